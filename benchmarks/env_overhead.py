"""Env overhead: ``env.rollout`` of a full episode on each backend versus bare SUMO loops, same run.

Every loop drives the same scenario, route file, SUMO seed and action sequence (a seeded
random sequence drawn up front, so no loop pays for drawing it):

* **bare (Python)**: libsumo's ``simulationStep()`` and the gap commands only: the
  physical floor (``reference_loop.raw_episode(..., reads=False)`` on a libsumo simulation);
* **raw (Python)**: the bare loop plus the SUMO reads the env needs (departure/arrival
  subscription, one subscription per departing vehicle, collisions, all subscription
  results per sub-step), nothing converted or measured;
* **bare (C++)** and **reads (C++)**: the same two loops in C++ on libsumocpp
  (``reference_loop.raw_episode`` on a native simulation, ``_native/reference_loop.cpp``; the
  reads are the native backend's getters);
* **native interval loop**: ``NativeSimulation.start``, ``set_equipped_gap`` and
  ``run_interval`` into an ``IntervalRecord``, without the env's measures or TorchRL;
* **env**: ``env.rollout`` of ``SumoHighwayEnv`` replaying the same actions, on the
  native backend and on libsumo (and over TraCI: ``--traci-repeats``); and on the native
  backend with the measures on numpy instead of C++ (**env native, numpy measures**, the
  native env before its measures moved to C++);
* the env's two costs on top of the simulation, each alone: **TorchRL rollout (canned)**,
  ``env.rollout`` of the same actions whose ``_step`` hands back one ready next tensordict
  (a real decision's, copied) without simulating or measuring: what TorchRL's ``step``,
  ``step_mdp``, done checks and the final stack cost for this env's specs; and
  **measures**, ``TrafficMeter.measure`` called once per decision on one real interval's
  record.

* **fleet env** and **multi-agent env** at each of ``--multi-agent-rates`` (20 % and 80 %):
  ``env.rollout`` of ``SumoHighwayEnv`` replaying the random gap sequence against
  ``MultiAgentHighwayEnv`` (``--max-agents`` slots) with a random gap per slot at every
  decision (drawn up front), same traffic (scenario, penetration, seed), on the default backend;
  the benchmark prints their ratio (target <= 1.3).

``native interval loop + TorchRL rollout (canned)`` is a floor of the native env: what it
would cost if its measures were free. The benchmark prints that floor over bare (Python)
beside the ratio.

Repeats alternate the loops; medians are reported. The last line is
``ratio=<env on the native backend / bare (Python)>`` (target <= 2); where the native
backend is not built it is the libsumo env's, and says so. Also reports the memory of one
decision's ``traffic``.

    python benchmarks/env_overhead.py                  # full 420 s episodes, 5 repeats
    python benchmarks/env_overhead.py --episode-length 60 --repeats 1 --traci-repeats 0
"""

from __future__ import annotations

import dataclasses
import resource
import statistics
import time
from collections.abc import Callable

import torch
import tyro
from tensordict import TensorDictBase

from saint_torchrl import SumoHighwayEnv, TrafficDemand
from saint_torchrl.environment import EPISODE_LENGTH, GAP_ACTIONS, TTC_ACTIONS, gap_of_action
from saint_torchrl.environment.agent_slots import DEFAULT_MAX_AGENTS
from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
from saint_torchrl.environment.sumo import DEFAULT_BACKEND, MAX_VEHICLES, IntervalRecord
from saint_torchrl.environment.sumo.reference_loop import raw_episode as reference_episode


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp", "offramp" or "roundabout"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles
    episode_length: float = EPISODE_LENGTH  # s of simulated time
    repeats: int = 5  # rounds of every loop; the ratios are of the medians
    traci_repeats: int = 1  # env episodes over TraCI (0: none)
    seed: int = 7  # traffic seed of every repeat (and of the action sequence)
    max_vehicles: int = MAX_VEHICLES  # slots of the env's per-vehicle tensors
    driver: str = "paper-regime"  # the human driver's calibration (DRIVER_PRESETS)
    multi_agent_rates: tuple[float, ...] = (0.2, 0.8)  # penetrations the multi-agent env is timed at (none: skip)
    max_agents: int = DEFAULT_MAX_AGENTS  # the multi-agent env's agent slots


class Replay:
    """Writes the next pre-drawn (acc, ttc) action pair at every call: the benchmark's policy."""

    def __init__(self, acc: torch.Tensor, ttc: torch.Tensor):
        self.acc, self.ttc, self.step = acc, ttc, 0

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(("acc", "action"), self.acc[self.step])
        tensordict.set(("ttc", "action"), self.ttc[self.step])
        self.step += 1
        return tensordict


def make_env_kwargs(args: Config, backend: str) -> dict:
    return dict(
        scenario=args.scenario,
        penetration_rate=args.penetration_rate,
        seed=args.seed,
        episode_length=args.episode_length,
        backend=backend,
        max_vehicles=args.max_vehicles,
        driver=args.driver,
    )


