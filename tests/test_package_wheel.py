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


OWN_CIRCUIT = """\
# a user's own ansatz, kept outside the package
name: my_ring_yz
encoding: y
features: qubit
variational: yz
entangler: ring
entangler_gate: cz
"""

CHECK_OWN_RUN = """\
import sys, torch
import qdrl_torchrl
from qdrl_torchrl.models.pennylane_backend import to_pennylane_qnode
run = qdrl_torchrl.load_run(sys.argv[1])
assert qdrl_torchrl.__file__.startswith(sys.argv[2]), qdrl_torchrl.__file__
assert run.circuit.name == "my_ring_yz" and run.circuit.n_layers == 3, run.circuit
x = torch.rand(4, 3, generator=torch.Generator().manual_seed(1)) * 2 - 1
qnode = to_pennylane_qnode(run.qnet)
reference = torch.stack([torch.as_tensor(qnode(xi.double().numpy()), dtype=torch.float64).reshape(-1) for xi in x])
assert torch.allclose(run.expectations(x).double(), reference, atol=1e-5), (run.expectations(x), reference)
print("ok", run.summary.iterations)
"""


def test_a_users_own_circuit_trains_from_the_wheel_and_loads_as_its_pennylane_circuit(wheel, tmp_path):
    pytest.importorskip("pennylane")
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    own = tmp_path / "home" / "my_circuits"
    (own / "circuit").mkdir(parents=True)
    (own / "circuit" / "my_ring_yz.yaml").write_text(OWN_CIRCUIT)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    proc = subprocess.run([sys.executable, "-m", "qdrl_torchrl.train", "--config-dir", str(own), "arch=pqc",
                           "circuit=my_ring_yz", "layers=3", "env=3x3", "seed=2", "max_iterations=100",
                           "init_random_frames=64", "progress=false", "out_dir=runs"],
                          capture_output=True, text=True, cwd=work, env=env)
    assert proc.returncode == 0, proc.stderr
    run_dir = work / "runs" / "3x3-my_ring_yz-L3-seed2"
    assert (run_dir / "summary.json").is_file(), proc.stdout
    check = subprocess.run([sys.executable, "-c", CHECK_OWN_RUN, str(run_dir), str(site)],
                           capture_output=True, text=True, cwd=work, env=env)
    assert check.returncode == 0, check.stderr
    assert check.stdout.split() == ["ok", "100"]
