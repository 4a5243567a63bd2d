#!/usr/bin/env bash
# The trainings of the multi-agent experiment (docs/guide/multi_agent.md#experiment): on the on-ramp
# at the default training penetration (20 %), 5 seeds each of IPPO and MAPPO (every equipped vehicle
# its own agent, R_ACC per vehicle, the paper's budget of 42,000 decisions, 512 slots).
#
#     bash studies/marl_trainings.sh            # from the repository root; rerun to resume
#
# Seeds go two at a time, IPPO's and MAPPO's in turn, so an interrupted run leaves both with about
# as many seeds. A finished training is skipped and an interrupted one resumes from its checkpoint
# (recipes/train_seeds.py). Policies go to docs/results/multi_agent/.
set -euo pipefail
python=${PYTHON:-python}
train() {
    "$python" recipes/train_seeds.py --methods saint --scenarios onramp --runs-dir runs/multi_agent \
        --policy-dir docs/results/multi_agent "$@"
}
for seeds in "0 1" "2 3"; do
    train --algorithm ippo --seeds $seeds
    train --algorithm mappo --seeds $seeds
done
train --algorithm ippo --seeds 4 --workers 1 &
train --algorithm mappo --seeds 4 --workers 1
wait
