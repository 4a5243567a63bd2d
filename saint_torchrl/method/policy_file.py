"""The one reader of a trained run's file: a policy file or a checkpoint, checked, migrated, its agents built.

:class:`PolicyFile` reads a run's ``policy.pt`` or ``checkpoint.pt`` (written by
:mod:`saint_torchrl.method.checkpoints`) weights-only in one pass: what the file looks like,
its keys and their types, older formats migrated (:func:`nest_agent_settings`), and
:meth:`PolicyFile.build_agents` rebuilds the agents with their algorithm's builder
(:data:`~saint_torchrl.method.algorithms.ALGORITHMS`). A file that is not one of them fails in
one line naming it, what it looks like and what to do
(:class:`~saint_torchrl.environment.malformed.MalformedFileError`). :func:`load_agents` and
:func:`load_checkpoint` are its two common uses.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from saint_torchrl.environment.malformed import EMPTY, TORCH_FILE, MalformedFileError, describe_file
from saint_torchrl.method.algorithms import ALGORITHMS, agent_builder, algorithm_settings
from saint_torchrl.method.checkpoints import CHECKPOINT_KEYS, POLICY_KEYS, previous_checkpoint
from saint_torchrl.method.training_configs import ABLATION_TTC_THRESHOLD, METHODS

if TYPE_CHECKING:
    from saint_torchrl.method.training import Agents

__all__ = [
    "CHECKPOINT",
    "POLICY_FILE",
    "PolicyFile",
    "load_agents",
    "load_checkpoint",
    "load_greedy_policy",
    "nest_agent_settings",
    "run_file",
]

POLICY_FILE, CHECKPOINT = "policy file", "checkpoint"  # the two kinds of file a trained run is read from
# what a user does with a policy file that is not one (the refusal and the damaged copy say their own)
POLICY_REMEDY = (
    "pass a policy.pt written by this package's training (recipes/saint_acc.py, zhu.py or saint_ppo.py; "
    "docs/results/ holds trained ones)"
)


def _remedy(path: Path, kind: str, *, damaged: bool = False) -> str:
    """What to do with a bad ``path``: a policy file is copied again or replaced, a checkpoint's predecessor named."""
    if kind == POLICY_FILE:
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


@dataclasses.dataclass(frozen=True)
class PolicyFile:
    """A trained run's file, read weights-only, checked and migrated: the one reader of policy files and checkpoints.

    :meth:`read` takes a ``policy.pt`` (the actors and the config: what people share), a
    ``checkpoint.pt`` (everything a run resumes from, the agents included) or a run folder
    (its checkpoint if it has one, else its policy file). It loads the file with
    ``torch.load(weights_only=True)`` (tensors, numbers, strings and plain containers; anything
    else is refused before any of it runs, with no fallback to full unpickling), checks what
    it holds, and migrates what older runs recorded otherwise (:func:`nest_agent_settings`).
    :meth:`build_agents` rebuilds the run's agents with its algorithm's builder
    (:data:`~saint_torchrl.method.algorithms.ALGORITHMS`) and loads their weights. A file that
    is not a trained run fails in one line naming it, what it looks like and the remedy
    (:class:`~saint_torchrl.environment.malformed.MalformedFileError`, a ``ValueError``).

    Attributes:
        path: the file read.
        kind: ``"policy file"`` or ``"checkpoint"`` (a file named ``checkpoint.pt``, unless
            :meth:`read` is told the kind), the words its errors use.
        state: the file's contents, its config nested as runs record it now.

    Examples:
        >>> run = PolicyFile.read("docs/results/zhu-onramp-s0-policy.pt")
        >>> run.kind, run.config["method"], run.frames, run.updates is None
        ('policy file', 'zhu', 42000, True)
        >>> agents = run.build_agents()
        >>> sorted(agents), type(agents.greedy_policy).__name__, run.run_config()["algorithm"]
        (['acc'], 'GreedyDecision', 'dqn')
    """

    path: Path
    kind: str
    state: dict

    @classmethod
    def read(cls, path: str | os.PathLike, *, kind: str | None = None) -> PolicyFile:
        """The trained run at ``path`` (a file or a run folder: :func:`run_file`), checked and migrated.

        Args:
            path: a ``policy.pt``, a ``checkpoint.pt`` or a run folder holding one.
            kind: ``"policy file"`` or ``"checkpoint"``; None: a checkpoint if the file is
                named ``checkpoint.pt``, else a policy file.

        Raises:
            FileNotFoundError: no file at ``path``.
            MalformedFileError: an empty, truncated, foreign or unsafe file, or one without a
                trained run's keys, in one line naming it, what it looks like and the remedy.
        """
        path = run_file(path)
        kind = kind or (CHECKPOINT if path.name == "checkpoint.pt" else POLICY_FILE)
        if kind not in (POLICY_FILE, CHECKPOINT):
            raise ValueError(f"kind must be {POLICY_FILE!r} or {CHECKPOINT!r}, got {kind!r}")
        if not path.is_file():
            raise FileNotFoundError(
                f"no policy file at {path}" if kind == POLICY_FILE else f"no {kind} at {path}: nothing to resume"
            )
        state = _check_keys(path, _load_weights_only(path, kind), kind)
        state["config"] = nest_agent_settings(state["config"])
        return cls(path, kind, state)

    @property
    def config(self) -> dict:
        """The run's config as files store it (its agents' settings nested under ``"agent"``)."""
        return self.state["config"]

    @property
    def frames(self) -> int:
        """The decisions the run collected."""
        return self.state["frames"]

    @property
    def updates(self) -> dict[str, int] | None:
        """The gradient steps per agent; None where the file predates the count (unknown, not none)."""
        return self.state.get("updates")

    @property
    def weights(self) -> dict:
        """The agents' states by name: a policy file's actors, or a checkpoint's learners."""
        return self.state["actors"] if "actors" in self.state else self.state["agents"]

    def run_config(self) -> dict:
        """The run's config as :func:`load_agents` returns it: ``algorithm`` (``"dqn"`` where a file
        predates it), ``trained_frames`` and ``trained_updates`` added."""
        return {"algorithm": "dqn", **self.config, "trained_frames": self.frames, "trained_updates": self.updates}

    def build_agents(self) -> Agents:
        """The run's agents with their trained weights, the greedy policy and the actors in eval mode.

        Raises:
            MalformedFileError: a config naming an algorithm or method this package lacks, lacking
                a setting or not building its agents, or weights that do not fit them.
        """
        path, kind, remedy = self.path, self.kind, _remedy(self.path, self.kind)
        cfg = self.run_config()
        _check_run_config(path, cfg, kind, self.weights)
        algorithm, method = cfg["algorithm"], cfg["method"]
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
        weights = self.weights
        if missing := sorted(set(agents) - set(weights)):
            raise MalformedFileError(
                f"{path} is a saint-torchrl {kind} without the weights of the {', '.join(missing)} agent a "
                f"{algorithm} {method} run has (it holds {_keys_of(weights)}); {remedy}"
            )
        try:
            if "actors" in self.state:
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
        return agents


