#!/usr/bin/env bash
# The trainings of the constrained-RL experiment (docs/guide/constrained.md#experiment): on the
# on-ramp at the default training penetration (20 %), 5 seeds each of SAINT-ACC's agents with PPO,
# with PPO-Lagrangian at cost limits 4000 and 2000 (the default TTC-indicator cost), and the
# DRAC-threshold SAINT-ACC (saint_drac, DQN). The limits were fixed before any training: 4000 is
# about half of what a fixed policy (gap 10 m, TTC* 4 s) costs per episode, 2000 about a quarter.
#
#     bash studies/constrained_trainings.sh            # from the repository root; rerun to resume
#
# Seeds go two at a time across the four agents, so an interrupted run leaves every agent with
# about as many seeds. A finished training is skipped and an interrupted one resumes from its
# checkpoint (recipes/train_seeds.py). Policies go to docs/results/constrained/.
set -euo pipefail
python=${PYTHON:-python}
train() {
    "$python" recipes/train_seeds.py --scenarios onramp --runs-dir runs/constrained \
        --policy-dir docs/results/constrained "$@"
}
for seeds in "0 1" "2 3"; do
    train --methods saint_drac --seeds $seeds
    train --algorithm ppo --methods saint --seeds $seeds
    train --algorithm ppo_lagrangian --cost-limit 4000 --methods saint --seeds $seeds
    train --algorithm ppo_lagrangian --cost-limit 2000 --methods saint --seeds $seeds
done
train --methods saint_drac --seeds 4 --workers 1 &
train --algorithm ppo --methods saint --seeds 4 --workers 1
wait
train --algorithm ppo_lagrangian --cost-limit 4000 --methods saint --seeds 4 --workers 1 &
train --algorithm ppo_lagrangian --cost-limit 2000 --methods saint --seeds 4 --workers 1
wait
