"""The readings of R_TTC: hand-computed cases, a brute-force reference, properties, and real SUMO."""

from __future__ import annotations

import dataclasses
import functools

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tensordict import TensorDict
from torchrl.envs import SerialEnv, TransformedEnv

from saint_torchrl import SumoHighwayEnv
from saint_torchrl.method.rewards import TTCReward
from saint_torchrl.method.ttc_reward_readings import (
    READINGS,
    WarningState,
    check_reading,
    horizon_steps,
    instantaneous,
    score,
    segment_decision,
    vehicle_decision,
    warnings,
)

INF = float("inf")
T, F = True, False


def col(*values):
    """One slot over sub-steps: [K, 1]."""
    return torch.tensor(values).reshape(-1, 1)


def run(intervals, threshold, horizon):
    """Scores a list of (ttc, near, valid, vehicle) intervals in order; per-interval (fp, fn, tp) and the state."""
    state, out = WarningState.empty(), []
    for ttc, near, valid, vehicle in intervals:
        counts, state = warnings(ttc, near, valid, vehicle, torch.tensor([threshold]), torch.tensor([horizon]), state)
        out.append(tuple(int(c) for c in counts))
    return out, state


# ---------------------------------------------------------------- stateless readings
def crafted():
    """Two sub-steps, three slots (slot 2 empty): the case of tests/method/test_rewards.py."""
    valid = torch.tensor([[T, T, F], [T, T, F]])
    ttc = torch.tensor([[1.0, 5.0, 0.5], [INF, 2.0, 0.5]])
    near = torch.tensor([[F, T, T], [T, F, F]])
    return ttc, near, valid


def test_instantaneous_counts_vehicle_sub_steps():
    # valid samples (ttc, near): (1, F) FP; (5, T) FN; (inf, T) FN; (2, F) FP
    counts = instantaneous(*crafted(), torch.tensor([3.0]))
    assert [int(c) for c in counts] == [2, 2, 0]


def test_vehicle_decision_counts_each_vehicle_once():
    # slot 0: warned (TTC 1) and near (sub-step 1) -> TP; slot 1: warned (TTC 2) and near -> TP
    assert [int(c) for c in vehicle_decision(*crafted(), torch.tensor([3.0]))] == [0, 0, 2]
    # TTC* 1.5: slot 0 still TP, slot 1 never below 1.5 but near -> FN
    assert [int(c) for c in vehicle_decision(*crafted(), torch.tensor([1.5]))] == [0, 1, 1]
    # TTC* 0: nobody warned; both near -> FN 2
    assert [int(c) for c in vehicle_decision(*crafted(), torch.tensor([0.0]))] == [0, 2, 0]


def test_segment_decision_is_zero_or_one():
    assert [int(c) for c in segment_decision(*crafted(), torch.tensor([3.0]))] == [0, 0, 1]
    assert [int(c) for c in segment_decision(*crafted(), torch.tensor([0.0]))] == [0, 1, 0]
    ttc, near, valid = crafted()
    assert [int(c) for c in segment_decision(ttc, near & False, valid, torch.tensor([3.0]))] == [1, 0, 0]


def test_stateless_readings_broadcast_over_thresholds():
    ttc, near, valid = crafted()
    thresholds = torch.tensor([[0.0], [1.5], [3.0]])
    expand = lambda x: x.expand(3, *x.shape)  # noqa: E731
    for reading in ("instantaneous", "vehicle_decision", "segment_decision"):
        batched, _ = score(reading, expand(ttc), expand(near), expand(valid), torch.tensor([0, 1, -1]), thresholds)
        for i in range(3):
            single, _ = score(reading, ttc, near, valid, torch.tensor([0, 1, -1]), thresholds[i])
            assert [int(c[i]) for c in batched] == [int(c) for c in single]


def test_bad_reading_names_the_allowed_ones():
    with pytest.raises(ValueError, match="instantaneous, vehicle_decision, .*predictive_interval"):
        check_reading("literal")
    with pytest.raises(ValueError, match="reading must be one of"):
        TTCReward(reading="per_vehicle")
    with pytest.raises(ValueError, match="decision_interval"):
        horizon_steps("predictive", torch.tensor([1.0]), 10, None)


def test_horizons():
    star = torch.tensor([[0.0], [0.5], [10.0]])
    assert horizon_steps("event", star, 10, 1.0).flatten().tolist() == [0, 0, 0]
    assert horizon_steps("predictive", star, 10, 1.0).flatten().tolist() == [0, 5, 100]
    assert horizon_steps("predictive", star, 10, 2.0).flatten().tolist() == [0, 2, 50]  # dt = 0.2 s
    assert horizon_steps("predictive_interval", star, 10, None).flatten().tolist() == [10, 10, 10]


