"""The agents' DQN gradient steps of one batch: ``DQNLoss``'s arithmetic with less Python around it.

:class:`DQNUpdate` is what :func:`~saint_torchrl.method.trainer.train` calls once per collected
batch; ``tests/method/test_update.py`` checks it against the per-step loop over TorchRL's
``DQNLoss`` and optimisers, weight for weight, and the golden trainings pin its bits.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import TYPE_CHECKING

import torch
from torch import nn
from torchrl.data import RandomSampler, TensorDictReplayBuffer

if TYPE_CHECKING:  # the learners it updates are built in training
    from saint_torchrl.method.training import Learner

__all__ = ["DQNUpdate"]


class _TiedTarget:
    """A copy of a learner's Q-network that computes with its loss's target weights and statistics.

    Its slots hold the target tensors themselves (not copies), tied again before each batch
    (:meth:`tie`), so the target updater's in-place copies and a loaded checkpoint are what it
    computes with, as the loss's own target forward does. Those tensors do not require grad,
    so :class:`~saint_torchrl.method.agents.InputNorm` uses the running statistics there too.
    """

    def __init__(self, learner: Learner):
        self.learner = learner
        self.network = copy.deepcopy(learner.network)
        # the loss's online entries share their storage with the network's own parameters and buffers
        by_storage = {tensor.data_ptr(): name for name, tensor in learner.network.state_dict(keep_vars=True).items()}
        self.slots = []
        for key, tensor in learner.loss.value_network_params.flatten_keys(".").items():
            module_name, _, leaf = by_storage[tensor.data_ptr()].rpartition(".")
            module = self.network.get_submodule(module_name)
            self.slots.append((key, module._parameters if leaf in module._parameters else module._buffers, leaf))
        self.tie()

    def tie(self) -> None:
        target = self.learner.loss.target_value_network_params.flatten_keys(".")
        for key, slots, leaf in self.slots:
            slots[leaf] = target.get(key)  # the target tensor itself (a Parameter slot may hold a plain tensor)


class DQNUpdate:
    """The agents' DQN gradient steps of one batch: the arithmetic of their ``DQNLoss``, less Python around it.

    What ``for step: for agent: loss = learner.loss(buffer.sample())["loss"]; zero_grad;
    backward; optimizer.step()`` computes, bit for bit, with its overhead paid once per batch
    where it can be: every step's replay indices are drawn first, in that loop's order (the
    steps between two draws draw no random numbers), and each agent's transitions gathered
    from its storage at once; per step, each agent's loss is computed from plain tensors with
    the operations ``DQNLoss`` runs (the online Q-network on the batch, its value of the
    action taken, the TD(0) target from the target network's greedy value, the squared error's
    mean), without its tensordict copies and parameter swaps; one backward pass serves every
    agent (their graphs share nothing, so each gradient is the one its own backward gives); the
    losses stay tensors, read once at the end. ``DQNLoss`` keeps the parameters (checkpoints and
    target updates are unchanged) and stays the reference: ``tests/method/test_training.py``
    checks the two give the same weights.

    Args:
        agents: the learners by agent name, updated in this order.
        buffers: each agent's replay buffer (:func:`~saint_torchrl.method.training.make_replay_buffer`:
            uniform, one dimension).

    Examples:
        >>> from saint_torchrl.method.training import make_agents, make_replay_buffer
        >>> agents = make_agents("zhu")
        >>> buffers = {"acc": make_replay_buffer(batch_size=4)}
        >>> from tensordict import TensorDict
        >>> _ = buffers["acc"].extend(TensorDict({
        ...     ("acc", "observation"): torch.randn(8, 13), ("acc", "action"): torch.randint(25, (8,)),
        ...     ("next", "acc", "observation"): torch.randn(8, 13), ("next", "acc", "reward"): torch.randn(8, 1),
        ...     ("next", "done"): torch.zeros(8, 1, dtype=torch.bool),
        ...     ("next", "terminated"): torch.zeros(8, 1, dtype=torch.bool)}, [8]))
        >>> losses = DQNUpdate(agents, buffers)(3)
        >>> len(losses["acc"])
        3
    """

    def __init__(self, agents: Mapping[str, Learner], buffers: Mapping[str, TensorDictReplayBuffer]):
        self.agents = dict(agents)
        self.buffers = {name: buffers[name] for name in self.agents}
        self.batch_sizes: dict[str, int] = {}
        for name, buffer in self.buffers.items():
            if type(buffer.sampler) is not RandomSampler or buffer.storage.ndim != 1 or buffer.batch_size is None:
                raise ValueError(
                    f"buffers[{name!r}] must sample batches uniformly from a flat storage (make_replay_buffer)"
                )
            self.batch_sizes[name] = buffer.batch_size
        self.keys = {}
        for name, learner in self.agents.items():
            estimator = learner.loss.value_estimator
            if learner.loss.double_dqn or learner.loss.action_space != "categorical" or estimator.average_rewards:
                raise ValueError(f"agents[{name!r}]: DQNUpdate computes the categorical, non-double DQN loss")
            tensor_keys = learner.loss.tensor_keys
            observation = learner.actor.in_keys[0]
            observation = observation if isinstance(observation, tuple) else (observation,)
            self.keys[name] = (
                observation,
                tensor_keys.action,
                ("next", *observation),
                ("next", *_nested(tensor_keys.reward)),
                ("next", *_nested(tensor_keys.terminated)),
            )
        self.targets = {name: _TiedTarget(learner) for name, learner in self.agents.items()}
        self.parameters = [
            parameter
            for learner in self.agents.values()
            for group in learner.optimizer.param_groups
            for parameter in group["params"]
        ]
        self.joint = _JointAdam.of([learner.optimizer for learner in self.agents.values()])

    def __call__(self, steps: int) -> dict[str, list[float]]:
        """Takes ``steps`` gradient steps per agent; returns each agent's loss per step."""
        if steps <= 0:
            return {name: [] for name in self.agents}
        for target in self.targets.values():
            target.tie()
        if self.joint is not None and not self.joint.tie():
            self.joint = None  # a learner's settings changed (a new learning rate): each steps alone
        drawn: dict[str, list[torch.Tensor]] = {name: [] for name in self.agents}
        for _ in range(steps):
            for name, buffer in self.buffers.items():
                drawn[name].append(buffer.sampler.sample(buffer.storage, self.batch_sizes[name])[0])
        batches = {}
        for name, buffer in self.buffers.items():
            data = buffer.storage[torch.cat(drawn[name])]
            batches[name] = [data.get(key).unflatten(0, (steps, -1)) for key in self.keys[name]]
        losses: dict[str, list[torch.Tensor]] = {name: [] for name in self.agents}
        for step in range(steps):
            terms = {name: self._loss(name, *(x[step] for x in batches[name])) for name in self.agents}
            for parameter in self.parameters:  # what optimizer.zero_grad() does (set_to_none), in one loop
                parameter.grad = None
            torch.autograd.backward(list(terms.values()))
            if self.joint is not None:
                self.joint.step()
            else:
                for learner in self.agents.values():
                    learner.optimizer.step()
            for name in self.agents:
                losses[name].append(terms[name].detach())
        if self.joint is not None:
            self.joint.hand_back()
        return {name: torch.stack(values).tolist() for name, values in losses.items()}

    def _loss(self, name: str, observation, action, next_observation, reward, terminated) -> torch.Tensor:
        """``DQNLoss.forward``'s loss, operation for operation (categorical actions, TD(0), l2, mean)."""
        learner = self.agents[name]
        action_value = learner.network(observation)
        chosen = torch.gather(action_value, -1, index=action.unsqueeze(-1)).squeeze(-1)
        with torch.no_grad():  # as in the loss: no parameter of the target requires grad
            next_action_value = self.targets[name].network(next_observation)
        greedy = torch.argmax(next_action_value, dim=-1).to(torch.long)
        next_value = next_action_value.gather(-1, greedy.unsqueeze(-1))
        not_terminated = (~terminated).int()
        target = (reward + learner.loss.value_estimator.gamma * not_terminated * next_value).squeeze(-1)
        return nn.functional.mse_loss(chosen, target, reduction="none").mean()


