"""leadpredict: predict the speed of the truck ahead and follow it with a fuel-saving MPC.

The Rust core in-process: `Road`, truck presets, every `Predictor` by name, the `MpcFollower`,
and the commands `simulate`, `compare`, `evaluate`, `sweep` returning what the CLI's JSON/CSV
files hold; `SumoScenario` and its `SumoTruck`s drive SUMO's trucks from a TraCI script as
`leadpredict-sumo` does. Errors raise `LeadpredictError` (a `ValueError`) with the CLI's message.
`python -m leadpredict.study plan.toml` runs a grid of them on Ray.
"""

from ._core import (
    LeadpredictError,
    MpcFollower,
    Predictor,
    Road,
    compare,
    evaluate,
    plan_cells,
    run_cell,
    simulate,
    sumo_cell,
    sweep_plan,
    truck_preset,
    truck_presets,
)
from ._core import sweep as _sweep

try:
    from ._core import SumoRoute, SumoScenario, SumoTruck
except ImportError:  # built without the `sumo` feature (python/Cargo.toml)
    pass

__all__ = [
    "LeadpredictError",
    "MpcFollower",
    "Predictor",
    "Road",
    "SumoRoute",
    "SumoScenario",
    "SumoTruck",
    "compare",
    "evaluate",
    "frame",
    "plan_cells",
    "run_cell",
    "simulate",
    "sumo_cell",
    "sweep",
    "sweep_plan",
    "truck_preset",
    "truck_presets",
]


def sweep(*args, **kwargs):
    """`leadpredict sweep`: the rows of sweep.csv, a pandas DataFrame where pandas is installed
    (else a list of dicts). Same arguments as the CLI: gaps, masses_t, drafting, distance_km,
    out (writes sweep.csv and sweep.svg there), cc, lacc."""
    rows = _sweep(*args, **kwargs)
    try:
        import pandas
    except ImportError:
        return rows
    return pandas.DataFrame(rows)


def flatten(result, prefix=""):
    """A nested result dict as one flat dict with dotted keys (`follower.fuel_kg`)."""
    flat = {}
    for key, value in result.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def frame(result):
    """A result as a pandas DataFrame: `compare` one row per mode (with the report's top-level
    fields on each), `sweep` or a list of rows one row each, `simulate`/`evaluate` one row of
    flattened fields."""
    import pandas

    if isinstance(result, list):
        return pandas.DataFrame([flatten(r) for r in result])
    if "modes" in result:
        top = {k: v for k, v in result.items() if k != "modes"}
        return pandas.DataFrame([{**top, **flatten(m)} for m in result["modes"]])
    return pandas.DataFrame([flatten(result)])
