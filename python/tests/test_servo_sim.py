"""servo_sim against host-sim's own figures (README's tables) and its refusals."""

import os
import pathlib

import numpy as np
import pytest

import servo_sim

ROOT = pathlib.Path(__file__).resolve().parents[2]
DEFAULT_TOML = ROOT / "host-sim" / "scenarios" / "default.toml"


def short(duration=1.0):
    """The default scenario as a dict, `duration` s long."""
    d = servo_sim.default_scenario()
    d["simulation"]["duration"] = duration
    return d


@pytest.fixture(scope="module")
def default_run():
    return servo_sim.run()


def test_default_run_matches_readme(default_run):
    s = default_run["summary"]
    # README: lugre 0.0357 mm rms, 0.0864 mm max, 8.15 / 1.25 A
    assert s["name"] == "seed-1 circle, stiff friction"
    assert s["compensation"] == "lugre" and s["plant_friction"] == "stiff"
    assert round(s["rms_task_error_mm"], 4) == 0.0357
    assert round(s["max_task_error_mm"], 4) == 0.0864
    assert [round(i, 2) for i in s["peak_current_a"]] == [8.15, 1.25]
    assert s["faults"] == [] and s["sim_seconds"] == 10.0
    assert "diverged" not in s


def test_trace_columns(default_run):
    t = default_run["trace"]
    assert list(t) == servo_sim.TRACE_COLUMNS
    assert len(servo_sim.TRACE_COLUMNS) == 25
    # 1 kHz for 10 s: rows at 1 ms .. 10 s
    assert all(a.dtype == np.float64 and a.shape == (10000,) for a in t.values())
    assert t["t"][0] == pytest.approx(1e-3) and t["t"][-1] == pytest.approx(10.0)
    assert np.allclose(np.diff(t["t"]), 1e-3)
    # no thermal model in the default scenario
    assert np.isnan(t["temp1"]).all() and np.isnan(t["temp_est2"]).all()
    # the RMS task error, recomputed from the trace's columns, is the summary's
    e = np.hypot(t["x"] - t["x_d"], t["y"] - t["y_d"])
    rms = 1e3 * np.sqrt(np.mean(e**2))
    assert rms == pytest.approx(default_run["summary"]["rms_task_error_mm"], rel=1e-3)


def test_path_text_dict_pathlike_agree_bit_for_bit():
    text = DEFAULT_TOML.read_text().replace("duration = 10.0", "duration = 1.0")
    assert "duration = 1.0" in text
    d = short()
    runs = [servo_sim.run(text), servo_sim.run(d)]
    for r in runs[1:]:
        for k, a in runs[0]["trace"].items():
            np.testing.assert_array_equal(a, r["trace"][k], err_msg=k)
        for k in ("rms_task_error_mm", "max_task_error_mm", "peak_current_a"):
            assert r["summary"][k] == runs[0]["summary"][k]
    assert runs[0]["summary"]["sim_seconds"] == 1.0
    assert runs[0]["trace"]["t"].shape == (1000,)


def test_path_and_pathlike(default_run, tmp_path):
    p = tmp_path / "short.toml"
    p.write_text(DEFAULT_TOML.read_text().replace("duration = 10.0", "duration = 1.0"))
    a, b = servo_sim.run(str(p)), servo_sim.run(p)
    np.testing.assert_array_equal(a["trace"]["q1"], b["trace"]["q1"])
    full = servo_sim.run(os.fspath(DEFAULT_TOML))
    assert full["summary"]["rms_task_error_mm"] == default_run["summary"]["rms_task_error_mm"]


def test_bad_field_names_field():
    d = short()
    d["trajectory"]["radius"] = -0.25
    with pytest.raises(servo_sim.ScenarioError, match=r"trajectory\.radius = -0\.25"):
        servo_sim.run(d)
    d = short()
    d["motor"]["resistance"] = [0.6, -0.6]
    with pytest.raises(ValueError, match=r"motor\.resistance .*elbow"):
        servo_sim.run(d)
    d = short()
    d["simulation"]["bogus"] = 1
    with pytest.raises(servo_sim.ScenarioError, match="bogus"):
        servo_sim.run(d)
    with pytest.raises(servo_sim.ScenarioError, match="missing.toml"):
        servo_sim.run("missing.toml")
    with pytest.raises(servo_sim.ScenarioError, match="compensation"):
        servo_sim.run(short(), compensation="magic")
    with pytest.raises(TypeError):
        servo_sim.run(42)


