"""The run plan: everything a run needs that follows from its config, worked out once.

A :class:`RunPlan` is made from the checked ``Config`` (``config.to_config``) by
:func:`make_plan`: one probe of the env (feature and action counts), the circuit spec built once,
the run's label, its evaluation protocol and its torch threads. ``train``, ``evaluate``, sweeps and
lockstep groups all start from a plan; nothing downstream rebuilds any of it.

=================  ==========================================================================
field              what it is
=================  ==========================================================================
``config``         the typed, checked ``Config`` (its ``seed`` fixed once the run dir is known)
``n_features``     observation length of the world (3 static, 12 dynamic)
``n_actions``      number of discrete actions (3 for the Turtlebot worlds)
``circuit``        the PQC's ``CircuitSpec`` (None for the NN), readout included
``arch``, ``size`` the run's label: ``("pqc1", "L36")``, ``("nn", "256x128")``, ``("hea", "L20")``;
                   a circuit with shots or noise adds ``models.factory.execution_variant``'s
                   tokens: ``("pqc3", "L24-N1000-shift")``, ``("pqc3", "L24-p0.001")``
``eval_mode``      ``training.evaluation.eval_mode`` of the world
``torch_threads``  threads for this process (``auto`` resolved: ``training/threads.py``)
``run_dir``        where the run's files go (None until :func:`with_run`)
=================  ==========================================================================
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym

from qdrl_torchrl.config import Config, ConfigError, EnvConfig
from qdrl_torchrl.envs import get_world, register_envs
from qdrl_torchrl.fidelity import tokens as fidelity_tokens
from qdrl_torchrl.models import make_circuit, model_label
from qdrl_torchrl.models.factory import execution_variant
from qdrl_torchrl.models.noise import check_noise_qubits
from qdrl_torchrl.training.environments import make_gym_env, world_options
from qdrl_torchrl.training.evaluation import eval_mode
from qdrl_torchrl.training.threads import available_cores, resolve_torch_threads

__all__ = ["RunPlan", "make_plan", "probe_env", "world_is_static"]


@dataclass(frozen=True)
class RunPlan:
    """What one run is, worked out once from its config (see the module's table)."""

    config: Config
    n_features: int
    n_actions: int
    circuit: object | None  # models.circuits.CircuitSpec
    arch: str
    size: str
    eval_mode: str
    torch_threads: int
    run_dir: Path | None = None

    @property
    def seed(self) -> int | None:
        return self.config.seed

    @property
    def n_qubits(self) -> int | None:
        return None if self.circuit is None else self.circuit.n_qubits

    @property
    def quantum(self) -> bool:
        return self.circuit is not None

    def with_run(self, run_dir: Path, seed: int) -> RunPlan:
        """The plan of the run in ``run_dir`` with its seed fixed."""
        return dataclasses.replace(self, run_dir=Path(run_dir), config=dataclasses.replace(self.config, seed=seed))

    def qnet_arguments(self) -> dict:
        """Keyword arguments of ``models.make_qnet`` for this plan's Q-network (the spec, not its
        fields: the circuit is never built twice)."""
        if self.circuit is None:
            return {"arch": "nn", "units": list(self.config.units), "init": self.config.arch.init}
        a = self.config.arch
        return {"arch": "pqc", "circuit": self.circuit, "backend": a.backend,
                "shots": a.shots, "gradient": a.gradient, "noise": a.noise}


def world_is_static(env: EnvConfig) -> bool:
    """Whether a Turtlebot world is deterministic (one goal, nothing moving), from its ``World``."""
    if env.kind != "turtlebot":
        return False
    register_envs()
    return get_world(gym.spec(env.gym_id).kwargs["world"]).deterministic


def probe_env(env: EnvConfig) -> tuple[int, int]:
    """``(n_features, n_actions)`` of the world, from one env's spaces (the network's shape)."""
    gym_env = make_gym_env(env.kind, env.gym_id, max_episode_steps=env.max_episode_steps,
                           **world_options(env))
    try:
        return int(gym_env.observation_space.shape[-1]), int(gym_env.action_space.n)
    finally:
        gym_env.close()


def make_plan(config: Config, *, parallel_jobs: int = 1, cores: int | None = None) -> RunPlan:
    """The plan of the run ``config`` describes (``ConfigError``, one line, if it cannot be built).

    ``parallel_jobs``: runs sharing this machine's cores (a local sweep's ``n_jobs``), for
    ``torch_threads=auto``.
    """
    n_features, n_actions = probe_env(config.env)
    spec = None
    if config.arch.name != "nn":
        circuit = config.arch.name if config.circuit is None else dataclasses.asdict(config.circuit)
        try:
            spec = make_circuit(circuit, n_features, n_actions, layers=config.layers, readout=config.arch.readout)
        except ValueError as exc:
            raise ConfigError(f"arch={config.arch.name} on env={config.env.name}: {exc}") from None
        if config.arch.noise:
            try:
                check_noise_qubits(spec.n_qubits)
            except ValueError as exc:
                reason = str(exc).partition(": ")[2]
                raise ConfigError(f"arch.noise={config.arch.noise} with arch={config.arch.name} on env={config.env.name}: "
                                  f"{reason}; expected arch.noise=null there") from None
    if spec is None:
        arch, size = model_label("nn", units=config.units)
    elif config.arch.name == "pqc":
        arch, size = model_label("pqc", circuit=spec)
    else:  # arch=pqc1 / pqc3: the registered circuit of that name
        arch, size = model_label(config.arch.name, layers=config.layers)
    a = config.arch  # finite shots, parameter shift, noise: a run name of their own ("L24-p0.001")
    size = "-".join((size, *execution_variant(a.shots, a.gradient, a.noise),
                     # the released code's options: a run name of their own ("256x128-keras")
                     *fidelity_tokens(dataclasses.asdict(config))))
    threads = resolve_torch_threads(config.torch_threads, arch=config.arch.name,
                                    n_qubits=None if spec is None else spec.n_qubits,
                                    cores=available_cores() if cores is None else cores,
                                    parallel_jobs=parallel_jobs)
    return RunPlan(config=config, n_features=n_features, n_actions=n_actions, circuit=spec, arch=arch,
                   size=size, eval_mode="released" if config.eval.mode == "released" else eval_mode(
                       config.env.kind, world_is_static(config.env)
                       # shot noise makes the greedy policy random; released resets, the starts
                       and config.arch.shots is None and config.env.reset == "exact"),
                   torch_threads=threads)
