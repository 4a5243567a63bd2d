"""Every committed policy file loads to the weights and greedy decisions it loaded to when they were pinned.

``committed_policies.json`` holds, per policy file under ``docs/results/``, what
:class:`~saint_torchrl.method.policy_file.PolicyFile` built from it when the reader was made
one (issue 29; taken with the loaders before it): the algorithm and method, a digest of the
actors' weights as loaded (every tensor, the batch-norm statistics included) and the greedy
decision on eight fixed observations. A change to the reader that migrates an older format
otherwise, drops a setting or builds another network moves them. A policy file committed
since has no entry: it is checked to build its method's agents, and pinned by adding what
:func:`pinned` gives for it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from saint_torchrl.environment.agent_features import AGENT_OBSERVATION_SIZE
from saint_torchrl.method.marl_settings import MARL_ALGORITHMS as MULTI_AGENT
from saint_torchrl.method.policy_file import PolicyFile

ROOT = Path(__file__).resolve().parents[2]
PINNED = json.loads(Path(__file__).with_name("committed_policies.json").read_text())
COMMITTED = sorted(str(path.relative_to(ROOT)) for path in (ROOT / "docs/results").rglob("*.pt"))
OBSERVATIONS = torch.rand(8, 13, generator=torch.Generator().manual_seed(0)) * 1.5


def weights_digest(agents) -> str:
    digest = hashlib.sha256()
    for name in sorted(agents):
        for key, tensor in sorted(agents[name].actor.state_dict().items()):
            digest.update(f"{name}.{key}".encode())
            digest.update(tensor.detach().contiguous().numpy().tobytes())
    return digest.hexdigest()[:16]


def pinned(path: str, agents=None) -> dict:
    """What ``path`` loads to (its agents, if built already): its entry in ``committed_policies.json``.

    A multi-agent policy (IPPO, MAPPO) decides for its slots: its first eight slots' gaps on
    fixed agent observations.
    """
    run = PolicyFile.read(ROOT / path)
    agents = run.build_agents() if agents is None else agents
    cfg = run.run_config()
    entry = {"algorithm": cfg["algorithm"], "method": cfg["method"], "weights": weights_digest(agents)}
    with torch.no_grad():
        if cfg["algorithm"] in MULTI_AGENT:
            slots = agents.greedy_policy.max_agents
            observation = torch.rand(slots, AGENT_OBSERVATION_SIZE, generator=torch.Generator().manual_seed(0))
            decided = agents.greedy_policy(TensorDict({("agents", "observation"): observation}))
            return {**entry, "agents": decided["agents", "action"][:8].tolist()}
        decided = agents.greedy_policy(TensorDict({"observation": OBSERVATIONS.clone()}, [8]))
    return {**entry, "acc": decided["acc", "action"].tolist(), "ttc": decided["ttc", "action"].tolist()}


def test_every_pinned_policy_file_is_still_committed():
    assert len(PINNED) >= 119 and set(PINNED) <= set(COMMITTED), sorted(set(PINNED) - set(COMMITTED))


@pytest.mark.parametrize("path", COMMITTED)
def test_a_committed_policy_file_builds_the_agents_it_did(path):
    run = PolicyFile.read(ROOT / path)
    agents = run.build_agents()
    one_agent = run.config["method"] in ("zhu", "ablation_trained")  # the ACC agent under a constant TTC*
    if run.run_config()["algorithm"] in MULTI_AGENT:
        assert set(agents) == {"agents"}, path  # one shared policy for every slot
    else:
        assert set(agents) == ({"acc"} if one_agent else {"acc", "ttc"}), path
    loaded = pinned(path, agents)
    if path in PINNED:
        assert loaded == PINNED[path], path
