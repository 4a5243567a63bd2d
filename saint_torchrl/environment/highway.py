"""``SumoHighwayEnv``: a TorchRL environment over SUMO highway traffic."""

from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from saint_torchrl.environment.actions import (
    GAP_ACTIONS,
    MAX_GAP,
    MAX_TTC_THRESHOLD,
    MIN_GAP,
    TTC_ACTIONS,
    action_spec,
    gap_of_action,
    ttc_threshold_of_action,
)
from saint_torchrl.environment.conditions import (
    DECISION_INTERVAL,
    EPISODE_LENGTH,
    STEP_LENGTH,
    TRAFFIC_SETTINGS,
    UNUSED_SETTINGS,
)
from saint_torchrl.environment.demand import TrafficDemand, write_routes
from saint_torchrl.environment.measures import NEAR_COLLISION_GAP
from saint_torchrl.environment.render_modes import SUMO_GUI_MODES, make_render_view
from saint_torchrl.environment.rendering import DEFAULT_RENDER_SIZE
from saint_torchrl.environment.safety import SafetyThresholds
from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.environment.sumo import (
    DEFAULT_BACKEND,
    MAX_VEHICLES,
    IntervalRecord,
    Simulation,
    SumoError,
    VehicleClass,
    free_backend,
    make_simulation,
)
from saint_torchrl.environment.traffic import OBSERVATION_SIZE, TrafficMeter, traffic_spec
from saint_torchrl.environment.vehicles import ACC_PREFIX, HUMAN_PREFIX, LENGTH_BINS, AccVehicle, HumanDriver

__all__ = [
    "DECISION_INTERVAL",
    "EPISODE_LENGTH",
    "STEP_LENGTH",
    "TRAFFIC_SETTINGS",
    "UNUSED_SETTINGS",
    "SumoHighwayEnv",
]

logger = logging.getLogger(__name__)

# The paper's timing (STEP_LENGTH, DECISION_INTERVAL, EPISODE_LENGTH), the traffic-condition
# settings (TRAFFIC_SETTINGS) and the ones a scenario kind does not use (UNUSED_SETTINGS) are
# environment.conditions', imported above and re-exported here.


WORK_DIR_PREFIX = "saint-"  # private route folders: saint-<pid>-<random> in the temp folder