def _load_weights_only(path: Path, kind: str) -> object:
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
        return torch.load(path, weights_only=True)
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


def _keys_of(state: Mapping) -> str:
    keys = [repr(key) for key in list(state)[:5]]
    return ", ".join(keys) + (", ..." if len(state) > 5 else "") if keys else "nothing"


def _check_keys(path: Path, state: object, kind: str) -> dict:
    """``state`` if it is a dict of the kind's keys with a config and frame count, else the error saying what it is."""
    keys = POLICY_KEYS if kind == POLICY_FILE else CHECKPOINT_KEYS
    needs = ", ".join(sorted(keys))
    remedy = _remedy(path, kind)
    if not isinstance(state, dict):
        raise MalformedFileError(
            f"{path} is a torch file holding a {type(state).__name__}, not a saint-torchrl {kind} "
            f"(a dict of {needs}); {remedy}"
        )
    missing = sorted(keys - set(state))
    if missing and kind == POLICY_FILE and CHECKPOINT_KEYS <= set(state):
        raise MalformedFileError(
            f"{path} is a saint-torchrl checkpoint, not a policy file: pass its run folder, or name it "
            "checkpoint.pt, and the agents are read from it"
        )
    if missing and kind == CHECKPOINT and POLICY_KEYS <= set(state):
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


def _largest_dim(value: object) -> int:
    """The longest side of any tensor in ``value`` (nested dicts, lists and tuples), 0 if none."""
    if isinstance(value, torch.Tensor):
        return max(value.shape, default=1)
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, (list, tuple)):
        return max(map(_largest_dim, value), default=0)
    return 0


def _check_run_config(path: Path, cfg: Mapping, kind: str, weights: Mapping) -> None:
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
    hidden, largest = cfg["agent"].get("hidden"), _largest_dim(weights)
    if isinstance(hidden, int) and hidden > largest:
        raise MalformedFileError(
            f"{path} is a saint-torchrl {kind} whose agent settings say hidden={hidden}, wider than any of its "
            f"weights ({largest}); {remedy}"
        )


def load_checkpoint(path: str | Path) -> dict:
    """A run's ``checkpoint.pt`` (what ``--resume`` reads), as :meth:`PolicyFile.read` checks a file.

    Raises:
        FileNotFoundError: no file at ``path``.
        MalformedFileError: as :meth:`PolicyFile.read`; the remedy names the checkpoint kept before it.
    """
    return PolicyFile.read(path, kind=CHECKPOINT).state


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


def run_file(path: str | os.PathLike) -> Path:
    """The file a trained run is read from: a run folder's ``checkpoint.pt`` if it has one, else its ``policy.pt``.

    A file path is returned as it is (whether or not it exists).
    """
    path = Path(path)
    if path.is_dir():
        return path / "checkpoint.pt" if (path / "checkpoint.pt").is_file() else path / "policy.pt"
    return path


def load_agents(path: str | os.PathLike) -> tuple[Agents, dict]:
    """The agents of a trained run with their trained weights, and the run's config (:class:`PolicyFile`).

    Args:
        path: a run directory, its ``checkpoint.pt`` (everything, for resuming) or its
            ``policy.pt`` (the actors only).

    Returns:
        the :class:`Agents` (greedy policy in eval mode) and the run's config plus
        ``trained_frames`` and ``trained_updates`` (the gradient steps per agent; None for a
        file written before they were counted); ``algorithm`` says how they were trained (``"dqn"``, ``"ppo"``),
        ``agent`` holds their settings (nested however old the run: :func:`nest_agent_settings`).
    """
    run = PolicyFile.read(path)
    return run.build_agents(), run.run_config()


def load_greedy_policy(path: str | os.PathLike) -> tuple[torch.nn.Module, dict]:
    """The greedy policy of a trained run, and the run's config (plus ``trained_frames``): :func:`load_agents`'.

    Args:
        path: a run directory, its ``checkpoint.pt`` (everything, for resuming) or its
            ``policy.pt`` (the actors only).
    """
    agents, cfg = load_agents(path)
    return agents.greedy_policy, cfg
