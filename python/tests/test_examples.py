"""The examples, run as a user would; each skipped where its package (matplotlib, ray) is not
installed (CI's environment has neither: `pip install matplotlib ray` to run them)."""

import pathlib
import subprocess
import sys

import pytest

from test_servo_sim import SWEEP

EXAMPLES = pathlib.Path(__file__).resolve().parents[1] / "examples"


def test_compare_plot(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "c.png"
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "compare_plot.py"), "--out", str(png)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert "lugre                         0.0357" in out
    assert png.stat().st_size > 10_000


def test_ray_sweep(tmp_path):
    pytest.importorskip("ray")
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP)
    out = subprocess.run(
        [sys.executable, str(EXAMPLES / "ray_sweep.py"), str(sweep), "--shards", "2",
         "--out", str(tmp_path / "o")],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    assert "py-test: 4 cases on 2 Ray tasks" in out
    assert (tmp_path / "o" / "merged" / "cases.csv").is_file()
