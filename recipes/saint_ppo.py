"""Train SAINT-ACC's two agents (or Zhu's ACC agent) with PPO instead of DQN.

    python recipes/saint_ppo.py                                   # both agents, 42,000 decisions
    python recipes/saint_ppo.py --method zhu --total-frames 8400  # Zhu's agent with PPO
    python recipes/saint_ppo.py --resume --out-dir runs/ppo-saint-onramp-s0
    python recipes/saint_ppo.py --help                            # every hyperparameter

The same env, rewards and run flags as ``recipes/saint_acc.py`` (``--total-frames``,
``--episode-length``, ``--seed``, ``--logger``, ``--out-dir``, ``--resume``,
``--workers``, ...), with PPO's own (``--agent.epochs``, ``--agent.clip-epsilon``, ...):
the fields of ``saint_torchrl.method.ppo.PPOConfig`` (its ``agent``: ``PPOSettings``).
The run directory is laid out as the DQN one; its ``policy.pt`` evaluates in the
harness as method ``ppo`` (``recipes/evaluate.py --experiments algorithms``).
"""

from __future__ import annotations

import logging

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.method.training_configs import PPOConfig  # torch-free: --help loads no torch

if __name__ == "__main__":
    with recipe(logging.INFO):
        cfg = tyro.cli(PPOConfig, description=__doc__)
        cfg.validate()  # a bad value fails before torch loads
        from saint_torchrl.method.checkpoints import updates_text
        from saint_torchrl.method.ppo import train_ppo  # torch, TorchRL: only once there is a run to train

        result = train_ppo(cfg, progress=tqdm)
        print(
            f"trained {result['method']} with PPO for {result['frames']} frames ({result['episodes']} episodes, "
            f"{updates_text(result.get('updates'))}) "
            f"in {result['wall_time_s']:.0f} s -> {result['run_dir']}"
        )
