"""The training command's input, checked in-process (``train.main`` with its argv): nonsense is
refused with one line before anything is written, paths stay inside ``out_dir``, circuits come
from the user's own directories, a saved config reruns without Hydra's ``outputs/``, and
``arch=pqc1`` trains exactly as ``arch=pqc circuit=pqc1``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from support import REPO

TINY = ["max_iterations=100", "init_random_frames=100", "eval.every=25", "log_every=25", "progress=false", "seed=0"]


def train(monkeypatch, capsys, cwd: Path, *args: str) -> tuple[int, str, str]:
    """``python -m qdrl_torchrl.train args...`` in this process: (exit status, stdout, stderr)."""
    from qdrl_torchrl import train as entry

    monkeypatch.chdir(cwd)
    # TorchRL's log handler keeps the stream of the test that imported it: leave its format alone
    monkeypatch.setattr(entry, "quiet_torchrl", lambda: None)
    monkeypatch.setattr(sys, "argv", ["qdrl_torchrl.train", *args])
    capsys.readouterr()
    try:
        entry.main()
        status = 0
    except SystemExit as exc:
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err


def circuit_dir(tmp_path: Path) -> Path:
    """A directory of the user's own with circuits: a good one and two broken ones."""
    own = tmp_path / "my_circuits"
    (own / "circuit").mkdir(parents=True)
    (own / "circuit" / "mine.yaml").write_text("name: mine\nencoding: y\nvariational: yz\nentangler: chain\n")
    (own / "circuit" / "typo.yaml").write_text("name: typo\n# a comment\nencodng: y\n")
    (own / "circuit" / "broken.yaml").write_text("name: broken\nencoding: [y, x\nvariational: yz\n")
    return own


LONG = "x" * 300
REFUSED = [
    (["env=gym", "env.gym_id=CartPole-v1", "env.name=../../escaped"], "env.name='../../escaped' is not allowed"),
    (["env=gym", "env.gym_id=CartPole-v1", "env.name=a/b"], "env.name='a/b' is not allowed"),
    (["env=gym", "env.gym_id=CartPole-v1", 'env.name="c[a]"'], "env.name='c[a]' is not allowed"),
    (["arch=nn", "algo.lr.nn=-1"], "algo.lr.nn=-1.0 is not allowed; expected a finite number > 0"),
    (["arch=nn", "algo.lr.nn=nan"], "algo.lr.nn=nan is not allowed"),
    (["algo.gamma=nan"], "algo.gamma=nan is not allowed; expected a number in (0, 1]"),
    (["algo.gamma=2"], "algo.gamma=2.0 is not allowed"),
    (["algo.eps.factor=1.5", "algo.eps.min=2"], "algo.eps.min=2.0 is not allowed; expected a number in [0, 1]"),
    (["algo.eps.start=-1"], "algo.eps.start=-1.0 is not allowed; expected a number in [0, 1]"),
    (["algo.buffer_size=10"], "algo.buffer_size=10 is not allowed; expected at least algo.batch_size=64"),
    (["arch=pqc", "circuit.n_qubits=0"], "n_qubits: expected an int >= 1; got 0"),
    (["arch=pqc", "circuit.n_qubits=-3"], "n_qubits: expected an int >= 1; got -3"),
    (["arch=pqc1", "circuit.n_qubits=-3"], "n_qubits: expected an int >= 1; got -3"),
    (["hydra.launcher.n_jobs=1"], "add hydra/launcher=local"),
    (["-m", "seed=0,1", "hydra.launcher.n_jobs=1"], "add hydra/launcher=local"),
    ([f"out_dir=OUT/{LONG}"], "expected folder names of at most 255 bytes (one has 300: the OS refuses it, ENAMETOOLONG)"),
    (["out_dir=OUT/é"], """quote the value: 'out_dir="OUT/é"'"""),
    (["out_dir=OUT/my", "runs"], "'runs' is not key=value; a value with spaces needs quotes: 'out_dir=OUT/my runs'"),
    (["arch.readout=[[0,1],[2]]"], "readout: expected 3 qubit lists (one per action); got 2"),
    (["--config-dir", "OWN", "arch=pqc", "circuit=typo"],
     "OWN/circuit/typo.yaml:3: unknown key 'encodng' in a circuit file; did you mean 'encoding'?"),
    (["--config-dir", "OWN", "arch=pqc", "circuit=broken"], "OWN/circuit/broken.yaml:3: not valid YAML"),
    (["arch=pqc", "circuit=mine"], "unknown circuit 'mine'"),  # not in the package: say where yours go
    (["-m", "seed=0,1", "--cfg", "job"], "--cfg and --multirun together; expected at most one of --cfg, --info,"),
    (["--run", "--info"], "--info and --run together"),
]


@pytest.mark.parametrize("args,message", REFUSED)
def test_refused_with_one_line_before_anything_is_written(tmp_path, monkeypatch, capsys, args, message):
    out, own = tmp_path / "runs", circuit_dir(tmp_path)
    args = [a.replace("OUT", str(out)).replace("OWN", str(own)) for a in args]
    message = message.replace("OUT", str(out)).replace("OWN", str(own))
    if not any(a.startswith("out_dir=") for a in args):
        args.append(f"out_dir={out}")
    status, stdout, stderr = train(monkeypatch, capsys, tmp_path, *args)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert status == 2, stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert message in lines[0], lines[0]
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["my_circuits"]


