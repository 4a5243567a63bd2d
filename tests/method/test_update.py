"""The cheap DQN update computes what the loop of ``DQNLoss`` steps did, bit for bit; the fused option is recorded.

No SUMO in the first tests: the replay buffers hold made-up transitions of the agents' shapes.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.method import TrainConfig, train
from saint_torchrl.method.dqn_update import DQNUpdate
from saint_torchrl.method.policy_file import load_checkpoint
from saint_torchrl.method.ppo import make_ppo_agents
from saint_torchrl.method.training import AgentSettings, make_adam, make_agents, make_replay_buffer

TINY = dict(total_frames=40, episode_length=20.0, warmup_frames=16, checkpoint_frames=40, logger="none", progress=False)


def transitions(agent: str, n: int) -> TensorDict:
    """``n`` made-up transitions of an agent, with some episode ends and terminations."""
    observation = ("acc", "observation") if agent == "acc" else ("observation",)
    data = TensorDict({}, [n])
    data.set(observation, torch.randn(n, 13))
    data.set(("next", *observation), torch.randn(n, 13))
    data.set((agent, "action"), torch.randint(GAP_ACTIONS if agent == "acc" else TTC_ACTIONS, (n,)))
    data.set(("next", agent, "reward"), torch.randn(n, 1))
    done = torch.rand(n, 1) < 0.05
    data.set(("next", "done"), done)
    data.set(("next", "terminated"), done & (torch.rand(n, 1) < 0.5))
    return data


def learners_and_buffers(method: str, settings: AgentSettings):
    torch.manual_seed(11)
    agents = make_agents(method, settings)
    buffers = {name: make_replay_buffer(batch_size=settings.batch_size) for name in agents}
    for name, buffer in buffers.items():
        buffer.extend(transitions(name, 300))
    return agents, buffers


def reference_steps(agents, buffers, steps: int) -> dict[str, list[float]]:
    """The update as the training loop ran it before: per step, per agent, ``DQNLoss`` on a fresh sample."""
    losses = {name: [] for name in agents}
    for _ in range(steps):
        for name, learner in agents.items():
            loss = learner.loss(buffers[name].sample())["loss"]
            learner.optimizer.zero_grad()
            loss.backward()
            learner.optimizer.step()
            losses[name].append(loss.item())
    return losses


def assert_same_state(a, b, where=""):
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same_state(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif hasattr(a, "keys"):  # a tensordict
        for key in a.keys(True, True):
            assert torch.equal(a.get(key), b.get(key)), f"{where}/{key}"
    else:
        assert a == b, where


@pytest.mark.parametrize("method", ["saint", "zhu"])
def test_the_cheap_update_is_the_reference_update(method):
    """Same weights, batch-norm statistics, optimiser moments, losses and random draws, through target copies."""
    settings = AgentSettings(batch_size=16, target_update_episodes=1)
    reference, reference_buffers = learners_and_buffers(method, settings)
    cheap, cheap_buffers = learners_and_buffers(method, settings)
    update = DQNUpdate(cheap, cheap_buffers)
    torch.manual_seed(5)
    expected = [reference_steps(reference, reference_buffers, steps) for steps in (3, 0, 7)]
    for learner in reference.values():
        learner.target.step()  # a hard copy: the cheap update must compute with the new target
    expected.append(reference_steps(reference, reference_buffers, 4))
    reference_rng = torch.get_rng_state()

    torch.manual_seed(5)
    actual = [update(steps) for steps in (3, 0, 7)]
    for learner in cheap.values():
        learner.target.step()
    actual.append(update(4))
    assert torch.equal(torch.get_rng_state(), reference_rng)  # the same replay indices were drawn
    assert actual == expected
    assert_same_state(cheap.state_dict(), reference.state_dict())


@pytest.mark.parametrize("method", ["saint", "zhu"])
def test_the_cheap_update_computes_with_a_loaded_checkpoint(method):
    """Loading a learner's state (a resumed run) changes what the update's target network and joint Adam use."""
    settings = AgentSettings(batch_size=16)
    trained, trained_buffers = learners_and_buffers(method, settings)
    DQNUpdate(trained, trained_buffers)(5)
    trained["acc"].target.step()
    for _ in range(settings.target_update_episodes):
        trained["acc"].target.step()  # the target now differs from a fresh learner's
    state = trained.state_dict()

    reference, reference_buffers = learners_and_buffers(method, settings)
    cheap, cheap_buffers = learners_and_buffers(method, settings)
    update = DQNUpdate(cheap, cheap_buffers)  # built before the state is loaded, as train() does not
    update(2)  # its joint optimiser holds the state it had: the loaded one must replace it
    reference.load_state_dict(copy.deepcopy(state))  # as from a file: torch's optimiser keeps the tensors it loads
    cheap.load_state_dict(copy.deepcopy(state))
    torch.manual_seed(9)
    expected = reference_steps(reference, reference_buffers, 4)
    torch.manual_seed(9)
    assert update(4) == expected
    assert_same_state(cheap.state_dict(), reference.state_dict())


def test_the_default_adam_is_the_same_arithmetic_as_torchs_default():
    """make_adam's foreach implementation gives the single-tensor loop's bits; the fused kernel does not."""
    torch.manual_seed(0)
    network = torch.nn.Sequential(torch.nn.Linear(13, 30), torch.nn.ReLU(), torch.nn.Linear(30, 25))

    copies = [network, copy.deepcopy(network), copy.deepcopy(network)]
    optimizers = [
        torch.optim.Adam(copies[0].parameters(), lr=1e-3),
        make_adam(copies[1].parameters(), 1e-3),
        make_adam(copies[2].parameters(), 1e-3, fused=True),
    ]
    for _ in range(50):
        x, y = torch.randn(64, 13), torch.randn(64, 25)
        for model, optimizer in zip(copies, optimizers):
            optimizer.zero_grad()
            ((model(x) - y) ** 2).mean().backward()
            optimizer.step()
    default, foreach, fused = (list(model.parameters()) for model in copies)
    assert all(torch.equal(a, b) for a, b in zip(default, foreach))
    assert all(torch.allclose(a, b, atol=1e-3) for a, b in zip(default, fused))


def test_fused_adam_reaches_the_optimisers():
    for agents in (make_agents("saint", fused_adam=True), make_ppo_agents("saint", fused_adam=True)):
        for learner in agents.values():
            assert learner.optimizer.param_groups[0]["fused"] is True
    for learner in make_agents("saint").values():
        group = learner.optimizer.param_groups[0]
        assert group["foreach"] is True and not group["fused"]


def test_fused_adam_is_recorded_and_a_resumed_run_keeps_it(tmp_path):
    out = tmp_path / "run"
    cfg = TrainConfig(method="zhu", out_dir=str(out), fused_adam=True, **TINY)
    train(cfg)
    assert json.loads((out / "manifest.json").read_text())["config"]["fused_adam"] is True
    state = load_checkpoint(out / "checkpoint.pt")
    assert state["config"]["fused_adam"] is True
    assert state["agents"]["acc"]["optimizer"]["param_groups"][0]["fused"] is True
    with pytest.raises(ValueError, match="different configuration.*fused_adam: True -> False"):
        train(dataclasses.replace(cfg, fused_adam=False, resume=True, total_frames=80))


def test_a_run_recorded_before_fused_adam_resumes_unfused(tmp_path):
    """A checkpoint without the setting (and with torch's default Adam flags) resumes on today's default."""
    out = tmp_path / "run"
    cfg = TrainConfig(method="zhu", out_dir=str(out), **TINY)
    train(cfg)
    path = out / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    del state["config"]["fused_adam"]
    for group in state["agents"]["acc"]["optimizer"]["param_groups"]:
        group["foreach"] = None  # as torch.optim.Adam(params, lr) recorded it
    torch.save(state, path)
    with pytest.raises(ValueError, match="fused_adam: False -> True"):
        train(dataclasses.replace(cfg, fused_adam=True, resume=True, total_frames=80))
    assert train(dataclasses.replace(cfg, resume=True, total_frames=80))["frames"] == 80
    group = load_checkpoint(path)["agents"]["acc"]["optimizer"]["param_groups"][0]
    assert group["foreach"] is True and not group["fused"]  # the run's implementation, not the file's
    assert Path(out / "policy.pt").is_file()


def test_the_agents_adam_steps_are_one_foreach_step_only_where_that_is_their_arithmetic():
    settings = AgentSettings(batch_size=16)
    saint, saint_buffers = learners_and_buffers("saint", settings)
    assert DQNUpdate(saint, saint_buffers).joint is not None  # two foreach Adams, the same settings
    zhu, zhu_buffers = learners_and_buffers("zhu", settings)
    assert DQNUpdate(zhu, zhu_buffers).joint is None  # one optimiser: nothing to join
    torch.manual_seed(11)
    fused = make_agents("saint", settings, fused_adam=True)
    assert DQNUpdate(fused, saint_buffers).joint is None  # the fused kernel steps per optimiser
    update = DQNUpdate(saint, saint_buffers)
    saint["ttc"].optimizer.param_groups[0]["lr"] = 1e-3  # changed after the update was built
    update(1)
    assert update.joint is None  # each steps alone, at its own learning rate
    assert DQNUpdate(saint, saint_buffers).joint is None  # other settings: each steps alone
