"""A short look at the environment: Base traffic versus equipped traffic, one table.

Runs a few minutes of on-ramp traffic for Base (no equipped vehicle) and for 20 %
equipped vehicles holding a fixed gap or a random one, on the same traffic seeds, and
prints near collisions, collisions, mean speed and comfort.

    python recipes/rollout.py
    python recipes/rollout.py --scenario offramp --episode-length 120 --seeds 2
"""
from __future__ import annotations

import argparse
import dataclasses

import torch
from tqdm import tqdm

from saint_torchrl import SumoHighwayEnv


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"
    episode_length: float = 180.0  # s of simulated traffic per run
    seeds: int = 2                 # traffic seeds, shared by every policy (paired runs)
    first_seed: int = 100
    penetration_rate: float = 0.2
    fixed_gap: int = 10            # m, for the fixed-gap policy


def run(cfg: Config, penetration_rate: float, seed: int, gap: int | None) -> dict[str, float]:
    env = SumoHighwayEnv(cfg.scenario, penetration_rate=penetration_rate, seed=seed,
                         episode_length=cfg.episode_length)
    generator = torch.Generator().manual_seed(seed)
    totals = {"near_collisions": 0.0, "collisions": 0.0, "mean_speed": 0.0, "mean_abs_accel": 0.0}
    steps = 0
    try:
        td = env.reset()
        while True:
            action = gap - 1 if gap is not None else int(torch.randint(25, (), generator=generator))
            td["acc", "action"] = torch.tensor(action)
            td["ttc", "action"] = torch.tensor(8)  # TTC* = 4 s; no reward reads it here
            td = env.step(td)
            traffic = td["next", "traffic"]
            for key in totals:
                totals[key] += float(traffic[key])
            steps += 1
            if bool(td["next", "done"]):
                break
            td = td["next"].exclude("traffic")
    finally:
        env.close()
    totals["mean_speed"] /= steps
    totals["mean_abs_accel"] /= steps
    return totals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for field in dataclasses.fields(Config):
        parser.add_argument(f"--{field.name.replace('_', '-')}", type=type(field.default), default=field.default)
    cfg = Config(**vars(parser.parse_args()))
    policies = {
        "Base (no ACC)": (0.0, None),
        f"fixed gap {cfg.fixed_gap} m": (cfg.penetration_rate, cfg.fixed_gap),
        "random gap": (cfg.penetration_rate, None),
    }
    rows = {}
    jobs = [(name, seed) for name in policies for seed in range(cfg.first_seed, cfg.first_seed + cfg.seeds)]
    for name, seed in tqdm(jobs, desc="episodes"):
        rate, gap = policies[name]
        result = run(cfg, rate, seed, gap)
        for key, value in result.items():
            rows.setdefault(name, {}).setdefault(key, []).append(value)
    print(f"\n{cfg.scenario}: {cfg.episode_length:g} s, {cfg.seeds} paired seeds, "
          f"penetration {cfg.penetration_rate:.0%} (Base: 0 %)")
    header = f"{'policy':<18} {'near coll.':>10} {'collisions':>10} {'speed m/s':>10} {'|accel| m/s2':>12}"
    print(header + "\n" + "-" * len(header))
    for name, metrics in rows.items():
        mean = {k: sum(v) / len(v) for k, v in metrics.items()}
        print(f"{name:<18} {mean['near_collisions']:>10.0f} {mean['collisions']:>10.1f} "
              f"{mean['mean_speed']:>10.2f} {mean['mean_abs_accel']:>12.3f}")


if __name__ == "__main__":
    main()
