"""The stacked group's double-DQN loss: TorchRL's ``DQNLoss`` against the plain-tensor one.

    python benchmarks/stacked_loss.py                    # 3x3, NN (256;128), K = 10, batch 64
    python benchmarks/stacked_loss.py --arch pqc1 --members 10 --repeats 200

Builds a stacked group (``lockstep.Group``), fills its replay with random steps, and times the
per-sample loss of one sampled batch, forward and backward, both ways, alternated (CPU ms,
median of ``--repeats``); checks that the two losses are equal to the bit.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch

from lockstep import ARCHES, plans_for  # benchmarks/ is the script's directory
from qdrl_torchrl.training.components import LOSS_FUNCTIONS, make_collector
from qdrl_torchrl.training.lockstep import Group, stacked_double_dqn_loss


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="3x3")
    parser.add_argument("--arch", default="nn", choices=list(ARCHES))
    parser.add_argument("--members", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        plans = plans_for(args.world, args.arch, 100, list(range(args.members)), Path(tmp))
        group = Group(plans)
        group.env.seed_members([p.seed for p in plans])
        collector = make_collector(group.env, group.policy, init_random_frames=0, total_frames=args.members * 300)
        frames = iter(collector)
        group.policy.armed = True
        for _ in range(200):
            group.buffer.extend(next(frames).squeeze(1))
        collector.shutdown()
        batch = group.buffer.sample()
        loss_function = LOSS_FUNCTIONS[plans[0].config.algo.loss]

        def torchrl_loss():
            return group.loss_module(batch.clone())["loss"]

        def plain_loss():
            return stacked_double_dqn_loss(group.stacked_net, group.loss_module, batch, loss_function=loss_function)

        assert torch.equal(torchrl_loss(), plain_loss()), "the two losses differ"
        times = {"DQNLoss": [], "plain": []}
        for _ in range(args.repeats):
            for name, fn in (("DQNLoss", torchrl_loss), ("plain", plain_loss)):
                t0 = time.process_time()
                fn().mean().backward()
                times[name].append(time.process_time() - t0)
        group.env.close()
    old, new = (statistics.median(times[k]) * 1e3 for k in ("DQNLoss", "plain"))
    print(f"{args.world}, {args.arch}, K={args.members}, batch 64: loss forward + backward, CPU ms (median of "
          f"{args.repeats}): DQNLoss {old:.2f}, plain tensors {new:.2f} ({new / old:.2f}x); equal to the bit")


if __name__ == "__main__":
    main()
