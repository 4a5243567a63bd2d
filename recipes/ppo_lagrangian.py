"""Train SAINT-ACC's agents (or Zhu's ACC agent) with PPO-Lagrangian: PPO under a limit on the episode cost.

    python recipes/ppo_lagrangian.py                                  # both agents, TTC cost, the default limit
    python recipes/ppo_lagrangian.py --cost-limit 10 --cost.measure drac --cost.kind graded
    python recipes/ppo_lagrangian.py --lagrangian-lr 0.01 --lagrangian-init 0.5
    python recipes/ppo_lagrangian.py --resume --out-dir runs/ppolag-saint-onramp-s0
    python recipes/ppo_lagrangian.py --help                           # every hyperparameter

The PPO recipe's flags (``recipes/saint_ppo.py``: ``--total-frames``, ``--agent.epochs``, ...)
with the cost channel's (``--cost.measure``, ``--cost.kind``, ``--cost.threshold``,
``--cost.collision-weight``) and the constraint's: ``--cost-limit`` (the mean episode cost
allowed), ``--lagrangian-init`` and ``--lagrangian-lr`` (the multiplier's start and Adam
learning rate, OmniSafe's PPOLag defaults): the fields of
``saint_torchrl.method.training_configs.PPOLagrangianConfig``. The csv log has ``episode_cost`` beside
the episode rewards and ``lagrangian`` (the multiplier); ``policy.pt`` evaluates as any agent:
``python recipes/evaluate.py --agent mine=runs/ppolag-saint-onramp-s0/policy.pt``. A resumed run
keeps its ``cost_limit`` (another one is refused).
"""

from __future__ import annotations

import logging

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.method.training_configs import PPOLagrangianConfig  # torch-free: --help loads no torch

if __name__ == "__main__":
    with recipe(logging.INFO):
        cfg = tyro.cli(PPOLagrangianConfig, description=__doc__)
        cfg.validate()  # a negative cost limit is one error line, before torch loads
        from saint_torchrl.method.lagrangian import train_ppo_lagrangian  # torch, TorchRL: only for a run

        result = train_ppo_lagrangian(cfg, progress=tqdm)
        print(
            f"trained {result['method']} with PPO-Lagrangian (cost_limit={cfg.cost_limit:g}) for {result['frames']} "
            f"frames ({result['episodes']} episodes) in {result['wall_time_s']:.0f} s -> {result['run_dir']}"
        )
