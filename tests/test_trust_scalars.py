"""The scalar CSVs and meta.json stay one run's record: afresh without a checkpoint, checked on
resume, written again when deleted mid-run; broken files are one line (``qdrl_torchrl.rundir``)."""

from __future__ import annotations

import errno
import json
import os
import shutil
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from qdrl_torchrl import rundir
from qdrl_torchrl.config import CONF_DIR, ConfigError
from qdrl_torchrl.train import run

TINY = ["env=3x3", "+model=nn-16x16", "max_iterations=20", "init_random_frames=64", "eval.every=10",
        "log_every=10", "progress=false"]
RUN = "3x3-nn-16x16-seed3"


def tiny_cfg(out: Path, *overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=[*TINY, f"out_dir={out}", *overrides])


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    run(tiny_cfg(out, "seed=3"))
    return out / RUN


def csvs(run_dir: Path) -> dict[str, str]:
    root = run_dir / "scalars"
    return {p.relative_to(root).as_posix(): p.read_text() for p in sorted(root.rglob("*.csv"))
            if not p.relative_to(root).as_posix().startswith("time/")}


def copy_incomplete(finished: Path, tmp_path: Path) -> Path:
    run_dir = shutil.copytree(finished, tmp_path / "runs" / RUN)
    (run_dir / "summary.json").unlink()
    return run_dir


def test_a_restart_without_a_checkpoint_starts_the_csvs_afresh(finished, tmp_path, capsys):
    """A kill (or a full disk) before the first checkpoint, or a deleted checkpoint.pt: the rerun
    starts at iteration 0 and must not append to the old CSVs (``0,10,20,0,10,20``)."""
    run_dir = copy_incomplete(finished, tmp_path)
    (run_dir / "checkpoint.pt").unlink()
    capsys.readouterr()
    run(tiny_cfg(tmp_path / "runs", "seed=3"))
    assert "starting afresh (no checkpoint): removed the" in capsys.readouterr().out
    assert (run_dir / "scalars" / "eval" / "reward_mean.csv").read_text().count("\n") == 3  # 0, 10, 20
    assert csvs(run_dir) == csvs(finished)


@pytest.mark.parametrize("damage, problem", [
    ("drop_line", "scalars/eval/reward_mean.csv has 2 of the 3 lines logged up to it"),
    ("delete", "scalars/eval/reward_mean.csv was deleted"),
    ("edit", "scalars/eval/reward_mean.csv differs from what was logged up to it"),
    ("non_utf8", "scalars/eval/reward_mean.csv differs from what was logged up to it"),
])
def test_a_resume_refuses_csvs_that_lost_or_changed_lines(finished, tmp_path, damage, problem):
    run_dir = copy_incomplete(finished, tmp_path)
    csv = run_dir / "scalars" / "eval" / "reward_mean.csv"
    text = csv.read_bytes()
    meta_before = (run_dir / "meta.json").read_bytes()
    if damage == "drop_line":
        csv.write_bytes(b"".join(text.splitlines(keepends=True)[:-1]))
    elif damage == "delete":
        csv.unlink()
    elif damage == "edit":
        csv.write_bytes(text.replace(b"10,", b"11,", 1))
    else:
        csv.write_bytes(b"\xff\xfe" + text)
    with pytest.raises(ConfigError) as caught:
        run(tiny_cfg(tmp_path / "runs", "seed=3"))
    message = str(caught.value)
    assert message.startswith(f"cannot resume {run_dir} from its checkpoint at iteration 20: {problem}; ")
    assert message.endswith(f"restore the scalar files, or delete {run_dir} and rerun to train the run again "
                            "from the start") and "\n" not in message
    assert (run_dir / "meta.json").read_bytes() == meta_before  # refused before anything was written
    assert not (run_dir / "summary.json").exists()


def test_a_resume_drops_what_came_after_the_checkpoint_even_non_utf8_bytes(finished, tmp_path):
    run_dir = copy_incomplete(finished, tmp_path)
    csv = run_dir / "scalars" / "eval" / "reward_mean.csv"
    csv.write_bytes(csv.read_bytes() + b"30,\xff\xfe")  # logged after the checkpoint, cut by a kill
    (run_dir / "scalars" / "train" / "late.csv").write_text("25,1.0\n")  # first logged after it
    summary = run(tiny_cfg(tmp_path / "runs", "seed=3"))
    assert summary["complete"] and summary["iterations"] == 20
    assert csvs(run_dir) == csvs(finished)
    assert [r["iteration"] for r in json.loads((run_dir / "meta.json").read_text())["resumes"]] == [20]


def test_a_csv_deleted_while_the_run_writes_it_is_written_again_in_full(tmp_path, capsys):
    from qdrl_torchrl.rundir import ScalarLogger

    logger = ScalarLogger(tmp_path, fresh=True)
    for step in (0, 10, 20):
        logger.log_scalar("eval/reward_mean", step / 10, step=step)
    csv = tmp_path / "scalars" / "eval" / "reward_mean.csv"
    assert csv.read_text() == "0,0.0\n10,1.0\n20,2.0\n"  # TorchRL's CSVLogger format
    csv.unlink()
    logger.log_scalar("eval/reward_mean", 3, step=30)
    assert csv.read_text() == "0,0.0\n10,1.0\n20,2.0\n30,3.0\n"
    assert f"warning: {csv} was deleted while the run was writing it; written again in full" in capsys.readouterr().err
    csv.write_text("0,0.0\n")  # cut
    assert rundir.RunDir(tmp_path).scalar_record()["eval/reward_mean.csv"]["lines"] == 4  # a checkpoint sees it whole
    logger.close()


