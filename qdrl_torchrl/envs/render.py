"""Top-down pictures of the worlds, optionally with a trajectory of actions overlaid.

Command line (headless: pybullet's TinyRenderer in DIRECT mode, matplotlib's Agg backend)::

    python -m qdrl_torchrl.envs.render env=5x5 out=5x5.png
    python -m qdrl_torchrl.envs.render env=3x3 out=3x3.png actions=0,0,0,2,0,0,2,0,0
    python -m qdrl_torchrl.envs.render env=dynamic out=dyn.png seed=0 width=640

Options: ``env`` (world name, required), ``out`` (PNG path, required), ``actions`` (comma-separated
0/1/2, played from ``reset(seed=seed)``; the picture shows the last pose), ``seed`` (0),
``width`` (pixels, 480), ``title`` (default: world name, actions and return).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from qdrl_torchrl.envs.navigation import TurtlebotNavEnv
from qdrl_torchrl.envs.worlds import WORLDS


def rollout(env: TurtlebotNavEnv, actions, seed: int = 0):
    """Play ``actions`` from ``reset(seed=seed)``; stop at episode end.

    Returns ``(poses (n+1, 3) float64, total reward, last event)``.
    """
    env.reset(seed=seed)
    poses = [env.pose()]
    total, event = 0.0, ""
    for a in actions:
        _, r, terminated, truncated, info = env.step(a)
        poses.append(env.pose())
        total += r
        event = info["event"]
        if terminated or truncated:
            break
    return np.asarray(poses), total, event


def draw(world: str, out: str | Path, actions=(), seed: int = 0, width: int = 480, title=None):
    """Render ``world`` after ``actions`` to the PNG ``out``; return the image array."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env = TurtlebotNavEnv(world, render_mode="rgb_array", render_width=width)
    try:
        poses, total, event = rollout(env, list(actions), seed)
        img, (x0, x1, y0, y1) = env.scene.render(width)
    finally:
        env.close()
    h, w = img.shape[:2]
    fig = plt.figure(figsize=(w / 100.0, h / 100.0 + (0.35 if title is not False else 0.0)))
    ax = fig.add_axes((0, 0, 1, h / (h + (35.0 if title is not False else 0.0))))
    ax.imshow(img, extent=(x0, x1, y0, y1), origin="upper", interpolation="nearest")
    if len(poses) > 1:
        ax.plot(poses[:, 0], poses[:, 1], "-", color="crimson", lw=1.5)
        ax.plot(poses[:, 0], poses[:, 1], ".", color="crimson", ms=3)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_axis_off()
    if title is None:
        title = f"{world}"
        if len(poses) > 1:
            title += f": {len(poses) - 1} actions, return {total:.1f}" + (
                f" ({event})" if event else ""
            )
    if title:
        fig.suptitle(title, fontsize=9, y=0.995, va="top")
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return img


def _parse(argv: list[str]) -> dict[str, str]:
    opts = {}
    for arg in argv:
        if "=" not in arg:
            raise SystemExit(
                f"bad argument {arg!r}; expected key=value (env=, out=, actions=, ...)"
            )
        k, v = arg.split("=", 1)
        opts[k] = v
    allowed = {"env", "out", "actions", "seed", "width", "title"}
    unknown = set(opts) - allowed
    if unknown:
        raise SystemExit(f"unknown option(s) {sorted(unknown)}; expected {sorted(allowed)}")
    if "env" not in opts or "out" not in opts:
        raise SystemExit(
            "usage: python -m qdrl_torchrl.envs.render env=5x5 out=5x5.png [actions=0,2,...]"
        )
    if opts["env"] not in WORLDS:
        raise SystemExit(f"unknown world {opts['env']!r}; expected one of {', '.join(WORLDS)}")
    return opts


def main(argv: list[str] | None = None) -> None:
    opts = _parse(sys.argv[1:] if argv is None else argv)
    actions = [int(a) for a in opts.get("actions", "").split(",") if a.strip()]
    bad = [a for a in actions if a not in (0, 1, 2)]
    if bad:
        raise SystemExit(f"invalid action(s) {bad}; expected 0 (forward), 1 (right), 2 (left)")
    draw(
        opts["env"],
        opts["out"],
        actions,
        seed=int(opts.get("seed", 0)),
        width=int(opts.get("width", 480)),
        title=opts.get("title"),
    )
    print(f"wrote {opts['out']}")


if __name__ == "__main__":
    main()
