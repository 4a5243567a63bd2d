"""The measurement path as it was before the performance work (issue 9), kept as the reference.

``reference_env`` builds a ``SumoHighwayEnv`` whose simulation and traffic meter run this
code instead of the library's: the library's faster path must give the same ``traffic``
and ``observation`` on the same seed (``test_measurement_reference.py``).
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.environment import measures
from saint_torchrl.environment.sumo import IntervalRecord, SumoSimulation
from saint_torchrl.environment.sumo.python_api import (
    NO_LEADER,
    VAR_ACCELERATION,
    VAR_ARRIVED_VEHICLES_IDS,
    VAR_DEPARTED_VEHICLES_IDS,
    VAR_LANE_ID,
    VAR_LEADER,
    VAR_SPEED,
)
from saint_torchrl.environment.traffic import (
    GAP_CAP,
    HEADWAY_CAP,
    JAM_DENSITY,
    LENGTH_SCALE,
    RAMP_SCALE,
    TRAFFIC_SCHEMA,
    TTC_CAP,
    TrafficMeter,
)


class ReferenceSimulation(SumoSimulation):
    def run_interval(self, record: IntervalRecord) -> None:
        """Advances ``record``'s sub-steps, filling it; frees the slots of arrived vehicles."""
        api = self.api
        roles = self.lane_roles
        slot_of = self._slot_of
        min_gap = self._min_gap
        record.clear()
        for k in range(record.speed.shape[0]):
            api.simulationStep()
            events = api.simulation.getSubscriptionResults()
            for vehicle in events[VAR_DEPARTED_VEHICLES_IDS]:
                self._admit(vehicle)
            arrived = events[VAR_ARRIVED_VEHICLES_IDS]
            for vehicle in arrived:
                self._leaving.append(slot_of.pop(vehicle))
            record.arrivals[k] = len(arrived)
            collisions = api.simulation.getCollisions()
            if collisions:
                record.collisions[k] = self._count_new_collisions(collisions)
            results = api.vehicle.getAllSubscriptionResults()
            if not results:
                continue
            rows = [
                (
                    slot_of[v],
                    r[VAR_SPEED],
                    r[VAR_ACCELERATION],
                    roles.get(r[VAR_LANE_ID], -1),
                    *(r[VAR_LEADER] or NO_LEADER),
                )
                for v, r in results.items()
            ]
            slots, speed, accel, role, leader, distance = zip(*rows)
            idx = np.array(slots)
            record.speed[k, idx] = speed
            record.accel[k, idx] = accel
            record.role[k, idx] = role
            leader_slot = np.array([slot_of.get(v, -1) for v in leader])
            has_leader = leader_slot >= 0
            followers = idx[has_leader]
            # SUMO's leader distance excludes the follower's own minGap
            record.gap[k, followers] = np.asarray(distance)[has_leader] + min_gap[followers]
            record.leader_speed[k, followers] = record.speed[k, leader_slot[has_leader]]
            # the junction clamp (issue 19): a leader whose front is inside a junction is reported
            # at distance 0; the gap is then front-to-front in the plane less the leader's length
            for follower, ahead, d in zip(results, leader, distance):
                if ahead in slot_of and d == 0.0 and results[ahead][VAR_LANE_ID].startswith(":"):
                    fx, fy = api.vehicle.getPosition(follower)
                    lx, ly = api.vehicle.getPosition(ahead)
                    real = ((lx - fx) ** 2 + (ly - fy) ** 2) ** 0.5 - self._length[slot_of[ahead]]
                    record.gap[k, slot_of[follower]] = max(real, 0.0)
        record.equipped[:] = self._equipped
        record.length[:] = self._length
        record.sigma[:] = self._sigma
        record.serial[:] = self._serial
        record.used = self._used
        self._release()