def _remove_orphaned_work_dirs() -> None:
    """Removes the private route folders of processes that died without closing their envs.

    A process killed with SIGKILL never runs ``close()``; its folder names its pid, so
    the next env in any process removes it once that pid is gone.
    """
    for folder in Path(tempfile.gettempdir()).glob(f"{WORK_DIR_PREFIX}*-*"):
        pid = folder.name[len(WORK_DIR_PREFIX) :].split("-", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:  # gone: nobody will close it
            shutil.rmtree(folder, ignore_errors=True)
        except PermissionError:  # alive, another user's
            continue


def _check_numbers(**values) -> None:
    """``ValueError`` naming the argument for anything that is not a real number (or is NaN)."""
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ValueError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
        if math.isnan(value):
            raise ValueError(f"{name} must be a number, got NaN")


class SumoHighwayEnv(EnvBase):
    """SAINT-ACC's environment: SUMO highway traffic with a share of ACC-equipped vehicles.

    One step is one decision: the ACC gap ``("acc", "action") + 1`` metres is applied to
    every equipped vehicle, SUMO advances ``decision_interval / step_length`` sub-steps,
    and every sub-step is measured. The env is reward-agnostic: it writes measurements
    under ``("next", "traffic")`` and rewards are transforms that read them together
    with ``("ttc", "threshold")``. ``("ttc", "action")`` (TTC* = 0.5 x action s) is
    passed through; the env only reports the TTC* in force as an observation feature.

    **How the gap is enforced.** Equipped vehicles drive SUMO's ACC car-following model
    (Milanés & Shladover 2014). The commanded gap is written as ``minGap`` of the
    equipped vehicle types (all equipped vehicles, present and future, at once); the
    ACC model regulates the bumper gap to ``minGap + tau * v`` with ``tau = 0.8 s`` by
    default, so at steady speed the gap is the commanded one plus 0.8 s x speed (see
    :class:`~saint_torchrl.environment.vehicles.AccVehicle`; tested on a platoon).

    Keys: ``observation`` [13] (see :mod:`saint_torchrl.environment.traffic` for each feature);
    ``traffic`` with per-sub-step ``time_to_collision``, ``near_collision``, ``valid``, ``mainline``,
    ``speed``, ``accel``, ``gap``, ``leader_speed`` of shape [K, S] (K sub-steps,
    S = ``max_vehicles`` slots; ``time_to_collision`` and ``gap`` are +inf where undefined, i.e. no
    leader within ``leader_lookahead``, and ``leader_speed`` is 0 there), per-slot ``equipped``,
    ``vehicle`` (the slot's vehicle as an episode-unique int64 serial, -1 when empty: a slot
    may hold another vehicle in the next interval),
    ``jerk`` (m/s^3 over the interval) and ``jerk_valid`` [S], and per-decision
    scalars [1]: ``near_collisions`` (flagged vehicle-sub-steps), ``collisions`` (new
    physical collisions, each counted once), ``equipped_collisions`` (those of them an
    equipped vehicle drove into), ``vehicles``, ``arrivals`` (vehicles that
    left the network during the interval: throughput), ``mean_speed``,
    ``mean_abs_accel``, ``mean_abs_jerk``, ``travel_time`` (segment length over the
    mainline space-mean speed) and ``congested_travel_time``, ``segment_delay`` (the mean
    delay to pass the segment of every vehicle on it, ramps included: the paper's "delay")
    and ``congested_delay``.

    Args:
        scenario: a catalogue name (``"onramp"``, ``"offramp"``, ``"roundabout"``) or a
            :class:`~saint_torchrl.environment.scenarios.Scenario`.
        penetration_rate: share of equipped vehicles in [0, 1].
        seed: base seed. Episode ``e`` draws its traffic and its SUMO ``--seed`` from
            ``(seed, e)``, so the same seed replays the same episodes.
        decision_interval: s between decisions; a whole multiple of ``step_length``.
        step_length: SUMO sim step in s (0.1; the paper gives none: docs/step_length.md).
        episode_length: s of simulated time per episode (paper: 7 min), a whole
            multiple of ``decision_interval``; episodes end truncated.
        mainline_inflow: veh/h per mainline lane (paper: 1800).
        merge_inflow: veh/h from the on-ramp.
        exit_inflow: veh/h leaving by the off-ramp.
        entry_inflow: veh/h entering at each arm of a roundabout.
        turning_shares: roundabouts: the share of entering vehicles taking the 1st, 2nd,
            ... exit (four arms: right, straight on, left), see
            :class:`~saint_torchrl.environment.demand.TrafficDemand`.
        backend: the simulation backend: ``"native"`` (the compiled interval loop, the
            default where it is built), ``"libsumo"`` (the default elsewhere) or ``"traci"``
            (see :data:`~saint_torchrl.environment.sumo.SIMULATION_BACKENDS`), or a
            :class:`~saint_torchrl.environment.sumo.simulation.Simulation` subclass to run instead
            (built with the env's network, lane roles and vehicle classes). None: ``"traci"``
            where sumo-gui runs (``gui=True``, ``render_mode="human"`` or
            ``"sumo_gui_rgb_array"``), else the default backend, or the next free one
            where an open simulation of this process holds it
            (:func:`~saint_torchrl.environment.sumo.free_backend`).
        gui: show ``sumo-gui`` (TraCI backend).
        render_mode: what :meth:`render` returns (:mod:`~saint_torchrl.environment.render_modes`):
            None (nothing), ``"rgb_array"`` (an ``[H, W, 3]`` uint8 top-down frame drawn in
            numpy: no display, any backend), ``"human"`` (sumo-gui's window on ``$DISPLAY``)
            or ``"sumo_gui_rgb_array"`` (sumo-gui's own view at each decision's end, on an
            Xvfb of the env's own where there is one).
        render_size: ``"rgb_array"``'s largest frame, ``(width, height)`` in pixels; the
            frame keeps the drawn region's aspect ratio.
        render_region: ``(x_min, y_min, x_max, y_max)`` in network metres that
            ``"rgb_array"`` draws (None: the whole network).
        sumo_binary: explicit path to ``sumo``/``sumo-gui``.
        max_vehicles: slots S of the per-vehicle tensors (default 512); more vehicles in the
            network raise an error naming this parameter, nothing is dropped.
        leader_lookahead: m within which leaders are found (TTC is +inf beyond).
        near_collision_gap: m (paper: 2.5).
        safety_thresholds: what the surrogate safety measures in ``traffic`` count against
            (:class:`~saint_torchrl.environment.safety.SafetyThresholds`: TET/TIT's TTC 1.5 s,
            DRAC 3 and MDRAC 3.4 m/s^2 with a 1 s reaction time, PET 2 s, hard braking 3 m/s^2).
        initial_gap: m, the gap in force before the first decision.
        initial_ttc_threshold: s, the TTC* in force before the first decision.
        driver: non-equipped driver model, or the name of a calibration in
            :data:`~saint_torchrl.environment.vehicles.DRIVER_PRESETS` (``"paper-regime"``, ``"v1"``).
        acc_vehicle: equipped vehicle model, or the name of one in
            :data:`~saint_torchrl.environment.vehicles.ACC_PRESETS` (``"iso-time-gap"``, the default,
            ``"safe-following"``, ``"sumo-default"``).
        time_to_teleport: SUMO's ``--time-to-teleport`` in s.
        work_dir: where route files go (default: a private temporary folder).
        first_episode: index of the first episode drawn from ``seed`` (and after every
            ``set_seed``): a resumed run passes the episodes it has done, so it goes on
            with the same seed's next episodes instead of replaying or colliding.

    Examples:
        >>> from saint_torchrl import SumoHighwayEnv
        >>> env = SumoHighwayEnv("onramp", penetration_rate=0.2, seed=1, episode_length=30)
        >>> td = env.rollout(5)
        >>> td["next", "traffic", "mean_speed"].shape
        torch.Size([5, 1])
        >>> env.close()
    """

    def __init__(
        self,
        scenario: str | Scenario = "onramp",
        *,
        penetration_rate: float = TrafficDemand.penetration_rate,
        seed: int = 0,
        decision_interval: float = DECISION_INTERVAL,
        step_length: float = STEP_LENGTH,
        episode_length: float = EPISODE_LENGTH,
        mainline_inflow: float = TrafficDemand.mainline_inflow,
        merge_inflow: float = TrafficDemand.merge_inflow,
        exit_inflow: float = TrafficDemand.exit_inflow,
        entry_inflow: float = TrafficDemand.entry_inflow,
        turning_shares: tuple[float, ...] = TrafficDemand.turning_shares,
        backend: str | type[Simulation] | None = None,
        gui: bool = False,
        render_mode: str | None = None,
        render_size: tuple[int, int] = DEFAULT_RENDER_SIZE,
        render_region: tuple[float, float, float, float] | None = None,
        sumo_binary: str | Path | None = None,
        max_vehicles: int = MAX_VEHICLES,
        leader_lookahead: float = 250.0,
        near_collision_gap: float = NEAR_COLLISION_GAP,
        safety_thresholds: SafetyThresholds = SafetyThresholds(),
        initial_gap: float = 10.0,
        initial_ttc_threshold: float = 4.0,
        driver: HumanDriver | str = HumanDriver(),
        acc_vehicle: AccVehicle | str = AccVehicle(),
        time_to_teleport: float = 300.0,
        work_dir: str | Path | None = None,
        first_episode: int = 0,
    ):
        if isinstance(driver, str):
            driver = HumanDriver.preset(driver)  # an unknown name fails here, listing the presets
        elif not isinstance(driver, HumanDriver):
            raise ValueError(f"driver must be a HumanDriver or a preset name, got {type(driver).__name__}")
        if isinstance(acc_vehicle, str):
            acc_vehicle = AccVehicle.preset(acc_vehicle)  # an unknown name fails here, listing the presets
        elif not isinstance(acc_vehicle, AccVehicle):
            raise ValueError(f"acc_vehicle must be an AccVehicle or a preset name, got {type(acc_vehicle).__name__}")
        if isinstance(scenario, str):
            scenario = Scenario.load(scenario)
        elif not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a catalogue name or a Scenario, got {type(scenario).__name__}")
        _check_numbers(
            penetration_rate=penetration_rate,
            decision_interval=decision_interval,
            step_length=step_length,
            episode_length=episode_length,
            mainline_inflow=mainline_inflow,
            merge_inflow=merge_inflow,
            exit_inflow=exit_inflow,
            entry_inflow=entry_inflow,
            leader_lookahead=leader_lookahead,
            near_collision_gap=near_collision_gap,
            initial_gap=initial_gap,
            initial_ttc_threshold=initial_ttc_threshold,
            time_to_teleport=time_to_teleport,
        )
        for name, value in dict(decision_interval=decision_interval, step_length=step_length).items():
            if not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number of seconds, got {value}")
        if isinstance(max_vehicles, bool) or not isinstance(max_vehicles, (int, np.integer)) or max_vehicles < 1:
            raise ValueError(f"max_vehicles must be a positive integer, got {max_vehicles!r}")
        self.demand = TrafficDemand(
            mainline_inflow,
            merge_inflow,
            exit_inflow,
            penetration_rate,
            entry_inflow,
            tuple(turning_shares) if isinstance(turning_shares, (list, tuple)) else turning_shares,
        )
        self.demand.validate(scenario)
        if not 0.001 <= step_length <= 1.0:
            raise ValueError(f"step_length must be in [0.001, 1] s, got {step_length}")
        steps = decision_interval / step_length
        if not decision_interval > 0 or abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ValueError(
                f"decision_interval must be a positive whole multiple of step_length={step_length} s "
                f"(e.g. 1.0 to 10.0 s), got {decision_interval}"
            )
        if not decision_interval <= episode_length <= 86400:
            raise ValueError(f"episode_length must be in [decision_interval, 86400] s, got {episode_length}")
        decisions = episode_length / decision_interval
        if abs(decisions - round(decisions)) > 1e-6:
            raise ValueError(
                f"episode_length must be a whole multiple of decision_interval={decision_interval} s "
                f"(an episode is whole decisions), got {episode_length}"
            )
        if not MIN_GAP <= initial_gap <= MAX_GAP:
            raise ValueError(f"initial_gap must be in [{MIN_GAP:g}, {MAX_GAP:g}] m, got {initial_gap}")
        if not 0.0 <= initial_ttc_threshold <= MAX_TTC_THRESHOLD:
            raise ValueError(
                f"initial_ttc_threshold must be in [0, {MAX_TTC_THRESHOLD:g}] s, got {initial_ttc_threshold}"
            )
        if not near_collision_gap > 0:
            raise ValueError(f"near_collision_gap must be > 0 m, got {near_collision_gap}")
        if not isinstance(safety_thresholds, SafetyThresholds):
            raise ValueError(
                f"safety_thresholds must be a SafetyThresholds (its fields: TET's TTC, DRAC, MDRAC, PET, "
                f"hard braking), got {type(safety_thresholds).__name__}"
            )
        self.safety_thresholds = safety_thresholds
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
        if isinstance(first_episode, bool) or not isinstance(first_episode, (int, np.integer)) or first_episode < 0:
            raise ValueError(f"first_episode must be a non-negative integer, got {first_episode!r}")
        self.first_episode = int(first_episode)
        if render_mode in SUMO_GUI_MODES:
            if isinstance(backend, str) and backend != "traci":
                raise ValueError(
                    f"render_mode={render_mode!r} runs sumo-gui, which needs backend='traci' (or none given), "
                    f"got backend={backend!r}; render_mode='rgb_array' draws on any backend"
                )
            gui = True
        if backend is None:
            backend = "traci" if gui else free_backend()
            if backend != DEFAULT_BACKEND and not gui:
                logger.info(
                    "another simulation of this process holds the %s backend: this env runs on %s (same answers)",
                    DEFAULT_BACKEND,
                    backend,
                )
        # checked before any SUMO: a sumo-gui mode without a display fails here, naming the fix
        self._view = make_render_view(render_mode, scenario.network, size=render_size, region=render_region)
        self.render_mode = render_mode
        super().__init__(device="cpu", batch_size=torch.Size([]))
        self.scenario = scenario
        self.decision_interval = float(decision_interval)
        self.step_length = float(step_length)
        self.steps_per_decision = int(round(steps))
        self.episode_length = float(episode_length)
        self.initial_gap = float(initial_gap)
        self.initial_ttc_threshold = float(initial_ttc_threshold)
        self.driver, self.acc_vehicle = driver, acc_vehicle
        self.max_vehicles = int(max_vehicles)
        classes = {}
        for length in LENGTH_BINS:
            classes[f"{HUMAN_PREFIX}{length}"] = VehicleClass(False, length, driver.sigma)
            classes[f"{ACC_PREFIX}{length}"] = VehicleClass(True, length, 0.0)
        # Constructing the env starts no SUMO (ParallelEnv builds one in the parent
        # just to read specs); the simulation starts at the first reset.
        self._sim = make_simulation(
            backend,
            scenario.net_file,
            scenario.lane_roles(),
            classes,
            gui=gui,
            sumo_binary=sumo_binary,
            step_length=self.step_length,
            max_vehicles=self.max_vehicles,
            leader_lookahead=leader_lookahead,
            time_to_teleport=time_to_teleport,
        )
        self._meter = TrafficMeter(
            decision_interval=self.decision_interval,
            segment_length=scenario.segment_length,
            congested_speed=scenario.congested_speed,
            speed_limit=scenario.speed_limit,
            lane_km=scenario.role_lane_length_km(),
            ramp_length=scenario.ramp_length,
            max_accel=driver.accel,
            max_decel=driver.decel,
            near_collision_gap=near_collision_gap,
            thresholds=safety_thresholds,
            native=self._sim.backend == "native",  # the native backend measures in C++ too
        )
        self._record = IntervalRecord(self.steps_per_decision, self.max_vehicles)
        self._own_work_dir = work_dir is None
        if work_dir is None:
            _remove_orphaned_work_dirs()
            work_dir = tempfile.mkdtemp(prefix=f"{WORK_DIR_PREFIX}{os.getpid()}-")
        self._work_dir = Path(work_dir)
        self._work_dir.mkdir(parents=True, exist_ok=True)
        self._route_file = self._work_dir / f"episode-{id(self):x}.rou.xml"
        self._make_specs()
        self._set_seed(int(seed))
        self._gap, self._ttc_threshold = self.initial_gap, self.initial_ttc_threshold
        self.last_episode_counts: dict[str, int] = {}

    # ----------------------------------------------------------------- specs
    def _make_specs(self) -> None:
        self.action_spec = action_spec()
        self.observation_spec = Composite(
            observation=Unbounded((OBSERVATION_SIZE,), dtype=torch.float32),
            traffic=traffic_spec(self.steps_per_decision, self.max_vehicles),
        )
        # Rewards are transforms (saint_torchrl.method.rewards); the env itself emits none.
        self.reward_spec = Composite()
        self.done_spec = Composite(
            done=Categorical(2, shape=(1,), dtype=torch.bool),
            terminated=Categorical(2, shape=(1,), dtype=torch.bool),
            truncated=Categorical(2, shape=(1,), dtype=torch.bool),
        )

    # ----------------------------------------------------------------- seeding
    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            raise ValueError("seed must be an explicit integer (SUMO's --random is never used)")
        self._base_seed = int(seed)
        self._episode = self.first_episode

    # ----------------------------------------------------------------- episodes
    def episode_inputs(self, route_file: str | Path | None = None) -> tuple[Path, int]:
        """Writes the next episode's route file and returns it with that episode's SUMO seed.

        What a plain SUMO loop needs to replay exactly the episode the next ``reset()``
        starts (``benchmarks/env_overhead.py`` does). Does not advance the episode count.

        Args:
            route_file: where to write (default: the env's own route file).
        """
        sequence = np.random.SeedSequence([self._base_seed, self._episode])
        traffic_sequence, sumo_sequence = sequence.spawn(2)
        sumo_seed = int(sumo_sequence.generate_state(1)[0] & 0x7FFFFFFF)
        path = Path(route_file) if route_file is not None else self._route_file
        self._work_dir.mkdir(parents=True, exist_ok=True)
        self.last_episode_counts = write_routes(
            path,
            self.scenario,
            self.demand,
            horizon=self.episode_length,
            rng=np.random.default_rng(traffic_sequence),
            driver=self.driver,
            acc_vehicle=self.acc_vehicle,
            initial_gap=self.initial_gap,
        )
        return path, sumo_seed

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        route_file, sumo_seed = self.episode_inputs()
        self._episode += 1
        if self._view is not None:
            self._view.before_start(self._sim)
        self._sim.start(route_file, sumo_seed)
        self._gap, self._ttc_threshold = self.initial_gap, self.initial_ttc_threshold
        self._sim.set_equipped_gap(self._gap)
        self._meter.reset()
        false = torch.zeros(1, dtype=torch.bool)
        return TensorDict(
            {
                "observation": self._meter.initial_observation(self._ttc_threshold, self._gap),
                "traffic": self._meter.empty(self.steps_per_decision, self.max_vehicles),
                "done": false,
                "terminated": false.clone(),
                "truncated": false.clone(),
            },
            batch_size=[],
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self._sim.running:
            raise RuntimeError("step() before reset(): call env.reset() first")
        self._gap = gap_of_action(self._action(tensordict, "acc"))
        self._ttc_threshold = ttc_threshold_of_action(self._action(tensordict, "ttc"))
        traffic, observation, truncated = self._run_decision()
        return TensorDict(
            {
                "observation": observation,
                "traffic": traffic,
                "done": torch.tensor([truncated]),
                "terminated": torch.zeros(1, dtype=torch.bool),
                "truncated": torch.tensor([truncated]),
            },
            batch_size=[],
        )

    def _run_decision(self, vehicle_gaps: tuple[np.ndarray, np.ndarray] | None = None):
        """One interval at the gap in force: (traffic, observation, truncated).

        ``vehicle_gaps``: (record columns, gaps in m) of vehicles that hold a gap of their own
        (the multi-agent view's), commanded after the fleet's.
        """
        try:
            self._sim.set_equipped_gap(self._gap)
            if vehicle_gaps is not None:
                self._sim.set_vehicle_gaps(*vehicle_gaps)
            if self._view is not None:
                self._view.before_interval(self._sim)
            self._sim.run_interval(self._record)
        except SumoError as error:  # the simulation is closed: the next reset() starts a fresh one
            raise SumoError(
                f"{error} (scenario {self.scenario.name!r}, seed {self._base_seed}, episode {self._episode - 1})"
            ) from error
        traffic, observation = self._meter.measure(self._record, self._ttc_threshold, self._gap)
        truncated = self._sim.time >= self.episode_length - 1e-6
        return traffic, observation, truncated

    def _action(self, tensordict: TensorDictBase, group: str) -> int:
        """The ``(group, "action")`` index, checked against the action spec (its ``is_in`` decides).

        A one-element int64 tensor inside the grid is what every policy writes; it is
        accepted without asking the spec (``is_in`` costs ~0.1 ms, a twentieth of a
        decision's Python work). Anything else goes to the spec, which decides.
        """
        action = tensordict.get((group, "action"), None)
        top = (GAP_ACTIONS if group == "acc" else TTC_ACTIONS) - 1
        if action is None:
            raise KeyError(
                f"step() needs ({group!r}, 'action'): an int64 index in [0, {top}] "
                f"(see saint_torchrl.environment.actions)"
            )
        if isinstance(action, torch.Tensor) and action.dtype == torch.int64 and action.numel() == 1 and not action.ndim:
            index = int(action)
            if 0 <= index <= top:
                return index
        if not self.full_action_spec[group, "action"].is_in(action):
            raise ValueError(
                f"({group!r}, 'action') must be an int64 index in [0, {top}] "
                f"(saint_torchrl.environment.actions), got {action!r}"
            )
        return int(action)

    @property
    def simulation(self) -> Simulation:
        """The SUMO simulation (statistics, positions, the GUI's view and screenshots).

        On the Python backends its ``api`` (libsumo or TraCI) reads anything else of SUMO's.
        """
        return self._sim

    def render(self) -> np.ndarray | None:
        """The frame of ``render_mode``: an ``[H, W, 3]`` uint8 array (None without a mode, or for ``"human"``).

        ``"rgb_array"`` draws the vehicles where they are now (the last decision's end, the
        road alone before the first reset), a few ms a frame (docs/guide/environment.md,
        Rendering); ``"sumo_gui_rgb_array"`` gives
        sumo-gui's view at the last decision's end (a white frame before the first).
        """
        return None if self._view is None else self._view.frame(self._sim)

    @property
    def frame_shape(self) -> tuple[int, int, int] | None:
        """``render()``'s frame shape ``(H, W, 3)`` where it is known before SUMO starts ("rgb_array"), else None."""
        return getattr(self._view, "shape", None)

    @property
    def accel_bound(self) -> float:
        """The vehicles' acceleration bound in m/s^2 (the driver's), for comfort scales."""
        return self.driver.accel

    @property
    def sim_time(self) -> float:
        """Current simulated time in s (0 before the first reset)."""
        return self._sim.time if self._sim.running else 0.0

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Closes SUMO and removes the private route folder. Idempotent."""
        self._sim.close()
        view = getattr(self, "_view", None)  # absent when construction failed before it
        if view is not None:
            view.close()  # after SUMO: sumo-gui leaves the display first
        if self._own_work_dir and self._work_dir.exists():
            shutil.rmtree(self._work_dir, ignore_errors=True)
        super().close(raise_if_closed=raise_if_closed)

    def __enter__(self) -> SumoHighwayEnv:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close(raise_if_closed=False)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(scenario={self.scenario.name!r}, "
            f"penetration_rate={self.demand.penetration_rate}, decision_interval={self.decision_interval}, "
            f"backend={self._sim.backend!r})"
        )
