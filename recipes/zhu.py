"""Train the Zhu et al. (2020) baseline: SAINT-ACC's ACC agent with Zhu's reward and TTC* = 4 s.

    python recipes/zhu.py                      # paper defaults
    python recipes/zhu.py --total-frames 2000  # a short run

Same loop and flags as ``recipes/saint_acc.py`` (see its ``Config``), with
``method="zhu"``: there is no TTC agent, the ACC agent is rewarded by ``ZhuReward``.
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from saint_acc import parse_config, train  # noqa: E402

if __name__ == "__main__":
    result = train(parse_config(method="zhu"))
    print(f"trained {result['method']} for {result['frames']} frames ({result['episodes']} episodes) "
          f"in {result['wall_time_s']:.0f} s -> {result['run_dir']}")
