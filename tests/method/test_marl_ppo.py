"""IPPO and MAPPO: the mask in GAE and in the loss, so a slot that did not act contributes nothing to the gradient."""

from __future__ import annotations

import copy

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import TransformedEnv

from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
from saint_torchrl.method.agent_rewards import AgentACCReward
from saint_torchrl.method.marl_learners import (
    acting_loss,
    make_marl_learner,
    marl_ppo_update,
    masked_advantages,
    masked_loss,
)
from saint_torchrl.method.training_configs import PPOSettings

T, N, F = 6, 4, 21
SILENT = 2  # a slot that never acts


def crafted_batch(seed: int, learner) -> TensorDict:
    """T decisions of N slots: slot 2 never holds a vehicle, slot 0 enters at decision 2, slot 3 leaves after 3."""
    generator = torch.Generator().manual_seed(seed)
    mask = torch.ones(T + 1, N, dtype=torch.bool)
    mask[:, SILENT] = False
    mask[:2, 0] = False
    mask[4:, 3] = False
    observation = torch.randn(T + 1, N, F, generator=generator) * mask.unsqueeze(-1)
    done = ~mask[1:]
    terminated = done.clone()
    batch = TensorDict(
        {
            "agents": TensorDict({"observation": observation[:-1], "mask": mask[:-1]}, [T, N]),
            "next": {
                "agents": TensorDict(
                    {
                        "observation": observation[1:],
                        "mask": mask[1:],
                        "reward": torch.randn(T, N, 1, generator=generator),
                        "done": done.unsqueeze(-1),
                        "terminated": terminated.unsqueeze(-1),
                    },
                    [T, N],
                ),
                "done": torch.zeros(T, 1, dtype=torch.bool),
                "terminated": torch.zeros(T, 1, dtype=torch.bool),
            },
        },
        [T],
    )
    with torch.no_grad():
        learner.actor(batch)
    return batch


def gradients(learner, batch, loss=masked_loss) -> list[torch.Tensor]:
    batch = batch.clone()
    masked_advantages(learner, batch)
    terms = loss(learner, batch)
    learner.optimizer.zero_grad()
    torch.stack(list(terms.values())).sum().backward()
    return [p.grad.clone() for p in learner.loss.parameters() if p.grad is not None]


@pytest.mark.parametrize("loss", [masked_loss, acting_loss], ids=["masked", "acting"])
@pytest.mark.parametrize("algorithm", ["ippo", "mappo"])
def test_a_masked_slot_contributes_nothing_to_the_gradient(algorithm, loss):
    torch.manual_seed(0)
    learner = make_marl_learner(algorithm, N, PPOSettings(hidden=16))
    batch = crafted_batch(1, learner)
    reference = gradients(copy.deepcopy(learner), batch, loss)
    changed = batch.clone()
    generator = torch.Generator().manual_seed(9)
    # everything the silent slot carries, and slot 0 before it entered (a centralised critic reads
    # every observation, a masked one too: the env zeroes them, so they stay)
    for slot, steps in ((SILENT, slice(None)), (0, slice(0, 2))):
        changed["agents", "action"][steps, slot] = torch.randint(0, 25, (T,), generator=generator)[steps]
        changed["agents", "action_log_prob"][steps, slot] = torch.randn(T, generator=generator)[steps]
        changed["next", "agents", "reward"][steps, slot] = torch.randn(T, 1, generator=generator)[steps] * 100
        if algorithm == "ippo":
            changed["agents", "observation"][steps, slot] = torch.randn(T, F, generator=generator)[steps]
    for ours, theirs in zip(gradients(copy.deepcopy(learner), changed, loss), reference):
        torch.testing.assert_close(ours, theirs, rtol=0, atol=0)
    # and an acting slot's reward does reach it (the check above can fail)
    acting = batch.clone()
    acting["next", "agents", "reward"][3, 1] += 5.0
    assert any(not torch.equal(a, b) for a, b in zip(gradients(copy.deepcopy(learner), acting, loss), reference))


@pytest.mark.parametrize("algorithm", ["ippo", "mappo"])
def test_the_acting_entries_alone_give_the_masked_loss_and_its_gradient(algorithm):
    torch.manual_seed(0)
    learner = make_marl_learner(algorithm, N, PPOSettings(hidden=16))
    batch = crafted_batch(4, learner)
    # a behaviour policy other than the current one: ratios away from 1, some clipped, so the
    # objective is not the mean of normalised advantages (0)
    batch["agents", "action_log_prob"] += torch.randn(T, N, generator=torch.Generator().manual_seed(6)) * 0.3
    masked_advantages(learner, batch)
    every_slot, acting_only = masked_loss(learner, batch), acting_loss(learner, batch)
    assert sorted(every_slot) == sorted(acting_only)
    for key, value in every_slot.items():
        assert value.abs() > 1e-4  # each term is there to compare
        torch.testing.assert_close(acting_only[key], value, rtol=1e-5, atol=1e-6)
    for ours, theirs in zip(gradients(copy.deepcopy(learner), batch, acting_loss), gradients(learner, batch)):
        torch.testing.assert_close(ours, theirs, rtol=1e-5, atol=1e-6)


