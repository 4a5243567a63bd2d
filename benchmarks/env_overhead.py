"""Env overhead: ``env.rollout`` of a full episode versus a raw libsumo loop, same run.

The raw loop drives the same scenario, route file, SUMO seed and action sequence:
it advances the same sub-steps, applies the same gaps, and reads the same variables
the env needs (per-vehicle subscriptions, departures/arrivals, collisions). The env
additionally turns them into tensors and measures. Repeats alternate the two; the
last line is ``ratio=<env/raw>`` of the medians (target <= 1.15). Also times the env
over TraCI.

    python benchmarks/env_overhead.py                  # full 420 s episodes, 3 repeats
    python benchmarks/env_overhead.py --episode-length 60 --repeats 1 --traci-repeats 0
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.demand import write_routes
from saint_torchrl.env import gap_of_action
from saint_torchrl.sumo import (
    VAR_ARRIVED_VEHICLES_IDS, VAR_DEPARTED_VEHICLES_IDS, VAR_LEADER, VEHICLE_VARIABLES,
)


def env_episode(args, backend: str, seed: int) -> tuple[float, list[int], int]:
    env = SumoHighwayEnv(args.scenario, penetration_rate=args.penetration_rate, seed=seed,
                         episode_length=args.episode_length, backend=backend)
    try:
        torch.manual_seed(seed)
        start = time.perf_counter()
        td = env.rollout(100_000)
        elapsed = time.perf_counter() - start
        steps = td.shape[0]
    finally:
        env.close()
    return elapsed, td["acc", "action"].tolist(), steps


def raw_episode(args, seed: int, actions: list[int]) -> float:
    """The same episode straight on libsumo: what the env cannot avoid doing."""
    import libsumo

    env = SumoHighwayEnv(args.scenario, penetration_rate=args.penetration_rate, seed=seed,
                         episode_length=args.episode_length)
    rng, sumo_seed = env._episode_seeds()
    route_file = env._work_dir / "raw.rou.xml"
    write_routes(route_file, env.scenario, env.demand, horizon=env.episode_length, rng=rng,
                 driver=env.driver, acc_vehicle=env.acc_vehicle, initial_gap=env.initial_gap)
    command = env._sim.command(route_file, sumo_seed)
    equipped_types = env._sim.equipped_types
    substeps = env.steps_per_decision
    try:
        start = time.perf_counter()
        libsumo.start(command)
        libsumo.simulation.subscribe([VAR_DEPARTED_VEHICLES_IDS, VAR_ARRIVED_VEHICLES_IDS])
        gap = env.initial_gap
        for vtype in equipped_types:
            libsumo.vehicletype.setMinGap(vtype, gap)
        for action in actions:
            if gap_of_action(action) != gap:
                gap = gap_of_action(action)
                for vtype in equipped_types:
                    libsumo.vehicletype.setMinGap(vtype, gap)
            for _ in range(substeps):
                libsumo.simulationStep()
                events = libsumo.simulation.getSubscriptionResults()
                for vehicle in events[VAR_DEPARTED_VEHICLES_IDS]:
                    libsumo.vehicle.subscribe(vehicle, VEHICLE_VARIABLES, 0.0, 2.0**31, {VAR_LEADER: 250.0})
                    libsumo.vehicle.getTypeID(vehicle)
                libsumo.simulation.getCollisions()
                libsumo.vehicle.getAllSubscriptionResults()
        elapsed = time.perf_counter() - start
        libsumo.close()
    finally:
        env.close()
    return elapsed


def main() -> None:
    import libsumo  # noqa: F401  (import cost is not per-episode cost)

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="onramp")
    parser.add_argument("--penetration-rate", type=float, default=0.2)
    parser.add_argument("--episode-length", type=float, default=420.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--traci-repeats", type=int, default=1)
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()

    env_times, raw_times = [], []
    for repeat in range(args.repeats):
        elapsed, actions, steps = env_episode(args, "libsumo", args.seed)
        env_times.append(elapsed)
        raw_times.append(raw_episode(args, args.seed, actions))
        print(f"repeat {repeat}: env {env_times[-1]:.3f} s, raw {raw_times[-1]:.3f} s ({steps} decisions)")
    traci_times = [env_episode(args, "traci", args.seed)[0] for _ in range(args.traci_repeats)]
    env_median, raw_median = statistics.median(env_times), statistics.median(raw_times)
    print(f"scenario={args.scenario} penetration={args.penetration_rate} episode={args.episode_length:g} s")
    print(f"raw libsumo loop median: {raw_median:.3f} s")
    print(f"env.rollout libsumo median: {env_median:.3f} s")
    if traci_times:
        traci_median = statistics.median(traci_times)
        print(f"env.rollout traci median: {traci_median:.3f} s (traci/libsumo = {traci_median / env_median:.2f})")
    print(f"ratio={env_median / raw_median:.3f}")


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
