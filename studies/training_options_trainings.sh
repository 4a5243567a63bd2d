#!/usr/bin/env bash
# The trainings of the training-options comparison (docs/guide/speed.md#training-options): SAINT-ACC
# and Zhu on the on-ramp at 20 %, seeds 0-4 (the committed report's agents' seeds), the paper's
# budget of 42,000 decisions, once with Adam's fused kernel and once with asynchronous collection.
#
#     bash studies/training_options_trainings.sh            # from the repository root; rerun to resume
#
# fused_adam trains two at a time; async_collection one at a time (each uses both cores: its
# worker process simulates while the learner updates). A finished training is skipped and an
# interrupted one resumes from its checkpoint (recipes/train_seeds.py). Policies go to
# docs/results/training_options/<option>/.
set -euo pipefail
python=${PYTHON:-python}
train() {
    local option=$1
    shift
    "$python" recipes/train_seeds.py --methods saint zhu --scenarios onramp --runs-dir "runs/$option" \
        --policy-dir "docs/results/training_options/$option" "$@"
}
train fused_adam --fused-adam
train async_collection --async-collection --workers 1
