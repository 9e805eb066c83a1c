"""host-sim's closed-loop servo simulations from Python.

The firmware-core drives and the simulated two-link arm of host-sim, built as a native
module (pyo3, maturin). A scenario is a path (str or os.PathLike), TOML text or a dict with
the sections and fields of a scenario file (see ``default_scenario()``); None is the embedded
default (the seed-1 circle, 10 s).

- ``run(scenario=None, compensation=None)``: one scenario; ``{"summary": dict, "trace":
  {column: numpy.ndarray}}``, the summary as ``servo-sim run`` writes summary.json, the trace
  with trace.csv's columns (``TRACE_COLUMNS``) at the trace rate, float64, NaN where a
  temperature has no model.
- ``compare(scenario=None)``: the four cases of ``servo-sim compare`` (compensation none,
  static, lugre and the friction-free reference); ``{"summary": dict, "traces": {case:
  trace}}``.
- ``sweep(sweep, jobs=None, shard=None, out=None)``: a sweep file (path, TOML text or dict)
  on ``jobs`` threads, optionally one shard ``"I/N"`` or ``(I, N)``; ``{"summary", "run",
  "rows"}``, rows as columns. With ``out`` the sweep directory is written as ``servo-sim
  sweep`` writes it (for ``merge``).
- ``merge(dirs, out=None)``: shard directories joined as ``servo-sim merge`` does.

A scenario or sweep host-sim refuses raises ``ScenarioError`` (a ``ValueError``) with
host-sim's message, which names the field and value; a run that left its bounds raises
``DivergedError`` (a ``RuntimeError``). Simulations run with the GIL released.
"""

from ._servo_sim import (
    TRACE_COLUMNS,
    DivergedError,
    ScenarioError,
    compare,
    default_scenario,
    merge,
    run,
    sweep,
)

__all__ = [
    "TRACE_COLUMNS",
    "DivergedError",
    "ScenarioError",
    "compare",
    "default_scenario",
    "merge",
    "run",
    "sweep",
]
