"""Trained runs on disk: checkpoints written atomically, policy files, and the agents rebuilt from either.

A run's ``checkpoint.pt`` holds everything it resumes from (agents, optimisers, replay
buffers, RNG state); its ``policy.pt`` only the trained actors and the config (a few KB,
what people share). Both load weights-only, and a file that is not one of them fails in one
line naming it, what it looks like and what to do
(:class:`~saint_torchrl.environment.malformed.MalformedFileError`). :func:`load_agents`
rebuilds a run's agents with their algorithm's builder
(:data:`~saint_torchrl.method.algorithms.ALGORITHMS`).
"""

from __future__ import annotations

import dataclasses
import os
import pickle
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from saint_torchrl.environment.malformed import EMPTY, TORCH_FILE, MalformedFileError, describe_file
from saint_torchrl.method.algorithms import ALGORITHMS, agent_builder, algorithm_settings
from saint_torchrl.method.settings import ABLATION_TTC_THRESHOLD, METHODS, TrainConfig

if TYPE_CHECKING:
    from saint_torchrl.method.training import Agents

__all__ = [
    "CHECKPOINT_KEYS",
    "FEW_UPDATES",
    "POLICY_KEYS",
    "load_agents",
    "load_checkpoint",
    "load_greedy_policy",
    "load_policy_file",
    "nest_agent_settings",
    "policy_state",
    "previous_checkpoint",
    "run_file",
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
# what a user does with a policy file that is not one (the refusal and the damaged copy say their own)
POLICY_REMEDY = (
    "pass a policy.pt written by this package's training (recipes/saint_acc.py, zhu.py or saint_ppo.py; "
    "docs/results/ holds trained ones)"
)


def _remedy(path: Path, kind: str, *, damaged: bool = False) -> str:
    """What to do with a bad ``path``: a policy file is copied again or replaced, a checkpoint's predecessor named."""
    if kind == "policy file":
        return "copy it again or retrain" if damaged else POLICY_REMEDY
    previous = previous_checkpoint(path)
    if previous.is_file():
        return f"the checkpoint before it is {previous}: move it over {path.name} and --resume again"
    return "resume from an earlier copy or start anew (without --resume)"


def _reason(error: BaseException) -> str:
    """The telling line of ``torch.load``'s error (its weights-only refusals are a page long)."""
    text = str(error)
    if "WeightsUnpickler error:" in text:
        text = text.split("WeightsUnpickler error:", 1)[1]
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    # load_state_dict's first line only names the module; the mismatch is on the next
    reason = " ".join(lines[:2]) if lines and lines[0].endswith(":") else (lines[0] if lines else "")
    return (reason or type(error).__name__)[:300]


def _load_weights_only(path: Path, kind: str) -> dict:
    """``torch.load(weights_only=True)``: tensors, numbers, strings and plain containers, nothing run.

    What is not a torch file (text, JSON, random bytes, another zip, an empty or cut file)
    is told apart before torch reads it, so the error says what the file looks like.
    """
    looks = describe_file(path)
    if looks != TORCH_FILE:
        damaged = looks == EMPTY or looks.startswith("is truncated")
        also = "" if "torch file" in looks else ", not a torch file"
        raise MalformedFileError(f"{path} {looks}{also}; {_remedy(path, kind, damaged=damaged)}")
    try:
        state = torch.load(path, weights_only=True)
    except pickle.UnpicklingError as error:
        if "global" not in _reason(error).lower():  # not a refused object: a pickle that does not parse
            raise MalformedFileError(
                f"{path} is a damaged torch file ({_reason(error)}); {_remedy(path, kind, damaged=True)}"
            ) from error
        raise MalformedFileError(
            f"{path} holds objects other than weights, numbers, strings and containers: refused "
            f"unread (a {kind} never needs them); use a {kind} written by this package"
        ) from error
    # a torch archive damaged inside trips torch.load's reader or unpickler in many ways (RuntimeError,
    # UnicodeDecodeError, KeyError, IndexError, TypeError, ...): each means the same damaged file
    except Exception as error:
        raise MalformedFileError(
            f"{path} is truncated or not a torch file (a damaged torch file: {_reason(error)}); "
            f"{_remedy(path, kind, damaged=True)}"
        ) from error
    return _check_keys(path, state, kind, POLICY_KEYS if kind == "policy file" else CHECKPOINT_KEYS)


def _keys_of(state: Mapping) -> str:
    keys = [repr(key) for key in list(state)[:5]]
    return ", ".join(keys) + (", ..." if len(state) > 5 else "") if keys else "nothing"


def _check_keys(path: Path, state: object, kind: str, keys: set[str]) -> dict:
    """``state`` if it is a dict of ``keys`` with a config and a frame count, else the error saying what it is."""
    needs = ", ".join(sorted(keys))
    remedy = _remedy(path, kind)
    if not isinstance(state, dict):
        raise MalformedFileError(
            f"{path} is a torch file holding a {type(state).__name__}, not a saint-torchrl {kind} "
            f"(a dict of {needs}); {remedy}"
        )
    missing = sorted(keys - set(state))
    if missing and kind == "policy file" and CHECKPOINT_KEYS <= set(state):
        raise MalformedFileError(
            f"{path} is a saint-torchrl checkpoint, not a policy file: pass its run folder, or name it "
            "checkpoint.pt, and the agents are read from it"
        )
    if missing and kind == "checkpoint" and POLICY_KEYS <= set(state):
        raise MalformedFileError(
            f"{path} is a saint-torchrl policy file (actor weights only), not a checkpoint: a run resumes "
            "only from the checkpoint.pt its training wrote; start anew (without --resume)"
        )
    if missing:
        if state and all(isinstance(value, torch.Tensor) for value in state.values()):
            holds = f"a plain state_dict of {len(state)} tensors ({_keys_of(state)})"
        else:
            holds = f"a dict of {_keys_of(state)}"
        raise MalformedFileError(
            f"{path} is a torch file without the keys a saint-torchrl {kind} has ({needs}; it holds {holds}); {remedy}"
        )
    config, frames = state["config"], state["frames"]
    if not isinstance(config, dict) or not all(isinstance(key, str) for key in config):
        raise MalformedFileError(
            f"{path} is a torch file whose config is a {type(config).__name__}, not a dict of run settings; {remedy}"
        )
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 0:
        raise MalformedFileError(f"{path} is a torch file whose frames is {frames!r}, not a frame count; {remedy}")
    if not isinstance(config.get("algorithm", "dqn"), str):  # nest_agent_settings looks it up by name
        raise MalformedFileError(
            f"{path} is a torch file whose config names the algorithm {config['algorithm']!r}, not a name; {remedy}"
        )
    updates = state.get("updates")
    if updates is not None and not (
        isinstance(updates, dict)
        and all(
            isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool) and v >= 0 for k, v in updates.items()
        )
    ):
        raise MalformedFileError(
            f"{path} is a torch file whose updates is {updates!r:.80}, not gradient steps per agent; {remedy}"
        )
    weights = state.get("actors", state.get("agents"))
    if not isinstance(weights, dict) or not all(isinstance(value, dict) for value in weights.values()):
        name = "actors" if "actors" in state else "agents"
        raise MalformedFileError(
            f"{path} is a torch file whose {name} is a {type(weights).__name__}, not a dict of the agents' "
            f"states; {remedy}"
        )
    return state


