"""A trained run, loaded for use: ``qdrl_torchrl.load_run(run_dir)``.

>>> import torch, qdrl_torchrl
>>> run = qdrl_torchrl.load_run("runs/3x3-pqc1-L12-seed4")            # doctest: +SKIP
>>> run.config.env.name, run.circuit.n_qubits                          # doctest: +SKIP
('3x3', 3)
>>> td = run.qnet(TensorDict({"observation": torch.zeros(1, 3)}, [1]))  # doctest: +SKIP
>>> run.expectations(torch.zeros(1, 3))                                # doctest: +SKIP

The run's ``config.yaml`` builds the network (the same plan as training: ``plan.make_plan``), and
its ``checkpoint.pt`` is loaded after the checks that ``evaluate`` makes: tensors and plain values
only, keys and shapes, and what the checkpoint was trained on (world, specs, config). Every
failure is one ``ConfigError`` line naming the file. The config is data: nothing it names is
imported (:func:`as_data`: no extra loggers; a ``module:Env-v0`` gym id only once you imported
the module).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from qdrl_torchrl.config import ConfigError, to_config
from qdrl_torchrl.rundir import RunDir, read_config

__all__ = ["TrainedRun", "load_run", "load_agent"]


@dataclass
class TrainedRun:
    """A run's typed config, its plan and its trained networks (see :func:`load_run`).

    * ``config``: the run's ``Config`` (``qdrl_torchrl.config``), ``plan`` its ``RunPlan``;
    * ``qnet``: the trained Q-network, a ``TensorDictModule`` reading ``"observation"`` and writing
      ``"action_value"`` (one value per action); ``actor``: the greedy ``QValueActor`` around it;
    * ``circuit``: the PQC's ``CircuitSpec`` (None for the NN); ``network``: the bare ``nn.Module``
      (a ``ReuploadingPQC`` or an ``MLP``);
    * ``meta`` and ``summary``: ``rundir.Meta`` and ``rundir.Summary`` (None for a run still going).
    """

    run_dir: RunDir
    config: object
    plan: object
    qnet: object
    actor: object
    agent: object
    meta: object
    summary: object

    @property
    def circuit(self):
        return self.plan.circuit

    @property
    def network(self) -> torch.nn.Module:
        return self.qnet.module

    def q_values(self, observation) -> torch.Tensor:
        """Q-values ``(B, n_actions)`` of observations ``(B, n_features)`` (or one ``(n_features,)``)."""
        x = self._batch(observation)
        with torch.no_grad():
            return self.network(x)

    def expectations(self, observation) -> torch.Tensor:
        """The PQC's raw readout expectation values ``(B, n_actions)``, before the output scaling
        (``q_values = output_scale * expectations``); ``ValueError`` for the NN."""
        if self.circuit is None:
            raise ValueError(f"{self.run_dir.path} is an NN run ({self.plan.arch}); expectation values exist for "
                             "PQC runs only")
        x = self._batch(observation)
        with torch.no_grad():
            return self.network.expectations(x)

    def _batch(self, observation) -> torch.Tensor:
        param = next(self.network.parameters())
        x = torch.as_tensor(observation, dtype=param.dtype, device=param.device)
        return x.unsqueeze(0) if x.dim() == 1 else x


def as_data(raw, path: Path):
    """A run's config with nothing in it that would import a module: no extra loggers (loading
    logs nothing); a gymnasium id ``module:Env-v0`` only when ``module`` is imported already
    (by you: ``import my_pkg`` before ``load_run``), else one ``ConfigError`` line."""
    import sys

    from omegaconf import OmegaConf

    from qdrl_torchrl.config import code_named

    raw = raw.copy()
    if OmegaConf.select(raw, "logger.extra", default=None) is not None:
        raw.logger.extra = []
    for key, value in code_named(raw):
        module = value.split(":", 1)[0]
        if key == "env.gym_id" and module not in sys.modules:
            raise ConfigError(f"{path}: env.gym_id={value!r} names the module {module}, and loading a run never "
                              f"imports from its config; expected {module} imported already (import {module} "
                              "before load_run)")
    return raw


def load_agent(run_dir: Path):
    """``(config, plan, agent)`` of ``run_dir``, its checkpoint checked and loaded
    (``ConfigError``, one line, when something does not fit)."""
    from qdrl_torchrl.plan import make_plan
    from qdrl_torchrl.quiet import quiet_torchrl
    from qdrl_torchrl.training.checkpoint import load_checked, trained_on_of
    from qdrl_torchrl.training.environments import make_env, world_options
    from qdrl_torchrl.training.loop import build_agent

    quiet_torchrl()
    rd = RunDir(run_dir)
    if not rd.checkpoint_path.is_file():
        raise ConfigError(f"{rd.checkpoint_path} does not exist; expected a run directory with a checkpoint")
    raw = as_data(read_config(rd.config_path), rd.config_path)  # a RunFileError names the file itself
    try:
        config = to_config(raw)
        plan = make_plan(config)
    except ConfigError as exc:
        raise ConfigError(f"{rd.config_path}: {exc}") from None
    world = config.env
    env = make_env(world.kind, world.gym_id, max_episode_steps=world.max_episode_steps,
                   **world_options(world))
    try:
        agent = build_agent(plan, env)
        load_checked(rd.checkpoint_path, agent.loss_module, trained_on=trained_on_of(rd.path, env))
    finally:
        env.close()
    return config, plan, agent


def load_run(run_dir: str | Path) -> TrainedRun:
    """The trained run in ``run_dir``: typed config, trained Q-network (a ``TensorDictModule``
    ``"observation" -> "action_value"``), its ``CircuitSpec`` and the raw expectation values."""
    rd = RunDir(run_dir)
    config, plan, agent = load_agent(rd.path)
    agent.actor.eval()
    return TrainedRun(run_dir=rd, config=config, plan=plan, qnet=agent.actor.module[0], actor=agent.actor,
                      agent=agent, meta=rd.read_meta(), summary=rd.read_summary())
