"""Trained runs on disk: checkpoints written atomically, policy files, what a run's gradient steps say.

A run's ``checkpoint.pt`` holds everything it resumes from (agents, optimisers, replay
buffers, RNG state; :func:`save_checkpoint` writes it); its ``policy.pt`` only the trained
actors and the config (a few KB, what people share; :func:`policy_state`). Both are read by
:class:`~saint_torchrl.method.policy_file.PolicyFile`, weights-only.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from saint_torchrl.method.training_configs import TrainConfig

if TYPE_CHECKING:
    from saint_torchrl.method.training import Agents

__all__ = [
    "CHECKPOINT_KEYS",
    "FEW_UPDATES",
    "POLICY_KEYS",
    "policy_state",
    "previous_checkpoint",
    "save_checkpoint",
    "training_caveat",
    "updates_text",
]


# an evaluated agent with fewer gradient steps (any of its agents) is warned of as barely trained
FEW_UPDATES = 1_000
PAPER_DQN_STEPS = TrainConfig().gradient_steps()  # per agent, over the paper's 100 episodes (41750)


def previous_checkpoint(path: str | Path) -> Path:
    """Where :func:`save_checkpoint` keeps the checkpoint before ``path`` (``checkpoint.previous.pt``)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.previous{path.suffix}")


def save_checkpoint(path: str | Path, state: dict, *, keep_previous: bool = True) -> None:
    """Writes a checkpoint atomically and keeps the one before it (:func:`previous_checkpoint`).

    The new state goes to a temporary file renamed over ``path``; the old ``path`` is
    first hard-linked (copied where links are not supported) to the previous name, so
    at every moment ``path`` is a complete checkpoint, and so is the previous one.

    Why not ``torchrl.checkpoint`` (TorchRL 0.15: ``Checkpoint``, ``RunCheckpointer``,
    ``CheckpointRotation``, ``GlobalRNGState``): it offers what this function does
    (atomic publishing, a rotation that keeps the last N, weights-only loading) plus a
    manifest with library versions, but as a directory (or zip) of a manifest and one
    payload per component, published by moving the old path aside and renaming the new
    one in (two renames; a single file here, one ``os.replace``). Adopting it would
    change the format of every ``checkpoint.pt`` a run resumes from and of every shared
    ``policy.pt`` (``docs/results``: one file of a few KB), so the old format would need
    its own reader beside it; its extra RNG streams (Python, NumPy) are ones training
    never draws from. So the package keeps its own.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(state, tmp)
    if keep_previous and path.is_file():
        previous = previous_checkpoint(path)
        staged = previous.with_suffix(previous.suffix + ".tmp")
        staged.unlink(missing_ok=True)
        try:
            os.link(path, staged)
        except OSError:
            shutil.copy2(path, staged)
        os.replace(staged, previous)
    os.replace(tmp, path)


POLICY_KEYS = {"config", "frames", "actors"}  # and "updates" (gradient steps per agent) since they are counted
CHECKPOINT_KEYS = {"config", "frames", "agents"}


def policy_state(agents: Agents, config: dict, frames: int, *, updates: Mapping[str, int] | None = None) -> dict:
    """The trained actors only (a few KB): enough to rebuild the greedy policy.

    Args:
        agents: the trained learners.
        config: the run's config as files store it.
        frames: the decisions the run collected.
        updates: the gradient steps each agent took (``"updates"`` in the file); None
            leaves them out, and the file reads as "unknown", as one written before the count.
    """
    actors = {name: learner.actor.state_dict() for name, learner in agents.items()}
    state = {"config": config, "frames": frames, "actors": actors}
    if updates is not None:
        state["updates"] = {name: int(updates[name]) for name in agents}
    return state


def updates_text(updates: Mapping[str, int] | None) -> str:
    """A run's gradient steps per agent in words (``load_agents``' ``trained_updates``).

    Examples:
        >>> updates_text({"acc": 6050, "ttc": 6050}), updates_text(None)
        ('acc 6050, ttc 6050 gradient steps', 'gradient steps unknown (a file from before they were counted)')
    """
    if updates is None:
        return "gradient steps unknown (a file from before they were counted)"
    return ", ".join(f"{name} {count}" for name, count in updates.items()) + " gradient steps"


def training_caveat(updates: Mapping[str, int] | None) -> str | None:
    """Why an evaluated run's agents are barely trained or not at all, for a warning; None if not (or unknown).

    Examples:
        >>> training_caveat({"acc": 0})
        'its agents took no gradient step (acc 0 gradient steps): untrained networks, whatever they score'
        >>> training_caveat({"acc": 41750, "ttc": 41750}) is None, training_caveat(None) is None
        (True, True)
    """
    if updates is None or not updates or min(updates.values()) >= FEW_UPDATES:
        return None
    if max(updates.values()) == 0:
        return f"its agents took no gradient step ({updates_text(updates)}): untrained networks, whatever they score"
    return (
        f"its agents took few gradient steps ({updates_text(updates)}; fewer than {FEW_UPDATES}, where the "
        f"paper's budget of 100 episodes takes {PAPER_DQN_STEPS} DQN steps per agent): barely trained"
    )
