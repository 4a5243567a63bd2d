"""Train the Zhu et al. (2020) baseline: SAINT-ACC's ACC agent with Zhu's reward and TTC* = 4 s.

    python recipes/zhu.py                      # paper defaults
    python recipes/zhu.py --total-frames 2000  # a short run
    python recipes/zhu.py --scenario roundabout  # the roundabout (section 4.1)

The same loop and flags as ``recipes/saint_acc.py`` with ``method="zhu"``: there is no
TTC agent, the ACC agent is rewarded by ``ZhuReward``.
"""

from __future__ import annotations

import logging

import tyro
from tqdm import tqdm

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2
from saint_torchrl.method.training_configs import TrainConfig  # torch-free: --help loads no torch

if __name__ == "__main__":
    with recipe(logging.INFO):
        cfg = tyro.cli(TrainConfig, default=TrainConfig(method="zhu"), description=__doc__)
        cfg.validate()  # a bad value (a budget under the warm-up too) fails before torch loads
        from saint_torchrl.method import train  # torch, TorchRL: only once there is a run to train
        from saint_torchrl.method.checkpoints import updates_text

        result = train(cfg, progress=tqdm)
        print(
            f"trained {result['method']} for {result['frames']} frames ({result['episodes']} episodes, "
            f"{updates_text(result.get('updates'))}) "
            f"in {result['wall_time_s']:.0f} s -> {result['run_dir']}"
        )
