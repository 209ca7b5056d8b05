"""Do the released learner and ours make the same updates from the same batches?

A check of the learner alone, without envs, exploration or replay: the released agent (TF-Agents
``DdqnAgent`` with the release's Keras network, Adam and Huber loss, built as ``qeval/runner.py``
builds it) and ours (``MLP`` + TorchRL ``DQNLoss(double_dqn=True)`` + torch Adam + ``HardUpdate``)
start from the same weights and train on the same sequence of synthetic batches. If the two
learners are the same algorithm, their weights and Q-values stay equal to float32 rounding; a
difference in the loss, its mean, the double-DQN target, the target copy or Adam shows at once.

Two steps, one per venv (the reference venv has TF, ours torch)::

    # reference venv (README.md): the batches, the initial weights, the released run
    python reference/learner_check.py dump --out /tmp/learner.npz --steps 1000
    # our venv: our learner on the same batches, compared
    python reference/learner_check.py compare /tmp/learner.npz

The batches: 64 transitions each, states uniform over the 5x5 world's observation box, uniform
actions, the released reward's values (+0.1 closer, -0.2 not, -1 crash and 10 goal, both
terminal with discount 0). ``--boundary P`` makes a share P of each batch boundary pairs (first
step LAST: masked out of the released loss and counted in its mean); ``compare`` then uses our
``algo.boundary=released`` mean (``masked_mean``).
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

N_FEATURES, N_ACTIONS, UNITS, BATCH = 3, 3, (256, 128), 64
LR, GAMMA, TARGET_UPDATE = 1e-3, 0.99, 100
WORLD = 5.0
PROBE_EVERY = 50  # steps between recorded Q-values of the probe states


def make_batches(steps: int, seed: int, boundary: float) -> dict[str, np.ndarray]:
    """``steps`` batches of synthetic transitions (see the module docstring) and 256 probe states."""
    rng = np.random.default_rng(seed)

    def states(*shape):
        xy = rng.uniform(0.0, WORLD, size=(*shape, 2))
        yaw = rng.uniform(-np.pi, np.pi, size=(*shape, 1))
        return np.concatenate([xy, yaw], axis=-1).astype(np.float32)

    outcome = rng.choice(4, size=(steps, BATCH), p=[0.55, 0.4, 0.04, 0.01])  # closer, not, crash, goal
    reward = np.array([0.1, -0.2, -1.0, 10.0], dtype=np.float32)[outcome]
    discount = np.where(outcome >= 2, 0.0, 1.0).astype(np.float32)
    return {
        "obs": states(steps, BATCH), "next_obs": states(steps, BATCH),
        "action": rng.integers(0, N_ACTIONS, size=(steps, BATCH)).astype(np.int32),
        "reward": reward, "discount": discount,
        "boundary": rng.random((steps, BATCH)) < boundary,
        "probe": states(256),
    }


# ------------------------------------------------------------------------------ the released side


def dump(out: str, steps: int, seed: int, boundary: float, adam_epsilon: float | None) -> None:
    os.environ.setdefault("TF_USE_LEGACY_KERAS", "1")
    import tensorflow as tf
    from qeval.models import create_classical_model
    from tf_agents.agents.dqn import dqn_agent
    from tf_agents.specs import tensor_spec
    from tf_agents.trajectories import time_step as ts
    from tf_agents.trajectories import trajectory
    from tf_agents.utils import common

    tf.keras.utils.set_random_seed(seed)
    data = make_batches(steps, seed, boundary)
    obs_spec = tensor_spec.BoundedTensorSpec((N_FEATURES,), tf.float32, minimum=[0.0, 0.0, -np.pi],
                                             maximum=[WORLD, WORLD, np.pi])
    action_spec = tensor_spec.BoundedTensorSpec((), tf.int32, minimum=0, maximum=N_ACTIONS - 1)
    q_online = create_classical_model(N_ACTIONS, list(UNITS))
    q_target = create_classical_model(N_ACTIONS, list(UNITS))
    optimizer = tf.keras.optimizers.Adam(LR) if adam_epsilon is None else tf.keras.optimizers.Adam(
        LR, epsilon=adam_epsilon)
    agent = dqn_agent.DdqnAgent(ts.time_step_spec(obs_spec), action_spec, q_network=q_online,
                                target_q_network=q_target, target_update_period=TARGET_UPDATE,
                                optimizer=optimizer, gamma=GAMMA, epsilon_greedy=0.1,
                                td_errors_loss_fn=common.element_wise_huber_loss,
                                train_step_counter=tf.Variable(0))
    agent.initialize()
    train = common.function(agent.train)
    initial = [v.numpy() for v in q_online.variables]  # kernel [in, out], bias, per Dense layer

    def q(states):
        return q_online(tf.constant(states))[0].numpy()

    losses, probes = [], [q(data["probe"])]
    mid, last = int(ts.StepType.MID), int(ts.StepType.LAST)
    for t in range(steps):
        first_type = np.where(data["boundary"][t], last, mid).astype(np.int32)
        next_type = np.where(data["discount"][t] == 0.0, last, mid).astype(np.int32)
        experience = trajectory.Trajectory(
            step_type=tf.constant(np.stack([first_type, next_type], axis=1)),
            observation=tf.constant(np.stack([data["obs"][t], data["next_obs"][t]], axis=1)),
            action=tf.constant(np.stack([data["action"][t], data["action"][t]], axis=1)),
            policy_info=(),
            next_step_type=tf.constant(np.stack([next_type, next_type], axis=1)),
            reward=tf.constant(np.stack([data["reward"][t], data["reward"][t]], axis=1)),
            discount=tf.constant(np.stack([data["discount"][t], data["discount"][t]], axis=1)),
        )
        losses.append(float(train(experience).loss))
        if (t + 1) % PROBE_EVERY == 0:
            probes.append(q(data["probe"]))
    final = [v.numpy() for v in q_online.variables]
    np.savez(out, **data, losses=np.array(losses), probes=np.array(probes),
             **{f"initial_{i}": w for i, w in enumerate(initial)}, **{f"final_{i}": w for i, w in enumerate(final)},
             adam_epsilon=np.array(optimizer.epsilon if adam_epsilon is None else adam_epsilon))
    print(f"released learner: {steps} steps, final loss {losses[-1]:.6g}; wrote {out}")


# ------------------------------------------------------------------------------------ our side


def run_ours(data, adam_epsilon: float, boundary_mean: bool, keras_adam: bool = False, noise: float = 0.0):
    """Our learner on ``data``'s batches: (losses, probe Q-values, final weights).

    ``keras_adam``: Keras's Adam, whose epsilon is added to the uncorrected sqrt(v) (torch adds it
    to the bias-corrected one): torch's Adam with epsilon / sqrt(1 - beta2^t) at step t is that
    update exactly. ``noise``: every gradient entry scaled by (1 + noise N(0, 1)) at every step,
    rounding-sized differences like those between two libraries' kernels: the chaos baseline."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.data import Categorical

    from qdrl_torchrl.models.mlp import MLP
    from qdrl_torchrl.training.components import make_actor, make_loss, masked_mean, make_target_updater

    net = MLP(N_FEATURES, N_ACTIONS, UNITS)
    with torch.no_grad():
        for i, layer in enumerate((net[0], net[2], net[4])):
            layer.weight.copy_(torch.as_tensor(data[f"initial_{2 * i}"].T))
            layer.bias.copy_(torch.as_tensor(data[f"initial_{2 * i + 1}"]))
    spec = Categorical(N_ACTIONS)
    actor = make_actor(TensorDictModule(net, in_keys=["observation"], out_keys=["action_value"]), spec)
    loss_module = make_loss(actor, spec, gamma=GAMMA, loss="huber", reduction="none" if boundary_mean else "mean")
    updater = make_target_updater(loss_module, TARGET_UPDATE)
    optimizer = torch.optim.Adam(actor.parameters(), lr=LR, eps=adam_epsilon)
    generator = torch.Generator().manual_seed(0)

    def q(states):
        with torch.no_grad():
            return net(torch.as_tensor(states)).numpy()

    losses, probes = [], [q(data["probe"])]
    steps = len(data["losses"])
    for t in range(steps):
        terminated = torch.as_tensor(data["discount"][t] == 0.0).unsqueeze(-1)
        batch = TensorDict({
            "observation": torch.as_tensor(data["obs"][t]),
            "action": torch.as_tensor(data["action"][t]).long(),
            "next": {"observation": torch.as_tensor(data["next_obs"][t]),
                     "reward": torch.as_tensor(data["reward"][t]).unsqueeze(-1),
                     "terminated": terminated, "done": terminated,
                     "truncated": torch.zeros_like(terminated)},
        }, batch_size=[BATCH])
        loss = loss_module(batch)["loss"]
        if boundary_mean:
            loss = masked_mean(loss, torch.as_tensor(~data["boundary"][t]))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if noise:
            for p in actor.parameters():
                p.grad.mul_(1 + noise * torch.randn(p.grad.shape, generator=generator))
        if keras_adam:
            optimizer.param_groups[0]["eps"] = adam_epsilon / (1 - 0.999 ** (t + 1)) ** 0.5
        optimizer.step()
        updater.step()
        losses.append(loss.item())
        if (t + 1) % PROBE_EVERY == 0:
            probes.append(q(data["probe"]))
    final = []
    for layer in (net[0], net[2], net[4]):
        final += [layer.weight.detach().numpy().T, layer.bias.detach().numpy()]
    return np.array(losses), np.array(probes), final


