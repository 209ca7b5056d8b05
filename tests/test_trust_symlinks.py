"""Nothing is written or deleted through a symbolic link inside a run dir: a run dir with one is
refused in one line that names it, and what the link points to is left as it was."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from support import REPO, build_once, run_in_process

TINY = ["env=3x3", "arch=nn", "units=[16,16]", "max_iterations=100", "init_random_frames=64", "eval.every=100",
        "eval.episodes=2", "checkpoint_every=50", "progress=false", "seed=3"]
RUN = "3x3-nn-16x16-seed3"


@pytest.fixture(scope="module")
def trained(shared_dir) -> Path:
    def build(out: Path) -> None:
        from hydra import compose, initialize_config_dir

        from qdrl_torchrl.config import CONF_DIR
        from qdrl_torchrl.train import run

        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            run(compose("config", overrides=[*TINY, f"out_dir={out}"]))

    return build_once(shared_dir, "symlinks-run", build) / RUN


@pytest.mark.parametrize("part", [".lock", "curve.png", "scalars", "scalars/eval"])
def test_a_run_dir_with_a_symlinked_part_is_refused_and_its_target_left_alone(trained, tmp_path, monkeypatch, capfd,
                                                                             part):
    out = tmp_path / "runs"
    run_dir = out / RUN
    shutil.copytree(trained, run_dir)
    # a run stopped before its first checkpoint: the rerun would start afresh, deleting its CSVs
    for name in ("summary.json", "checkpoint.pt"):
        (run_dir / name).unlink()
    outside = tmp_path / "outside"
    if (trained / part).is_dir():
        shutil.copytree(trained / part, outside)
        shutil.rmtree(run_dir / part)
    else:
        outside.write_bytes(b"someone else's file\n")
        (run_dir / part).unlink(missing_ok=True)
    (run_dir / part).symlink_to(outside, target_is_directory=outside.is_dir())
    before = {p: p.read_bytes() for p in ([outside] if outside.is_file() else outside.rglob("*.csv"))}
    assert before
    done = run_in_process("qdrl_torchrl.train", *TINY, f"out_dir={out}", cwd=REPO, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert done.returncode == 2, done.stdout + done.stderr
    [line] = done.stderr.strip().splitlines()
    assert line.startswith(f"error: {run_dir / part} is a symbolic link (to {outside})"), line
    assert {p: p.read_bytes() for p in before} == before and all(p.exists() for p in before)


def test_the_run_lock_is_never_opened_through_a_link(tmp_path):
    from qdrl_torchrl.config import ConfigError
    from qdrl_torchrl.training.run_dir import RunLock

    target = tmp_path / "target"
    target.write_text("kept\n")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / ".lock").symlink_to(target)
    with pytest.raises(ConfigError, match="is a symbolic link"):
        with RunLock(tmp_path / "run"):
            pass
    assert target.read_text() == "kept\n"


def test_the_curve_is_never_drawn_through_a_link(trained, tmp_path):
    from qdrl_torchrl.analysis.run_curve import save_run_curve

    run_dir = tmp_path / RUN
    shutil.copytree(trained, run_dir)
    target = tmp_path / "target.png"
    target.write_bytes(b"kept")
    (run_dir / "curve.png").unlink()
    (run_dir / "curve.png").symlink_to(target)
    with pytest.raises(ValueError, match="is a symbolic link"):
        save_run_curve(run_dir)
    assert target.read_bytes() == b"kept"
