"""``kernels=portable``: set before torch loads (the rerun route too), recorded in meta.json with
the CPU; a native run rerun on another CPU model warns in one line."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from support import REPO, run_in_process

TINY = ["env=3x3", "arch=nn", "units=[16,16]", "max_iterations=100", "init_random_frames=64", "eval.every=100",
        "eval.episodes=2", "progress=false", "seed=3"]
RUN = "3x3-nn-16x16-seed3"


def _csvs(run_dir: Path) -> dict:
    root = run_dir / "scalars"
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*.csv"))
            if p.relative_to(root).parts[0] != "time"}


@pytest.mark.slow
def test_portable_kernels_are_set_before_torch_loads_on_both_routes_and_recorded(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MKL_CBWR", "ATEN_CPU_CAPABILITY")}
    import subprocess
    import sys

    def train(*words):
        return subprocess.run([sys.executable, "-m", "qdrl_torchrl.train", *words], cwd=REPO, env=env,
                              capture_output=True, text=True, timeout=600)

    first = train(*TINY, "kernels=portable", f"out_dir={tmp_path / 'a'}")
    assert first.returncode == 0, first.stderr
    meta = json.loads((tmp_path / "a" / RUN / "meta.json").read_text())
    assert meta["cpu"]["kernels"] == "portable" and meta["cpu"]["capability"] == "DEFAULT", meta["cpu"]
    assert meta["cpu"]["model"] and isinstance(meta["cpu"]["flags"], list)
    # the rerun route: the saved config says portable, and the rerun runs portable kernels too
    rerun = train("--config-path", str(tmp_path / "a" / RUN), "--config-name", "config", f"out_dir={tmp_path / 'b'}")
    assert rerun.returncode == 0, rerun.stderr
    assert json.loads((tmp_path / "b" / RUN / "meta.json").read_text())["cpu"]["kernels"] == "portable"
    assert _csvs(tmp_path / "b" / RUN) == _csvs(tmp_path / "a" / RUN)


def test_a_native_run_rerun_on_another_cpu_model_warns_in_one_line(tmp_path, monkeypatch, capfd):
    args = [*TINY, "max_iterations=1"]
    done = run_in_process("qdrl_torchrl.train", *args, f"out_dir={tmp_path / 'a'}", cwd=REPO, monkeypatch=monkeypatch,
                          capfd=capfd)
    assert done.returncode == 0, done.stderr
    meta_path = tmp_path / "a" / RUN / "meta.json"
    meta = json.loads(meta_path.read_text())
    assert meta["cpu"]["kernels"] == "native"
    same = run_in_process("qdrl_torchrl.train", "--config-path", str(tmp_path / "a" / RUN), "--config-name", "config",
                          f"out_dir={tmp_path / 'b'}", cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert same.returncode == 0 and "warning: this run was made" not in same.stderr
    meta_path.write_text(json.dumps({**meta, "cpu": {**meta["cpu"], "model": "Some Other CPU"}}))
    other = run_in_process("qdrl_torchrl.train", "--config-path", str(tmp_path / "a" / RUN), "--config-name",
                           "config", f"out_dir={tmp_path / 'c'}", cwd=REPO, monkeypatch=monkeypatch, capfd=capfd)
    assert other.returncode == 0, other.stderr
    [line] = [ln for ln in other.stderr.splitlines() if "warning: this run was made" in ln]
    assert "native kernels on Some Other CPU" in line and "kernels=portable" in line


def test_unknown_kernels_and_portable_without_its_variables_are_one_line(tmp_path, monkeypatch, capfd):
    bad = run_in_process("qdrl_torchrl.train", *TINY, "kernels=fast", f"out_dir={tmp_path}", cwd=REPO,
                         monkeypatch=monkeypatch, capfd=capfd)
    assert bad.returncode == 2 and bad.stderr.strip() == "error: kernels: expected one of native, portable; got 'fast'"
    from hydra import compose, initialize_config_dir

    from qdrl_torchrl.config import CONF_DIR, ConfigError
    from qdrl_torchrl.train import run

    monkeypatch.delenv("MKL_CBWR", raising=False)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("config", overrides=[*TINY, "kernels=portable", f"out_dir={tmp_path}"])
    with pytest.raises(ConfigError, match="kernels=portable, but this process runs native kernels"):
        run(cfg)  # a process whose torch loaded without them: never a run that says portable and is not
    assert not any(tmp_path.iterdir())
