"""Top-down pictures of the worlds, optionally with a trajectory of actions overlaid.

Command line (headless: pybullet's TinyRenderer in DIRECT mode, matplotlib's Agg backend)::

    python -m qdrl_torchrl.envs.render env=5x5 out=5x5.png
    python -m qdrl_torchrl.envs.render env=3x3 out=3x3.png actions=0,0,0,2,0,0,2,0,0
    python -m qdrl_torchrl.envs.render env=dynamic out=dyn.png seed=0 width=640

Options (``--help``; each as ``key=value`` or ``--key value``): ``env`` (world name, required),
``out`` (PNG path, required), ``actions`` (comma-separated 0/1/2, played from
``reset(seed=seed)``; the picture shows the last pose), ``seed`` (0), ``width`` (pixels, 480),
``title`` (default: world name, actions and return). :func:`write_animation` turns a list of
rendered frames into a GIF (``python -m qdrl_torchrl.evaluate ... out=episode.gif``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from qdrl_torchrl.cli import Parser, positive_int, seed_int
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


def write_animation(frames, out: str | Path, fps: float = 2.0) -> None:
    """Write ``frames`` (a list of (H, W, 3) uint8 images) to the animated GIF ``out``, looping."""
    from PIL import Image

    if not frames:
        raise ValueError("no frames to animate; expected at least one image")
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def _actions(text: str) -> list[int]:
    actions = [a.strip() for a in text.split(",") if a.strip()]
    bad = [a for a in actions if a not in ("0", "1", "2")]
    if bad:
        raise argparse.ArgumentTypeError(f"expected 0 (forward), 1 (right), 2 (left); got {', '.join(bad)}")
    return [int(a) for a in actions]


def parse_args(argv: list[str] | None = None):
    parser = Parser(prog="python -m qdrl_torchrl.envs.render",
                    description="Draw a Turtlebot world from above, optionally after a list of actions.")
    parser.add_argument("--env", required=True, choices=list(WORLDS), help="the world")
    parser.add_argument("--out", required=True, help="the PNG file to write")
    parser.add_argument("--actions", type=_actions, default=[],
                        help="comma-separated actions played from the reset: 0 forward, 1 right, 2 left")
    parser.add_argument("--seed", type=seed_int, default=0, help="seed of the reset, 0..2**32-1 (default 0)")
    parser.add_argument("--width", type=positive_int, default=480, help="image width in pixels (default 480)")
    parser.add_argument("--title", default=None, help="title (default: world, actions and return)")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    draw(args.env, args.out, args.actions, seed=args.seed, width=args.width, title=args.title)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