def _nested(key) -> tuple:
    return key if isinstance(key, tuple) else (key,)


class _JointAdam:
    """The agents' Adam steps as one foreach step over all their parameters, the same arithmetic.

    Each learner keeps its own ``torch.optim.Adam`` (its checkpoint, its state dict); a step of
    two of them is two passes through the optimiser's Python (its hooks, its grouping of tensors,
    a foreach call per operation), about as long as the arithmetic itself on networks this small.
    Adam's foreach implementation applies the same per-tensor kernels to a list of tensors, each
    with its own moments and step count, so one step over the concatenated lists computes what
    the two steps compute, bit for bit. The joint optimiser holds the learners' own per-parameter
    state (the same dicts, updated in place), tied again before each batch (:meth:`tie`: a
    loaded checkpoint replaces a learner's state) and handed back after it (:meth:`hand_back`:
    the state of a parameter's first step is created in the joint optimiser).
    """

    def __init__(self, optimizers: list[torch.optim.Adam]):
        self.optimizers = optimizers
        params = [p for optimizer in optimizers for p in optimizer.param_groups[0]["params"]]
        self.optimizer = torch.optim.Adam(params, **_settings(optimizers[0].param_groups[0]))

    @classmethod
    def of(cls, optimizers: list[torch.optim.Optimizer]) -> _JointAdam | None:
        """The joint step of ``optimizers``, or ``None`` where it would not be their arithmetic.

        That needs every optimiser to be an Adam on the CPU with one parameter group, the same
        settings and the foreach implementation; otherwise (the fused kernel included, whose bits
        no test pins) each steps alone, as before.
        """
        if len(optimizers) < 2 or not all(type(optimizer) is torch.optim.Adam for optimizer in optimizers):
            return None
        groups = [optimizer.param_groups for optimizer in optimizers]
        if any(len(group) != 1 for group in groups):
            return None
        settings = [_settings(group[0]) for group in groups]
        if any(other != settings[0] for other in settings) or settings[0].get("foreach") is not True:
            return None
        if any(p.device.type != "cpu" for group in groups for p in group[0]["params"]):
            return None
        return cls(optimizers)

    def tie(self) -> bool:
        """The joint optimiser's state is the learners' own, as they hold it now; False if their settings moved."""
        settings = _settings(self.optimizer.param_groups[0])
        if any(_settings(optimizer.param_groups[0]) != settings for optimizer in self.optimizers):
            return False
        self.optimizer.state.clear()
        for optimizer in self.optimizers:
            for parameter in optimizer.param_groups[0]["params"]:
                if parameter in optimizer.state:
                    self.optimizer.state[parameter] = optimizer.state[parameter]
        return True

    def step(self) -> None:
        self.optimizer.step()

    def hand_back(self) -> None:
        """A parameter's state created by the joint step (its first) goes to its learner's optimiser."""
        for optimizer in self.optimizers:
            for parameter in optimizer.param_groups[0]["params"]:
                if parameter not in optimizer.state and parameter in self.optimizer.state:
                    optimizer.state[parameter] = self.optimizer.state[parameter]


def _settings(group: dict) -> dict:
    """A parameter group's Adam settings: everything but its parameters."""
    return {key: value for key, value in group.items() if key != "params"}
