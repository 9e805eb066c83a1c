"""The default comparison (servo-sim compare) from Python, plotted with matplotlib.

    python python/examples/compare_plot.py [SCENARIO.toml] [--out compare_py.png]

Runs the four cases (compensation none, static, lugre and the friction-free reference),
prints README's table and saves the end-effector paths and the task-space error against time.
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import servo_sim  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario", nargs="?", help="scenario TOML (default: the embedded one)")
    ap.add_argument("--out", default="compare_py.png", help="PNG written")
    a = ap.parse_args()

    r = servo_sim.compare(a.scenario)
    print(f"{'case':<26} {'rms [mm]':>9} {'max [mm]':>9} {'i1 [A]':>7} {'i2 [A]':>7}")
    for c in r["summary"]["cases"]:
        i1, i2 = c["peak_current_a"]
        print(
            f"{c['name']:<26} {c['rms_task_error_mm']:>9.4f} {c['max_task_error_mm']:>9.4f}"
            f" {i1:>7.2f} {i2:>7.2f}"
        )

    fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(13, 5.5))
    first = next(iter(r["traces"].values()))
    ax_path.plot(first["x_d"], first["y_d"], "b-", lw=2.5, label="ideal")
    for name, t in r["traces"].items():
        ax_path.plot(t["x"], t["y"], lw=1, label=name)
        err_mm = 1e3 * np.hypot(t["x"] - t["x_d"], t["y"] - t["y_d"])
        ax_err.plot(t["t"], err_mm, lw=0.8, label=name)
    ax_path.set(title="End-effector paths", xlabel="x [m]", ylabel="y [m]", aspect="equal")
    ax_err.set(title="Task-space error", xlabel="t [s]", ylabel="|p - p_d| [mm]")
    for ax in (ax_path, ax_err):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(r["summary"]["scenario"])
    fig.tight_layout()
    fig.savefig(a.out, dpi=110)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