def compare(path: str) -> int:
    data = dict(np.load(path))  # plain arrays only (no pickles)
    boundary = bool(data["boundary"].any())
    released_eps = float(data["adam_epsilon"])
    steps = len(data["losses"])
    change = np.abs(data["probes"][-1] - data["probes"][0]).mean()
    print(f"{steps} steps, boundary pairs {data['boundary'].mean():.1%}; the released learner's mean |Q change| "
          f"over the probe states: {change:.4g}. Relative loss differences at steps 2, 10, 100 and {steps}; Q "
          "differences at the end, as a share of that change:")
    print(f"| our learner against the released one | loss 2 | loss 10 | loss 100 | loss {steps} | first step > 1e-3 "
          "| Q at the end |")
    print("|---|---|---|---|---|---|---|")
    mean = ", masked mean" if boundary else ""
    rows = [(f"torch Adam, eps 1e-08 (ours){mean}", dict(adam_epsilon=1e-8)),
            (f"torch Adam, eps {released_eps:g}{mean}", dict(adam_epsilon=released_eps)),
            (f"Keras's Adam, eps {released_eps:g}{mean}", dict(adam_epsilon=released_eps, keras_adam=True))]
    results = {}
    for name, kwargs in rows:
        results[name] = run_ours(data, boundary_mean=boundary, **kwargs)
    reference = {"losses": data["losses"], "probes": data["probes"]}
    keras = results[rows[-1][0]]
    table = [(name, *results[name][:2], reference) for name, _ in rows]
    for noise in (1e-7, 1e-6):
        noisy = run_ours(data, released_eps, boundary, keras_adam=True, noise=noise)
        table.append((f"chaos baseline: Keras's Adam against itself, gradients x (1 + {noise:g} N(0, 1))",
                      *noisy[:2], {"losses": keras[0], "probes": keras[1]}))
    for name, losses, probes, ref in table:
        rel = np.abs(losses - ref["losses"]) / np.abs(ref["losses"])
        q = np.abs(probes[-1] - ref["probes"][-1]).mean() / change
        apart = np.flatnonzero(rel > 1e-3)
        first = str(apart[0] + 1) if len(apart) else "none"
        print(f"| {name} | " + " | ".join(f"{rel[t]:.1e}" for t in (1, 9, 99, steps - 1)) + f" | {first} | {q:.1%} |")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    d = sub.add_parser("dump", help="the released learner (reference venv)")
    d.add_argument("--out", required=True)
    d.add_argument("--steps", type=int, default=1000)
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--boundary", type=float, default=0.0, help="share of boundary pairs per batch")
    d.add_argument("--adam-epsilon", type=float, default=None, help="default: Keras's 1e-07")
    c = sub.add_parser("compare", help="our learner on the same batches (our venv)")
    c.add_argument("path")
    args = parser.parse_args(argv)
    if args.command == "dump":
        if args.steps < PROBE_EVERY or not 0.0 <= args.boundary < 1.0:
            print(f"--steps {args.steps} / --boundary {args.boundary}: expected steps >= {PROBE_EVERY} and "
                  "0 <= boundary < 1", file=sys.stderr)
            return 2
        dump(args.out, args.steps, args.seed, args.boundary, args.adam_epsilon)
        return 0
    return compare(args.path)


if __name__ == "__main__":
    sys.exit(main())
