"""The DQN training loop of SAINT-ACC and of the Zhu baseline, top to bottom.

:class:`TrainConfig` (written torch-free in :mod:`saint_torchrl.method.training_configs`) holds every
hyperparameter (defaults: the paper's Table 1, nested as ``agent``, and section 5) and is the
command line of ``recipes/saint_acc.py`` and ``recipes/zhu.py``.
:func:`train` collects with TorchRL's ``Collector`` (one SUMO per worker process when
``workers > 1``), fills one replay buffer per agent, updates both DQN losses, logs to
csv and/or an offline wandb run, and checkpoints atomically so that ``resume`` goes on
where a run stopped (the plumbing it shares with PPO is :class:`~saint_torchrl.method.runs.TrainingRun`).
A run directory holds the logs, ``checkpoint.pt`` (everything needed to resume),
``policy.pt`` (the trained actors only, a few KB) and ``summary.json``.
"""

from __future__ import annotations

from saint_torchrl.method.agents import acc_next_observation
from saint_torchrl.method.dqn_update import DQNUpdate
from saint_torchrl.method.runs import ProgressBar, ProgressFactory, TrainingRun
from saint_torchrl.method.training import (
    TRANSITION_KEYS,
    make_agents,
    make_replay_buffer,
    ttc_transitions,
)
from saint_torchrl.method.training_configs import TrainConfig  # torch-free, for the recipes' --help; re-exported here

__all__ = ["ProgressBar", "ProgressFactory", "TrainConfig", "train"]


def train(cfg: TrainConfig, progress: ProgressFactory | None = None) -> dict:
    """Trains the DQN agents of ``cfg.method``; returns the run's summary (also in ``summary.json``).

    Args:
        cfg: the run.
        progress: makes the progress bar (e.g. ``tqdm``), shown when ``cfg.progress``.
    """
    run = TrainingRun(cfg, progress)  # seeds torch, checks the env's arguments, makes the run folder
    agents = make_agents(cfg.method, cfg.agent, **cfg.hierarchy(), fused_adam=cfg.fused_adam)
    buffers = {name: make_replay_buffer(cfg.agent.buffer_size, cfg.agent.batch_size) for name in agents}
    updates_owed = 0.0
    state = run.resume()
    if state is not None:
        agents.load_state_dict(state["agents"])
        for name, buffer in buffers.items():
            buffer.load_state_dict(state["buffers"][name])
        updates_owed = state["updates_owed"]

    def checkpoint() -> dict:
        return {
            "agents": agents.state_dict(),
            "updates_owed": updates_owed,
            "buffers": {name: buffer.state_dict() for name, buffer in buffers.items()},
        }

    if run.remaining <= 0:
        return run.done_summary()
    # each agent's loop of sample, DQNLoss, backward, Adam step, with the same arithmetic and less around it
    update = DQNUpdate(agents, buffers)
    for data in run.batches(agents.policy):
        metrics = run.traffic_metrics(data)
        data = data.exclude("traffic", ("next", "traffic"))
        acc_next_observation(data)
        buffers["acc"].extend(data.reshape(-1).select(*TRANSITION_KEYS["acc"]))
        if "ttc" in buffers:
            buffers["ttc"].extend(ttc_transitions(data, cfg.ttc_period, cfg.agent.gamma))

        if len(buffers["acc"]) >= cfg.warmup_frames:  # no backlog of updates from the warm-up
            updates_owed += cfg.updates_per_frame * data.numel()
        steps = 0
        while updates_owed >= 1:  # counted down as ever: a resumed run's fraction of an update owed is the same
            updates_owed -= 1
            steps += 1
        losses = update(steps)  # per agent (in the order they update and draw their samples), per step
        run.count_updates(dict.fromkeys(agents, steps))  # every agent takes the batch's steps
        for name, learner in agents.items():
            # epsilon decays per decision of that agent: the TTC agent decides every ttc_period
            learner.explore.step(data.numel() // (cfg.ttc_period if name == "ttc" else 1))
        if cfg.remote_workers and not cfg.async_collection:  # asynchronous: sent at the next hand-over
            run.current_collector.update_policy_weights_()  # new weights and epsilon to the worker processes

        for _ in range(run.count_batch(data)):
            for learner in agents.values():
                learner.target.step()  # copies the target every target_update_episodes episodes
        for name, learner in agents.items():
            metrics[f"{name}/eps"] = float(learner.explore.eps)
            if losses[name]:
                metrics[f"{name}/loss"] = sum(losses[name]) / len(losses[name])
        run.record(
            data,
            metrics,
            agents,
            checkpoint,
            postfix={"eps": f"{metrics['acc/eps']:.2f}", "speed": f"{metrics['mean_speed']:.1f}"},
        )
    return run.finish(checkpoint, agents)