class ReferenceMeter(TrafficMeter):
    def measure(self, record: IntervalRecord, ttc_threshold: float, gap: float) -> tuple[TensorDict, torch.Tensor]:
        """(traffic, observation) for one interval; the record may be reused afterwards.

        Only the slots in use (``record.used``, the first columns) are computed on;
        the rest is padded, which keeps the per-decision work and memory traffic small.
        """
        n = max(record.used, 1)
        role = torch.from_numpy(record.role[:, :n])
        valid = role >= 0
        mainline = role == 0
        speed = torch.from_numpy(record.speed[:, :n])
        accel = torch.from_numpy(record.accel[:, :n])
        gap_m = torch.from_numpy(record.gap[:, :n])
        leader_speed = torch.from_numpy(record.leader_speed[:, :n])
        zero = torch.zeros((), dtype=speed.dtype)
        inf = torch.full((), float("inf"), dtype=speed.dtype)
        speed = torch.where(valid, speed, zero)
        accel = torch.where(valid, accel, zero)
        gap_m = torch.where(valid, gap_m, inf)
        ttc = measures.time_to_collision(gap_m, speed, leader_speed)
        near = measures.near_collision(gap_m, speed, leader_speed, self.near_collision_gap) & valid
        leader_speed = torch.where(torch.isfinite(gap_m), leader_speed, zero)

        serial = torch.from_numpy(record.serial.copy())
        end_accel = torch.full(serial.shape, float("nan"))
        end_accel[:n] = torch.where(valid[-1], accel[-1], torch.full((), float("nan")))
        last_accel, last_serial = self._last_accel, self._last_serial
        if last_serial is None or last_accel is None:  # the first interval of an episode
            jerk_valid = torch.zeros_like(serial, dtype=torch.bool)
            jerk = torch.zeros_like(end_accel)
        else:
            jerk_valid = (serial >= 0) & (serial == last_serial)
            jerk_valid &= torch.isfinite(end_accel) & torch.isfinite(last_accel)
            jerk = measures.jerk(last_accel, end_accel, self.decision_interval)
            jerk = torch.where(jerk_valid, jerk, zero)
        self._last_accel, self._last_serial = end_accel, serial

        mean_speed = measures.masked_mean(speed, valid)
        mainline_speed_interval = measures.masked_mean(speed, mainline)
        slots = record.speed.shape[1]
        per_step = {
            "time_to_collision": ttc,  # named "ttc" before issue 10 (it collided with the action group)
            "near_collision": near,
            "valid": valid,
            "mainline": mainline,
            "speed": speed,
            "accel": accel,
            "gap": gap_m,
            "leader_speed": leader_speed,
        }
        traffic = TensorDict(
            {
                **{key: _pad(values, slots, TRAFFIC_SCHEMA[key][2]) for key, values in per_step.items()},
                "equipped": torch.from_numpy(record.equipped.copy()),
                "jerk": jerk,
                "jerk_valid": jerk_valid,
                "near_collisions": near.sum().reshape(1),
                "collisions": torch.tensor([int(record.collisions.sum())]),
                "vehicles": valid[-1].sum().reshape(1),
                "arrivals": torch.tensor([int(record.arrivals.sum())]),
                "mean_speed": mean_speed.reshape(1),
                "mean_abs_accel": measures.masked_mean(accel.abs(), valid).reshape(1),
                "mean_abs_jerk": measures.masked_mean(jerk.abs(), jerk_valid).reshape(1),
                # an empty mainline flows freely: its travel time is the free-flow one
                "travel_time": measures.travel_time(
                    self.segment_length,
                    mainline_speed_interval if mainline.any() else torch.tensor(self.speed_limit),
                ).reshape(1),
                "congested_travel_time": torch.tensor([self.segment_length / self.congested_speed]),
            },
            batch_size=[],
        )
        observation = self._features(record, valid, mainline, speed, accel, gap_m, ttc_threshold, gap)
        return traffic, observation

    def _features(self, record, valid, mainline, speed, accel, gap_m, ttc_threshold, gap) -> torch.Tensor:
        end_valid, end_mainline = valid[-1], mainline[-1]
        end_non_mainline = end_valid & ~end_mainline
        headway = measures.time_headway(gap_m, speed)
        has_headway = valid & torch.isfinite(headway)
        headway = headway.clamp(max=HEADWAY_CAP)
        end_gaps = torch.where(end_valid, gap_m[-1], torch.full_like(gap_m[-1], float("inf")))
        min_gap = end_gaps.min() if end_gaps.numel() else torch.tensor(float("inf"))
        n = valid.shape[1]
        sigma = torch.from_numpy(record.sigma[:n])
        length = torch.from_numpy(record.length[:n])
        mainline_km, non_mainline_km = self.lane_km
        features = torch.stack(
            [
                measures.masked_mean(accel.clamp(min=0), valid) / self.max_accel,
                measures.masked_mean((-accel).clamp(min=0), valid) / self.max_decel,
                measures.masked_mean(headway, has_headway) / HEADWAY_CAP,
                measures.masked_mean(sigma, end_valid),
                min_gap.clamp(max=GAP_CAP) / GAP_CAP,
                measures.masked_mean(length, end_valid) / LENGTH_SCALE,
                torch.as_tensor(measures.density(end_mainline.sum(), mainline_km) / JAM_DENSITY),
                measures.masked_mean(speed[-1], end_mainline) / self.speed_limit,
                torch.as_tensor(
                    measures.density(end_non_mainline.sum(), non_mainline_km) / JAM_DENSITY
                    if non_mainline_km > 0
                    else 0.0
                ),
                measures.masked_mean(speed[-1], end_non_mainline) / self.speed_limit,
                torch.tensor(self.ramp_length / RAMP_SCALE),
                torch.tensor(ttc_threshold / TTC_CAP),
                torch.tensor(gap / GAP_CAP),
            ]
        ).to(torch.float32)
        return features


def _pad(values: torch.Tensor, slots: int, fill) -> torch.Tensor:
    """[K, n] -> [K, slots], the unused slots set to ``fill``."""
    out = torch.full((values.shape[0], slots), fill, dtype=values.dtype)
    out[:, : values.shape[1]] = values
    return out


def reference_env(**kwargs) -> SumoHighwayEnv:
    """A ``SumoHighwayEnv`` measured by the reference code (same seeds, same SUMO)."""
    env = SumoHighwayEnv(backend=ReferenceSimulation, **kwargs)
    env._meter.__class__ = ReferenceMeter
    return env
