"""Type stubs of the Rust extension `leadpredict._core`."""

from os import PathLike
from typing import Any, Literal, Optional, Sequence, TypedDict, Union, overload

import numpy as np
import numpy.typing as npt

Path = Union[str, PathLike[str]]
FloatArray = npt.NDArray[np.float64]

class LeadpredictError(ValueError):
    """Bad input or a failed run; the message is the one the leadpredict CLI prints."""

class Road:
    """A road profile: piecewise-constant grade over distance."""

    @staticmethod
    def from_csv(path: Path) -> Road:
        """Reads a `s_m,grade` CSV; errors name the file and the line."""
    @staticmethod
    def from_bins(s_m: Sequence[float], grade: Sequence[float], name: str = "road") -> Road: ...
    @property
    def name(self) -> str: ...
    @property
    def start(self) -> float: ...
    @property
    def end(self) -> float: ...
    @property
    def length(self) -> float: ...
    def __len__(self) -> int: ...
    @overload
    def grade(self, s: float) -> float: ...
    @overload
    def grade(self, s: FloatArray) -> FloatArray: ...
    @overload
    def angle(self, s: float) -> float: ...
    @overload
    def angle(self, s: FloatArray) -> FloatArray: ...
    @overload
    def elevation(self, s: float) -> float: ...
    @overload
    def elevation(self, s: FloatArray) -> FloatArray: ...
    def mean_grade(self, a: float, b: float) -> float: ...
    def bins(self) -> tuple[FloatArray, FloatArray]: ...

def truck_presets() -> list[str]: ...
def truck_preset(name: str) -> dict[str, Any]: ...

class Prediction(TypedDict):
    t: FloatArray
    s: FloatArray
    v: FloatArray
    std: Optional[FloatArray]

class Predictor:
    """A predictor of the truck ahead by name (see `Predictor.names()`)."""

    def __init__(self, name: str, road: Road) -> None: ...
    @staticmethod
    def names() -> list[str]: ...
    @property
    def name(self) -> str: ...
    def observe(self, t: float, position: float, speed: float) -> None: ...
    def predict(self, horizon_s: float = 150.0, dt_s: float = 1.0) -> Prediction: ...
    @property
    def is_trained(self) -> bool: ...
    @property
    def believed_controller(self) -> Optional[str]: ...
    def estimates(self) -> dict[str, Any]: ...
    def reset(self) -> None: ...

class Plan(TypedDict):
    t: FloatArray
    v: FloatArray
    gap: FloatArray
    traction_n: FloatArray
    brake_n: FloatArray

class FollowerCommand(TypedDict):
    engine_torque_nm: float
    brake_force_n: float
    speed_after_mps: float
    gear: int
    status: dict[str, Any]
    plan: Optional[Plan]

class MpcFollower:
    """The predictor + MPC follower with a model of its own truck."""

    def __init__(
        self,
        road: Road,
        config: Union[dict[str, Any], str, None] = None,
        predictor: str = "auto",
        truck: str = "vecto40t",
        mass_kg: Optional[float] = None,
        drafting: bool = False,
        max_step_s: float = 0.1,
        until_trained: str = "truck_prior",
    ) -> None: ...
    def command(
        self,
        t: float,
        position_m: float,
        speed_mps: float,
        gap_m: Optional[float] = None,
        relative_speed_mps: Optional[float] = None,
        dt_s: float = 1.0,
    ) -> FollowerCommand: ...
    def plan(self) -> Optional[Plan]: ...
    @property
    def fuel_g(self) -> float: ...
    @property
    def believed_controller(self) -> Optional[str]: ...
    def predicted_leader_speed(self, ahead_s: float) -> float: ...
    @property
    def config(self) -> dict[str, Any]: ...
    def solve_times_ms(self) -> FloatArray: ...

def simulate(scenario: Path, out: Optional[Path] = None) -> dict[str, Any]: ...
def compare(scenario: Path, out: Optional[Path] = None) -> dict[str, Any]: ...
def evaluate(
    log: Path,
    road: Path,
    predictor: str,
    train_until: float = 1200.0,
    horizon: float = 150.0,
    out: Optional[Path] = None,
) -> dict[str, Any]: ...
def sweep(
    gaps: Sequence[float] = ...,
    masses_t: Sequence[float] = ...,
    drafting: Sequence[bool] = ...,
    distance_km: Optional[float] = None,
    out: Optional[Path] = None,
    seeds: int = 1,
    cc: Path = "scenarios/long_haul_cc.toml",
    lacc: Path = "scenarios/long_haul_lacc.toml",
) -> list[dict[str, Any]]: ...

