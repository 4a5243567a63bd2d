"""Train every equipped vehicle as its own agent: IPPO or MAPPO on the multi-agent env.

    python recipes/marl_ppo.py                                        # IPPO, R_ACC per vehicle, 42,000 decisions
    python recipes/marl_ppo.py --algorithm mappo --max-agents 256     # a centralised critic
    python recipes/marl_ppo.py --method zhu --total-frames 8400       # Zhu's reward per vehicle
    python recipes/marl_ppo.py --resume --out-dir runs/ippo-saint-onramp-s0
    python recipes/marl_ppo.py --help                                 # every hyperparameter

One policy shared by the ``--max-agents`` slots of ``MultiAgentHighwayEnv`` (each slot an
equipped vehicle, from entry to exit), on TorchRL's ``MultiAgentMLP`` and ``ClipPPOLoss`` with
``GAE``, the mask applied in both; the critic reads the slot's own observation (``ippo``) or
every slot's (``mappo``). The run flags are the PPO recipe's (``--total-frames``, ``--seed``,
``--logger``, ``--out-dir``, ``--resume``, ``--workers``, ``--agent.epochs``, ...): the fields
of ``saint_torchrl.method.marl_settings.MARLPPOConfig``. The csv log has ``agents/episode_reward``
(an agent's mean return), ``episode_cost`` and ``unslotted_total``; ``policy.pt`` evaluates
beside the other methods, on the multi-agent env with as many slots:
``python recipes/evaluate.py --agent ippo=runs/ippo-saint-onramp-s0/policy.pt`` (docs/guide/multi_agent.md).
"""

from __future__ import annotations

import logging

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.method.marl_settings import MARLPPOConfig  # torch-free: --help loads no torch

if __name__ == "__main__":
    with recipe(logging.INFO):
        cfg = tyro.cli(MARLPPOConfig, description=__doc__)
        cfg.validate()  # a bad value fails before torch loads
        from saint_torchrl.method.checkpoints import updates_text
        from saint_torchrl.method.marl_training import train_marl_ppo  # torch, TorchRL: only for a run

        result = train_marl_ppo(cfg, progress=tqdm)
        print(
            f"trained {cfg.algorithm.upper()} ({result['method']} reward per vehicle, {cfg.max_agents} slots) for "
            f"{result['frames']} frames ({result['episodes']} episodes, {updates_text(result.get('updates'))}) "
            f"in {result['wall_time_s']:.0f} s -> {result['run_dir']}"
        )
