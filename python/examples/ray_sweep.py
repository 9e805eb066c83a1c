"""A sweep fanned out over Ray tasks in local mode, one shard each, merged by servo_sim.merge.

    python python/examples/ray_sweep.py [SWEEP.toml] [--shards 4] [--out out/ray-sweep]

Each Ray task runs `servo_sim.sweep(sweep, jobs=1, shard=(i, n), out=DIR/shard-i)` (the cases
i, i + n, ...; the GIL is released while they run) and writes a shard directory as
`servo-sim sweep --shard i/n` would; `servo_sim.merge` (or `servo-sim merge DIR/shard-*`)
joins them into DIR/merged, the same files one whole run writes. The default sweep is
host-sim/sweeps/payload-grid.toml (18 cases of 10 s). On a cluster, `ray.init(address=...)`
instead of the local one is the only change; the shard directories must then be on a shared
file system (or returned as rows and written by the driver).
"""

import argparse
import pathlib
import time

import ray

import servo_sim

ROOT = pathlib.Path(__file__).resolve().parents[2]


@ray.remote(num_cpus=1)
def shard(sweep_path, i, n, out):
    import servo_sim  # each worker process imports the package itself

    r = servo_sim.sweep(sweep_path, jobs=1, shard=(i, n), out=out)
    return out, r["run"]["cases"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", nargs="?", default=str(ROOT / "host-sim/sweeps/payload-grid.toml"))
    ap.add_argument("--shards", type=int, default=4)
    ap.add_argument("--out", default="out/ray-sweep")
    a = ap.parse_args()
    out = pathlib.Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)

    ray.init(include_dashboard=False, log_to_driver=False)
    t0 = time.perf_counter()
    futures = [
        shard.remote(str(pathlib.Path(a.sweep).resolve()), i, a.shards, str(out / f"shard-{i}"))
        for i in range(a.shards)
    ]
    done = ray.get(futures)
    wall = time.perf_counter() - t0
    ray.shutdown()
    for d, cases in done:
        print(f"  {d}: {cases} cases")

    merged = servo_sim.merge([d for d, _ in done], out=out / "merged")
    s = merged["summary"]
    rms = s["metrics"]["rms_task_error_mm"]
    print(
        f"{s['sweep']}: {s['cases']} cases on {a.shards} Ray tasks in {wall:.1f} s; "
        f"rms_task_error_mm p50 {rms['p50']:.4f}, p95 {rms['p95']:.4f}, max {rms['max']:.4f}"
    )
    print(f"merged into {out / 'merged'}")


if __name__ == "__main__":
    main()
