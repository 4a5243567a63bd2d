"""The main job: train SAINT-ACC and Zhu briefly, then compare them with Base on held-out seeds.

    python recipes/compare.py                       # ~4 minutes on 2 cores
    python recipes/compare.py --train-frames 42000 --eval-seeds 10
    python recipes/compare.py --saint-run docs/results/iso-time-gap-segment-delay/saint-onramp-s0-policy.pt \\
        --zhu-run docs/results/iso-time-gap-segment-delay/zhu-onramp-s0-policy.pt   # the committed agents

Both methods train on the same scenario and budget (``saint_torchrl.method.train``),
then each method, Base and a random policy included, runs one greedy episode on each
held-out traffic seed (paired: seed i is the same traffic for every method). A given run
is labelled by what its file is (its saved method and algorithm: a PPO run of SAINT-ACC is
"SAINT-ACC (PPO)"). The penetration rate defaults to the agents' training rate (20 %).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import logging
import statistics
from pathlib import Path

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DEFAULT_DRIVER, TRAFFIC_SETTINGS, TrafficDemand
from saint_torchrl.environment.conditions import UNUSED_SETTINGS
from saint_torchrl.method.settings import DEFAULT_TTC_READING, SETTINGS_BEFORE_THEY_EXISTED, TrainConfig
from saint_torchrl.reproduction.settings import trained_label


@dataclasses.dataclass
class Config:
    scenario: str = "onramp"  # "onramp" or "offramp"
    penetration_rate: float = TrafficDemand.penetration_rate  # share of equipped vehicles, training and evaluation
    merge_inflow: float = TrafficDemand.merge_inflow  # veh/h
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    ttc_reading: str = DEFAULT_TTC_READING  # what one FP / FN of R_TTC is (docs/ttc_readings.md)
    train_frames: int = 6300  # decisions per method: 15 episodes of 420
    seed: int = 0  # training seed (and the random policy's)
    eval_seeds: int = 3  # held-out traffic seeds (paired across methods)
    first_eval_seed: int = 10_000  # far from the training seeds
    out_dir: str = "runs/compare"  # training runs and results.json
    saint_run: str = ""  # evaluate this trained SAINT run (folder or policy.pt) instead of training one
    zhu_run: str = ""  # evaluate this trained Zhu run instead of training one


def main(cfg: Config) -> None:
    # torch and TorchRL load here, once the command line is parsed: --help needs neither
    from saint_torchrl.method import load_greedy_policy, make_env, train
    from saint_torchrl.reproduction import RandomActions, base_policy, evaluate

    env_kwargs = dict(scenario=cfg.scenario, merge_inflow=cfg.merge_inflow, driver=cfg.driver)
    policies, trained_frames = {}, {}
    labels = {"random": "random", "base": "Base"}
    for method, given in (("saint", cfg.saint_run), ("zhu", cfg.zhu_run)):
        if given:
            run_dir = given
        else:
            run = train(
                TrainConfig(
                    method=method,
                    total_frames=cfg.train_frames,
                    seed=cfg.seed,
                    penetration_rate=cfg.penetration_rate,
                    out_dir=f"{cfg.out_dir}/{method}",
                    checkpoint_frames=cfg.train_frames,
                    ttc_reading=cfg.ttc_reading,
                    **env_kwargs,
                ),
                progress=tqdm,
            )
            run_dir = run["run_dir"]
            print(f"trained {method}: {run['frames']} frames in {run['wall_time_s']:.0f} s")
        policy, trained = load_greedy_policy(run_dir)
        trained_frames[method] = trained["trained_frames"]
        labels[method] = trained_label(trained["method"], trained["algorithm"])  # what the file is, not its flag
        evaluated = {**dataclasses.asdict(TrainConfig()), **env_kwargs, "penetration_rate": cfg.penetration_rate}
        trained = {**SETTINGS_BEFORE_THEY_EXISTED, **trained}  # an older run used the earlier values
        for key in TRAFFIC_SETTINGS:
            if key not in UNUSED_SETTINGS.get(cfg.scenario, ()) and trained[key] != evaluated[key]:
                print(f"note: {method} was trained with {key}={trained[key]}, is evaluated with {evaluated[key]}")
        policies[method] = (policy, cfg.penetration_rate)
    policies["random"] = (RandomActions(cfg.seed), cfg.penetration_rate)
    policies["base"] = (base_policy, 0.0)  # no equipped vehicle at all

    seeds = range(cfg.first_eval_seed, cfg.first_eval_seed + cfg.eval_seeds)
    results = {}
    for name in tqdm(policies, desc="evaluating methods"):
        policy, rate = policies[name]
        # every env scores SAINT-ACC's rewards, so they can be compared across methods
        make = functools.partial(
            make_env, "saint", penetration_rate=rate, ttc_reading=cfg.ttc_reading, keep_traffic=True, **env_kwargs
        )
        results[name] = evaluate(lambda seed, make=make: make(seed=seed), policy, seeds)

    Path(cfg.out_dir).mkdir(parents=True, exist_ok=True)
    (Path(cfg.out_dir) / "results.json").write_text(json.dumps(results, indent=1))
    print(
        f"\n{cfg.scenario}, penetration {cfg.penetration_rate:.0%}, merging {cfg.merge_inflow:g} veh/h, "
        f"driver {cfg.driver!r}, R_TTC reading {cfg.ttc_reading!r}; "
        f"trained decisions: {labels['saint']} {trained_frames['saint']}, {labels['zhu']} {trained_frames['zhu']}; "
        f"{cfg.eval_seeds} held-out seeds (mean ± sd)"
    )
    columns = [
        ("near_collisions", "near coll.", 0),
        ("collisions", "collisions", 1),
        ("mean_speed", "speed m/s", 2),
        ("mean_abs_accel", "|accel| m/s2", 3),
        ("ttc_reward", "SAINT R_TTC", 0),
        ("acc_reward", "SAINT R_ACC", 0),
    ]
    print("(R_TTC and R_ACC: SAINT-ACC's own episode rewards, computed for every method's traffic)")
    width = max(10, *(len(label) + 1 for label in labels.values()))
    print(f"{'method':<{width}}" + "".join(f"{title:>20}" for _, title, _ in columns))
    for name, runs in results.items():
        cells = []
        for key, _, digits in columns:
            values = [run[key] for run in runs]
            sd = statistics.stdev(values) if len(values) > 1 else 0.0
            cells.append(f"{statistics.mean(values):.{digits}f} ± {sd:.{digits}f}")
        print(f"{labels[name]:<{width}}" + "".join(f"{cell:>20}" for cell in cells))


if __name__ == "__main__":
    with recipe(logging.INFO):
        main(tyro.cli(Config, description=__doc__))