def test_a_full_disk_while_writing_a_csv_line_is_one_line(tmp_path, monkeypatch):
    from qdrl_torchrl.rundir import ScalarLogger

    logger = ScalarLogger(tmp_path, fresh=True)
    logger.log_scalar("train/loss", 0.5, step=10)

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(rundir.RunFileError) as caught:
        logger.log_scalar("train/loss", 0.25, step=20)
    assert str(caught.value) == (f"no space left on {tmp_path} while writing scalars/train/loss.csv; free some space "
                                 "and rerun the same command to resume from the last checkpoint")
    monkeypatch.undo()
    logger.close()


def test_a_full_disk_says_the_previous_file_is_kept_only_when_there_was_one(tmp_path, monkeypatch):
    def fsync(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    rundir.write_json(tmp_path / "summary.json", {"complete": False})
    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(rundir.RunFileError, match=r"while writing summary.json \(the previous one is kept\)"):
        rundir.write_json(tmp_path / "summary.json", {"complete": True})
    with pytest.raises(rundir.RunFileError, match=r"while writing meta.json \(nothing was written\)"):
        rundir.write_json(tmp_path / "meta.json", {})


@pytest.mark.parametrize("resumes", ["ab", 5])
def test_resumes_of_the_wrong_type_is_one_line_and_meta_is_not_rewritten(tmp_path, resumes):
    (tmp_path / "meta.json").write_text(json.dumps({"seed": 3, "resumes": resumes}))
    before = (tmp_path / "meta.json").read_bytes()
    with pytest.raises(rundir.RunFileError) as caught:
        rundir.record_resume(tmp_path, 100, command="python -m qdrl_torchrl.train seed=3")
    assert str(caught.value).startswith(f"{tmp_path / 'meta.json'}: resumes = {resumes!r}; expected a list of "
                                        "mappings; fix that key, or delete meta.json")
    assert (tmp_path / "meta.json").read_bytes() == before


@pytest.mark.parametrize("what", [".lock", "meta.json"])
def test_lock_or_meta_replaced_by_a_directory_is_one_line(tmp_path, what):
    run_dir = tmp_path / "runs" / RUN
    (run_dir / what).mkdir(parents=True)
    with pytest.raises(ConfigError) as caught:
        run(tiny_cfg(tmp_path / "runs", "seed=3"))
    assert str(caught.value).startswith(f"{run_dir / what} is a directory") and "remove it" in str(caught.value)


def test_a_corrupt_config_yaml_in_the_run_dir_is_one_line(finished, tmp_path):
    run_dir = copy_incomplete(finished, tmp_path)
    (run_dir / "config.yaml").write_bytes(b"seed: 3\nenv: {name: 3x3\n")
    with pytest.raises(ConfigError) as caught:
        run(tiny_cfg(tmp_path / "runs", "seed=3"))
    assert str(caught.value).startswith(f"{run_dir / 'config.yaml'} is not valid YAML")


CONFIG_TEXTS = {
    "kept run": None,  # a config.yaml from docs/results, as a run writes it
    "yaml 1.1 edge cases": "lr: 1e-3\nmomentum: 5e-1\nbig: .inf\ndate: 2024-01-01\nflag: yes\n"
                           "none: null\nlist: [1, 2.5, x]\nnested: {a: {b: 1_000}}\n",
    "interpolation": "a: 2\nb: ${a}\nc: {d: '${b}'}\n",
    "non-string key": "1: one\n2.5: two\n",
    "empty": "",
}


@pytest.mark.parametrize("what", CONFIG_TEXTS)
def test_the_config_reader_gives_what_omegaconf_gives(tmp_path, what):
    """``_config_dict`` parses with libyaml and skips OmegaConf for plain files (the analysis
    reads hundreds): the result must be OmegaConf's, value and type, for every kind of file."""
    from omegaconf import OmegaConf

    text = CONFIG_TEXTS[what]
    if text is None:
        [path, *_] = sorted((Path(__file__).parents[1] / "docs" / "results").rglob("config.yaml"))
        text = path.read_text()
    path = tmp_path / "config.yaml"
    path.write_text(text)
    expected = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    got = rundir._config_dict(path)
    assert repr(got) == repr(expected)


def test_the_config_reader_refuses_a_repeated_key_as_omegaconf_does(tmp_path):
    path = tmp_path / "config.yaml"
    path.write_text("seed: 3\nseed: 4\n")
    with pytest.raises(rundir.RunFileError) as caught:
        rundir._config_dict(path)
    assert str(caught.value).startswith(f"{path} is not valid YAML (found duplicate key seed at line 2)")


def test_a_corrupt_config_yaml_in_a_sibling_run_dir_is_skipped_with_a_warning(tmp_path, capsys):
    sibling = tmp_path / "runs" / "3x3-nn-16x16-seed9"
    sibling.mkdir(parents=True)
    (sibling / "config.yaml").write_bytes(b"\xff\xfe: [")
    summary = run(tiny_cfg(tmp_path / "runs"))  # unseeded: looks at the runs of this config
    assert summary["complete"]
    err = capsys.readouterr().err
    assert f"warning: skipped {sibling} when looking for runs of this config: {sibling / 'config.yaml'} is not" in err
