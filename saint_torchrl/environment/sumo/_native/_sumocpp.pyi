# Types of the compiled module (source: _native/interval.cpp; loaded by native.py).
from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

SUMO_VERSION: str

class Interval:
    def __init__(
        self,
        max_vehicles: int,
        leader_lookahead: float,
        lane_roles: Mapping[str, int],
        classes: Sequence[tuple[str, bool, float, float, float]],
    ) -> None: ...
    def reset(self) -> None: ...
    def set_equipped_gap(self, gap: float) -> None: ...
    def take_collisions(self) -> list[tuple[float, str, str, str, str, float, float, str, str]]: ...
    @property
    def equipped_gap(self) -> float: ...
    @property
    def used(self) -> int: ...
    @property
    def slots(self) -> int: ...
    def run(
        self,
        speed: npt.NDArray[np.float32],
        accel: npt.NDArray[np.float32],
        gap: npt.NDArray[np.float32],
        leader_speed: npt.NDArray[np.float32],
        leader_slot: npt.NDArray[np.int32],
        role: npt.NDArray[np.int8],
        collisions: npt.NDArray[np.int64],
        arrivals: npt.NDArray[np.int64],
        equipped: npt.NDArray[np.bool_],
        length: npt.NDArray[np.float32],
        sigma: npt.NDArray[np.float32],
        serial: npt.NDArray[np.int64],
        previous_used: int,
    ) -> int: ...

def start(command: Sequence[str]) -> None: ...
def load(args: Sequence[str]) -> None: ...
def close() -> None: ...
def is_loaded() -> bool: ...
def time() -> float: ...
def parameter(object_id: str, key: str) -> str: ...
def runtime_version() -> str: ...
def vehicle_positions() -> list[tuple[str, int, float, float]]: ...
def _py_hypot(x: float, y: float) -> float: ...
def raw_episode(
    command: Sequence[str],
    gaps: Sequence[float],
    steps_per_decision: int,
    initial_gap: float,
    equipped_types: Sequence[str],
    reads: bool,
    leader_lookahead: float,
) -> float: ...
