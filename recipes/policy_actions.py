"""What trained agents choose: their TTC* and gaps per traffic condition, one table.

    python recipes/policy_actions.py          # SAINT-ACC's on-ramp seeds 0-4, light to heavy merging
    python recipes/policy_actions.py --seeds 0 --setting penetration_rate --values 0.05 0.2 0.8
    python recipes/policy_actions.py --scenario roundabout --setting entry_inflow --values 200 600 1000

Plays one greedy episode per agent and condition on the same held-out traffic seed and
counts the decisions: the most frequent TTC* (SAINT-ACC's TTC agent; Zhu's is 4 s) and
gaps, with their shares. The paper's premise is that the best TTC* depends on the
traffic: this shows whether a trained TTC agent's choice moves with it, and how much
agents trained on different seeds differ.
"""

from __future__ import annotations

import collections
import dataclasses
from pathlib import Path

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import TrafficDemand
from saint_torchrl.reproduction.settings import CURRENT_AGENTS

SETTINGS = ("merge_inflow", "exit_inflow", "entry_inflow", "penetration_rate")


@dataclasses.dataclass
class Config:
    method: str = "saint"  # "saint" or "zhu": whose agents
    scenario: str = "onramp"  # the scenario the agents were trained on
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)  # training seeds of the agents (<method>-<scenario>-s<seed>-policy.pt)
    checkpoint_dir: str = CURRENT_AGENTS  # the policy files (previous report: docs/results/paper-regime-event)
    setting: str = "merge_inflow"  # the setting varied: merge_inflow, exit_inflow, entry_inflow, penetration_rate
    values: tuple[float, ...] = (400.0, 1200.0, 2000.0)  # its values (veh/h, or a share for penetration_rate)
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles where it is not varied
    traffic_seed: int = 10_001  # the held-out traffic seed of every episode (training used seeds from 0)
    top: int = 3  # how many of the most frequent TTC* and gaps to show


def shares(counts: collections.Counter, top: int) -> str:
    total = sum(counts.values())
    return ", ".join(f"{value:g} ({100 * n / total:.0f} %)" for value, n in counts.most_common(top))


def main(cfg: Config) -> None:
    # torch and TorchRL load here, once the command line is parsed: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.environment.actions import gap_of_action, ttc_threshold_of_action
    from saint_torchrl.reproduction.evaluation import make_policy, play_episode

    if cfg.setting not in SETTINGS:
        raise ValueError(f"setting must be one of {SETTINGS}, got {cfg.setting!r}")
    if cfg.method not in ("saint", "zhu"):
        raise ValueError(f"method must be 'saint' or 'zhu', got {cfg.method!r}")
    files = [Path(cfg.checkpoint_dir) / f"{cfg.method}-{cfg.scenario}-s{seed}-policy.pt" for seed in cfg.seeds]
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        raise FileNotFoundError(f"no policy file {', '.join(missing)}: train it with recipes/train_seeds.py")
    print(f"| agent | {cfg.setting} | TTC* (s), share of decisions | gap (m), share of decisions |")
    print("|---|---|---|---|")
    rows = [(seed, file, value) for seed, file in zip(cfg.seeds, files, strict=True) for value in cfg.values]
    policies = {file: make_policy(cfg.method, file) for file in files}  # each file loaded once
    for seed, file, value in tqdm(rows, desc="episodes", leave=False):
        policy = policies[file]
        settings = {"penetration_rate": cfg.penetration_rate, cfg.setting: value}
        ttc, gap = collections.Counter(), collections.Counter()
        with SumoHighwayEnv(cfg.scenario, seed=cfg.traffic_seed, **settings) as env:
            for td, _ in play_episode(env, policy):
                ttc[float(ttc_threshold_of_action(int(td["ttc", "action"])))] += 1
                gap[float(gap_of_action(int(td["acc", "action"])))] += 1
        tqdm.write(f"| s{seed} | {value:g} | {shares(ttc, cfg.top)} | {shares(gap, cfg.top)} |")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
