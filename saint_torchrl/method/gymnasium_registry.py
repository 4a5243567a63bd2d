"""The Gymnasium ids of the env and their registration, without importing the env.

``import saint_torchrl`` calls :func:`register_gymnasium_envs`: Gymnasium records an entry
point string per id and imports :class:`~saint_torchrl.method.gymnasium_view.SaintGymEnv`
(torch, TorchRL) only when ``gymnasium.make`` builds one, so the registration costs the
import of Gymnasium alone.

Examples:
    >>> import gymnasium
    >>> register_gymnasium_envs()
    >>> gymnasium.spec("saint_torchrl/OnRamp-v0").kwargs
    {'scenario': 'onramp'}
"""

from __future__ import annotations

import gymnasium

__all__ = ["GYM_IDS", "register_gymnasium_envs"]

GYM_IDS = {
    "saint_torchrl/OnRamp-v0": "onramp",
    "saint_torchrl/OffRamp-v0": "offramp",
    "saint_torchrl/Roundabout-v0": "roundabout",
}
ENTRY_POINT = "saint_torchrl.method.gymnasium_view:SaintGymEnv"


def register_gymnasium_envs() -> None:
    """Registers :data:`GYM_IDS` with Gymnasium (done on ``import saint_torchrl``; idempotent)."""
    for gym_id, scenario in GYM_IDS.items():
        if gym_id not in gymnasium.registry:
            gymnasium.register(id=gym_id, entry_point=ENTRY_POINT, kwargs={"scenario": scenario})
