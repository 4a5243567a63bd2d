"""Named human-driver calibrations: the presets, the first one kept exactly, and the new one safer."""

from __future__ import annotations

import numpy as np
import pytest

from saint_torchrl import DRIVER_PRESETS, HumanDriver, Scenario, SumoHighwayEnv, TrafficDemand
from saint_torchrl.environment.demand import write_routes
from saint_torchrl.environment.vehicles import AccVehicle
from saint_torchrl.reproduction import base_policy, run_episode

# The <vType> lines the first calibration wrote before presets existed (commit ae320b2).
V1_HUMAN = (
    '<vType id="human_4.05" length="4.05" minGap="0" carFollowModel="Krauss" sigma="0.7" tau="1.0" '
    'actionStepLength="1.5" laneChangeModel="LC2013" lcAssertive="1.0" lcCooperative="1.0" speedDev="0.1" '
    'accel="2.6" decel="4.5" emergencyDecel="9.0"/>'
)
V1_ACC = (
    '<vType id="acc_4.05" length="4.05" carFollowModel="ACC" tau="0.1" actionStepLength="0.1" minGap="10.0" '
    'sigma="0" gapControlGainSpace="0.45" gapControlGainSpeed="1.0" gapClosingControlGainSpace="0.2" '
    'gapClosingControlGainSpeed="0.8" collisionAvoidanceGainSpace="0.45" collisionAvoidanceGainSpeed="0.8" '
    'laneChangeModel="LC2013" lcAssertive="1.0" lcCooperative="1.0" speedDev="0.1" accel="2.6" decel="4.5" '
    'emergencyDecel="9.0"/>'
)


def test_presets_exist_and_the_default_is_paper_regime():
    assert set(DRIVER_PRESETS) == {"paper-regime", "v1"}
    assert HumanDriver.preset("paper-regime") == HumanDriver()
    assert HumanDriver.preset("v1") != HumanDriver()
    assert all(isinstance(driver, HumanDriver) for driver in DRIVER_PRESETS.values())


def test_v1_reproduces_the_first_calibrations_vtypes_exactly(tmp_path):
    v1 = HumanDriver.preset("v1")
    assert v1.vtype_attributes() == {
        "carFollowModel": "Krauss",
        "sigma": "0.7",
        "tau": "1.0",
        "actionStepLength": "1.5",
        "laneChangeModel": "LC2013",
        "lcAssertive": "1.0",
        "lcCooperative": "1.0",
        "speedDev": "0.1",
        "accel": "2.6",
        "decel": "4.5",
        "emergencyDecel": "9.0",
    }
    routes = tmp_path / "v1.rou.xml"
    write_routes(
        routes,
        Scenario.load("onramp"),
        TrafficDemand(),
        horizon=10.0,
        rng=np.random.default_rng(0),
        driver=v1,
        acc_vehicle=AccVehicle.preset("sumo-default"),  # the first calibration's equipped vehicle
    )
    lines = [line.strip() for line in routes.read_text().splitlines()]
    assert V1_HUMAN in lines
    assert V1_ACC in lines


def test_the_human_types_keep_min_gap_zero(tmp_path):
    routes = tmp_path / "new.rou.xml"
    write_routes(routes, Scenario.load("onramp"), TrafficDemand(), horizon=10.0, rng=np.random.default_rng(0))
    humans = [line for line in routes.read_text().splitlines() if '<vType id="human_' in line]
    assert len(humans) == 10 and all('minGap="0"' in line for line in humans)
    assert all('lcSpeedGain="0.2"' in line and 'actionStepLength="0.8"' in line for line in humans)


def test_unknown_preset_names_the_allowed_ones():
    with pytest.raises(ValueError, match=r"driver preset must be one of \['paper-regime', 'v1'\], got 'v2'"):
        HumanDriver.preset("v2")


def test_car_follow_model_stays_in_the_krauss_family():
    with pytest.raises(ValueError, match=r"car_follow_model must be one of \('Krauss', 'KraussPS', 'KraussOrig1'\)"):
        HumanDriver(car_follow_model="IDM")


def test_the_new_default_crashes_less_than_v1_under_heavy_merging():
    """Real SUMO, Base (no equipped vehicle), 2200 veh/h merging, 3 simulated minutes, one seed."""

    def collisions(driver: HumanDriver) -> int:
        env = SumoHighwayEnv(
            "onramp", penetration_rate=0.0, seed=3, merge_inflow=2200.0, episode_length=180.0, driver=driver
        )
        try:
            return int(run_episode(env, base_policy)["collisions"])
        finally:
            env.close()

    old, new = collisions(HumanDriver.preset("v1")), collisions(HumanDriver())
    assert old >= 10  # the first calibration's demolition derby (46 with this seed)
    assert new < old


def test_the_env_takes_a_preset_by_name():
    env = SumoHighwayEnv("onramp", driver="v1", episode_length=10.0)
    try:
        assert env.driver == HumanDriver.preset("v1")
    finally:
        env.close()
    with pytest.raises(ValueError, match=r"driver preset must be one of \['paper-regime', 'v1'\]"):
        SumoHighwayEnv("onramp", driver="v2")
