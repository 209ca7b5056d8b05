"""Train the released agent (TF-Agents ``DdqnAgent``) on the released env, into our run-dir format.

The reference arm of the reproduction: the paper's own code, run from clones of its two
repositories (``qdrl-turtlebot-eval`` and ``qdrl-turtlebot-env``, pinned in README.md), never
copied into this one. This script builds the same objects as the release's ``qeval/runner.py``
(its env, network, epsilon schedule, replay buffer and driver, imported from the clone) and runs
the same loop; it adds only what a reproduction needs around it:

* every world, architecture and size of the paper (``released_configs.yaml``, the release's own
  config keys);
* N runs at a time (``--seeds 0-9 --jobs 2``), each a process of its own with its seed set
  (``tf.keras.utils.set_random_seed``; the release leaves TF unseeded);
* our run-dir format: ``scalars/{eval,train,time}/*.csv``, ``config.yaml`` (with a
  ``reference`` section naming the code and the switches), ``meta.json`` (released commits,
  library versions, CPU) and, when the run ends, ``summary.json``; ``qdrl_torchrl.analysis``
  reads these beside our own runs;
* switches, each swapping one of our agent's choices into the released one (all off by default:
  the release unchanged):

  ==================  =================  =====================================================
  switch              released (default)  switched
  ==================  =================  =====================================================
  ``init``            ``keras``           ``torch``: PyTorch ``nn.Linear``'s init (weights and
                                          biases U(-1/sqrt(fan_in), 1/sqrt(fan_in)))
  ``loss_mean``       ``batch``           ``valid``: mean over the pairs that are no episode
                                          boundary (the release divides by the batch size)
  ``boundary``        ``masked``          ``dropped``: boundary pairs never sampled: a batch
                                          is 64 valid pairs (needs ``prefetch=off``)
  ``prefetch``        ``on``              ``off``: each batch sampled when it is used (the
                                          release samples up to 6 batches ahead, 3 in parallel)
  ``adam_epsilon``    ``1e-07``           any float, e.g. ``1e-08`` (torch's default)
  ==================  =================  =====================================================

(The release spends no iteration on resets: TF-Agents' ``DynamicStepDriver`` counts only the
steps that are no episode boundary, so the call after an episode's end resets the env and takes
one step of the next episode; only the boundary pair stays in the buffer.)

Run it with the reference venv's python (README.md)::

    python reference/run_released.py --world 5x5 --arch nn --size 256x128 --seeds 0-9 --jobs 2 \\
        --out runs/released --switch init=torch

Checkpoints (``--checkpoint-every``, 1,000 iterations, at the next episode's end): the agent's
networks, optimizer and counters and the replay buffer (TF-Agents' ``Checkpointer``) in
``tf_checkpoint/``, the loop's state in ``resume.json``; the same command resumes a stopped run
from them (both removed once the run is complete). A resumed run goes on from the same agent,
buffer, counters and epsilon; its envs start afresh at rest and TF's random streams from a seed
of the run and the iteration (TF cannot save them): the same run in distribution, not bit for
bit. ``meta.json`` lists each resume.

Progress: one line per evaluation that improves, and one every 30 s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
CONFIGS = HERE / "released_configs.yaml"
DEFAULT_HOME = Path(os.environ.get("QDRL_REFERENCE_HOME", Path.home() / "qdrl-reference"))
#: switch -> (released value, allowed values; None: any float)
SWITCHES = {
    "init": ("keras", ("keras", "torch")),
    "loss_mean": ("batch", ("batch", "valid")),
    "boundary": ("masked", ("masked", "dropped")),
    "prefetch": ("on", ("on", "off")),
    "adam_epsilon": ("1e-07", None),
}
GOAL_REWARD = 10.0  # the released reward for reaching the goal (qturtle's builder)
PROGRESS_EVERY_S = 30.0
CHECKPOINT_EVERY = 1000  # iterations between checkpoints (taken at the first episode end after)


class UsageError(Exception):
    """Bad command-line input: printed as one line."""


# ------------------------------------------------------------------------------------- arguments


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"3"`` or ``"0,2,5"``."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            seeds.extend(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise UsageError(f"--seeds {text!r}: expected N, N-M or N,M,...") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise UsageError(f"--seeds {text!r}: expected distinct integers >= 0")
    return seeds


def parse_switches(items: list[str]) -> dict[str, str]:
    """``["init=torch", ...]`` -> every switch's value (defaults filled in), checked."""
    values = {name: default for name, (default, _) in SWITCHES.items()}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in SWITCHES:
            raise UsageError(f"--switch {item!r}: expected NAME=VALUE with NAME one of {', '.join(SWITCHES)}")
        allowed = SWITCHES[name][1]
        if allowed is None:
            try:
                if not float(value) > 0:
                    raise ValueError
            except ValueError:
                raise UsageError(f"--switch {item!r}: expected a float > 0") from None
        elif value not in allowed:
            raise UsageError(f"--switch {item!r}: expected {name}= one of {', '.join(allowed)}")
        values[name] = value
    if values["boundary"] == "dropped" and values["prefetch"] == "on":
        raise UsageError("--switch boundary=dropped samples each batch when it is used; add --switch prefetch=off")
    return values


