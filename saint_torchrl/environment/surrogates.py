"""The surrogate safety measures of one decision interval, for the env's ``traffic`` (docs/guide/safety.md).

:class:`SurrogateMeter` is the part of :class:`~saint_torchrl.environment.traffic.TrafficMeter`
that turns an interval's arrays into DRAC, MDRAC, time headway, PET, TET and TIT and the
counts beyond their thresholds (:class:`~saint_torchrl.environment.safety.SafetyThresholds`).
It keeps the previous interval's last sub-step, so that a merge or diverge at an interval's
first sub-step has its PET. The formulas are the pure functions of
:mod:`~saint_torchrl.environment.measures`; numpy, on the slots in use only.
"""

from __future__ import annotations

import numpy as np

from saint_torchrl.environment import measures
from saint_torchrl.environment.safety import SafetyThresholds
from saint_torchrl.environment.sumo import IntervalRecord

__all__ = ["SURROGATE_STEP_KEYS", "SurrogateMeter", "padded"]

# what SurrogateMeter.measure returns per sub-step and slot (the rest: per slot, or counts)
SURROGATE_STEP_KEYS = ("drac", "mdrac", "time_headway", "post_encroachment_time")
# what a slot holds in the previous sub-step's row when it held no vehicle
_FILL = dict(mainline=False, valid=False, leader_slot=-1, gap=np.inf, speed=0.0, leader_speed=0.0)


def padded(values: np.ndarray, slots: int, fill=0) -> np.ndarray:
    """``values`` of the slots in use (``[n]``) padded with ``fill`` to all ``slots``.

    Examples:
        >>> padded(np.array([1.0, 2.0]), 4, np.inf).tolist()
        [1.0, 2.0, inf, inf]
    """
    out = np.full(slots, fill, values.dtype)
    out[: values.shape[0]] = values
    return out


class SurrogateMeter:
    """DRAC, MDRAC, headway, PET, TET/TIT and threshold counts of one interval after another.

    Args:
        decision_interval: s, the interval's length (TET and TIT are times: sub-steps x step length).
        thresholds: what the counts and TET/TIT are taken against.

    Examples:
        >>> from saint_torchrl.environment.sumo import IntervalRecord
        >>> record = IntervalRecord(2, 3)
        >>> record.serial[:2] = [0, 1]
        >>> valid = np.ones((2, 2), bool)
        >>> speed, gap = np.full((2, 2), 20.0, np.float32), np.array([[np.inf, 4.0]] * 2, np.float32)
        >>> leader_speed = np.array([[0.0, 16.0]] * 2, np.float32)
        >>> ttc = measures.time_to_collision(gap, speed, leader_speed)  # 1 s for slot 1
        >>> out = SurrogateMeter(1.0).measure(record, valid, valid, speed, speed * 0, gap, leader_speed, ttc)
        >>> out["drac"][0].tolist(), out["tet"].tolist(), int(out["mdrac_exceedances"])
        ([0.0, 2.0], [0.0, 1.0], 2)
    """

    def __init__(self, decision_interval: float, thresholds: SafetyThresholds | None = None):
        self.decision_interval = float(decision_interval)
        self.thresholds = SafetyThresholds() if thresholds is None else thresholds
        self._last_row: dict[str, np.ndarray] | None = None  # [S] each: the previous interval's last sub-step

    def reset(self) -> None:
        """A new episode: no previous sub-step."""
        self._last_row = None

    def measure(
        self,
        record: IntervalRecord,
        valid: np.ndarray,
        mainline: np.ndarray,
        speed: np.ndarray,
        accel: np.ndarray,
        gap: np.ndarray,
        leader_speed: np.ndarray,
        ttc: np.ndarray,
    ) -> dict:
        """The interval's measures on the ``n`` slots in use (the arrays' ``[K, n]``; ``record`` for the leaders).

        Returns:
            :data:`SURROGATE_STEP_KEYS` (``[K, n]`` float32), ``tet`` and ``tit`` (``[n]``, s and s^2) and
            the counts ``drac_exceedances``, ``mdrac_exceedances``, ``hard_brakings``, ``pet_conflicts``.
        """
        thresholds = self.thresholds
        steps, n = speed.shape
        dt = np.float32(self.decision_interval / steps)
        drac = measures.deceleration_rate_to_avoid_crash(gap, speed, leader_speed)
        mdrac = measures.modified_drac(ttc, speed, leader_speed, thresholds.reaction_time)
        exposed, shortfall = measures.ttc_exposure(ttc, thresholds.ttc_exposure)
        exposed &= valid
        headway = measures.time_headway(gap, speed)
        pet = self._post_encroachment(record, valid, mainline, speed, gap, leader_speed)
        return dict(
            drac=drac,
            mdrac=mdrac,
            time_headway=headway,
            post_encroachment_time=pet,
            tet=exposed.sum(0).astype(np.float32) * dt,
            tit=(shortfall * exposed).sum(0, dtype=np.float32) * dt,
            drac_exceedances=np.count_nonzero(valid & (drac > thresholds.drac)),
            mdrac_exceedances=np.count_nonzero(valid & (mdrac > thresholds.mdrac)),
            hard_brakings=np.count_nonzero(valid & measures.hard_braking(accel, thresholds.hard_braking)),
            pet_conflicts=np.count_nonzero(pet < thresholds.pet),
        )

    def _post_encroachment(self, record, valid, mainline, speed, gap, leader_speed) -> np.ndarray:
        """PETs of the interval, with the previous interval's last sub-step in front (the same vehicles only)."""
        n = speed.shape[1]
        slots = record.speed.shape[1]
        row = self._last_row
        if row is None:
            row = dict(mainline=np.zeros(slots, bool), valid=np.zeros(slots, bool))
            row.update(leader_slot=np.full(slots, -1, np.int32), gap=np.full(slots, np.inf, np.float32))
            row.update(speed=np.zeros(slots, np.float32), leader_speed=np.zeros(slots, np.float32))
            row.update(serial=np.full(slots, -1, np.int64))
        same = (row["serial"][:n] == record.serial[:n]) & (record.serial[:n] >= 0)
        leader_slot = np.where(valid, record.leader_slot[:, :n], np.int32(-1))
        current = dict(
            mainline=mainline, valid=valid, leader_slot=leader_slot, gap=gap, speed=speed, leader_speed=leader_speed
        )
        previous = {key: row[key][:n] for key in current}
        previous["valid"] = previous["valid"] & same
        # most intervals see no change of stream: then there is no PET to look for
        first = previous["valid"] & valid[0] & (previous["mainline"] != mainline[0])
        later = valid[1:] & valid[:-1] & (mainline[1:] != mainline[:-1])
        if first.any() or later.any():
            pet = measures.post_encroachment_times(
                *(np.concatenate([previous[key][None], current[key]]) for key in current)
            )
        else:
            pet = np.full(speed.shape, np.inf, np.float32)
        self._last_row = {
            key: padded(values[-1], slots, row[key].dtype.type(_FILL[key])) for key, values in current.items()
        }
        self._last_row["serial"] = record.serial.copy()
        return pet
