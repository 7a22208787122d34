from typing import Any, Union

import pandas

from ._core import (
    LeadpredictError as LeadpredictError,
    MpcFollower as MpcFollower,
    Predictor as Predictor,
    Road as Road,
    SumoRoute as SumoRoute,
    SumoScenario as SumoScenario,
    SumoTruck as SumoTruck,
    compare as compare,
    evaluate as evaluate,
    plan_cells as plan_cells,
    run_cell as run_cell,
    simulate as simulate,
    sumo_cell as sumo_cell,
    sweep_plan as sweep_plan,
    truck_preset as truck_preset,
    truck_presets as truck_presets,
)

def sweep(*args: Any, **kwargs: Any) -> Union["pandas.DataFrame", list[dict[str, Any]]]: ...
def flatten(result: dict[str, Any], prefix: str = "") -> dict[str, Any]: ...
def frame(result: Union[dict[str, Any], list[dict[str, Any]]]) -> "pandas.DataFrame": ...