# ---------------------------------------------------------------- warnings, hand-computed
ON, OFF = 1.0, 9.0  # TTC below / above a TTC* of 2 s


def interval(ttc, near, serial=0, valid=None):
    ttc, near = col(*ttc), col(*near)
    valid = torch.ones_like(near) if valid is None else col(*valid)
    return ttc, near, valid, torch.tensor([serial])


def test_event_warning_without_near_collision_is_a_false_positive_when_it_ends():
    out, _ = run([interval([OFF, ON, ON, OFF], [F, F, F, F])], 2.0, 0)
    assert out == [(1, 0, 0)]


def test_event_warning_with_a_near_collision_is_a_true_positive():
    out, _ = run([interval([ON, ON, OFF, OFF], [F, T, F, F])], 2.0, 0)
    assert out == [(0, 0, 1)]


def test_event_near_collision_onset_without_warning_is_a_false_negative():
    # near at sub-steps 1-2 with TTC >= TTC*: one onset, one FN; the TTC then drops: a late warning, TP
    out, _ = run([interval([OFF, OFF, ON, OFF], [F, T, T, F])], 2.0, 0)
    assert out == [(0, 1, 1)]


def test_predictive_horizon_forgives_a_near_collision_shortly_after_the_warning():
    steps = interval([ON, OFF, OFF, OFF, OFF], [F, F, T, F, F])
    assert run([steps], 2.0, 0)[0] == [(1, 1, 0)]  # same instant: FP then FN
    assert run([steps], 2.0, 2)[0] == [(0, 0, 1)]  # horizon 2 sub-steps covers the onset at 2
    assert run([steps], 2.0, 1)[0] == [(1, 1, 0)]  # horizon 1 closes before it


def test_warning_crossing_the_decision_boundary_is_scored_where_its_horizon_closes():
    # detected at the last sub-step of decision 0, horizon 3 sub-steps (K = 2): covers
    # decision 1 wholly and sub-step 0 of decision 2; it closes at decision 2's sub-step 1
    first = interval([OFF, ON], [F, F])
    quiet = interval([OFF, OFF], [F, F])
    out, state = run([first, quiet, quiet, quiet], 2.0, 3)
    assert out == [(0, 0, 0), (0, 0, 0), (1, 0, 0), (0, 0, 0)]
    assert int(state.open_warnings()) == 0
    # the same with a near collision in decision 1: a TP at decision 2, no FN
    hit = interval([OFF, OFF], [T, F])
    out, _ = run([first, hit, quiet], 2.0, 3)
    assert out == [(0, 0, 0), (0, 0, 0), (0, 0, 1)]


def test_near_collision_spanning_two_decisions_is_one_onset():
    out, _ = run([interval([OFF, OFF], [F, T]), interval([OFF, OFF], [T, F])], 2.0, 0)
    assert out == [(0, 1, 0), (0, 0, 0)]


def test_warning_of_a_vehicle_that_left_closes_on_time():
    # serial 0 is warned at the last sub-step and then leaves: its slot is empty, then
    # holds serial 1, whose near collision is not serial 0's
    out, state = run(
        [
            interval([OFF, ON], [F, F], serial=0),
            interval([INF, INF], [F, F], serial=-1, valid=[F, F]),
            interval([OFF, OFF], [T, T], serial=1),
        ],
        2.0,
        3,
    )
    assert out == [(0, 0, 0), (0, 0, 0), (1, 1, 0)]
    assert state.capacity >= 2


def test_warnings_stay_open_at_the_end_and_are_counted_there():
    _, state = run([interval([OFF, ON], [F, F])], 2.0, 5)
    assert int(state.open_warnings()) == 1
    assert int(state.reset(torch.tensor(True)).open_warnings()) == 0


def test_threshold_zero_never_warns():
    out, _ = run([interval([0.0, 0.5, OFF], [T, T, F])], 0.0, 10)
    assert out == [(0, 1, 0)]


