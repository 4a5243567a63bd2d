"""The per-sub-step work of :class:`~saint_torchrl.environment.traffic.TrafficMeter` in C++, for the native backend.

:class:`NativeMeasures` wraps the compiled module's ``Meter`` (``_native/measures.cpp``):
TTC, near collisions, DRAC, MDRAC, headways, TET/TIT, hard braking, PET, jerk, the
per-decision means and counts and the observation's features 0-10 of one interval, in one
call, written into the blocks ``TrafficMeter`` hands it. The values are numpy's, bit for bit
(float32 where numpy computes in float32, numpy's pairwise order in every sum):
``tests/environment/test_native_measures.py`` compares both paths on real intervals. On the
env's arrays of a few hundred elements numpy's cost is per call, and the Python path makes
a few hundred calls a decision.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from saint_torchrl.environment.sumo.common import IntervalRecord
from saint_torchrl.environment.sumo.native import BUILD_HINT, native_extension

__all__ = ["NativeMeasures"]


class NativeMeasures:
    """One interval's measures after another, in C++, keeping what the next interval needs (jerk, PET).

    Args:
        settings: every setting the compiled ``Meter`` names (``MEASURE_SETTINGS``: the
            meter's fields, its thresholds and ``traffic.py``'s normalisations), in s, m,
            m/s, m/s^2, km.
        rows: what the caller expects in each block, in its order: the row names of the
            per-step floats and flags, the per-slot floats and flags, the decision floats and
            counts, then the number of features written. They must be the compiled module's.

    Raises:
        ValueError: the native module is not built, or is a stale build (without the native
            measures, or with other rows or settings): rebuild with ``pip install -e .``.

    Examples:
        >>> from saint_torchrl.environment.sumo import native_built
        >>> from saint_torchrl.environment.traffic import TrafficMeter
        >>> meter = TrafficMeter(1.0, 1500.0, 8.0, 30.0, (3.0, 0.5), 300.0, native=native_built())
        >>> traffic, observation = meter.measure(IntervalRecord(10, 4), 2.0, 5.0)
        >>> int(traffic["vehicles"]), observation.shape
        (0, torch.Size([13]))
    """

    def __init__(self, settings: Mapping[str, float], rows: Sequence):
        module = native_extension()
        built = getattr(module, "MEASURE_ROWS", None)
        if built is None:
            raise ValueError(f"the compiled native module predates the native measures; {BUILD_HINT}")
        built_rows = (*(tuple(names) for names in built[:-1]), int(built[-1]))
        expected = (*(tuple(names) for names in rows[:-1]), int(rows[-1]))
        if built_rows != expected:
            raise ValueError(
                f"the native measures write {built_rows}, the traffic schema expects {expected}: "
                "the compiled module is stale, rebuild it with `pip install -e .`"
            )
        if sorted(settings) != sorted(module.MEASURE_SETTINGS):
            raise ValueError(f"settings must name exactly {sorted(module.MEASURE_SETTINGS)}, got {sorted(settings)}")
        self._features = int(built[-1])  # how many of the observation's first features it writes
        self._meter = module.Meter({name: float(value) for name, value in settings.items()})

    def reset(self) -> None:
        """A new episode: no previous interval."""
        self._meter.reset()

    def measure(self, record: IntervalRecord, blocks: Sequence[np.ndarray]) -> None:
        """Writes ``record``'s measures into ``blocks`` (per-step floats ``[R, K, S]`` and flags, per-slot
        floats ``[R, S]`` and flags, vehicle serials ``[S]``, decision floats and counts, features)."""
        self._meter.measure(
            record.speed,
            record.accel,
            record.gap,
            record.leader_speed,
            record.leader_slot,
            record.role,
            record.collisions,
            record.arrivals,
            record.equipped,
            record.length,
            record.sigma,
            record.serial,
            int(record.used),
            int(record.equipped_collisions),
            *blocks[:-1],
            blocks[-1][: self._features],
        )
