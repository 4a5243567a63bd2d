"""Watch a trained SAINT-ACC (or Zhu, or Base) drive in sumo-gui, and take screenshots.

    python recipes/watch.py                                             # SAINT-ACC on the on-ramp
    python recipes/watch.py --method zhu --checkpoint docs/results/paper-regime-event/zhu-onramp-s0-policy.pt
    python recipes/watch.py --screenshot docs/sumo-gui-onramp.png --screenshot-at 150 --delay-ms 0

Equipped vehicles are red, the others yellow. sumo-gui needs a display: on a machine
without one, run it under Xvfb (``xvfb-run -a python recipes/watch.py ...``, Debian's
``xvfb`` package). ``--screenshot`` saves the view at decision ``--screenshot-at`` with
SUMO's own screenshot command; ``--quit-after-screenshot`` ends the episode there.
"""

from __future__ import annotations

import dataclasses
import time

import tyro

from saint_torchrl.cli import recipe  # torch-free: a bad value is one line on stderr, exit status 2

VIEW = "View #0"


@dataclasses.dataclass
class Config:
    method: str = "saint"  # "saint", "zhu" or "base" (no equipped vehicle)
    checkpoint: str = "docs/results/paper-regime-predictive/saint-onramp-s0-policy.pt"  # saint or zhu policy
    scenario: str = "onramp"  # "onramp" or "offramp"
    penetration_rate: float = 0.4  # share of equipped vehicles (Base: 0)
    merge_inflow: float = 1800.0  # veh/h: heavy merging, the congestion the agents face
    seed: int = 10_000  # traffic seed
    episode_length: float = 420.0  # s of simulated time
    delay_ms: int = 50  # wall time between decisions, so a person can follow
    zoom: float = 230.0  # sumo-gui zoom (%)
    center: tuple[float, float] = (700.0, -20.0)  # network coordinates (m) the view is centred on
    screenshot: str = ""  # a .png to save the view to (empty: none)
    screenshot_at: int = 150  # the decision whose view (at its end) is saved; at least 2
    quit_after_screenshot: bool = False  # end the episode once the screenshot is saved


def main(cfg: Config) -> None:
    # torch and TorchRL load here, once the command line is parsed: --help needs neither
    from saint_torchrl import SumoHighwayEnv
    from saint_torchrl.reproduction import make_policy, play_episode

    policy = make_policy(cfg.method, cfg.checkpoint if cfg.method != "base" else None)
    rate = 0.0 if cfg.method == "base" else cfg.penetration_rate
    env = SumoHighwayEnv(
        cfg.scenario,
        penetration_rate=rate,
        merge_inflow=cfg.merge_inflow,
        seed=cfg.seed,
        episode_length=cfg.episode_length,
        backend="traci",
        gui=True,
    )
    try:
        for decision, _ in enumerate(play_episode(env, policy), 1):
            if decision == 1:
                env.simulation.set_gui_view(zoom=cfg.zoom, offset=cfg.center, view=VIEW)
            if cfg.screenshot and decision == max(cfg.screenshot_at - 1, 1):
                # SUMO writes it at the end of the next decision's interval
                env.simulation.request_screenshot(cfg.screenshot, VIEW)
            if cfg.screenshot and decision == max(cfg.screenshot_at, 2) and cfg.quit_after_screenshot:
                print(f"saved {cfg.screenshot} at decision {decision}")
                break
            time.sleep(cfg.delay_ms / 1000)
    finally:
        env.close()


if __name__ == "__main__":
    with recipe():
        main(tyro.cli(Config, description=__doc__))
