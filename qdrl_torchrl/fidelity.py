"""Where this package's agent and worlds differ from the released code, each an option.

The paper's numbers come from its authors' released implementation (TF-Agents and their own
pybullet worlds). This package follows the paper and the physics as described; where the release
does something else, the released behaviour is an option here, off by default, and
``+fidelity=released`` (``conf/fidelity/released.yaml``) turns on all of them:

==================  ===========  ============  ==========================================================
key                 ours         released      what the released value reproduces
==================  ===========  ============  ==========================================================
``arch.init``       ``torch``    ``keras``     the NN's start: Keras ``Dense`` (Glorot-uniform weights,
                                               zero biases) instead of PyTorch ``Linear``'s
``env.robot``       ``lean``     ``released``  the released URDF's collision body (plates reaching
                                               0.23 m from the centre) and wheel radii (0.0352 and
                                               0.0350 m: the robot drifts right)
``env.cylinders``   ``cylinder``  ``sphere``   cylinders that collide as spheres of their radius,
                                               centred at half their height
``env.reset``       ``exact``    ``released``  resets that move the base back without stopping it or
                                               its wheels: each start differs a little
``eval.mode``       ``auto``     ``released``  10 greedy episodes one after another on one
                                               evaluation env that persists between evaluations
``algo.boundary``   ``none``     ``released``  the replay buffer's pair (last step, first step) at every
                                               episode boundary, masked out of the loss and counted
                                               in its mean over the batch
==================  ===========  ============  ==========================================================

A run with any released value carries it in its run name and analysis label (:func:`tokens`),
so that it never shares a run directory or a table row with the default runs.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = ["OPTIONS", "PRESET_TOKEN", "ROBOT_PHYSICS", "tokens", "option_values"]

#: key -> the allowed values: ours (the default), the released code's, then any others.
OPTIONS: dict[str, tuple[str, ...]] = {
    "arch.init": ("torch", "keras"),
    "env.robot": ("lean", "released"),
    "env.cylinders": ("cylinder", "sphere"),
    "env.reset": ("exact", "released"),
    "env.physics": ("auto", "released", "fast"),
    "eval.mode": ("auto", "released"),
    "algo.boundary": ("none", "released"),
}
#: ``env.physics=auto``: each robot's own physics (``envs.scene.PHYSICS``). The released robot's
#: drift shows only with the released solver settings (docs/ENVIRONMENTS.md, "The released world").
ROBOT_PHYSICS = {"lean": "fast", "released": "released"}
#: run-name token of each released value
_TOKENS = {"arch.init": "keras", "env.robot": "robot-released", "env.cylinders": "sphere",
           "env.reset": "reset-released", "env.physics": "physics-released", "eval.mode": "eval-released",
           "algo.boundary": "boundary"}
#: the one token of a run with every option that applies to it at the released value
PRESET_TOKEN = "fidelity-released"


def _get(config: Mapping, key: str):
    node = config
    for part in key.split("."):
        if not isinstance(node, Mapping):
            return None
        node = node.get(part)
    return node


def option_values(config: Mapping) -> dict[str, str]:
    """Each option's value in a run's config (a plain dict; a key it lacks: ours)."""
    return {key: (_get(config, key) if _get(config, key) is not None else values[0])
            for key, values in OPTIONS.items()}


def applies(key: str, config: Mapping) -> bool:
    """``arch.init`` is the NN's; the ``env.*`` options are the Turtlebot worlds'."""
    if key == "arch.init":
        return _get(config, "arch.name") == "nn"
    if key.startswith("env."):
        return _get(config, "env.kind") in ("turtlebot", None)
    return True


def tokens(config: Mapping) -> tuple[str, ...]:
    """The run-name tokens of the released values in ``config`` (none for the defaults).

    Example:
        >>> tokens({"arch": {"name": "nn", "init": "keras"}, "env": {"kind": "turtlebot"}})
        ('keras',)
        >>> tokens({"arch": {"name": "nn", "init": "keras"}, "env": {"kind": "turtlebot", "robot": "released",
        ...         "cylinders": "sphere", "reset": "released"}, "eval": {"mode": "released"},
        ...         "algo": {"boundary": "released"}})
        ('fidelity-released',)
    """
    values = option_values(config)
    # physics: what the run simulates with, "auto" resolved by the robot
    own = ROBOT_PHYSICS.get(values["env.robot"], "fast")
    physics = own if values["env.physics"] == "auto" else values["env.physics"]
    released = [key for key, allowed in OPTIONS.items() if applies(key, config)
                and (physics == "released" if key == "env.physics" else values[key] == allowed[1])]
    if released and len(released) == sum(applies(key, config) for key in OPTIONS):
        return (PRESET_TOKEN,)
    out = [_TOKENS[key] for key in released if not (key == "env.physics" and own == "released")]
    if physics != own:  # a robot simulated with the other one's physics
        out.append(f"physics-{physics}")
    return tuple(dict.fromkeys(out))