def switch_tokens(switches: dict[str, str]) -> list[str]:
    """The switches that differ from the release, as run-name tokens (``torchinit``, ...)."""
    tokens = []
    for name, (default, _) in SWITCHES.items():
        value = switches[name]
        if value != default:
            tokens.append(f"{name.replace('_', '')}{value}" if name == "adam_epsilon" else f"{name.replace('_', '')}-{value}")
    return tokens


def load_configs() -> dict:
    import yaml

    return yaml.safe_load(CONFIGS.read_text())


def release_config(world: str, arch: str, size: str, max_iterations: int | None, data: dict) -> dict:
    """The release's CONFIG dict for one cell (its keys; the values of ``released_configs.yaml``)."""
    if world not in data["worlds"]:
        raise UsageError(f"--world {world!r}: expected one of {', '.join(data['worlds'])}")
    if arch not in data["archs"]:
        raise UsageError(f"--arch {arch!r}: expected one of {', '.join(data['archs'])}")
    if size not in data["sizes"][arch]:
        raise UsageError(f"--size {size!r} for {arch}: expected one of {', '.join(data['sizes'][arch])}")
    config = {**data["protocol"], **data["worlds"][world]}
    spec = dict(data["archs"][arch])
    if arch == "nn":
        spec["LAYERS"] = [int(u) for u in size.split("x")]
    else:
        spec["QUANTUM_MODEL_CONFIG"] = {**spec["QUANTUM_MODEL_CONFIG"], "layers": int(size[1:])}
    config.update(spec)
    if max_iterations is not None:
        if max_iterations < 1:
            raise UsageError(f"--max-iterations {max_iterations}: expected an integer >= 1")
        config["N_ITERATIONS"] = int(max_iterations)
    return config


def run_name(world: str, arch: str, size: str, seed: int, switches: dict[str, str]) -> str:
    return "-".join([world, arch, size, "released", *switch_tokens(switches), f"seed{seed}"])


# ------------------------------------------------------------------------------------ run files


class Scalars:
    """``scalars/<prefix>/<name>.csv``, lines ``step,value`` (the layout our CSV logger writes).

    ``resume_at``: a resumed run's checkpoint iteration; the lines logged after it are dropped and
    the files continued."""

    def __init__(self, run_dir: Path, resume_at: int | None = None):
        self.root = run_dir / "scalars"
        self._files: dict[str, object] = {}
        self.mode = "w" if resume_at is None else "a"
        if resume_at is None and self.root.is_dir():
            shutil.rmtree(self.root)
        for path in self.root.rglob("*.csv") if resume_at is not None else ():
            kept = [ln for ln in path.read_text().splitlines() if ln and int(ln.split(",")[0]) <= resume_at]
            path.write_text("".join(f"{ln}\n" for ln in kept))

    def log(self, name: str, value: float, step: int) -> None:
        f = self._files.get(name)
        if f is None:
            path = self.root / f"{name}.csv"
            path.parent.mkdir(parents=True, exist_ok=True)
            f = self._files[name] = open(path, self.mode)
        f.write(f"{int(step)},{float(value)!r}\n")
        f.flush()  # a run stopped midway keeps its curves

    def close(self) -> None:
        for f in self._files.values():
            f.close()


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


