"""Train several seeds of SAINT-ACC, Zhu and the trained ablation per scenario, a few at a time, resumable.

    python recipes/train_seeds.py                                  # 5 seeds x 3 methods x (onramp, offramp)
    python recipes/train_seeds.py --methods saint zhu              # no trained ablation
    python recipes/train_seeds.py --scenarios onramp --seeds 0 1   # a part of it
    python recipes/train_seeds.py --scenarios roundabout           # the roundabout's agents (section 4.1)
    python recipes/train_seeds.py --total-frames 2000 --runs-dir runs/try --policy-dir runs/try/policies
    python recipes/train_seeds.py --fused-adam --runs-dir runs/fused --policy-dir runs/fused/policies
    python recipes/train_seeds.py --async-collection --workers 1 --runs-dir runs/async --policy-dir runs/async/policies
    python recipes/train_seeds.py --algorithm ppo --methods saint --scenarios onramp      # SAINT-ACC with PPO
    python recipes/train_seeds.py --algorithm ppo_lagrangian --cost-limit 2000 --methods saint --scenarios onramp
    python recipes/train_seeds.py --algorithm ippo --methods saint --scenarios onramp     # every vehicle an agent

Each training is ``saint_torchrl.method.train`` with the paper's defaults (and this
config's driver and R_TTC reading) in ``<runs-dir>/<agent>-<scenario>-s<seed>``. The agent's
name is the method's for DQN; ``--algorithm ppo`` trains the method's agents with PPO
(``train_ppo``, agent ``ppo`` for SAINT-ACC's, ``ppo_<method>`` for another's) and
``--algorithm ppo_lagrangian`` with PPO-Lagrangian under ``--cost-limit`` (agent
``ppolag<limit>``, ``ppolag<limit>_<method>``); ``--algorithm ippo`` / ``mappo`` trains every
equipped vehicle as its own agent (``train_marl_ppo`` on the multi-agent env, the method's
per-vehicle reward; agent ``ippo``, ``mappo_zhu``, ...). These are the names
``recipes/evaluate.py`` looks for (a multi-agent one through ``--agent``). Run the
same command again after an interruption: a finished training (its ``policy.pt``
exists) is skipped, an interrupted one resumes from its last checkpoint. Every finished
policy (a few KB) and its summary are copied to ``<policy-dir>`` as
``<method>-<scenario>-s<seed>-policy.pt`` / ``-summary.json`` (default
``docs/results/<driver>-<reading>/``), where ``recipes/evaluate.py --checkpoint-dir``
finds them. ``ablation_trained`` is SAINT-ACC's ACC agent trained alone under its reward
with TTC* held at 4 s (the harness's ``ablation`` needs no training: it runs SAINT-ACC's
own ACC agent with a constant TTC*). Zhu's and the ablation's trainings do not depend on
the R_TTC reading, so their finished policies can be copied between the reading folders
of one driver.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import shutil
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.environment import DEFAULT_DRIVER
from saint_torchrl.method.cost_settings import DEFAULT_COST_LIMIT
from saint_torchrl.method.marl_settings import MARL_ALGORITHMS, MARLPPOConfig
from saint_torchrl.method.training_configs import (
    DEFAULT_TTC_READING,
    METHODS,
    PPOConfig,
    PPOLagrangianConfig,
    RunConfig,
    TrainConfig,
)

ALGORITHMS = ("dqn", "ppo", "ppo_lagrangian", "ippo", "mappo")


@dataclasses.dataclass
class Config:
    methods: tuple[str, ...] = METHODS  # "saint" (TTC + ACC agents), "zhu", "ablation_trained" (TTC* held at 4 s)
    scenarios: tuple[str, ...] = ("onramp", "offramp")  # catalogue scenarios, trained in this order (or "roundabout")
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)  # training seeds (torch and the training traffic)
    workers: int = 2  # trainings at once, each in its own process with its own SUMO
    total_frames: int = TrainConfig.total_frames  # decisions per training (paper: 100 episodes of 420)
    driver: str = DEFAULT_DRIVER  # human drivers' calibration: "paper-regime" or "v1" (docs/calibration.md)
    ttc_reading: str = DEFAULT_TTC_READING  # what one FP / FN of R_TTC is (docs/ttc_readings.md)
    runs_dir: str = "runs/seeds"  # holds <driver>-<reading>/<method>-<scenario>-s<seed>/ (logs, checkpoints)
    policy_dir: str = ""  # where finished policies and summaries go; empty: docs/results/<driver>-<reading>
    fused_adam: bool = False  # Adam's fused kernel (TrainConfig.fused_adam: faster, not the default's bits)
    async_collection: bool = False  # DQN: a worker process collects beside the update (TrainConfig.async_collection)
    algorithm: str = "dqn"  # what trains the agents: "dqn" (the paper's), "ppo", "ppo_lagrangian", "ippo" or "mappo"
    cost_limit: float = DEFAULT_COST_LIMIT  # ppo_lagrangian's limit on the mean episode cost (>= 0)


def agent_name(cfg: Config, method: str) -> str:
    """The trained agent's name in file names: the method's for DQN, with the algorithm's prefix otherwise.

    Examples:
        >>> agent_name(Config(), "zhu"), agent_name(Config(algorithm="ppo"), "saint")
        ('zhu', 'ppo')
        >>> agent_name(Config(algorithm="ppo_lagrangian", cost_limit=2000), "zhu")
        'ppolag2000_zhu'
        >>> agent_name(Config(algorithm="mappo"), "saint"), agent_name(Config(algorithm="ippo"), "zhu")
        ('mappo', 'ippo_zhu')
    """
    prefix = {"dqn": "", "ppo_lagrangian": f"ppolag{cfg.cost_limit:g}"}.get(cfg.algorithm, cfg.algorithm)
    if not prefix:
        return method
    return prefix if method == "saint" else f"{prefix}_{method}"


def configs(cfg: Config) -> list[RunConfig]:
    """Every training, scenario-major: all seeds of the first scenario finish first."""
    if cfg.algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {cfg.algorithm!r}")
    if cfg.async_collection and cfg.algorithm != "dqn":
        raise ValueError(f"async_collection is a DQN setting (PPO is on-policy), got algorithm={cfg.algorithm!r}")
    runs = []
    for scenario in cfg.scenarios:
        for seed in cfg.seeds:
            for method in cfg.methods:
                name = f"{agent_name(cfg, method)}-{scenario}-s{seed}"
                common = dict(
                    method=method,
                    scenario=scenario,
                    seed=seed,
                    total_frames=cfg.total_frames,
                    driver=cfg.driver,
                    ttc_reading=cfg.ttc_reading,
                    out_dir=str(Path(cfg.runs_dir) / f"{cfg.driver}-{cfg.ttc_reading}" / name),
                    logger="csv",
                    progress=False,
                    fused_adam=cfg.fused_adam,
                )
                run: RunConfig
                if cfg.algorithm == "dqn":
                    # named only when set: a synchronous run's config is what it was before the setting
                    run = TrainConfig(**common, **({"async_collection": True} if cfg.async_collection else {}))
                elif cfg.algorithm == "ppo":
                    run = PPOConfig(**common)
                elif cfg.algorithm in MARL_ALGORITHMS:
                    run = MARLPPOConfig(**common, algorithm=cfg.algorithm)
                else:
                    run = PPOLagrangianConfig(**common, cost_limit=cfg.cost_limit)
                run.validate()  # every training's settings are checked before any starts
                runs.append(run)
    return runs


def train_one(run: RunConfig) -> dict:
    """One training in a worker process; resumes when the run folder holds a checkpoint."""
    run = dataclasses.replace(run, resume=(Path(run.out_dir) / "checkpoint.pt").is_file())
    # torch and TorchRL load in the workers only: --help needs neither
    if isinstance(run, MARLPPOConfig):
        from saint_torchrl.method.marl_training import train_marl_ppo

        return train_marl_ppo(run)
    if isinstance(run, PPOLagrangianConfig):
        from saint_torchrl.method.lagrangian import train_ppo_lagrangian

        return train_ppo_lagrangian(run)
    if isinstance(run, PPOConfig):
        from saint_torchrl.method.ppo import train_ppo

        return train_ppo(run)
    from saint_torchrl.method import train

    assert isinstance(run, TrainConfig)
    return train(run)


def publish(run: RunConfig, policy_dir: Path) -> None:
    """Copies the finished run's policy and summary next to the other agents."""
    source, name = Path(run.out_dir), Path(run.out_dir).name
    policy_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source / "policy.pt", policy_dir / f"{name}-policy.pt")
    shutil.copyfile(source / "summary.json", policy_dir / f"{name}-summary.json")


