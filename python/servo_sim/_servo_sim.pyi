"""Type stubs of the native module servo_sim._servo_sim (see servo_sim's docstring)."""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ScenarioLike = Union[str, "os.PathLike[str]", Mapping[str, Any], None]
"""A path to a TOML file, TOML text, a dict of sections, or None (the embedded default)."""

Trace = Dict[str, npt.NDArray[np.float64]]
"""trace.csv's columns (TRACE_COLUMNS) as float64 arrays."""

TRACE_COLUMNS: List[str]
"""The trace's column names, in trace.csv's order."""

class ScenarioError(ValueError):
    """A scenario or sweep host-sim refuses; the message names the field and value."""

class DivergedError(RuntimeError):
    """A simulation left its bounds (what, which joint, when)."""

def run(scenario: ScenarioLike = None, compensation: Optional[str] = None) -> Dict[str, Any]:
    """Simulate one scenario (GIL released).

    compensation overrides the scenario's friction compensation: "none", "static" or "lugre".
    Returns {"summary": dict as summary.json, "trace": Trace}. Raises ScenarioError for a
    refused scenario and DivergedError for a diverged run.
    """

def compare(scenario: ScenarioLike = None) -> Dict[str, Any]:
    """The four cases of `servo-sim compare`: none, static, lugre, friction-free reference.

    Returns {"summary": {"scenario": name, "cases": [case summary, ...]},
    "traces": {case name: Trace}}.
    """

def sweep(
    sweep: Union[str, "os.PathLike[str]", Mapping[str, Any]],
    jobs: Optional[int] = None,
    shard: Union[str, Tuple[int, int], None] = None,
    out: Union[str, "os.PathLike[str]", None] = None,
) -> Dict[str, Any]:
    """Run a sweep (its base scenario relative to the file; to the working directory for text).

    jobs: worker threads (default: every core); shard: "I/N" or (I, N), the cases I, I+N, ...
    out: write the sweep directory there as `servo-sim sweep --out` does (merge reads it).
    Returns {"summary": dict as summary.json (over the cases run), "run": dict as run.json,
    "rows": {column: ndarray or list of str}}.
    """

def merge(
    dirs: Sequence[Union[str, "os.PathLike[str]"]],
    out: Union[str, "os.PathLike[str]", None] = None,
) -> Dict[str, Any]:
    """Join shard directories as `servo-sim merge` does; same result as sweep()."""

def default_scenario() -> Dict[str, Any]:
    """The embedded default scenario (host-sim/scenarios/default.toml) as a dict."""
