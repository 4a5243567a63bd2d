"""Golden traffic: one short episode per scenario and backend, at a fixed seed, pinned by digest.

The digests in ``golden_traffic.json`` were taken from the simulation itself (SUMO's state as
the env reads it: speeds, accelerations, gaps, leaders' speeds, who is where, collisions,
arrivals), not from what the package derives from it, so a new measure or feature leaves them
alone while anything that moves the traffic (seeding, demand, vehicle types, the gap control,
SUMO's options, a backend's reads) fails here, key by key.

Moving the traffic on purpose is a deliberate act: regenerate the digests with
``SAINT_TORCHRL_UPDATE_GOLDEN=1 python -m pytest tests/environment/test_golden_traffic.py``
and add a line to ``CHANGELOG.md`` that names the new ``digest_id`` and says why the traffic
moved; :func:`test_the_digests_in_force_are_in_the_changelog` fails until that line exists.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pytest
import torch

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment.actions import GAP_ACTIONS, TTC_ACTIONS
from saint_torchrl.environment.sumo import native as native_module
from saint_torchrl.environment.traffic import TRAFFIC_SCHEMA
from saint_torchrl.reproduction.evaluation import play_episode

GOLDEN = Path(__file__).with_name("golden_traffic.json")
CHANGELOG = Path(__file__).parents[2] / "CHANGELOG.md"
UPDATE = os.environ.get("SAINT_TORCHRL_UPDATE_GOLDEN") == "1"
# what SUMO's state is, as read each sub-step and decision; derived measures (TTC, near
# collisions, headways, ...) are left out on purpose: a new reading of them is not traffic
STATE_KEYS = (
    "speed",
    "accel",
    "gap",
    "leader_speed",
    "valid",
    "mainline",
    "equipped",
    "vehicle",
    "collisions",
    "equipped_collisions",
    "arrivals",
    "vehicles",
)
SEED = 7
EPISODES = {
    "onramp": dict(penetration_rate=0.4, merge_inflow=1600.0),
    "offramp": dict(penetration_rate=0.4, exit_inflow=1200.0),
    "roundabout": dict(penetration_rate=0.4, entry_inflow=900.0),
}
EPISODE_LENGTH = 70.0  # s: long enough for merging, exiting, circulating and arriving traffic and gap changes
BACKENDS = ("libsumo", "native")


class CyclingActions:
    """A fixed sequence of gaps and TTC* that sweeps both grids: deterministic with no generator."""

    def __init__(self):
        self.decision = 0

    def __call__(self, td):
        td.set(("acc", "action"), torch.tensor((7 * self.decision) % GAP_ACTIONS))
        td.set(("ttc", "action"), torch.tensor((3 * self.decision) % TTC_ACTIONS))
        self.decision += 1
        return td


def digest(tensor: torch.Tensor) -> str:
    return hashlib.sha256(tensor.contiguous().numpy().tobytes()).hexdigest()[:16]


def episode_digests(scenario: str, backend: str, keys: tuple[str, ...] = STATE_KEYS) -> dict[str, str]:
    """Per key of ``traffic`` (or ``"observation"``): its values over every decision of the episode, digested."""
    stacks: dict[str, list[torch.Tensor]] = {key: [] for key in (*keys, "vehicles", "arrivals")}
    with SumoHighwayEnv(
        scenario, backend=backend, seed=SEED, episode_length=EPISODE_LENGTH, **EPISODES[scenario]
    ) as env:
        for td, _ in play_episode(env, CyclingActions()):
            for key in stacks:
                stacks[key].append(td["next", key] if key == "observation" else td["next", "traffic", key])
    assert int(torch.stack(stacks["vehicles"]).max()) > 10, "an empty road pins nothing"
    assert int(torch.stack(stacks["arrivals"]).sum()) > 0, "no vehicle arrived: the exits are not pinned"
    return {key: digest(torch.stack(stacks[key])) for key in keys}


def digest_id(digests: dict) -> str:
    return hashlib.sha256(json.dumps(digests, sort_keys=True).encode()).hexdigest()[:12]


def load_golden() -> dict:
    return json.loads(GOLDEN.read_text())


def backend_available(backend: str) -> bool:
    return backend != "native" or native_module.native_built()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scenario", sorted(EPISODES))
def test_the_traffic_of_a_seed_is_pinned(scenario, backend):
    if not backend_available(backend):
        pytest.skip(f"the native SUMO backend is not built ({native_module.BUILD_HINT})")
    actual = episode_digests(scenario, backend)
    if UPDATE:
        golden = load_golden() if GOLDEN.exists() else {"episodes": {}}
        golden["episodes"][f"{scenario}/{backend}"] = actual
        golden["digest_id"] = digest_id(golden["episodes"])
        GOLDEN.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
        return
    expected = load_golden()["episodes"][f"{scenario}/{backend}"]
    moved = [key for key in STATE_KEYS if actual[key] != expected[key]]
    assert not moved, (
        f"the traffic of {scenario} on {backend} at seed {SEED} moved in {moved}: if that is meant, "
        f"regenerate {GOLDEN.name} (SAINT_TORCHRL_UPDATE_GOLDEN=1) and say why in CHANGELOG.md"
    )


def test_both_backends_pin_the_same_traffic():
    """The backends give the same answers bit for bit (the parity test), so their digests agree too."""
    episodes = load_golden()["episodes"]
    for scenario in EPISODES:
        assert episodes[f"{scenario}/libsumo"] == episodes[f"{scenario}/native"], scenario


@pytest.mark.skipif(not native_module.native_built(), reason="the native SUMO backend is not built")
@pytest.mark.parametrize("scenario", sorted(EPISODES))
def test_both_backends_measure_the_pinned_traffic_alike(scenario):
    """What the package derives from the traffic (TTC, DRAC, PET, TET, the counts, the features: numpy on
    libsumo, C++ on native) is the same bytes on both backends; not pinned, so a new measure moves no digest."""
    derived = (*(key for key in TRAFFIC_SCHEMA if key not in STATE_KEYS), "observation")
    native, python = (episode_digests(scenario, backend, derived) for backend in ("native", "libsumo"))
    assert native == python, [key for key in derived if native[key] != python[key]]


def test_the_digests_in_force_are_in_the_changelog():
    golden = load_golden()
    assert golden["digest_id"] == digest_id(golden["episodes"]), "golden_traffic.json was edited by hand"
    assert golden["digest_id"] in CHANGELOG.read_text(), (
        f"CHANGELOG.md has no line for the golden traffic {golden['digest_id']}: say why the traffic moved"
    )