def make_env(args: Config, backend: str) -> SumoHighwayEnv:
    return SumoHighwayEnv(**make_env_kwargs(args, backend))


def env_episode(
    args: Config, actions: tuple[torch.Tensor, torch.Tensor], backend: str, numpy_measures: bool = False
) -> float:
    """``env.rollout`` of the episode; ``numpy_measures``: the native backend with the meter on numpy (as before)."""
    env = make_env(args, backend)
    if numpy_measures:
        env._meter = dataclasses.replace(env._meter, native=False)
    try:
        policy = Replay(*actions)
        start = time.perf_counter()
        env.rollout(len(actions[0]), policy=policy)
        return time.perf_counter() - start
    finally:
        env.close()


class SlotReplay:
    """Writes the next pre-drawn gap index of every agent slot at every call: the multi-agent env's policy."""

    def __init__(self, gaps: torch.Tensor):
        self.gaps, self.step = gaps, 0

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(("agents", "action"), self.gaps[self.step])
        self.step += 1
        return tensordict


def fleet_and_agents(args: Config, rate: float, actions: tuple[torch.Tensor, ...], slot_gaps: torch.Tensor):
    """The two loops at penetration ``rate``: the fleet env's rollout and the multi-agent env's, same traffic."""
    kwargs = {**make_env_kwargs(args, DEFAULT_BACKEND), "penetration_rate": rate}

    def fleet() -> float:
        env = SumoHighwayEnv(**kwargs)
        try:
            start = time.perf_counter()
            env.rollout(len(actions[0]), policy=Replay(*actions))
            return time.perf_counter() - start
        finally:
            env.close()

    def agents() -> float:
        env = MultiAgentHighwayEnv(max_agents=args.max_agents, **kwargs)
        try:
            start = time.perf_counter()
            # slots without a vehicle read done: the episode ends with the top-level done alone
            env.rollout(len(slot_gaps), policy=SlotReplay(slot_gaps), break_when_any_done=False)
            return time.perf_counter() - start
        finally:
            env.close()

    return fleet, agents


def raw_episode(args: Config, actions: tuple[torch.Tensor, torch.Tensor], backend: str, reads: bool) -> float:
    """The same episode straight on libsumo (Python) or libsumocpp (C++): what the env cannot avoid doing."""
    env = make_env(args, backend)
    try:
        route_file, sumo_seed = env.episode_inputs()
        gaps = [gap_of_action(int(a)) for a in actions[0]]
        # in the language of the env's backend: Python on libsumo, C++ on libsumocpp
        return reference_episode(
            env.simulation, route_file, sumo_seed, gaps, env.steps_per_decision, env.initial_gap, reads=reads
        )
    finally:
        env.close()


def native_loop(args: Config, actions: tuple[torch.Tensor, torch.Tensor]) -> float:
    """The native backend's interval loop the env drives, without the env's measures or TorchRL."""
    env = make_env(args, "native")
    try:
        route_file, sumo_seed = env.episode_inputs()
        gaps = [gap_of_action(int(a)) for a in actions[0]]
        sim, record = env.simulation, IntervalRecord(env.steps_per_decision, env.max_vehicles)
        start = time.perf_counter()
        sim.start(route_file, sumo_seed)
        sim.set_equipped_gap(env.initial_gap)
        for gap in gaps:
            sim.set_equipped_gap(gap)
            sim.run_interval(record)
        return time.perf_counter() - start
    finally:
        env.close()


class CannedSteps(SumoHighwayEnv):
    """The env with ``_step`` handing back a copy of one real decision's output: TorchRL's cost alone."""

    def _reset(self, tensordict=None, **kwargs):
        self.decisions = 0
        return super()._reset(tensordict, **kwargs)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self.decisions += 1
        out = self.canned.clone(recurse=False)  # a fresh tensordict, as the env's own step builds one
        if self.decisions >= self.episode_decisions:
            out["done"] = out["truncated"] = torch.ones(1, dtype=torch.bool)
        return out


def torchrl_rollout(args: Config, actions: tuple[torch.Tensor, torch.Tensor]) -> float:
    env = CannedSteps(**make_env_kwargs(args, DEFAULT_BACKEND))
    try:
        env.canned = SumoHighwayEnv._step(env, Replay(*actions)(env.reset()))  # one real decision
        env.episode_decisions = len(actions[0])
        start = time.perf_counter()
        env.rollout(len(actions[0]), policy=Replay(*actions))
        return time.perf_counter() - start
    finally:
        env.close()


def measures_alone(args: Config, actions: tuple[torch.Tensor, torch.Tensor], native: bool) -> float:
    """``TrafficMeter.measure`` once per decision on the record of the episode's 60th decision.

    ``native``: the env's own meter (C++ on the native backend); else the same meter on numpy.
    """
    env = make_env(args, DEFAULT_BACKEND)
    try:
        env.rollout(min(60, len(actions[0])), policy=Replay(*actions))
        # the env's own meter (or its numpy twin), on a record with traffic in it
        meter = env._meter if native else dataclasses.replace(env._meter, native=False)
        record = env._record
        start = time.perf_counter()
        for gap in actions[0]:
            meter.measure(record, 4.0, gap_of_action(int(gap)))
        return time.perf_counter() - start
    finally:
        env.close()