def test_a_minibatch_where_no_slot_acted_gives_zero_terms():
    learner = make_marl_learner("ippo", N, PPOSettings(hidden=16))
    batch = crafted_batch(5, learner)
    masked_advantages(learner, batch)
    batch["agents", "mask"] = torch.zeros(T, N, dtype=torch.bool)
    terms = acting_loss(learner, batch)
    assert all(float(value) == 0 for value in terms.values())
    torch.stack(list(terms.values())).sum().backward()  # an optimiser step still runs on it, as on masked_loss's
    assert all(p.grad is not None and not p.grad.any() for p in learner.loss.parameters())


def test_advantages_are_normalised_over_the_acting_entries_only():
    learner = make_marl_learner("ippo", N, PPOSettings(hidden=16))
    batch = crafted_batch(2, learner)
    masked_advantages(learner, batch)
    advantage = batch["agents", "advantage"].squeeze(-1)
    acting = batch["agents", "mask"]
    assert (advantage[~acting] == 0).all()
    assert advantage[acting].mean().abs() < 1e-5 and (advantage[acting].std() - 1).abs() < 1e-4


def test_an_update_on_the_env_runs_and_changes_the_policy():
    env = TransformedEnv(
        MultiAgentHighwayEnv("onramp", max_agents=16, penetration_rate=0.4, seed=2, episode_length=20.0),
        AgentACCReward(),
    )
    learner = make_marl_learner("mappo", 16, PPOSettings(hidden=16, epochs=2, minibatch_size=8))
    try:
        with torch.no_grad():  # one whole episode: 20 decisions (slots without a vehicle read done: no break on them)
            batch = env.rollout(20, learner.actor, break_when_any_done=False).exclude("traffic", ("next", "traffic"))
    finally:
        env.close()
    assert bool(batch["next", "done"][-1]) and int(batch["agents", "mask"].sum()) > 20
    before = [p.detach().clone() for p in learner.actor.parameters()]
    logged = marl_ppo_update(learner, batch, PPOSettings(hidden=16, epochs=2, minibatch_size=8))
    assert all(torch.isfinite(torch.tensor(value)) for value in logged.values())
    assert any(not torch.equal(a, b) for a, b in zip(before, learner.actor.parameters()))


def test_bad_algorithm_and_slots_are_named():
    with pytest.raises(ValueError, match=r"algorithm must be one of ippo, mappo"):
        make_marl_learner("qmix", 4)
    with pytest.raises(ValueError, match=r"max_agents must be an integer >= 1"):
        make_marl_learner("ippo", 0)


def test_gae_runs_along_time_per_slot_and_stops_where_a_slot_is_done():
    settings = PPOSettings(hidden=16)
    learner = make_marl_learner("ippo", N, settings)
    batch = crafted_batch(3, learner)
    with torch.no_grad():
        learner.loss.value_estimator(
            batch, params=learner.loss.critic_network_params, target_params=learner.loss.target_critic_network_params
        )
        value = learner.critic(batch.select(("agents", "observation")).clone())["agents", "state_value"][..., 0]
        next_value = learner.critic(batch["next"].select(("agents", "observation")).clone())["agents", "state_value"]
    reward = batch["next", "agents", "reward"][..., 0]
    done = batch["next", "agents", "done"][..., 0].float()
    terminated = batch["next", "agents", "terminated"][..., 0].float()
    expected = torch.zeros(T, N)
    running = torch.zeros(N)
    for t in reversed(range(T)):  # the textbook recursion, slot by slot
        delta = reward[t] + settings.gamma * next_value[t, :, 0] * (1 - terminated[t]) - value[t]
        running = delta + settings.gamma * settings.lmbda * (1 - done[t]) * running
        expected[t] = running
    torch.testing.assert_close(batch["agents", "advantage"][..., 0], expected, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("algorithm", ["ippo", "mappo"])
def test_a_policy_and_a_checkpoint_written_before_shared_rows_load(algorithm):
    """Files from before the networks were wrapped (and the value loss weighted apart) keep loading."""
    trained = make_marl_learner(algorithm, N, PPOSettings(hidden=16))
    with torch.no_grad():
        for parameter in trained.loss.parameters():
            parameter.add_(torch.randn_like(parameter))

    def unwrapped(state: dict) -> dict:
        return {key.replace(".network.params.", ".params."): value for key, value in state.items()}

    actor_state = unwrapped(trained.actor.state_dict())
    assert not any(".network." in key for key in actor_state)
    fresh = make_marl_learner(algorithm, N, PPOSettings(hidden=16))
    fresh.actor.load_state_dict(actor_state)
    for ours, theirs in zip(fresh.actor.parameters(), trained.actor.parameters()):
        assert torch.equal(ours, theirs)
    state = trained.state_dict()
    state["loss"] = {**unwrapped(state["loss"]), "critic_coeff": torch.tensor(1.0)}
    fresh = make_marl_learner(algorithm, N, PPOSettings(hidden=16))
    fresh.load_state_dict(state)
    for ours, theirs in zip(fresh.loss.parameters(), trained.loss.parameters()):
        assert torch.equal(ours, theirs)