# ---------------------------------------------------------------- a brute-force reference
def reference(episode, threshold, horizon):
    """Totals (fp, fn, tp, open) from each vehicle's whole timeline, straight from the definitions."""
    timelines: dict[int, dict[int, tuple[bool, bool]]] = {}
    steps = 0
    for ttc, near, valid, vehicle in episode:
        for k in range(ttc.shape[0]):
            for s, serial in enumerate(vehicle.tolist()):
                if serial >= 0:
                    ok = bool(valid[k, s])
                    timelines.setdefault(serial, {})[steps + k] = (
                        ok and float(ttc[k, s]) < threshold,
                        ok and bool(near[k, s]),
                    )
        steps += ttc.shape[0]
    fp = fn = tp = still_open = 0
    for line in timelines.values():
        detected = [line.get(t, (False, False))[0] for t in range(steps)]
        near = [line.get(t, (False, False))[1] for t in range(steps)]
        covered = [any(detected[s] for s in range(max(0, t - horizon), t + 1)) for t in range(steps)]
        t = 0
        while t < steps:
            if not covered[t]:
                t += 1
                continue
            end = t
            while end < steps and covered[end]:
                end += 1
            matched = any(near[t:end])
            if end == steps:
                still_open += 1
            elif matched:
                tp += 1
            else:
                fp += 1
            t = end
        fn += sum(near[t] and not (t and near[t - 1]) and not covered[t] for t in range(steps))
    return fp, fn, tp, still_open


@st.composite
def episodes(draw):
    """Random intervals over a few slots, with serials that come, go and change slots."""
    steps = draw(st.integers(1, 4))
    slots = draw(st.integers(1, 3))
    decisions = draw(st.integers(1, 5))
    serials = draw(st.integers(1, 5))
    episode = []
    for _ in range(decisions):
        order = draw(st.permutations(list(range(serials))))
        vehicle = [order[s] if s < len(order) and draw(st.booleans()) else -1 for s in range(slots)]
        ttc = draw(
            st.lists(st.sampled_from([0.0, 0.5, 1.0, 2.0, 3.0, INF]), min_size=steps * slots, max_size=steps * slots)
        )
        near = draw(st.lists(st.booleans(), min_size=steps * slots, max_size=steps * slots))
        valid = draw(st.lists(st.booleans(), min_size=steps * slots, max_size=steps * slots))
        present = torch.tensor(vehicle) >= 0
        episode.append(
            (
                torch.tensor(ttc).reshape(steps, slots),
                torch.tensor(near).reshape(steps, slots),
                torch.tensor(valid).reshape(steps, slots) & present,
                torch.tensor(vehicle),
            )
        )
    return episode


@settings(max_examples=150, deadline=None)
@given(episode=episodes(), threshold=st.sampled_from([0.0, 0.75, 1.5, 2.5, 10.0]), horizon=st.integers(0, 7))
def test_warnings_match_the_reference_definition(episode, threshold, horizon):
    out, state = run(episode, threshold, horizon)
    totals = tuple(sum(c[i] for c in out) for i in range(3))
    assert (*totals, int(state.open_warnings())) == reference(episode, threshold, horizon)


@settings(max_examples=60, deadline=None)
@given(episode=episodes(), horizon=st.integers(0, 6))
def test_batched_thresholds_equal_one_at_a_time(episode, horizon):
    thresholds = torch.tensor([[0.0], [1.0], [2.5], [INF]])
    state, totals = WarningState.empty((4,)), torch.zeros(4, 3, dtype=torch.int64)
    for ttc, near, valid, vehicle in episode:
        expand = lambda x: x.expand(4, *x.shape)  # noqa: E731
        counts, state = warnings(
            expand(ttc), expand(near), expand(valid), vehicle, thresholds, torch.full((4, 1), horizon), state
        )
        totals += torch.cat(counts, -1)
    for i in range(4):
        out, _ = run(episode, float(thresholds[i]), horizon)
        assert totals[i].tolist() == [sum(c[j] for c in out) for j in range(3)]


@settings(max_examples=60, deadline=None)
@given(episode=episodes(), threshold=st.sampled_from([0.5, 1.5, 2.5]))
def test_a_longer_horizon_never_adds_false_negatives(episode, threshold):
    fns = [sum(c[1] for c in run(episode, threshold, h)[0]) for h in range(5)]
    assert fns == sorted(fns, reverse=True)


# ---------------------------------------------------------------- the transform
def traffic(ttc, near, vehicle, collisions=0, valid=None):
    ttc, near = torch.as_tensor(ttc), torch.as_tensor(near)
    return TensorDict(
        {
            "time_to_collision": ttc,
            "near_collision": near,
            "valid": torch.ones_like(near) if valid is None else valid,
            "vehicle": torch.as_tensor(vehicle),
            "collisions": torch.full((*ttc.shape[:-2], 1), collisions),
        },
        batch_size=ttc.shape[:-2],
    )


