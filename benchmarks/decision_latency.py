"""Decision latency: one hierarchical decision versus bare torch forwards of the same weights.

A decision is the greedy SAINT-ACC policy on one observation (batch 1): TTC Q-net,
TTC* into the ACC input, ACC Q-net, argmaxes, read from and written to a tensordict
(``agents.greedy_policy``, a ``GreedyDecision``). The baseline runs the same two
``nn.Sequential`` networks on plain tensors. The composable training policy
(``make_hierarchical_policy``, QValueActors in a TensorDictSequential) is timed too. Both run many
times in one process; the last line is ``ratio=<hierarchical/bare>`` of the medians
(target <= 2). Also prints Zhu's decision (ACC agent only) and the paper's numbers
(26.9 ms SAINT / 22.3 ms Zhu on a 1.4 GHz laptop with Keras: other hardware, other
software, so only the order of magnitude compares).

    python benchmarks/decision_latency.py
    python benchmarks/decision_latency.py --checkpoint runs/saint-onramp-s0
"""

from __future__ import annotations

import dataclasses
import statistics
import time

import torch
import tyro
from tensordict import TensorDict

from saint_torchrl.environment import GAP_ACTIONS, MAX_TTC_THRESHOLD, TTC_ACTIONS, ttc_threshold_of_action
from saint_torchrl.environment.traffic import OBSERVATION_SIZE, TTC_FEATURE
from saint_torchrl.method.agents import (
    GreedyDecision,
    make_acc_actor,
    make_hierarchical_policy,
    make_q_network,
    make_ttc_actor,
)
from saint_torchrl.method.policy_file import load_greedy_policy
from saint_torchrl.method.rewards import ZHU_TTC_THRESHOLD


@dataclasses.dataclass
class Config:
    repeats: int = 5000  # timed decisions per variant
    checkpoint: str | None = None  # a SAINT run directory or policy.pt (default: fresh weights)


def timed(fn, repeats: int) -> list[float]:
    for _ in range(100):  # warm-up
        fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return samples


def main(args: Config) -> None:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    if args.checkpoint:
        saint, _ = load_greedy_policy(args.checkpoint)
        ttc_net, acc_net = saint.ttc_network, saint.acc_network
    else:
        ttc_net, acc_net = make_q_network(TTC_ACTIONS), make_q_network(GAP_ACTIONS)
        saint = GreedyDecision(acc_net, ttc_net)
    zhu = GreedyDecision(acc_net, constant_threshold=ZHU_TTC_THRESHOLD)
    composable = make_hierarchical_policy(make_acc_actor(acc_net), make_ttc_actor(ttc_net))
    for module in (saint, zhu, composable, ttc_net, acc_net):
        module.eval()
    observation = torch.rand(OBSERVATION_SIZE)

    def bare() -> int:
        ttc_action = ttc_net(observation).argmax(-1)
        acc_input = observation.clone()
        acc_input[TTC_FEATURE] = ttc_threshold_of_action(ttc_action) / MAX_TTC_THRESHOLD
        return int(acc_net(acc_input).argmax(-1))

    def hierarchical() -> int:
        return int(saint(TensorDict({"observation": observation}))["acc", "action"])

    def zhu_decision() -> int:
        return int(zhu(TensorDict({"observation": observation}))["acc", "action"])

    def composable_decision() -> int:
        return int(composable(TensorDict({"observation": observation}))["acc", "action"])

    assert hierarchical() == composable_decision() == bare()  # the same decision three ways

    with torch.no_grad():
        times = {
            name: statistics.median(timed(fn, args.repeats)) * 1000
            for name, fn in (
                ("bare", bare),
                ("hierarchical", hierarchical),
                ("zhu", zhu_decision),
                ("composable", composable_decision),
            )
        }
    print(f"bare nn.Sequential TTC + ACC forward: median {times['bare']:.3f} ms")
    print(f"hierarchical SAINT-ACC decision:      median {times['hierarchical']:.3f} ms (paper: 26.9 ms)")
    print(f"Zhu decision (ACC agent only):        median {times['zhu']:.3f} ms (paper: 22.3 ms)")
    print(f"composable training policy, greedy:   median {times['composable']:.3f} ms")
    print(f"ratio={times['hierarchical'] / times['bare']:.3f}")


if __name__ == "__main__":
    main(tyro.cli(Config, description=__doc__))