def traffic_bytes(args: Config) -> int:
    """Bytes of one decision's ``("next", "traffic")``."""
    env = make_env(args, "libsumo")
    try:
        return env.rollout(1)["next", "traffic"][0].bytes()
    finally:
        env.close()


def main(args: Config) -> None:
    import libsumo  # noqa: F401  (import cost is not per-episode cost)

    native = DEFAULT_BACKEND == "native"  # the compiled backend is built
    if native:
        make_env(args, "native").close()  # loads libsumocpp (~0.4 s, once per process)
    decisions = round(args.episode_length)  # at most one decision per second of sim time
    generator = torch.Generator().manual_seed(args.seed)
    actions = (
        torch.randint(GAP_ACTIONS, (decisions,), generator=generator),
        torch.randint(TTC_ACTIONS, (decisions,), generator=generator),
    )
    loops: dict[str, Callable[[], float]] = {
        "bare (Python)": lambda: raw_episode(args, actions, "libsumo", reads=False),
        "raw (Python)": lambda: raw_episode(args, actions, "libsumo", reads=True),
        "env libsumo": lambda: env_episode(args, actions, "libsumo"),
    }
    if native:
        loops |= {
            "bare (C++)": lambda: raw_episode(args, actions, "native", reads=False),
            "reads (C++)": lambda: raw_episode(args, actions, "native", reads=True),
            "native interval loop": lambda: native_loop(args, actions),
            "env native": lambda: env_episode(args, actions, "native"),
            "env native, numpy measures": lambda: env_episode(args, actions, "native", numpy_measures=True),
        }
    loops |= {
        "TorchRL rollout (canned)": lambda: torchrl_rollout(args, actions),
        "measures": lambda: measures_alone(args, actions, native=True),
    }
    if native:  # the same measures on numpy, as the libsumo backend takes them
        loops["measures (numpy)"] = lambda: measures_alone(args, actions, native=False)
    slot_gaps = torch.randint(GAP_ACTIONS, (decisions, args.max_agents), generator=generator)
    for rate in args.multi_agent_rates:
        fleet, agents = fleet_and_agents(args, rate, actions, slot_gaps)
        loops |= {f"fleet env {rate:.0%}": fleet, f"multi-agent env {rate:.0%}": agents}
    times: dict[str, list[float]] = {name: [] for name in loops}
    for repeat in range(args.repeats):
        for name, loop in loops.items():
            times[name].append(loop())
        print(f"repeat {repeat}: " + ", ".join(f"{name} {t[-1]:.3f} s" for name, t in times.items()))
    median = {name: statistics.median(t) for name, t in times.items()}
    bare = median["bare (Python)"]
    print(
        f"scenario={args.scenario} penetration={args.penetration_rate} driver={args.driver} "
        f"episode={args.episode_length:g} s, {decisions} decisions, medians of {args.repeats}"
    )
    for name, value in median.items():
        print(f"{name + ' median:':34s} {value:7.3f} s  ({value / bare:5.2f} x bare Python)")
    if native:
        print(
            f"env native / bare (C++) = {median['env native'] / median['bare (C++)']:.2f}; "
            f"env libsumo / env native = {median['env libsumo'] / median['env native']:.2f}; "
            f"env native / native interval loop = {median['env native'] / median['native interval loop']:.2f}"
        )
        floor = median["native interval loop"] + median["TorchRL rollout (canned)"]
        print(
            f"floor of the native env with free measures (native interval loop + TorchRL rollout): "
            f"{floor:.3f} s = {floor / bare:.2f} x bare Python"
        )
    if args.traci_repeats:
        traci = statistics.median(env_episode(args, actions, "traci") for _ in range(args.traci_repeats))
        print(f"env.rollout traci median: {traci:.3f} s (traci/libsumo = {traci / median['env libsumo']:.2f})")
    print(f"traffic per decision: {traffic_bytes(args) / 1024:.1f} KiB at max_vehicles={args.max_vehicles}")
    print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    for rate in args.multi_agent_rates:
        fleet, agents = median[f"fleet env {rate:.0%}"], median[f"multi-agent env {rate:.0%}"]
        # each repeat's pair ran back to back: their ratios see the same load, where the medians may not
        pairs = zip(times[f"multi-agent env {rate:.0%}"], times[f"fleet env {rate:.0%}"])
        print(
            f"multi-agent env / fleet env at {rate:.0%} penetration ({args.max_agents} slots, {DEFAULT_BACKEND}): "
            f"{agents:.3f} / {fleet:.3f} s = {agents / fleet:.2f} (target <= 1.3); per repeat "
            + ", ".join(f"{a / f:.2f}" for a, f in pairs)
        )
    if not native:
        print("the native backend is not built: the ratio is the libsumo env's (env/bare)")
    print(f"ratio={median['env native' if native else 'env libsumo'] / bare:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
