from ._servo_sim import (
    TRACE_COLUMNS as TRACE_COLUMNS,
    DivergedError as DivergedError,
    ScenarioError as ScenarioError,
    compare as compare,
    default_scenario as default_scenario,
    merge as merge,
    run as run,
    sweep as sweep,
)
