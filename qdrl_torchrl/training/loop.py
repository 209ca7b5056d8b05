"""The double-DQN training loop, for one seed or K, top to bottom like CleanRL's ``dqn.py``.

warm-up (random steps, evaluation 0) -> per iteration: collect one step -> extend the replay
buffer -> sample -> loss -> optimizer step -> target update -> evaluate (every ``eval.every``) ->
log (every ``log_every``) -> members that are done leave -> checkpoint.

:func:`run_loop` is the one loop. What is per member lives in the members it is given:

* :class:`~qdrl_torchrl.training.single.SingleRuns` (``training/single.py``): each member its
  own single run (its env, network, replay buffer of any kind, its random streams). ``train``
  (one seed) is a group of one of these; so is a group whose config a stack does not take.
* :class:`~qdrl_torchrl.training.lockstep.Stacked` (``training/lockstep.py``): K members'
  networks stacked, one batched call acting, learning and evaluating for all, one storage with a
  member axis, one group checkpoint (``training/group_checkpoint.py``).

Both have one method per step of the loop, taking and returning per-member values (lists, or
tensors with a member axis). A member that is done (solved, or at the end of its budget) writes
its last checkpoint and its summary and leaves: the members go on without it.

SIGINT, SIGTERM and SIGUSR2 stop the loop after the iteration in progress, with a checkpoint
(``signals``): :class:`Interrupted` names the iteration.
"""

from __future__ import annotations

import time

from qdrl_torchrl.plan import RunPlan
from qdrl_torchrl.training.lockstep import Stacked, stacks
from qdrl_torchrl.training.signals import Interrupted, StopRequest
from qdrl_torchrl.training.single import SingleRuns


def train(plan: RunPlan, command: str | None = None) -> dict:
    """Train the run of ``plan`` (its seed and run dir fixed), resuming from its checkpoint if
    there is one; a resume is recorded in ``meta.json`` with ``command`` (default: as typed)."""
    return run_loop(SingleRuns([plan], command))[0]


def train_group(plans: list[RunPlan], command: str | None = None, on_done=None) -> list[dict]:
    """Train the members ``plans`` (one config, their seeds and run dirs fixed) side by side,
    resuming from their checkpoints; ``on_done(plan, result)`` is called as each member finishes
    (its summary). Returns the members' results (``single.summary_of``), in ``plans``' order.

    Stacked (:class:`~qdrl_torchrl.training.lockstep.Stacked`) when ``lockstep.stacks`` says the
    config can be; else each member its single run (``buffer.kind=prioritized``, ``arch.shots``,
    ``arch.gradient=parameter_shift``)."""
    members = Stacked(plans, command) if stacks(plans[0]) else SingleRuns(plans, command)
    return run_loop(members, on_done)


def run_loop(members, on_done=None) -> list[dict]:
    """The loop over ``members`` (built, resumed from their checkpoints where they have them);
    returns each member's result, in the members' order; closes them."""
    stop = StopRequest()
    plans = list(members.plans)
    results: list[dict | None] = [None] * len(plans)

    def leave_done() -> None:
        """Members that are done write their last checkpoint and summary, and leave."""
        for k in members.done():
            result = members.finish(k)
            index = plans.index(members.plans[k])
            results[index] = result
            if on_done is not None:
                on_done(plans[index], result)

    try:
        with stop:
            members.warm_up(stop)  # fresh members: random steps into the buffer, evaluation 0
            leave_done()
            while members.active():
                t0 = time.perf_counter()
                members.set_epsilon()                     # the schedule at the iteration
                steps = members.collect()                 # 1. one epsilon-greedy step per member
                members.extend(steps)                     # 2. into its replay buffer
                t1 = time.perf_counter()
                batches = members.sample()                # 3. 64 transitions per member
                losses = members.loss(batches)            # 4. double-DQN loss per member
                members.optimizer_step(losses)            # 5. one Adam step
                members.update_priorities(batches)        #    buffer.kind=prioritized: the td errors
                members.update_target()                   # 6. the target network (every N steps)
                members.advance(steps, losses, env_s=t1 - t0, learn_s=time.perf_counter() - t1)
                members.evaluate_due()                    # 7. greedy evaluation, every eval.every
                members.log_due()                         # 8. train/* and time/* scalars
                leave_done()
                members.report()
                if not members.active():
                    break
                members.checkpoint_due(stop)              # 9. checkpoint (and at a stop)
                if stop.signum is not None:
                    raise Interrupted(stop.signum, members.iteration())
                members = members.compacted()             # a group steps no member that is done
    finally:
        members.close()
    return results
