"""Env overhead: ``env.rollout`` of a full episode versus a raw libsumo loop, same run.

Three loops drive the same scenario, route file, SUMO seed and action sequence (a
seeded random sequence drawn up front, so no loop pays for drawing it):

* **bare**: ``simulationStep()`` and the gap commands only: the physical floor;
* **raw**: the bare loop plus the SUMO reads the env needs (departure/arrival
  subscription, one subscription per departing vehicle, collisions, all subscription
  results per sub-step), nothing converted or measured;
* **env**: ``env.rollout`` of ``SumoHighwayEnv`` replaying the same actions.

Repeats alternate the three; medians are reported. The last line is
``ratio=<env/raw>`` (target <= 1.25); ``env/bare`` is printed beside it. Also times
the env over TraCI, and reports the memory of one decision's ``traffic``.

    python benchmarks/env_overhead.py                  # full 420 s episodes, 5 repeats
    python benchmarks/env_overhead.py --episode-length 60 --repeats 1 --traci-repeats 0
"""

from __future__ import annotations

import dataclasses
import resource
import statistics
import time

import torch
import tyro
from tensordict import TensorDictBase

from saint_torchrl import SumoHighwayEnv, TrafficDemand
from saint_torchrl.environment import EPISODE_LENGTH, GAP_ACTIONS, TTC_ACTIONS, gap_of_action
from saint_torchrl.environment.sumo import MAX_VEHICLES


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp" or "offramp"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles
    episode_length: float = EPISODE_LENGTH  # s of simulated time
    repeats: int = 5  # bare/raw/env triples; the ratios are of the medians
    traci_repeats: int = 1  # env episodes over TraCI (0: none)
    seed: int = 7  # traffic seed of every repeat (and of the action sequence)
    max_vehicles: int = MAX_VEHICLES  # slots of the env's per-vehicle tensors
    driver: str = "paper-regime"  # the human driver's calibration (DRIVER_PRESETS)


class Replay:
    """Writes the next pre-drawn (acc, ttc) action pair at every call: the benchmark's policy."""

    def __init__(self, acc: torch.Tensor, ttc: torch.Tensor):
        self.acc, self.ttc, self.step = acc, ttc, 0

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set(("acc", "action"), self.acc[self.step])
        tensordict.set(("ttc", "action"), self.ttc[self.step])
        self.step += 1
        return tensordict


def make_env(args: Config, backend: str = "libsumo") -> SumoHighwayEnv:
    return SumoHighwayEnv(
        args.scenario,
        penetration_rate=args.penetration_rate,
        seed=args.seed,
        episode_length=args.episode_length,
        backend=backend,
        max_vehicles=args.max_vehicles,
        driver=args.driver,
    )


def env_episode(args: Config, actions: tuple[torch.Tensor, torch.Tensor], backend: str) -> tuple[float, int]:
    env = make_env(args, backend)
    try:
        policy = Replay(*actions)
        start = time.perf_counter()
        td = env.rollout(len(actions[0]), policy=policy)
        elapsed = time.perf_counter() - start
    finally:
        env.close()
    return elapsed, td.shape[0]


def raw_episode(args: Config, actions: tuple[torch.Tensor, torch.Tensor], reads: bool) -> float:
    """The same episode straight on libsumo: what the env cannot avoid doing."""
    env = make_env(args)
    try:
        route_file, sumo_seed = env.episode_inputs()
        gaps = [gap_of_action(int(a)) for a in actions[0]]
        return env.simulation.raw_episode(
            route_file, sumo_seed, gaps, env.steps_per_decision, env.initial_gap, reads=reads
        )
    finally:
        env.close()


def traffic_bytes(args: Config) -> int:
    """Bytes of one decision's ``("next", "traffic")``."""
    env = make_env(args)
    try:
        return env.rollout(1)["next", "traffic"][0].bytes()
    finally:
        env.close()


def main(args: Config) -> None:
    import libsumo  # noqa: F401  (import cost is not per-episode cost)

    decisions = round(args.episode_length)  # at most one decision per second of sim time
    generator = torch.Generator().manual_seed(args.seed)
    actions = (
        torch.randint(GAP_ACTIONS, (decisions,), generator=generator),
        torch.randint(TTC_ACTIONS, (decisions,), generator=generator),
    )
    bare_times, raw_times, env_times = [], [], []
    for repeat in range(args.repeats):
        bare_times.append(raw_episode(args, actions, reads=False))
        raw_times.append(raw_episode(args, actions, reads=True))
        elapsed, steps = env_episode(args, actions, "libsumo")
        env_times.append(elapsed)
        print(
            f"repeat {repeat}: bare {bare_times[-1]:.3f} s, raw {raw_times[-1]:.3f} s, "
            f"env {env_times[-1]:.3f} s ({steps} decisions)"
        )
    traci_times = [env_episode(args, actions, "traci")[0] for _ in range(args.traci_repeats)]
    bare, raw, env = (statistics.median(t) for t in (bare_times, raw_times, env_times))
    print(
        f"scenario={args.scenario} penetration={args.penetration_rate} driver={args.driver} "
        f"episode={args.episode_length:g} s"
    )
    print(f"bare simulation median: {bare:.3f} s")
    print(f"raw libsumo loop median: {raw:.3f} s (raw/bare = {raw / bare:.2f})")
    print(f"env.rollout libsumo median: {env:.3f} s (env/bare = {env / bare:.2f})")
    if traci_times:
        traci = statistics.median(traci_times)
        print(f"env.rollout traci median: {traci:.3f} s (traci/libsumo = {traci / env:.2f})")
    print(f"traffic per decision: {traffic_bytes(args) / 1024:.1f} KiB at max_vehicles={args.max_vehicles}")
    print(f"peak RSS of this process: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print(f"ratio={env / raw:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