def test_unknown_circuit_says_where_your_own_go(tmp_path, monkeypatch, capsys):
    _, _, stderr = train(monkeypatch, capsys, tmp_path, "arch=pqc", "circuit=mine", f"out_dir={tmp_path / 'r'}")
    assert "or a file of your own: --config-dir DIR with DIR/circuit/mine.yaml" in stderr


def test_a_circuit_of_your_own_from_your_own_directory(tmp_path, monkeypatch, capsys):
    """--config-dir DIR and hydra.searchpath=[file://DIR] both find DIR/circuit/mine.yaml (the
    package's configs stay where they are: this works the same from a wheel); the run trains."""
    from qdrl_torchrl.command_line import check_command_line
    from qdrl_torchrl.config import to_config
    from qdrl_torchrl.plan import make_plan

    own = circuit_dir(tmp_path)
    for where in (["--config-dir", str(own)], [f"--config-dir={own}"], [f"hydra.searchpath=[file://{own}]"]):
        cfg = check_command_line([*where, "arch=pqc", "circuit=mine", "layers=2"])
        plan = make_plan(to_config(cfg))
        assert (plan.arch, plan.size, plan.circuit.encoding_axes[0]) == ("mine", "L2", "y"), where
        assert plan.circuit.entangler == (("cz", 0, 1), ("cz", 1, 2))
    assert check_command_line(["-m", f"hydra.searchpath=[file://{own}]", "arch=pqc", "circuit=mine,hea"]) is None
    out = tmp_path / "runs"
    status, stdout, stderr = train(monkeypatch, capsys, tmp_path, "--config-dir", str(own), "arch=pqc",
                                   "circuit=mine", "layers=2", "max_iterations=20", "init_random_frames=64",
                                   "progress=false", "seed=0", f"out_dir={out}")
    assert status == 0, stderr
    assert (out / "3x3-mine-L2-seed0" / "summary.json").is_file()


def test_help_into_a_closed_pipe_is_no_error(tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "qdrl_torchrl.train", "--help"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before a byte is written (``| head`` that has read enough)
    stderr = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 0, stderr
    assert "BrokenPipeError" not in stderr and "Traceback" not in stderr, stderr


def scalars(run_dir: Path, up_to: int | None = None) -> dict[str, list[str]]:
    """Every scalar CSV but time/* (wall-clock), line by line (rows up to step ``up_to``)."""
    out = {}
    for path in sorted((run_dir / "scalars").rglob("*.csv")):
        name = path.relative_to(run_dir / "scalars").as_posix()
        if not name.startswith("time/"):
            lines = path.read_text().splitlines()
            out[name] = [ln for ln in lines if up_to is None or int(ln.split(",")[0]) <= up_to]
    return out


@pytest.mark.slow
def test_arch_pqc1_and_arch_pqc_circuit_pqc1_give_the_same_csvs(tmp_path, monkeypatch, capsys):
    runs = {}
    for name, arch in (("alias", ["arch=pqc1"]), ("explicit", ["arch=pqc", "circuit=pqc1"])):
        out = tmp_path / name
        status, _, stderr = train(monkeypatch, capsys, tmp_path, "env=3x3", *arch, "layers=4", *TINY, f"out_dir={out}")
        assert status == 0, stderr
        (run_dir,) = out.iterdir()
        assert run_dir.name == "3x3-pqc1-L4-seed0"  # the same run name (and label, summary arch)
        runs[name] = run_dir
    alias, explicit = scalars(runs["alias"]), scalars(runs["explicit"])
    assert sorted(alias) == sorted(explicit) and "eval/reward_mean" + ".csv" in alias
    assert alias == explicit
    import json

    summaries = [json.loads((d / "summary.json").read_text()) for d in runs.values()]
    assert summaries[0]["arch"] == summaries[1]["arch"] == "pqc1"


KEPT = REPO / "docs" / "results" / "repro_3x3" / "3x3-pqc3-L24-seed0"


@pytest.mark.slow
@pytest.mark.skipif(not KEPT.is_dir(), reason="docs/results is in the source checkout only")
def test_a_kept_run_of_the_old_layout_reruns_from_its_config_without_hydra_outputs(tmp_path, monkeypatch, capsys):
    """docs/results' PQC-3 run (arch.name: pqc3, circuit: null) reruns from its config.yaml: the
    first 100 iterations' CSVs (outside time/*) are the kept ones byte for byte (test_run_plan.py
    reruns kept logs for 1000), and nothing but
    out_dir is written in the working directory (no outputs/<date>/)."""
    out = tmp_path / "rerun"
    status, _, stderr = train(monkeypatch, capsys, tmp_path, "--config-path", str(KEPT), "--config-name", "config",
                              f"out_dir={out}", "max_iterations=100", "progress=false")
    assert status == 0, stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rerun"]
    (run_dir,) = out.iterdir()
    assert run_dir.name == KEPT.name
    rerun, kept = scalars(run_dir), scalars(KEPT, up_to=100)
    assert set(kept) <= set(rerun) and len(kept["eval/reward_mean.csv"]) == 2  # iterations 0 and 100
    # train/loss is a float64 mean of float32 losses: the kept logs' CPU moved its last float32
    # digit (the BLAS's summation order), nothing else (as in test_run_plan.py)
    want = [ln.split(",") for ln in kept.pop("train/loss.csv")]
    got = [ln.split(",") for ln in rerun.pop("train/loss.csv")]
    assert [step for step, _ in got] == [step for step, _ in want]
    assert [float(v) for _, v in got] == pytest.approx([float(v) for _, v in want], rel=1e-6)
    for name, lines in kept.items():  # (scalars added since are new files: not compared)
        assert rerun[name] == lines, name