def test_compensation_override():
    a = servo_sim.run(short(), compensation="none")["summary"]
    b = servo_sim.run(short(), compensation="lugre")["summary"]
    assert a["compensation"] == "none" and b["compensation"] == "lugre"
    assert a["rms_task_error_mm"] > b["rms_task_error_mm"]


def test_compare_matches_readme():
    r = servo_sim.compare()
    cases = r["summary"]["cases"]
    assert r["summary"]["scenario"] == "seed-1 circle, stiff friction"
    names = [c["name"] for c in cases]
    assert names == ["none", "static", "lugre", "friction-free reference"]
    rms = [round(c["rms_task_error_mm"], 4) for c in cases]
    assert rms == [0.3821, 0.0485, 0.0357, 0.0508]
    assert [round(c["max_task_error_mm"], 4) for c in cases] == [0.4578, 0.0681, 0.0864, 0.0676]
    assert [c["plant_friction"] for c in cases] == ["stiff", "stiff", "stiff", "none"]
    assert set(r["traces"]) == set(names)
    assert r["traces"]["none"]["x"].shape == (10000,)


def test_diverged_raises():
    # host-sim's own divergence case: a viscous friction of 100 N m s/rad in the cascade
    # scenario, integrated without an error bound, leaves the bounds at the first tick
    text = (ROOT / "host-sim" / "scenarios" / "cascade.toml").read_text()
    for old, new in [
        ("viscous_friction = 0.0", "viscous_friction = 100.0"),
        ("duration = 10.0", "duration = 0.05"),
        ("substeps = 1\n", "substeps = 1\ntolerance = 1e300\n"),
    ]:
        assert old in text
        text = text.replace(old, new)
    with pytest.raises(servo_sim.DivergedError, match=r"tick 1\)"):
        servo_sim.run(text)
    assert issubclass(servo_sim.DivergedError, RuntimeError)
    assert issubclass(servo_sim.ScenarioError, ValueError)


SWEEP = """
name = "py-test"
seed = 3
rank_by = "rms_task_error_mm"
worst = 1

[overrides]
simulation.duration = 0.5

[[variables]]
field = "friction.compensation"
values = ["static", "lugre"]

[[variables]]
field = "plant.payload"
values = [0.0, 1.0]
"""


def test_sweep_and_shards_merge(tmp_path):
    whole = servo_sim.sweep(SWEEP, jobs=2)
    rows = whole["rows"]
    assert whole["summary"]["cases"] == 4 and whole["run"]["cases"] == 4
    assert list(rows["index"]) == [0, 1, 2, 3]
    assert rows["friction.compensation"] == ["static", "static", "lugre", "lugre"]
    assert list(rows["plant.payload"]) == [0.0, 1.0, 0.0, 1.0]
    assert (rows["rms_task_error_mm"] > 0).all() and (rows["faults"] == 0).all()
    # each case is its scenario run alone (with the seed the sweep drew for it)
    d = short(0.5)
    d["simulation"]["seed"] = int(rows["seed"][3])
    d["friction"]["compensation"] = "lugre"
    d.setdefault("plant", {})["payload"] = 1.0
    alone = servo_sim.run(d)["summary"]["rms_task_error_mm"]
    assert rows["rms_task_error_mm"][3] == alone
    # two shards written and merged give the same rows
    dirs = [tmp_path / f"shard{i}" for i in range(2)]
    for i, o in enumerate(dirs):
        part = servo_sim.sweep(SWEEP, jobs=1, shard=(i, 2), out=o)
        assert list(part["rows"]["index"]) == [i, i + 2]
        assert (o / "cases.csv").is_file()
    merged = servo_sim.merge(dirs, out=tmp_path / "merged")
    np.testing.assert_array_equal(merged["rows"]["rms_task_error_mm"], rows["rms_task_error_mm"])
    assert merged["summary"] == whole["summary"]
    with pytest.raises(servo_sim.ScenarioError, match="shard"):
        servo_sim.sweep(SWEEP, shard="2/2")
    with pytest.raises(servo_sim.ScenarioError, match="plant.bogus"):
        servo_sim.sweep(SWEEP.replace("plant.payload", "plant.bogus"))