def load_policy_file(path: str | Path) -> dict:
    """A ``policy.pt`` (config, frames, actor weights), loaded without running code from the file.

    Policy files are what people share, so they load with ``torch.load(weights_only=True)``:
    tensors, numbers, strings and plain containers only. Anything else is refused before
    any of it runs; there is no fallback to full unpickling.

    Raises:
        FileNotFoundError: no file at ``path``.
        MalformedFileError: (a ``ValueError``) an empty, truncated, foreign or unsafe file, in one line naming
            it, what it looks like (a text file, a zip archive, a torch file without a policy's keys, ...) and
            the remedy.
    """
    return _load_run_state(Path(path), "policy file", f"no policy file at {path}")


def load_checkpoint(path: str | Path) -> dict:
    """A run's ``checkpoint.pt``, loaded weights-only as policy files are (its replay buffers,
    optimiser states and RNG state are plain tensors and containers).

    Raises:
        FileNotFoundError: no file at ``path``.
        MalformedFileError: as :func:`load_policy_file`; the remedy names the checkpoint kept before it.
    """
    return _load_run_state(Path(path), "checkpoint", f"no checkpoint at {path}: nothing to resume")


def _load_run_state(path: Path, kind: str, missing: str) -> dict:
    """A policy file's or checkpoint's state, weights-only, its config nested as runs record it now."""
    if not path.is_file():
        raise FileNotFoundError(missing)
    state = _load_weights_only(path, kind)
    state["config"] = nest_agent_settings(state["config"])
    return state


