"""The wheel is a complete package: configs and the robot's URDF inside, usable from any directory."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
SOURCES = ("pyproject.toml", "setup.py", "README.md", "LICENSE", "qdrl_torchrl", "conf")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built from a copy of the sources (the checkout stays free of build output)."""
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        copy = shutil.copytree if (REPO / name).is_dir() else shutil.copy2
        copy(REPO / name, src / name, **({"ignore": shutil.ignore_patterns("__pycache__")}
                                         if (REPO / name).is_dir() else {}))
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                           "--no-build-isolation", "-v", "-w", str(out)],
                          capture_output=True, text=True, cwd=src)
    assert proc.returncode == 0, proc.stderr
    log = (proc.stdout + proc.stderr).lower()
    assert "deprecat" not in log and "backendwarning" not in log, log  # e.g. setuptools' license box
    (whl,) = out.glob("qdrl_torchrl-*.whl")
    return whl


def test_wheel_holds_every_config_and_the_urdf(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"qdrl_torchrl/conf/{p.relative_to(REPO / 'conf').as_posix()}"
                for p in (REPO / "conf").rglob("*.yaml")}
    assert "qdrl_torchrl/conf/config.yaml" in expected
    assert expected <= names, sorted(expected - names)
    assert "qdrl_torchrl/envs/turtlebot.urdf" in names
    assert not [n for n in names if n.startswith(("tests/", "conf/", "benchmarks/"))]


def test_train_composes_from_the_unpacked_wheel_in_another_directory(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    where = subprocess.run(
        [sys.executable, "-c", "import qdrl_torchrl, qdrl_torchrl.resources as r; "
                               "print(qdrl_torchrl.__file__); print(r.CONF_DIR)"],
        capture_output=True, text=True, cwd=work, env=env)
    assert where.returncode == 0, where.stderr
    assert where.stdout.split() == [str(site / "qdrl_torchrl" / "__init__.py"), str(site / "qdrl_torchrl" / "conf")]
    proc = subprocess.run([sys.executable, "-m", "qdrl_torchrl.train", "arch=nn", "env=3x3", "--cfg", "job"],
                          capture_output=True, text=True, cwd=work, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "name: nn" in proc.stdout and "name: 3x3" in proc.stdout
    assert not list(work.iterdir())  # composing writes nothing
