"""``MultiAgentHighwayEnv``: every equipped vehicle its own agent, on ``SumoHighwayEnv``'s simulation.

The same scenario, seeding, demand, backends and ``traffic`` as the single-agent env (it is a
subclass: only the action and what is observed per agent are its own), with one TorchRL agent
group ``"agents"`` of ``max_agents`` slots (the convention of ``PettingZooWrapper(use_mask=True)``:
a fixed group size and a mask). :class:`SharedGap` gives every agent one shared action and
reproduces the single-agent env's traffic bit for bit: the fleet-wide gap is the special case.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform, TransformedEnv

from saint_torchrl.environment.actions import GAP_ACTIONS, MAX_GAP, action_spec, gap_of_action
from saint_torchrl.environment.agent_features import AGENT_OBSERVATION_SIZE, MergeDistance, own_features
from saint_torchrl.environment.agent_slots import DEFAULT_MAX_AGENTS, AgentSlots, SlotUpdate
from saint_torchrl.environment.highway import SumoHighwayEnv
from saint_torchrl.environment.sumo import SumoError
from saint_torchrl.environment.traffic import FEATURES

__all__ = ["AGENTS", "DEFAULT_MAX_AGENTS", "MultiAgentHighwayEnv", "SharedGap"]

AGENTS = "agents"  # the agent group's key
GAP_FEATURE = len(FEATURES) - 1  # the segment features' "gap in force", an agent's own here
_FLAGS = ("done", "terminated", "truncated")


class MultiAgentHighwayEnv(SumoHighwayEnv):
    """SAINT-ACC's traffic with a gap per equipped vehicle: one TorchRL agent group of ``max_agents`` slots.

    Everything of :class:`~saint_torchrl.environment.highway.SumoHighwayEnv` holds (its
    arguments, ``traffic``, the 13-feature ``observation`` of the segment), except the action:
    ``("agents", "action")``, ``[max_agents]`` int64, slot i's gap index on the paper's 25 gaps
    (gap = index + 1 m). There is no TTC agent: TTC* is fixed at ``initial_ttc_threshold``.

    **Slots** (:mod:`~saint_torchrl.environment.agent_slots`): an equipped vehicle takes the
    next unused slot at the first decision it is in the network, keeps it until it leaves, and
    the slot is never given to another vehicle in the episode. When all ``max_agents`` slots
    have been used, later equipped vehicles get none; those (and a vehicle in the interval it
    departs in, before its first decision) hold the *fleet gap*: the mean of the gaps the agents
    chose at the decision (the last one while no agent is on the road; ``initial_gap`` at
    first), or, with ``fleet_action=True``, the gap of ``("acc", "action")``, an action of the
    fleet's beside the agents' (the single-agent env's). ``unslotted`` counts them at every
    decision; ``unslotted_total`` the vehicles of the episode that found every slot used.

    **Keys** of the group (batch ``[max_agents]``):

    * ``mask`` [N] bool: the slot holds an equipped vehicle in the network now. Actions of
      masked slots are ignored; masked slots read as done with a zero observation.
    * ``observation`` [N, 21] float32: its own speed, acceleration, gap, leader's speed, TTC,
      lane, mainline flag and distance to the merge or diverge, then the 13 segment features
      with its own gap in force (:mod:`~saint_torchrl.environment.agent_features`).
    * ``vehicle`` [N] int64: the slot's vehicle as ``traffic``'s serial (-1 before it has one;
      kept after it leaves); :meth:`vehicle_name` gives SUMO's id.
    * ``traffic_index`` [N] int64: the column of ``traffic``'s per-vehicle tensors that held
      the slot's vehicle during the interval just measured, for the slots that chose its gap
      (-1 elsewhere: what per-agent reward transforms read, see ``method.agent_rewards``).
    * ``collisions`` [N] int64: new collisions the slot's vehicle drove into in the interval.
    * ``done``, ``terminated``, ``truncated`` [N, 1] bool: a vehicle that left the network in
      the interval is terminated (and masked from then on: its last reward still comes with
      it); at the episode's end the vehicles still in the network are truncated; any other
      masked slot reads all three True, as ``PettingZooWrapper(use_mask=True)`` writes them.
      The episode itself ends with the top-level ``done``: roll out with
      ``break_when_any_done=False`` or a collector, both of which reset on it alone.

    The env writes no reward: per-agent reward transforms do
    (:mod:`saint_torchrl.method.agent_rewards`), zero for slots that did not act.

    Args:
        scenario: as :class:`~saint_torchrl.environment.highway.SumoHighwayEnv`.
        max_agents: the group's size N (>= 1).
        fleet_action: also take ``("acc", "action")``, the fleet gap's index (see above;
            :class:`SharedGap` needs it).
        **settings: every other argument of
            :class:`~saint_torchrl.environment.highway.SumoHighwayEnv`.

    Examples:
        >>> from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv
        >>> env = MultiAgentHighwayEnv("onramp", max_agents=64, penetration_rate=0.4, seed=1, episode_length=10)
        >>> td = env.rollout(5, break_when_any_done=False)
        >>> td["next", "agents", "observation"].shape
        torch.Size([5, 64, 21])
        >>> bool(td["next", "agents", "mask"][-1].any())  # equipped vehicles on the road
        True
        >>> env.close()
    """

    def __init__(
        self, scenario="onramp", *, max_agents: int = DEFAULT_MAX_AGENTS, fleet_action: bool = False, **settings
    ):
        self._slots = AgentSlots(max_agents)  # checks max_agents before anything else
        self.max_agents = self._slots.size
        if not isinstance(fleet_action, bool):
            raise ValueError(f"fleet_action must be True or False, got {fleet_action!r}")
        self.fleet_action = fleet_action
        super().__init__(scenario, **settings)
        self._merge = MergeDistance(self.scenario)
        self._agent_gap = np.full(self.max_agents, self.initial_gap)  # each slot's gap in the last interval
        self._slot_of_name: dict[str, int] = {}

    # ----------------------------------------------------------------- specs
    def _make_specs(self) -> None:
        super()._make_specs()
        n = self.max_agents
        actions = {AGENTS: Composite(action=Categorical(GAP_ACTIONS, shape=(n,), dtype=torch.int64), shape=(n,))}
        if self.fleet_action:
            actions["acc"] = action_spec()["acc"]
        self.action_spec = Composite(actions)
        observation = self.full_observation_spec.clone()
        observation[AGENTS] = Composite(
            observation=Unbounded((n, AGENT_OBSERVATION_SIZE), dtype=torch.float32),
            mask=Categorical(2, shape=(n,), dtype=torch.bool),
            vehicle=Unbounded((n,), dtype=torch.int64),
            traffic_index=Unbounded((n,), dtype=torch.int64),
            collisions=Unbounded((n,), dtype=torch.int64),
            # ("agents", "cost") belongs here: the cost channel's per-vehicle cost (issue 31)
            shape=(n,),
        )
        observation["unslotted"] = Unbounded((1,), dtype=torch.int64)
        observation["unslotted_total"] = Unbounded((1,), dtype=torch.int64)
        self.full_observation_spec = observation
        done = self.full_done_spec.clone()
        done[AGENTS] = Composite({flag: Categorical(2, shape=(n, 1), dtype=torch.bool) for flag in _FLAGS}, shape=(n,))
        self.full_done_spec = done

    # ----------------------------------------------------------------- episodes
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        out = super()._reset(tensordict, **kwargs)
        self._slots.reset()
        self._agent_gap.fill(self.initial_gap)
        self._slot_of_name = {}
        n = self.max_agents
        none = torch.full((n,), -1, dtype=torch.int64)
        agents = {
            "observation": torch.zeros(n, AGENT_OBSERVATION_SIZE),
            "mask": torch.zeros(n, dtype=torch.bool),
            "vehicle": none,
            "traffic_index": none.clone(),
            "collisions": torch.zeros(n, dtype=torch.int64),
            **{flag: torch.ones(n, 1, dtype=torch.bool) for flag in _FLAGS},
        }
        out[AGENTS] = TensorDict(agents, batch_size=[n])
        out["unslotted"] = torch.zeros(1, dtype=torch.int64)
        out["unslotted_total"] = torch.zeros(1, dtype=torch.int64)
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self._sim.running:
            raise RuntimeError("step() before reset(): call env.reset() first")
        slots = self._slots
        alive = np.flatnonzero(slots.alive)
        gaps = self._agent_gaps(tensordict, alive)
        # the fleet gap: unslotted vehicles and those departing in the interval hold it
        if self.fleet_action:
            self._gap = gap_of_action(self._action(tensordict, "acc"))
        elif alive.size:
            self._gap = float(np.mean(gaps))
        logged = len(self._sim.collision_log)
        traffic, observation, truncated = self._run_decision((slots.column[alive], gaps))
        self._agent_gap[alive] = gaps
        update = slots.update(self._sim.present_serials(), self._record.equipped)
        self._agent_gap[update.entered] = self._gap
        self._name_entered(update)
        return TensorDict(
            {
                "observation": observation,
                "traffic": traffic,
                AGENTS: self._agents_out(update, traffic, observation, truncated, logged),
                "unslotted": torch.tensor([slots.unslotted]),
                "unslotted_total": torch.tensor([slots.refused]),
                "done": torch.tensor([truncated]),
                "terminated": torch.zeros(1, dtype=torch.bool),
                "truncated": torch.tensor([truncated]),
            },
            batch_size=[],
        )

    def _agent_gaps(self, tensordict: TensorDictBase, alive: np.ndarray) -> np.ndarray:
        """The gaps (m, float64) of the slots ``alive``, from ``("agents", "action")``, checked."""
        n, top = self.max_agents, GAP_ACTIONS - 1
        action = tensordict.get((AGENTS, "action"), None)
        if action is None:
            raise KeyError(f"step() needs ('agents', 'action'): [{n}] int64 gap indices in [0, {top}], one per slot")
        if not isinstance(action, torch.Tensor) or action.shape != (n,):
            shape = tuple(action.shape) if isinstance(action, torch.Tensor) else type(action).__name__
            raise ValueError(f"('agents', 'action') must have shape [{n}] (one gap index per agent slot), got {shape}")
        if action.dtype.is_floating_point or action.dtype.is_complex or action.dtype == torch.bool:
            raise ValueError(f"('agents', 'action') must hold integer gap indices in [0, {top}], got {action.dtype}")
        chosen = action[torch.from_numpy(alive)]
        bad = (chosen < 0) | (chosen > top)
        if bool(bad.any()):
            first = int(torch.nonzero(bad)[0, 0])
            raise ValueError(
                f"('agents', 'action') of slot {int(alive[first])} must be a gap index in [0, {top}] "
                f"(gaps 1..{MAX_GAP:g} m), got {int(chosen[first])}"
            )
        return gap_of_action(chosen).numpy().astype(np.float64)

    def _name_entered(self, update: SlotUpdate) -> None:
        for slot in np.flatnonzero(update.entered):
            self._slot_of_name[self._sim.vehicle_id(int(self._slots.serial[slot]))] = int(slot)

    def _agents_out(self, update: SlotUpdate, traffic, observation, truncated: bool, logged: int) -> TensorDict:
        slots, n = self._slots, self.max_agents
        alive = torch.from_numpy(slots.alive.copy())
        left = torch.from_numpy(update.left)
        present = np.flatnonzero(slots.alive)
        features = torch.zeros(n, AGENT_OBSERVATION_SIZE)
        if present.size:
            columns = torch.from_numpy(slots.column[present])
            lanes = self._sim.lane_positions(slots.column[present].tolist())
            own = own_features(traffic, columns, lanes, self._merge, self.scenario.speed_limit, self.driver.accel)
            segment = observation.expand(present.size, -1).clone()
            segment[:, GAP_FEATURE] = torch.from_numpy(self._agent_gap[present] / MAX_GAP).to(torch.float32)
            features[torch.from_numpy(present)] = torch.cat([own, segment], dim=-1)
        collisions = torch.zeros(n, dtype=torch.int64)
        for report in self._sim.collision_log[logged:]:
            slot = self._slot_of_name.get(report.collider)
            if slot is not None:
                collisions[slot] += 1
        masked_away = ~alive & ~left  # neither in the network nor leaving it now
        truncated_now = alive & truncated
        terminated = left | masked_away
        return TensorDict(
            {
                "observation": features,
                "mask": alive,
                "vehicle": torch.from_numpy(slots.serial.copy()),
                "traffic_index": torch.from_numpy(update.acted_column),
                "collisions": collisions,
                "done": (terminated | truncated_now | masked_away).unsqueeze(-1),
                "terminated": terminated.unsqueeze(-1),
                "truncated": (truncated_now | masked_away).unsqueeze(-1),
            },
            batch_size=[n],
        )

    @property
    def ttc_threshold(self) -> float:
        """TTC* in s, fixed for the episode (``initial_ttc_threshold``: there is no TTC agent)."""
        return self.initial_ttc_threshold

    def vehicle_name(self, serial: int) -> str:
        """SUMO's id of the vehicle with this episode's serial ``serial`` (``("agents", "vehicle")``).

        Raises:
            ValueError: ``serial`` is not a vehicle of the running episode.
        """
        try:
            if int(serial) < 0:
                raise IndexError(serial)
            return self._sim.vehicle_id(int(serial))
        except (IndexError, ValueError, SumoError) as error:
            raise ValueError(f"serial must be a vehicle of the running episode (>= 0), got {serial!r}") from error


class SharedGap(Transform):
    """Gives every agent of a :class:`MultiAgentHighwayEnv` one shared gap: the single-agent env's action.

    On an env with ``fleet_action=True`` the transformed env takes ``("acc", "action")`` alone
    (a gap index, as :class:`~saint_torchrl.environment.highway.SumoHighwayEnv` does) and hands
    it to every slot. The fleet gap is that gap as well, no vehicle needs a gap of its own, and
    the traffic is the single-agent env's, bit for bit, on the same seed (tested).

    Examples:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from saint_torchrl import SumoHighwayEnv
        >>> from saint_torchrl.environment.multi_agent import MultiAgentHighwayEnv, SharedGap
        >>> base = MultiAgentHighwayEnv("onramp", max_agents=32, fleet_action=True, seed=1, episode_length=5)
        >>> env = TransformedEnv(base, SharedGap())
        >>> td = env.reset().set(("acc", "action"), torch.tensor(9))
        >>> env.step(td)["next", "traffic", "vehicles"].shape
        torch.Size([1])
        >>> env.close()
    """

    def __init__(self):
        super().__init__(in_keys_inv=[("acc", "action")], out_keys_inv=[(AGENTS, "action")])

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(("acc", "action"), None)
        if action is None:
            raise KeyError("SharedGap needs ('acc', 'action'): the gap index every agent holds")
        batch = tensordict.batch_size
        tensordict.set((AGENTS, "action"), action.reshape(*batch, 1).expand(*batch, self._slots()))
        return tensordict

    def _slots(self) -> int:
        env = self.parent
        while isinstance(env, TransformedEnv):
            env = env.base_env
        if not isinstance(env, MultiAgentHighwayEnv) or not env.fleet_action:
            raise ValueError(
                f"SharedGap needs a MultiAgentHighwayEnv(fleet_action=True), not {env!r}: "
                "the fleet gap is the shared one"
            )
        return env.max_agents

    def set_container(self, container) -> None:
        super().set_container(container)
        self._slots()  # the env it sits on takes a fleet gap: refused when the transform is placed

    def transform_input_spec(self, input_spec: Composite) -> Composite:
        del input_spec["full_action_spec"][AGENTS]  # ("acc", "action") stays: the one action
        return input_spec
