"""Train SAINT-ACC (both DQN agents) or the Zhu baseline on a SUMO highway.

    python recipes/saint_acc.py                                  # SAINT-ACC, paper defaults
    python recipes/saint_acc.py --total-frames 2000 --logger csv # a short run
    python recipes/saint_acc.py --method zhu                     # = recipes/zhu.py
    python recipes/saint_acc.py --method ablation_trained        # the ACC agent alone, TTC* held at 4 s
    python recipes/saint_acc.py --method saint_drac              # the threshold agent thresholds DRAC, not TTC
    python recipes/saint_acc.py --scenario roundabout            # the roundabout (section 4.1)
    python recipes/saint_acc.py --resume --out-dir runs/saint-onramp-s0
    python recipes/saint_acc.py --help                           # every hyperparameter, with its unit

Every hyperparameter is a field of ``saint_torchrl.method.TrainConfig`` (defaults: the
paper's Table 1 and section 5) and a flag of the same name; the agents' Table 1 settings
are its ``agent`` (``AgentSettings``): ``--agent.lr``, ``--agent.hidden``, ... The loop,
top to bottom, is ``saint_torchrl.method.train``. A run directory holds the logs (csv and/or an
offline wandb run), ``checkpoint.pt`` (everything needed to resume), ``policy.pt`` (the
trained actors only, a few KB) and ``summary.json``.
"""

from __future__ import annotations

import logging

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.method.training_configs import TrainConfig  # torch-free: --help loads no torch

if __name__ == "__main__":
    with recipe(logging.INFO):
        cfg = tyro.cli(TrainConfig, description=__doc__)
        cfg.validate()  # a bad value (a budget under the warm-up too) fails before torch loads
        from saint_torchrl.method import train  # torch, TorchRL: only once there is a run to train
        from saint_torchrl.method.checkpoints import updates_text

        result = train(cfg, progress=tqdm)
        print(
            f"trained {result['method']} for {result['frames']} frames ({result['episodes']} episodes, "
            f"{updates_text(result.get('updates'))}) "
            f"in {result['wall_time_s']:.0f} s -> {result['run_dir']}"
        )
