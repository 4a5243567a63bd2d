"""A short look at the environment: Base traffic versus equipped traffic, one table.

Runs a few minutes of on-ramp traffic for Base (no equipped vehicle) and for 20 %
equipped vehicles holding a fixed gap or a random one, on the same traffic seeds, and
prints near-collision events, collisions, mean speed and comfort.

    python recipes/rollout.py
    python recipes/rollout.py --scenario offramp --episode-length 120 --seeds 2
"""

from __future__ import annotations

import dataclasses

import tyro
from tqdm import tqdm

from saint_torchrl import TrafficDemand
from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.reproduction.studies import check_study  # torch-free


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp" or "offramp"
    episode_length: float = 180.0  # s of simulated traffic per run
    seeds: int = 2  # traffic seeds, shared by every policy (paired runs)
    first_seed: int = 100  # traffic seed of the first run
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles (Base: 0)
    fixed_gap: float = 10.0  # m, the fixed-gap policy's gap (1..25)


def main(cfg: Config) -> None:
    check_study(cfg)  # the settings the studies share, named by this recipe's flags, before any SUMO
    # torch and TorchRL load here, once the command line is parsed: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.reproduction import ConstantActions, RandomActions, base_policy, run_episode

    fixed = ConstantActions(gap=cfg.fixed_gap)  # an off-grid gap fails here, before any simulation
    policies = {
        "Base (no ACC)": (0.0, lambda seed: base_policy),
        f"fixed gap {cfg.fixed_gap:g} m": (cfg.penetration_rate, lambda seed: fixed),
        "random gap": (cfg.penetration_rate, RandomActions),
    }
    rows: dict[str, dict[str, list[float]]] = {}
    jobs = [(name, seed) for name in policies for seed in range(cfg.first_seed, cfg.first_seed + cfg.seeds)]
    for name, seed in tqdm(jobs, desc="episodes"):
        rate, make_policy = policies[name]
        env = SumoHighwayEnv(cfg.scenario, penetration_rate=rate, seed=seed, episode_length=cfg.episode_length)
        try:
            result = run_episode(env, make_policy(seed))
        finally:
            env.close()
        for key in ("near_collision_events", "collisions", "mean_speed", "mean_abs_accel"):
            rows.setdefault(name, {}).setdefault(key, []).append(result[key])
    print(
        f"\n{cfg.scenario}: {cfg.episode_length:g} s, {cfg.seeds} paired seeds, "
        f"penetration {cfg.penetration_rate:.0%} (Base: 0 %); per episode, mean over the seeds: near-collision events "
        "(vehicles entering a near collision, as evaluate.py counts them), collisions, mean speed, mean |acceleration|"
    )
    header = f"{'policy':<18} {'near-coll. events':>17} {'collisions':>10} {'speed m/s':>10} {'|accel| m/s2':>12}"
    print(header + "\n" + "-" * len(header))
    for name, metrics in rows.items():
        mean = {k: sum(v) / len(v) for k, v in metrics.items()}
        print(
            f"{name:<18} {mean['near_collision_events']:>17.0f} {mean['collisions']:>10.1f} "
            f"{mean['mean_speed']:>10.2f} {mean['mean_abs_accel']:>12.3f}"
        )


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
