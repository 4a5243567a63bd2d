"""Table 1 networks, exploration schedules and the hierarchical policy's key flow."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Categorical

from saint_torchrl.method.agents import (
    ConstantThreshold,
    ExponentialEGreedy,
    InputNorm,
    TTCHold,
    make_acc_actor,
    make_hierarchical_policy,
    make_q_network,
    make_ttc_actor,
)


def test_q_network_follows_table_1():
    torch.manual_seed(0)
    net = make_q_network(21)
    norm, hidden, relu, out = net
    assert isinstance(norm, InputNorm) and norm.num_features == 13
    assert (hidden.in_features, hidden.out_features, out.out_features) == (13, 30, 21)
    assert isinstance(relu, nn.ReLU) and len(net) == 4  # linear output layer
    assert 0.03 < hidden.weight.std().item() < 0.07  # random_normal(stddev=0.05)
    assert torch.all(hidden.bias == 0)


def test_input_norm_uses_batch_statistics_only_when_training():
    norm = InputNorm(3)
    x = torch.randn(64, 3) * 5 + 2
    out = norm(x)  # training batch with grad: batch statistics
    assert out.mean(0).abs().max() < 1e-4
    assert norm.running_mean.abs().sum() > 0
    running = norm.running_mean.clone(), norm.running_var.clone()
    sample = torch.randn(3)
    with torch.no_grad():
        single = norm(sample)  # acting: one unbatched sample, running statistics
    expected = (sample - running[0]) / torch.sqrt(running[1] + norm.eps) * norm.weight + norm.bias
    assert single.shape == (3,) and torch.allclose(single, expected)
    assert torch.equal(norm.running_mean, running[0]) and torch.equal(norm.running_var, running[1])  # not updated
    with torch.no_grad():
        batch = norm(x)  # a batch without gradients (the collector's) uses them too
    assert torch.allclose(batch, (x - running[0]) / torch.sqrt(running[1] + norm.eps) * norm.weight + norm.bias)


def test_exponential_epsilon_schedule():
    explore = ExponentialEGreedy(Categorical(25), eps_init=1.0, eps_end=0.01, decay=0.99985)
    explore.step(1000)
    assert float(explore.eps) == pytest.approx(0.99985**1000, rel=1e-4)
    explore.step(100_000)
    assert float(explore.eps) == pytest.approx(0.01)
    with pytest.raises(ValueError, match="decay"):
        ExponentialEGreedy(Categorical(25), decay=1.5)


def test_ttc_output_reaches_the_acc_input():
    torch.manual_seed(0)
    ttc, acc = make_ttc_actor(), make_acc_actor()
    policy = make_hierarchical_policy(acc, ttc)
    observation = torch.rand(13)
    td = policy(TensorDict({"observation": observation}))
    action = td["ttc", "action"].item()
    assert td["ttc", "threshold"].item() == pytest.approx(0.5 * action)
    acc_input = td["acc", "observation"]
    assert acc_input[11].item() == pytest.approx(0.5 * action / 10)  # feature 11 := new TTC*
    assert torch.equal(acc_input[:11], observation[:11]) and acc_input[12] == observation[12]
    assert td["acc", "action_value"].shape == (25,) and 0 <= td["acc", "action"].item() < 25
    # a different TTC choice changes what the ACC network sees
    with torch.no_grad():
        ttc.module[0].module[-1].bias.copy_(torch.arange(21.0) * (1 if action < 20 else -1))
    other = policy(TensorDict({"observation": observation}))
    assert other["ttc", "action"].item() != action
    assert other["acc", "observation"][11] != acc_input[11]


def test_constant_threshold_stands_in_for_the_ttc_agent():
    policy = make_hierarchical_policy(make_acc_actor(), constant_threshold=4.0)
    td = policy(TensorDict({"observation": torch.rand(5, 13)}, batch_size=[5]))
    assert (td["ttc", "action"] == 8).all() and torch.allclose(td["ttc", "threshold"], torch.tensor(4.0))
    assert torch.allclose(td["acc", "observation"][:, 11], torch.tensor(0.4))
    with pytest.raises(ValueError, match="threshold must be on the grid 0, 0.5, ..., 10 s"):
        ConstantThreshold(4.2)
    with pytest.raises(ValueError, match="exactly one"):
        make_hierarchical_policy(make_acc_actor())


def test_ttc_hold_keeps_the_choice_between_decisions():
    hold = TTCHold(3)
    observation = torch.zeros(4, 13)
    observation[:, 11] = 0.35  # TTC* in force: 3.5 s -> action 7
    td = TensorDict(
        {
            "observation": observation,
            "step_count": torch.tensor([[0], [1], [2], [3]]),
            "ttc": {"action": torch.tensor([15, 15, 15, 15])},
        },
        batch_size=[4],
    )
    assert hold(td)["ttc", "action"].tolist() == [15, 7, 7, 15]


@pytest.mark.parametrize("method", ["saint", "zhu"])
def test_fused_greedy_decision_matches_the_composable_policy(method):
    from saint_torchrl.method.training import make_agents

    torch.manual_seed(1)
    agents = make_agents(method)
    composable = (
        make_hierarchical_policy(agents["acc"].actor, agents["ttc"].actor)
        if method == "saint"
        else make_hierarchical_policy(agents["acc"].actor, constant_threshold=4.0)
    )
    for module in (agents.greedy_policy, composable):
        module.eval()
    observation = torch.rand(200, 13)
    with torch.no_grad():
        fused = agents.greedy_policy(TensorDict({"observation": observation}, batch_size=[200]))
        reference = composable(TensorDict({"observation": observation}, batch_size=[200]))
    for key in (("ttc", "action"), ("ttc", "threshold"), ("acc", "observation"), ("acc", "action")):
        assert torch.equal(fused[key], reference[key]), key