def nest_agent_settings(config: dict) -> dict:
    """A saved run config with its agents' settings under ``"agent"``, as runs record them now.

    Runs recorded before the settings were nested (the policies in ``docs/results``, older
    checkpoints) hold them as top-level keys (``"hidden"``, ``"lr"``, ...); they move under
    ``"agent"``, so such a run resumes (``--resume`` compares the nested settings) and
    rebuilds its agents as a new one does. A nested config is returned unchanged.

    Examples:
        >>> nest_agent_settings({"method": "zhu", "seed": 0, "hidden": 30, "lr": 1e-4})
        {'method': 'zhu', 'seed': 0, 'agent': {'hidden': 30, 'lr': 0.0001}}
    """
    if "agent" in config:
        return config
    names = [field.name for field in dataclasses.fields(algorithm_settings(config.get("algorithm", "dqn")))]
    flat = {key: value for key, value in config.items() if key not in names}
    return {**flat, "agent": {name: config[name] for name in names if name in config}}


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


def run_file(path: str | os.PathLike) -> Path:
    """The file a trained run is read from: a run folder's ``checkpoint.pt`` if it has one, else its ``policy.pt``.

    A file path is returned as it is (whether or not it exists).
    """
    path = Path(path)
    if path.is_dir():
        return path / "checkpoint.pt" if (path / "checkpoint.pt").is_file() else path / "policy.pt"
    return path


def load_agents(path: str | Path) -> tuple[Agents, dict]:
    """The agents of a trained run with their trained weights, and the run's config.

    Args:
        path: a run directory, its ``checkpoint.pt`` (everything, for resuming) or its
            ``policy.pt`` (the actors only).

    Returns:
        the :class:`Agents` (greedy policy in eval mode) and the run's config plus
        ``trained_frames`` and ``trained_updates`` (the gradient steps per agent; None for a
        file written before they were counted); ``algorithm`` says how they were trained (``"dqn"``, ``"ppo"``),
        ``agent`` holds their settings (nested however old the run: :func:`nest_agent_settings`).
    """
    path = run_file(path)
    kind = "checkpoint" if path.name == "checkpoint.pt" else "policy file"
    state = load_checkpoint(path) if kind == "checkpoint" else load_policy_file(path)
    # gradient steps per agent; None where the file predates the count (unknown, not none)
    cfg = {
        "algorithm": "dqn",
        **state["config"],
        "trained_frames": state["frames"],
        "trained_updates": state.get("updates"),
    }
    _check_run_config(path, cfg, kind, state)
    algorithm, method = cfg["algorithm"], cfg["method"]
    remedy = _remedy(path, kind)
    try:
        settings = algorithm_settings(algorithm)(**cfg["agent"])
        hierarchy = {
            "ttc_period": cfg["ttc_period"],
            "zhu_threshold": cfg["zhu_threshold"],
            "ablation_threshold": cfg.get("ablation_threshold", ABLATION_TTC_THRESHOLD),  # older runs: none trained
        }
        # what else the builder takes from the run (the multi-agent learners' max_agents); absent: its TypeError
        extra = {name: cfg[name] for name in ALGORITHMS[algorithm].run_settings if name in cfg}
        # the algorithm's builder by name (make_agents, ppo's make_ppo_agents): ppo builds on this module
        agents = agent_builder(algorithm)(method, settings, **hierarchy, **extra)
    # the settings come from the file: a wrong name or value fails in the dataclass or in torch's layers
    except (TypeError, ValueError, RuntimeError, OverflowError) as error:
        raise MalformedFileError(
            f"{path} is a saint-torchrl {kind} whose config does not build {algorithm} {method} agents "
            f"({_reason(error)}); {remedy}"
        ) from error
    weights = state["actors"] if "actors" in state else state["agents"]
    if missing := sorted(set(agents) - set(weights)):
        raise MalformedFileError(
            f"{path} is a saint-torchrl {kind} without the weights of the {', '.join(missing)} agent a "
            f"{algorithm} {method} run has (it holds {_keys_of(weights)}); {remedy}"
        )
    try:
        if "actors" in state:
            for name, learner in agents.items():
                learner.actor.load_state_dict(weights[name])
        else:
            agents.load_state_dict(weights)
    # torch's load_state_dict: missing or unexpected keys, shapes that differ, a value that is no tensor
    except (KeyError, RuntimeError, TypeError, ValueError, AttributeError) as error:
        raise MalformedFileError(
            f"{path} is a saint-torchrl {kind} whose weights do not fit the {algorithm} {method} agents its "
            f"config describes ({_reason(error)}); {remedy}"
        ) from error
    agents.greedy_policy.eval()
    for learner in agents.values():
        learner.actor.eval()
    return agents, cfg