def sweep_plan(
    gaps: Sequence[float] = ...,
    masses_t: Sequence[float] = ...,
    drafting: Sequence[bool] = ...,
    distance_km: Optional[float] = None,
    seeds: int = 1,
    cc: Path = "scenarios/long_haul_cc.toml",
    lacc: Path = "scenarios/long_haul_lacc.toml",
) -> str:
    """The grid `leadpredict sweep` runs for these arguments, as plan-file text for
    `python -m leadpredict.study` (scenario paths absolute)."""

class PlanCells(TypedDict):
    run: Literal["compare", "simulate", "sumo"]
    out: Optional[str]
    cells: list[dict[str, Any]]

def plan_cells(plan: Path) -> PlanCells: ...
def run_cell(plan: Path, index: int) -> dict[str, Any]: ...

class SumoCell(TypedDict):
    cell: str
    scenario: str
    toml: str
    seed: Optional[int]

def sumo_cell(plan: Path, index: int) -> SumoCell:
    """Cell `index` of a `run = "sumo"` plan as the leadpredict-sumo scenario file it runs: its
    TOML text (the cell's keys set, `sumocfg` absolute) and the seed the cell sets (None: the
    file's and the .sumocfg's)."""

LeaderTuple = tuple[str, float, float, float]
Lane = tuple[float, Sequence[tuple[float, float, float]]]

class SumoScenario:
    """A `leadpredict-sumo` scenario file (the TOML of `leadpredict-sumo run`), read and checked
    as the plugin reads it; errors carry its messages naming the file and the field."""

    @staticmethod
    def from_toml(path: Path, seed: Optional[int] = None, end_s: Optional[float] = None) -> SumoScenario:
        """`seed` and `end_s` override the file's as `leadpredict-sumo run --seed/--end` do (the
        seed is also SUMO's traffic seed in `sumo_args`)."""
    def sumo_args(self) -> list[str]:
        """SUMO's command line without the binary, as the plugin starts SUMO."""
    @property
    def end_s(self) -> Optional[float]:
        """Where the run stops [s]: the file's `end_s`, else the .sumocfg's end."""
    @property
    def seed(self) -> int:
        """Seed of the trucks' sensor noise."""
    @property
    def radar_range_m(self) -> float: ...
    @property
    def control_period_s(self) -> float: ...
    @property
    def drafting(self) -> bool:
        """Whether the drag depends on the gaps: then give `SumoTruck.step` the gap behind."""
    def controller(self, vtype: str) -> Optional[Literal["cc", "lacc", "acc", "mpc"]]:
        """The controller of a vType, or None: SUMO drives it."""
    def route(self, name: str, edges: Sequence[str], lanes: Sequence[Lane],
              offsets: Sequence[float]) -> SumoRoute:
        """A route from each edge's rightmost lane, `(length [m], 3D shape)`, and SUMO's driving
        distance to each edge's start [m]: the plugin's slope map."""
    def truck(self, vehicle_id: str, vtype: str, route: SumoRoute, t: float, route_index: int,
              road_id: str, lane_position_m: float, speed_mps: float) -> SumoTruck:
        """A truck of a controlled vType that departed at `t` [s] where SUMO reports it."""

class SumoRoute:
    """One route of a SUMO scenario: route positions and the slope map."""

    def position(self, route_index: int, road_id: str, lane_position_m: float) -> float:
        """Distance along the route [m] of SUMO's (route index, road id, lane position)."""
    @property
    def length(self) -> float: ...
    @property
    def road(self) -> Road: ...

class SumoTruck:
    """A truck of a controlled vType: our truck model under the scenario's controller (CC/LACC
    leader with its ACC, or the ACC/MPC follower) behind the plugin's safety layer."""

    def step(self, t: float, dt_s: float, speed_mps: float, route_index: int, road_id: str,
             lane_position_m: float, leader: Optional[LeaderTuple] = None,
             gap_behind_m: Optional[float] = None) -> float:
        """One SUMO step: SUMO's speed and route place, the vehicle ahead in radar range
        `(id, gap [m], speed [m/s], length [m])` or None, the gap behind [m] or None; returns
        the speed to ask SUMO for [m/s]."""
    def solve_pending(self) -> None:
        """Runs a pending QP solve (followers with `solve_latency_s` > 0)."""
    @property
    def controller(self) -> Literal["cc", "lacc", "acc", "mpc"]: ...
    @property
    def fuel_g(self) -> float:
        """Fuel of the truck model so far (our VECTO map) [g]."""
    @property
    def distance_m(self) -> float: ...
    @property
    def brake_energy_j(self) -> float: ...
    @property
    def safety_interventions(self) -> int: ...
    @property
    def gear(self) -> int: ...