def git_commit(repo: Path) -> str | None:
    try:
        return subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def git_dirty(repo: Path) -> bool | None:
    try:
        return bool(subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--", "."], capture_output=True,
                                   text=True, check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        return None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def our_config(world: str, arch: str, size: str, seed: int, config: dict, switches: dict) -> dict:
    """config.yaml in our layout, so that the analysis labels and checks the run like ours."""
    quantum = config["TYPE"] == "quantum"
    return {
        "arch": {"name": arch},
        "layers": int(size[1:]) if quantum else None,
        "units": None if quantum else [int(u) for u in size.split("x")],
        "env": {"name": world, "kind": "released", "max_episode_steps": config["MAX_STEPS"],
                "solved_threshold": float(config["EVAL_THRESHOLD"])},
        "eval": {"every": config["EVAL_EVERY"], "episodes": config["EVAL_RUNS"]},
        "seed": seed,
        "max_iterations": config["N_ITERATIONS"],
        "init_random_frames": config["INITIAL_COLLECT"],
        "reference": {"code": "released", "switches": dict(switches),
                      # the switches away from the release, which make the run a configuration of its own
                      "switched": {k: v for k, v in switches.items() if v != SWITCHES[k][0]},
                      "release_config": config},
    }


# ------------------------------------------------------------------------------------- one run


def train_one(args) -> int:
    """One run of the released agent (in this process); returns an exit code."""
    os.environ.setdefault("TF_USE_LEGACY_KERAS", "1")  # tf_keras: the Keras 2 API the release is written for
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    sys.path[:0] = [str(args.released_eval), str(args.released_env)]
    import numpy as np
    import tensorflow as tf
    import yaml
    from tf_agents.agents.dqn import dqn_agent
    from tf_agents.drivers import dynamic_step_driver
    from tf_agents.networks import sequential
    from tf_agents.replay_buffers import tf_uniform_replay_buffer
    from tf_agents.utils import common

    from qeval.envs import get_default_envs
    from qeval.models import create_classical_model, create_quantum_model
    from qeval.train import EpsilonDecay, MultiOptimizer, initial_collect

    data = load_configs()
    switches = parse_switches(args.switch)
    config = release_config(args.world, args.arch, args.size, args.max_iterations, data)
    run_dir = Path(args.out) / run_name(args.world, args.arch, args.size, args.seed, switches)
    if (run_dir / "summary.json").is_file():
        print(f"{run_dir}: complete, skipped", flush=True)
        return 0
    run_dir.mkdir(parents=True, exist_ok=True)
    ckpt_dir, resume_file = run_dir / "tf_checkpoint", run_dir / "resume.json"
    resume = json.loads(resume_file.read_text()) if resume_file.is_file() and ckpt_dir.is_dir() else None
    if resume is not None and resume.get("run_name") != run_dir.name:
        raise UsageError(f"{resume_file}: a checkpoint of {resume.get('run_name')!r}, not of {run_dir.name!r}")
    if resume is None:
        shutil.rmtree(ckpt_dir, ignore_errors=True)
    # a resumed run's random streams go on from a seed of its own: TF's cannot be saved
    tf.keras.utils.set_random_seed(args.seed if resume is None else args.seed + 7919 * resume["iteration"])
    import tf_agents

    (run_dir / "config.yaml").write_text(yaml.safe_dump(our_config(args.world, args.arch, args.size, args.seed,
                                                                   config, switches), sort_keys=False))
    meta_path = run_dir / "meta.json"
    resumes = json.loads(meta_path.read_text()).get("resumes", []) if resume is not None else []
    if resume is not None:
        resumes.append({"iteration": resume["iteration"], "runner": git_commit(HERE),
                        "at": datetime.now(timezone.utc).isoformat(timespec="seconds")})
    write_json(meta_path, {
        "resumes": resumes,
        "seed": args.seed, "run_name": run_dir.name, "command": shlex.join(sys.orig_argv),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"), "host": platform.node(),
        "cpu": {"model": cpu_model()},
        "code": {"implementation": "released", "runner": git_commit(HERE), "runner_dirty": git_dirty(HERE),
                 "qdrl-turtlebot-eval": git_commit(args.released_eval),
                 "qdrl-turtlebot-env": git_commit(args.released_env)},
        "versions": {"python": platform.python_version(), "tensorflow": tf.__version__,
                     "tf_agents": tf_agents.__version__, "numpy": np.__version__,
                     "pybullet": _dist_version("pybullet"),
                     "tensorflow-quantum": _dist_version("tensorflow-quantum"),
                     "tf-keras": _dist_version("tf-keras")},
    })

    # --- the release's objects (qeval/runner.py), with the switches -----------------------
    train_env, eval_env = get_default_envs(config["ENV"], config["MAX_STEPS"])
    n_actions = 3
    adam_eps = float(switches["adam_epsilon"])
    if config["TYPE"] == "classic":
        if switches["init"] == "keras":
            q_online = create_classical_model(n_actions, config["LAYERS"])
            q_target = create_classical_model(n_actions, config["LAYERS"])
        else:
            q_online = torch_init_model(sequential, tf, n_actions, config["LAYERS"], n_inputs=3)
            q_target = torch_init_model(sequential, tf, n_actions, config["LAYERS"], n_inputs=3)
        optimizer = tf.keras.optimizers.Adam(config["LRATE"], epsilon=adam_eps)
    else:
        if switches["init"] != "keras":
            raise UsageError("--switch init applies to the NN; a PQC is initialised as the paper says")
        model_config = {**config["QUANTUM_MODEL_CONFIG"], "activition": tf.math.atan}
        q_online = create_quantum_model(**model_config)
        q_target = create_quantum_model(**model_config)
        optimizer = MultiOptimizer([tf.keras.optimizers.Adam(config[k], epsilon=adam_eps)
                                    for k in ("INPUT_LRATE", "CIRCUIT_LRATE", "OUTPUT_LRATE")])
    train_step_counter = tf.Variable(0)
    epsilon = EpsilonDecay(config["EPSILON_START"], config["EPSILON_MIN"], config["EPSILON_DECAY"])
    agent = dqn_agent.DdqnAgent(
        train_env.time_step_spec(), train_env.action_spec(), q_network=q_online, target_q_network=q_target,
        target_update_period=config["TARGET_UPDATE"], optimizer=optimizer, gamma=config["GAMMA"],
        epsilon_greedy=epsilon, td_errors_loss_fn=common.element_wise_huber_loss,
        train_step_counter=train_step_counter)
    agent.initialize()
    replay_buffer = tf_uniform_replay_buffer.TFUniformReplayBuffer(
        agent.collect_data_spec, batch_size=train_env.batch_size, max_length=config["RB_CAPACITY"])
    # a checkpoint: the agent's networks, optimizer and counter, and the replay buffer's contents
    checkpointer = common.Checkpointer(ckpt_dir=str(ckpt_dir), max_to_keep=1, agent=agent,
                                       replay_buffer=replay_buffer, global_step=train_step_counter)
    if resume is None:
        initial_collect(replay_buffer, train_env, config["INITIAL_COLLECT"])
    else:
        checkpointer.initialize_or_restore().assert_existing_objects_matched()
        epsilon.epsilon = resume["epsilon"]
    batch_size = config["BATCH_SIZE"]
    if switches["prefetch"] == "on":
        iterator = iter(replay_buffer.as_dataset(num_parallel_calls=3, sample_batch_size=batch_size,
                                                 num_steps=2).prefetch(3))
        next_batch = lambda: next(iterator)[0]  # noqa: E731
    elif switches["boundary"] == "masked":
        next_batch = lambda: replay_buffer.get_next(sample_batch_size=batch_size, num_steps=2)[0]  # noqa: E731
    else:
        def next_batch():
            """64 pairs whose first step is no episode's last (the boundary pairs never drawn)."""
            kept = None
            while kept is None or kept.step_type.shape[0] < batch_size:
                draw = replay_buffer.get_next(sample_batch_size=2 * batch_size, num_steps=2)[0]
                valid = tf.logical_not(draw.step_type[:, 0] == 2)  # StepType.LAST
                draw = tf.nest.map_structure(lambda t: tf.boolean_mask(t, valid), draw)
                kept = draw if kept is None else tf.nest.map_structure(lambda a, b: tf.concat([a, b], 0), kept, draw)
            return tf.nest.map_structure(lambda t: t[:batch_size], kept)
    agent.train = common.function(agent.train)
    if resume is None:
        agent.train_step_counter.assign(0)

    scalars = Scalars(run_dir, resume_at=None if resume is None else resume["iteration"])
    spent = (0.0, 0.0) if resume is None else (resume["wall_s"], resume["cpu_s"])
    t0_wall, t0_cpu = time.perf_counter() - spent[0], time.process_time() - spent[1]
    result = {"best": -math.inf, "best_at": 0, "best_goals": 0.0, "last": None}
    if resume is not None:
        result.update(resume["result"])

    # The greedy policy in graph mode (tf.function): the same argmax of the same network, several
    # times faster than eager calls. Only the greedy one: the collect policy reads epsilon from a
    # Python object, which a traced graph would freeze at its first value.
    greedy_action = common.function(agent.policy.action)

    def evaluate(step: int) -> float:
        """The release's compute_avg_reward (10 greedy episodes on one persistent env), recorded
        per episode."""
        returns, lengths, goals = [], [], 0
        for _ in range(config["EVAL_RUNS"]):
            time_step = eval_env.reset()
            ep_reward, n = 0.0, 0
            while not time_step.is_last():
                time_step = eval_env.step(greedy_action(time_step).action)
                ep_reward += float(time_step.reward.numpy()[0])
                n += 1
            goals += float(time_step.reward.numpy()[0]) == GOAL_REWARD
            returns.append(ep_reward)
            lengths.append(n)
        mean = float(np.float32(np.sum(np.asarray(returns, dtype=np.float32)) / config["EVAL_RUNS"]))
        for name, value in (("reward_mean", mean), ("reward_std", float(np.std(returns))),
                            ("goals", float(goals)), ("episode_length_mean", float(np.mean(lengths)))):
            scalars.log(f"eval/{name}", value, step)
        if mean > result["best"]:
            result.update(best=mean, best_at=step, best_goals=float(goals))
        result["last"] = mean
        return mean

    # training episodes' returns, from the driver's trajectories
    episode = {"reward": 0.0, "count": 0 if resume is None else resume["episodes"], "ended": False}

    def watch(traj) -> None:
        if int(traj.step_type.numpy()[0]) == 2:  # the reset step after an episode's end
            return
        episode["reward"] += float(traj.reward.numpy()[0])
        if int(traj.next_step_type.numpy()[0]) == 2:
            episode["ended"] = True

    if resume is None:
        evaluate(0)  # the release's evaluation before training (its threshold is not checked)
    else:
        print(f"{run_dir.name}: resuming at iteration {resume['iteration']} (envs restarted at rest)", flush=True)
    time_step = train_env.reset()
    policy_state = None
    collect_driver = dynamic_step_driver.DynamicStepDriver(
        train_env, agent.collect_policy, [replay_buffer.add_batch, watch], num_steps=config["COLLECT_STEPS"])
    losses, window_t0, line_t0 = [], time.perf_counter(), time.perf_counter()
    solved_at, step = None, int(agent.train_step_counter.numpy())
    last_checkpoint = step

    def save_checkpoint() -> None:
        """Agent and buffer (TF-Agents' Checkpointer), then the loop's state: resume.json last."""
        checkpointer.save(global_step=train_step_counter)
        write_json(resume_file, {"run_name": run_dir.name, "iteration": step, "epsilon": epsilon(),
                                 "result": result, "episodes": episode["count"],
                                 "wall_s": time.perf_counter() - t0_wall, "cpu_s": time.process_time() - t0_cpu})

    while step < config["N_ITERATIONS"]:
        time_step, policy_state = collect_driver.run(time_step, policy_state)
        experience = next_batch()
        if switches["loss_mean"] == "valid":
            n_valid = tf.reduce_sum(tf.cast(experience.step_type[:, 0] != 2, tf.float32))
            loss = agent.train(experience, weights=batch_size / tf.maximum(n_valid, 1.0)).loss
        else:
            loss = agent.train(experience).loss
        losses.append(float(loss.numpy()))
        step = int(agent.train_step_counter.numpy())
        if episode["ended"]:
            episode["count"] += 1
            scalars.log("train/episode_reward", episode["reward"], step)
            episode.update(reward=0.0, ended=False)
        solved = False
        if step % config["EVAL_EVERY"] == 0:
            previous_best = result["best"]
            mean = evaluate(step)
            solved = mean > config["EVAL_THRESHOLD"]
            if mean > previous_best or solved:
                print(f"{run_dir.name}: iteration {step}, eval reward {mean:.2f}, epsilon {epsilon():.3f}"
                      + (" (solved)" if solved else ""), flush=True)
        if step % 100 == 0 or solved:
            now = time.perf_counter()
            scalars.log("train/loss", float(np.mean(losses)), step)
            scalars.log("train/epsilon", float(epsilon()), step)
            scalars.log("time/steps_per_s", len(losses) / max(now - window_t0, 1e-9), step)
            scalars.log("time/wall_s", now - t0_wall, step)
            scalars.log("time/cpu_s", time.process_time() - t0_cpu, step)
            losses, window_t0 = [], now
        if time.perf_counter() - line_t0 > PROGRESS_EVERY_S:
            line_t0 = time.perf_counter()
            print(f"{run_dir.name}: iteration {step}/{config['N_ITERATIONS']}, last eval {result['last']:.2f}",
                  flush=True)
        if solved:
            solved_at = step
            break
        if step % config["DECAY_EVERY"] == 0:
            epsilon.decay()  # after the evaluation of the same iteration, as the release does
        # at an episode's end (the next call resets the env), so a resume starts a fresh episode
        if step - last_checkpoint >= args.checkpoint_every and bool(time_step.is_last().numpy()[0]):
            save_checkpoint()
            last_checkpoint = step
    train_env.close()
    eval_env.close()
    scalars.close()
    write_json(run_dir / "summary.json", {
        "arch": args.arch, "env": args.world, "seed": args.seed, "size": args.size,
        "layers": int(args.size[1:]) if config["TYPE"] == "quantum" else None,
        "units": None if config["TYPE"] == "quantum" else config["LAYERS"],
        "params": int(sum(np.prod(v.shape) for v in q_online.trainable_variables)),
        "complete": True, "solved": solved_at is not None,
        "steps_to_solve": solved_at if solved_at is not None else config["N_ITERATIONS"],
        "best_eval_reward": result["best"], "best_eval_iteration": result["best_at"],
        "best_eval_goals": result["best_goals"], "final_eval_reward": result["last"],
        "iterations": step, "max_iterations": config["N_ITERATIONS"], "episodes": episode["count"],
        "wall_time_s": time.perf_counter() - t0_wall, "cpu_time_s": time.process_time() - t0_cpu,
        "eval_mode": "released",
    })
    shutil.rmtree(ckpt_dir, ignore_errors=True)  # the run is complete: its summary says what it did
    resume_file.unlink(missing_ok=True)
    print(f"{run_dir.name}: {'solved at ' + str(solved_at) if solved_at is not None else 'not solved'} "
          f"({time.perf_counter() - t0_wall:.0f} s)", flush=True)
    return 0


def torch_init_model(sequential, tf, n_actions: int, layers: list[int], n_inputs: int):
    """The release's ``create_classical_model`` with PyTorch ``nn.Linear``'s initialisation: weights
    (Kaiming uniform with a = sqrt(5)) and biases both U(-1/sqrt(fan_in), 1/sqrt(fan_in))."""
    fans = [n_inputs, *layers]
    out = []
    for units, fan_in, activation in zip([*layers, n_actions], fans, ["relu"] * len(layers) + ["linear"]):
        bound = 1.0 / math.sqrt(fan_in)
        out.append(tf.keras.layers.Dense(
            units, activation=activation,
            kernel_initializer=tf.keras.initializers.RandomUniform(-bound, bound),
            bias_initializer=tf.keras.initializers.RandomUniform(-bound, bound)))
    return sequential.Sequential(out)


def _dist_version(name: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


# --------------------------------------------------------------------------------- many runs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", required=True, help="3x3 | 4x4 | 5x5")
    parser.add_argument("--arch", required=True, help="nn | pqc1 | pqc3")
    parser.add_argument("--size", required=True, help="nn: u1xu2 (256x128); pqc: L<layers> (L36)")
    parser.add_argument("--seeds", default="0", help="N, N-M or N,M,... (default 0)")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time, one process each (default 1)")
    parser.add_argument("--out", default="runs/released", help="run dirs go under this root")
    parser.add_argument("--max-iterations", type=int, default=None, help="budget (default: the paper's 50,000)")
    parser.add_argument("--switch", action="append", default=[], metavar="NAME=VALUE",
                        help=f"one of our agent's choices swapped in: {', '.join(SWITCHES)} (see the docstring)")
    parser.add_argument("--released-eval", type=Path, default=DEFAULT_HOME / "qdrl-turtlebot-eval",
                        help="clone of qdrl-turtlebot-eval (default $QDRL_REFERENCE_HOME/qdrl-turtlebot-eval)")
    parser.add_argument("--released-env", type=Path, default=DEFAULT_HOME / "qdrl-turtlebot-env",
                        help="clone of qdrl-turtlebot-env (default $QDRL_REFERENCE_HOME/qdrl-turtlebot-env)")
    parser.add_argument("--checkpoint-every", type=int, default=CHECKPOINT_EVERY,
                        help=f"iterations between checkpoints (default {CHECKPOINT_EVERY})")
    parser.add_argument("--seed", type=int, default=None, help=argparse.SUPPRESS)  # one run, in this process
    args = parser.parse_args(argv)
    try:
        parse_switches(args.switch)
        release_config(args.world, args.arch, args.size, args.max_iterations, load_configs())
        for key, path, marker in (("--released-eval", args.released_eval, "qeval/runner.py"),
                                  ("--released-env", args.released_env, "qturtle/core.py")):
            if not (path / marker).is_file():
                raise UsageError(f"{key} {path}: expected a clone holding {marker} (README.md: clone it)")
        if args.seed is not None:
            return train_one(args)
        seeds = parse_seeds(args.seeds)
        if args.jobs < 1:
            raise UsageError(f"--jobs {args.jobs}: expected an integer >= 1")
    except UsageError as exc:
        print(f"run_released.py: {exc}", file=sys.stderr)
        return 2

    def one(seed: int) -> int:
        command = [sys.executable, __file__, "--world", args.world, "--arch", args.arch, "--size", args.size,
                   "--out", args.out, "--seed", str(seed), "--released-eval", str(args.released_eval),
                   "--released-env", str(args.released_env)]
        command += [f"--switch={s}" for s in args.switch] + ["--checkpoint-every", str(args.checkpoint_every)]
        if args.max_iterations is not None:
            command += ["--max-iterations", str(args.max_iterations)]
        return subprocess.run(command).returncode

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        codes = list(pool.map(one, seeds))
    failed = [s for s, c in zip(seeds, codes) if c != 0]
    if failed:
        print(f"run_released.py: seeds {failed} failed", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