def step(transform, threshold, traffic_td):
    td = TensorDict({"ttc": {"threshold": torch.as_tensor(threshold)}}, batch_size=traffic_td.batch_size)
    out = transform._step(td, TensorDict({"traffic": traffic_td}, batch_size=traffic_td.batch_size))
    return out.get(transform.reward_key)


def test_transform_instantaneous_keeps_the_literal_reward():
    ttc, near, valid = crafted()
    got = step(TTCReward(reading="instantaneous"), [3.0], traffic(ttc, near, [0, 1, -1], collisions=1, valid=valid))
    assert float(got) == -(1 * 2 + 2 * 2 + 10 * 1)


def test_transform_carries_warnings_across_steps_and_resets():
    reward = TTCReward(reading="predictive_interval")  # horizon = K = 2 sub-steps
    warned = traffic([[OFF], [ON]], [[F], [F]], [0])
    quiet = traffic([[OFF], [OFF]], [[F], [F]], [0])
    assert float(step(reward, [2.0], warned)) == 0
    assert float(step(reward, [2.0], quiet)) == 0  # in force through this interval
    assert float(step(reward, [2.0], quiet)) == -1  # closed at sub-step 0 of the third: FP
    step(reward, [2.0], warned)
    reward._reset(TensorDict(), TensorDict())  # an env reset forgets the open warning
    assert float(step(reward, [2.0], quiet)) == 0
    assert float(step(reward, [2.0], quiet)) == 0


def test_transform_on_a_batch_with_a_partial_reset():
    reward = TTCReward(reading="event")
    warned = traffic([[[OFF], [ON]]] * 2, [[[F], [F]]] * 2, [[0], [0]])
    quiet = traffic([[[OFF], [OFF]]] * 2, [[[F], [F]]] * 2, [[0], [0]])
    step(reward, [[2.0], [2.0]], warned)
    reward._reset(TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=[2]), TensorDict())
    assert step(reward, [[2.0], [2.0]], quiet).flatten().tolist() == [0.0, -1.0]


def test_predictive_needs_the_interval_without_an_env():
    reward = TTCReward(reading="predictive")
    with pytest.raises(ValueError, match="decision_interval"):
        step(reward, [2.0], traffic([[OFF], [ON]], [[F], [F]], [0]))
    reward = TTCReward(reading="predictive", decision_interval=0.2)  # dt = 0.1 s: TTC* 2 s is 20 sub-steps
    assert float(step(reward, [2.0], traffic([[OFF], [ON]], [[F], [F]], [0]))) == 0


@pytest.mark.parametrize("reading", READINGS)
def test_every_reading_in_a_real_rollout(reading):
    env = TransformedEnv(
        SumoHighwayEnv("onramp", seed=2, episode_length=10, merge_inflow=2200.0), TTCReward(reading=reading)
    )
    try:
        td = env.rollout(20, break_when_any_done=False)  # two episodes: through an auto-reset
        reward = td["next", "ttc", "reward"]
        assert reward.shape == (20, 1) and bool(torch.isfinite(reward).all()) and bool((reward <= 0).all())
        assert env.transform.decision_interval == env.base_env.decision_interval
    finally:
        env.close()


def test_a_per_event_reading_over_a_batched_env():
    """Batch dims [1] from a real SerialEnv (one SUMO process), through partial-reset keys."""
    make = functools.partial(SumoHighwayEnv, "onramp", seed=3, episode_length=8, merge_inflow=2200.0)
    env = TransformedEnv(SerialEnv(1, make), TTCReward(reading="predictive"))
    try:
        td = env.rollout(20, break_when_any_done=False)
        assert td["next", "ttc", "reward"].shape == (1, 20, 1)
        assert env.transform._state is not None and env.transform._state.deadline.shape[0] == 1
    finally:
        env.close()


def test_runs_choose_the_reading_and_old_checkpoints_keep_theirs(tmp_path):
    from saint_torchrl.method.rewards import DEFAULT_TTC_READING, LEGACY_TTC_READING
    from saint_torchrl.method.runs import RunConfig, check_resumable

    assert RunConfig().ttc_reading == DEFAULT_TTC_READING == "event"
    with pytest.raises(ValueError, match="ttc_reading must be one of"):
        RunConfig(ttc_reading="per_vehicle").validate()
    # a checkpoint written before the reading was a setting was trained on the literal one
    saved = {k: v for k, v in dataclasses.asdict(RunConfig()).items() if k != "ttc_reading"}
    check_resumable(saved, RunConfig(ttc_reading=LEGACY_TTC_READING))
    with pytest.raises(ValueError, match="ttc_reading: 'instantaneous' -> 'event'"):
        check_resumable(saved, RunConfig())
