"""A trained run, loaded for use: ``qdrl_torchrl.load_run(run_dir)``.

>>> import torch, qdrl_torchrl
>>> run = qdrl_torchrl.load_run("runs/3x3-pqc1-L12-seed4")            # doctest: +SKIP
>>> run.config.env.name, run.circuit.n_qubits                          # doctest: +SKIP
('3x3', 3)
>>> td = run.qnet(TensorDict({"observation": torch.zeros(1, 3)}, [1]))  # doctest: +SKIP
>>> run.expectations(torch.zeros(1, 3))                                # doctest: +SKIP
>>> run.predict(np.zeros(3)), run.iteration                            # doctest: +SKIP
(array(1), 1400)

The run's ``config.yaml`` builds the network (the same plan as training: ``plan.make_plan``), and
its ``checkpoint.pt`` is loaded after the checks that ``evaluate`` makes: tensors and plain values
only, keys and shapes, and what the checkpoint was trained on (world, specs, config). Every
failure is one ``ConfigError`` line naming the file. The config is data: nothing it names is
imported (:func:`as_data`: no extra loggers; a ``module:Env-v0`` gym id only once you imported
the module).
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf

from qdrl_torchrl.config import ConfigError, code_named, to_config
from qdrl_torchrl.plan import make_plan
from qdrl_torchrl.quiet import quiet_torchrl
from qdrl_torchrl.rundir import RunDir
from qdrl_torchrl.training.checkpoint import load_checked, trained_on_of
from qdrl_torchrl.training.environments import make_env, world_options
from qdrl_torchrl.training.single import build_agent

__all__ = ["TrainedRun", "load_run", "load_agent"]


@dataclass
class TrainedRun:
    """A run's typed config, its plan and its trained networks (see :func:`load_run`).

    * ``config``: the run's ``Config`` (``qdrl_torchrl.config``), ``plan`` its ``RunPlan``;
    * ``qnet``: the trained Q-network, a ``TensorDictModule`` reading ``"observation"`` and writing
      ``"action_value"`` (one value per action); ``actor``: the greedy ``QValueActor`` around it;
    * ``circuit``: the PQC's ``CircuitSpec`` (None for the NN); ``network``: the bare ``nn.Module``
      (a ``ReuploadingPQC`` or an ``MLP``);
    * ``meta`` and ``summary``: ``rundir.Meta`` and ``rundir.Summary`` (None for a run still going);
    * ``iteration``: the training iteration the checkpoint was taken at (what ``evaluate`` scores).
    """

    run_dir: RunDir
    config: object
    plan: object
    qnet: object
    actor: object
    agent: object
    meta: object
    summary: object
    iteration: int | None = None

    @property
    def circuit(self):
        return self.plan.circuit

    @property
    def network(self) -> torch.nn.Module:
        return self.qnet.module

    @property
    def shots(self) -> int | None:
        """The shots of the run's readouts (``arch.shots``): an int for a run trained on N-shot
        estimates, None for exact expectation values."""
        return getattr(self.network, "shots", None)

    @contextlib.contextmanager
    def _readouts(self, shots):
        """The network with ``shots`` for the block: ``"run"`` the run's own (sampled for a
        shot-trained run), None exact values, N an N-shot estimate (a shot-trained run only)."""
        if shots == "run":
            yield
            return
        if not hasattr(self.network, "shots"):
            if shots is None:
                yield
                return
            raise ValueError(f"{self.run_dir.path}: shots={shots!r}: this run's circuit computes exact values only "
                             "(trained without arch.shots); expected shots='run' or None")
        if shots is not None and (isinstance(shots, bool) or not isinstance(shots, int) or shots < 1):
            raise ValueError(f"{self.run_dir.path}: expected shots='run', None (exact) or an integer >= 1; "
                             f"got {shots!r}")
        before = self.network.shots
        self.network.shots = shots
        try:
            yield
        finally:
            self.network.shots = before

    def q_values(self, observation, shots="run") -> torch.Tensor:
        """Q-values ``(B, n_actions)`` of observations ``(B, n_features)`` (or one ``(n_features,)``);
        ``shots`` as in :meth:`expectations`."""
        x = self._batch(observation)
        with torch.no_grad(), self._readouts(shots):
            return self.network(x)

    def expectations(self, observation, shots="run") -> torch.Tensor:
        """The PQC's raw readout expectation values ``(B, n_actions)``, before the output scaling
        (``q_values = output_scale * expectations``); ``ValueError`` for the NN.

        ``shots``: ``"run"`` (default) as the run computed them: N-shot estimates, a fresh draw per
        call, for a run trained with ``arch.shots`` (:attr:`shots`), exact values otherwise; None:
        exact values; N: N-shot estimates (a shot-trained run's circuit only)."""
        if self.circuit is None:
            raise ValueError(f"{self.run_dir.path} is an NN run ({self.plan.arch}); expectation values exist for "
                             "PQC runs only")
        x = self._batch(observation)
        with torch.no_grad(), self._readouts(shots):
            return self.network.expectations(x)

    def predict(self, observation, shots="run"):
        """Greedy actions (the largest Q-value) of observations: one ``(n_features,)`` or a batch
        ``(B, n_features)``, a NumPy array, a tensor or a list; the actions come back as the same kind
        (a NumPy ``int64`` array, or a tensor for a tensor) of shape ``()`` or ``(B,)``. ``shots`` as
        in :meth:`expectations` (a shot-trained run acts on fresh estimates unless ``shots=None``).

        Refuses (``ValueError``, one line) an observation of another shape than the world's.
        """
        actions = self.q_values(observation, shots).argmax(dim=-1)
        if torch.as_tensor(observation).dim() == 1:
            actions = actions[0]
        return actions if isinstance(observation, torch.Tensor) else actions.cpu().numpy()

    def _batch(self, observation) -> torch.Tensor:
        param = next(self.network.parameters())
        x = torch.as_tensor(np.asarray(observation) if isinstance(observation, list) else observation,
                            dtype=param.dtype, device=param.device)
        n = self.plan.n_features
        if x.dim() not in (1, 2) or x.shape[-1] != n:
            raise ValueError(f"{self.run_dir.path}: expected an observation of shape ({n},) or a batch ({'B'}, {n}) "
                             f"for the {self.config.env.name} world; got shape {tuple(x.shape)}")
        return x.unsqueeze(0) if x.dim() == 1 else x


def as_data(raw, path: Path):
    """A run's config with nothing in it that would import a module: no extra loggers (loading
    logs nothing); a gymnasium id ``module:Env-v0`` only when ``module`` is imported already
    (by you: ``import my_pkg`` before ``load_run``), else one ``ConfigError`` line."""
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
    """``(config, plan, agent, iteration)`` of ``run_dir``, its checkpoint checked and loaded
    (``ConfigError``, one line, when something does not fit); ``iteration``: the training
    iteration the checkpoint was taken at."""
    quiet_torchrl()
    rd = RunDir(run_dir)
    if not rd.checkpoint_path.is_file():
        raise ConfigError(f"{rd.checkpoint_path} does not exist; expected a run directory with a checkpoint")
    raw = as_data(rd.read_config(), rd.config_path)  # a RunFileError names the file itself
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
        payload = load_checked(rd.checkpoint_path, agent.loss_module, trained_on=trained_on_of(rd.path, env))
    finally:
        env.close()
    iteration = (payload.get("loop") or {}).get("iteration")
    if not isinstance(iteration, int) or isinstance(iteration, bool) or iteration < 0:
        raise ConfigError(f"{rd.checkpoint_path}: expected the loop's iteration, an integer >= 0; got {iteration!r}")
    return config, plan, agent, iteration


def load_run(run_dir: str | Path) -> TrainedRun:
    """The trained run in ``run_dir``: typed config, trained Q-network (a ``TensorDictModule``
    ``"observation" -> "action_value"``), its ``CircuitSpec`` and the raw expectation values."""
    rd = RunDir(run_dir)
    config, plan, agent, iteration = load_agent(rd.path)
    agent.actor.eval()
    return TrainedRun(run_dir=rd, config=config, plan=plan, qnet=agent.actor.module[0], actor=agent.actor,
                      agent=agent, meta=rd.read_meta(), summary=rd.read_summary(), iteration=iteration)
