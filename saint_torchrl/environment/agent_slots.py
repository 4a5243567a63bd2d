"""The slot policy of the multi-agent view: which equipped vehicle each agent slot holds in an episode.

Torch-free and SUMO-free (numpy on the backend's serials), so it is unit-tested on its own.

* An equipped vehicle gets the next unused slot at the first decision it is in the network
  (several at once: in the order they departed), keeps it until it leaves the network, and the
  slot is never given to another vehicle in that episode (a PettingZoo agent is never revived).
* When every slot has been used, later equipped vehicles get none: they are *unslotted* for
  their whole trip. They hold the fleet gap (the env's ``MultiAgentHighwayEnv`` says which) and
  are counted at every decision (:attr:`AgentSlots.unslotted`) and once each per episode
  (:attr:`AgentSlots.refused`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["DEFAULT_MAX_AGENTS", "AgentSlots", "SlotUpdate"]

# Slots by default: more than the equipped vehicles of a default 7-minute on-ramp episode at 80 %
# penetration (a slot is never reused within an episode, so they are counted over the episode).
# Here, torch-free, so that the recipes' configs (method.training_configs) default to it for --help.
DEFAULT_MAX_AGENTS = 512


@dataclasses.dataclass(frozen=True)
class SlotUpdate:
    """What one interval did to the slots.

    Attributes:
        acted: [N] bool, the slots that were alive during the interval (they chose its gap).
        acted_column: [N] int64, each acting slot's record column in the interval, -1 elsewhere.
        left: [N] bool, slots whose vehicle left the network during the interval.
        entered: [N] bool, slots opened for vehicles that entered during the interval.
    """

    acted: np.ndarray
    acted_column: np.ndarray
    left: np.ndarray
    entered: np.ndarray


class AgentSlots:
    """``max_agents`` agent slots over an episode's equipped vehicles, identified by their serials.

    Args:
        max_agents: the number of slots N (>= 1).

    Examples:
        >>> import numpy as np
        >>> slots = AgentSlots(2)
        >>> present = np.array([0, 1, 2, -1])  # serials in record columns 0-3 (-1: none)
        >>> equipped = np.array([True, False, True, False])
        >>> update = slots.update(present, equipped)
        >>> slots.serial.tolist(), slots.column.tolist(), update.entered.tolist()
        ([0, 2], [0, 2], [True, True])
        >>> update = slots.update(np.array([-1, 1, 2, 3]), np.array([True, False, True, True]))
        >>> slots.alive.tolist(), update.left.tolist(), slots.unslotted, slots.refused
        ([False, True], [True, False], 1, 1)
    """

    def __init__(self, max_agents: int):
        if isinstance(max_agents, bool) or not isinstance(max_agents, (int, np.integer)) or max_agents < 1:
            raise ValueError(f"max_agents must be an integer >= 1 (agent slots), got {max_agents!r}")
        self.size = int(max_agents)
        self.reset()

    def reset(self) -> None:
        """A new episode: every slot unused."""
        self.serial = np.full(self.size, -1, np.int64)  # the slot's vehicle, kept after it leaves
        self.column = np.full(self.size, -1, np.int64)  # its record column while it is in the network
        self.alive = np.zeros(self.size, bool)
        self.opened = 0  # slots [0, opened) have been given out
        self.unslotted = 0  # equipped vehicles in the network without a slot, now
        self.refused = 0  # equipped vehicles this episode that found every slot used
        self._known: set[int] = set()  # serials that have a slot or were refused one

    def update(self, present: np.ndarray, equipped: np.ndarray) -> SlotUpdate:
        """Follows one interval: ``present`` [S] the serial in each record column now (-1: none), ``equipped`` [S]."""
        acted = self.alive.copy()
        acted_column = np.where(acted, self.column, -1)
        alive = np.flatnonzero(acted)
        gone = present[self.column[alive]] != self.serial[alive]
        left = np.zeros(self.size, bool)
        left[alive[gone]] = True
        self.alive[left] = False
        self.column[left] = -1
        entered = np.zeros(self.size, bool)
        columns = np.flatnonzero(equipped & (present >= 0))
        new = [(int(present[c]), int(c)) for c in columns if int(present[c]) not in self._known]
        for serial, column in sorted(new):  # in the order they departed
            self._known.add(serial)
            if self.opened == self.size:
                self.refused += 1
                continue
            slot = self.opened
            self.opened += 1
            self.serial[slot], self.column[slot], self.alive[slot], entered[slot] = serial, column, True, True
        self.unslotted = len(columns) - int(np.count_nonzero(self.alive))
        return SlotUpdate(acted, acted_column, left, entered)