def main(cfg: Config) -> None:
    if cfg.workers < 1:
        raise ValueError(f"workers must be >= 1, got {cfg.workers}")
    runs = configs(cfg)
    policy_dir = Path(cfg.policy_dir or f"docs/results/{cfg.driver}-{cfg.ttc_reading}")
    todo = []
    for run in runs:
        if (Path(run.out_dir) / "policy.pt").is_file():
            publish(run, policy_dir)  # finished earlier: make sure its copy is there
        elif not (policy_dir / f"{Path(run.out_dir).name}-policy.pt").is_file():
            todo.append(run)  # (a policy already in policy_dir, e.g. a copied Zhu one, counts as done)
    print(f"{len(runs)} trainings, {len(runs) - len(todo)} already finished, {len(todo)} to run")
    # spawn: each worker starts clean, with its own libsumo
    with ProcessPoolExecutor(cfg.workers, mp_context=mp.get_context("spawn")) as pool:
        futures = {pool.submit(train_one, run): run for run in todo}
        for future in tqdm(as_completed(futures), total=len(futures), desc="trainings"):
            run = futures[future]
            result = future.result()  # a failed training stops the command; rerun to resume it
            publish(run, policy_dir)
            print(f"{Path(run.out_dir).name}: {result['frames']} frames in {result['wall_time_s']:.0f} s")


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