def _largest_dim(value: object) -> int:
    """The longest side of any tensor in ``value`` (nested dicts, lists and tuples), 0 if none."""
    if isinstance(value, torch.Tensor):
        return max(value.shape, default=1)
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, (list, tuple)):
        return max(map(_largest_dim, value), default=0)
    return 0


def _check_run_config(path: Path, cfg: Mapping, kind: str, state: Mapping) -> None:
    """The error for a run config that names an algorithm or method this package lacks, or lacks a setting."""
    remedy = _remedy(path, kind)
    if not isinstance(cfg["algorithm"], str) or cfg["algorithm"] not in ALGORITHMS:
        raise MalformedFileError(
            f"{path} is a torch file of algorithm {cfg['algorithm']!r}, which saint-torchrl does not train "
            f"(it trains {', '.join(ALGORITHMS)}); {remedy}"
        )
    if cfg.get("method") not in METHODS:
        raise MalformedFileError(
            f"{path} is a torch file of method {cfg.get('method')!r}, which saint-torchrl does not train "
            f"(it trains {', '.join(METHODS)}); {remedy}"
        )
    if missing := [key for key in ("ttc_period", "zhu_threshold") if key not in cfg]:
        raise MalformedFileError(f"{path} is a saint-torchrl {kind} whose config lacks {', '.join(missing)}; {remedy}")
    if not isinstance(cfg["agent"], dict) or not all(isinstance(key, str) for key in cfg["agent"]):
        raise MalformedFileError(
            f"{path} is a saint-torchrl {kind} whose agent settings are a {type(cfg['agent']).__name__}, "
            f"not a dict; {remedy}"
        )
    # the file's weights have a layer this wide: a wider one, built before they are compared, could fill the memory
    hidden, largest = cfg["agent"].get("hidden"), _largest_dim(state.get("actors", state.get("agents")))
    if isinstance(hidden, int) and hidden > largest:
        raise MalformedFileError(
            f"{path} is a saint-torchrl {kind} whose agent settings say hidden={hidden}, wider than any of its "
            f"weights ({largest}); {remedy}"
        )


def load_greedy_policy(path: str | Path) -> tuple[torch.nn.Module, dict]:
    """The greedy policy of a trained run, and the run's config (plus ``trained_frames``).

    Args:
        path: a run directory, its ``checkpoint.pt`` (everything, for resuming) or its
            ``policy.pt`` (the actors only).
    """
    agents, cfg = load_agents(path)
    return agents.greedy_policy, cfg
