"""The run directory, defined once: its layout, its typed files, the one CSV reader and writer.

Layout (stable; the analysis reads it)::

    <out_dir>/<env>-<arch>-<size>-seed<seed>/
        config.yaml      resolved config (seed included)
        meta.json        :class:`Meta`: seed, command as typed, versions, code version, eval mode, resumes
        scalars/...csv   one headerless ``step,value`` file per scalar (:class:`ScalarLogger`, a
                         TorchRL ``CSVLogger``; read by :func:`read_scalars`)
        checkpoint.pt    latest checkpoint (resume point; ``training/checkpoint.py``)
        summary.json     :class:`Summary`, written last and atomically: its presence means "complete"
        curve.png        the learning curve, drawn once the run is complete (``analysis/run_curve.py``)
        .lock            held (``fcntl.flock``) by the process training in the directory

:class:`RunDir` is the one way into a run directory: every path above, and the readers and
writers of its files, are its properties and methods; nothing outside this module joins a run
directory's path by hand (``tests/test_run_dir_paths.py`` fails on one). Training (``train.py``,
``training/``), ``evaluate.py``, ``load_run`` (``trained.py``) and the analysis
(``analysis/loading.py``) all go through it. (The module-level ``add_to_meta``,
``record_resume``, ``truncate_scalars``, ``remove_empty_dirs`` and ``CHECKPOINT`` are RunDir's
implementation, still imported by the training loop until its rewrite, issue #34.)

* :class:`Meta` and :class:`Summary` check every field on read (a wrong type is one
  :class:`RunFileError` line naming the file and the key); :class:`RunConfig` is what the
  analysis reads of ``config.yaml``, after :func:`migrate` (the one place that knows old layouts).
* :func:`read_scalars` is the one CSV reader: a cut-short last line (a kill) is dropped with a
  warning, a malformed line too, and a step that appears twice is refused (one line): a run logs
  each step once, so a repeated step means a file appended to by a restart, or edited.
* :class:`ScalarLogger` writes the CSVs (TorchRL's format, byte for byte). A restart without a
  checkpoint starts them afresh; a resume first checks them against what the checkpoint recorded
  (:meth:`RunDir.scalar_record`, :func:`truncate_scalars`); a file deleted or cut while the run writes it
  is written again in full from the logger's own record; a full disk is one line.
* Every file is created with the mode the user's umask gives (0644 under umask 0022).
"""

from __future__ import annotations

import errno
import functools
import hashlib
import io
import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import warnings
import weakref
from collections import defaultdict
from dataclasses import dataclass, field, fields
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

from qdrl_torchrl import kernels
from qdrl_torchrl.config import ConfigError

CONFIG = "config.yaml"
META = "meta.json"
SUMMARY = "summary.json"
#: What every finished run's summary.json holds besides ``complete: true`` (a summary without
#: one of them, ``{}`` say, is not a finished run's).
SUMMARY_REQUIRED = ("complete", "solved", "iterations", "max_iterations", "best_eval_reward")
CHECKPOINT = "checkpoint.pt"
CURVE = "curve.png"
LOCK = ".lock"
SCALARS = "scalars"
#: Every name a run directory's own files and folders have (tests/test_run_dir_paths.py: no
#: module but this one spells them as a path).
NAMES = (CONFIG, META, SUMMARY, CHECKPOINT, CURVE, LOCK, SCALARS)
#: A directory holding one of these is a run directory.
RUN_MARKERS = (META, SUMMARY, CONFIG)
#: Config keys that do not change what a run computes: a resumed run may differ in them.
VOLATILE_KEYS = ("progress", "out_dir", "run_dir", "torch_threads")

VERSIONED_PACKAGES = ("torch", "torchrl", "tensordict", "gymnasium", "pybullet", "numpy",
                      "hydra-core", "omegaconf", "pennylane", "qdrl_torchrl")


class RunFileError(ConfigError):
    """A run directory's file that cannot be read as what it claims to be, or cannot be written."""


class ScalarsError(RunFileError):
    """A scalar CSV that cannot be read as one run's log (a step logged twice)."""


class ScalarsWarning(UserWarning):
    """A scalar file held a line that is not a complete ``step,value`` pair."""


def run_name(env: str, arch: str, size: str, seed) -> str:
    return f"{env}-{arch}-{size}-seed{seed}"


# ----------------------------------------------------------------------------- writing files


def umask_mode() -> int:
    """The mode a new file gets under the process's umask (``mkstemp`` would give 0600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _no_space(exc: BaseException) -> bool:
    return isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT)


def write_atomic(path: Path, data: str | bytes | memoryview) -> None:
    """Write ``data`` (text, or bytes such as a checkpoint) to ``path`` so that readers see the
    old file or the whole new one: a crash or a full disk mid-write keeps the old one."""
    path = Path(path)
    existed = path.is_file()
    try:
        if path.is_dir():
            raise IsADirectoryError(errno.EISDIR, "Is a directory")
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _write_error(path, exc, existed) from None
    try:
        os.fchmod(fd, umask_mode())
        with os.fdopen(fd, "w" if isinstance(data, str) else "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise _write_error(path, exc, existed) from None
        raise


def _write_error(path: Path, exc: OSError, existed: bool) -> RunFileError:
    if _no_space(exc):
        kept = "the previous one is kept" if existed else "nothing was written"
        return RunFileError(f"no space left on {path.parent} while writing {path.name} ({kept}); free some "
                            "space and rerun the same command to resume")
    if isinstance(exc, IsADirectoryError) or path.is_dir():
        return RunFileError(f"{path} is a directory, not a file; expected a file there: remove it "
                            "and rerun")
    return RunFileError(f"cannot write {path} ({exc.strerror or exc}); expected a writable run directory")


def write_json(path: Path, obj: dict) -> None:
    write_atomic(path, json.dumps(obj, indent=2, sort_keys=True) + "\n")


# ----------------------------------------------------------------------------- reading files


def _is_file(path: Path) -> bool:
    """Whether ``path`` is a file; False if absent; ``RunFileError`` if something else is there."""
    path = Path(path)
    if path.is_file():
        return True
    if path.exists() or path.is_symlink():
        what = "a directory" if path.is_dir() else "not a regular file"
        raise RunFileError(f"{path} is {what}; expected a file there (or none): remove it and rerun")
    return False


def read_json_object(path: Path, fix: str) -> dict:
    """The JSON object in ``path``, or a one-line ``RunFileError`` that ends with ``fix``."""
    path = Path(path)
    try:
        obj = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise RunFileError(f"{path} is not UTF-8 text; {fix}") from None
    except json.JSONDecodeError as exc:
        raise RunFileError(f"{path} is not valid JSON ({exc.msg} at line {exc.lineno}); {fix}") from None
    except IsADirectoryError:
        raise RunFileError(f"{path} is a directory, not a file; {fix}") from None
    except OSError as exc:
        raise RunFileError(f"cannot read {path} ({exc.strerror}); {fix}") from None
    if not isinstance(obj, dict):
        raise RunFileError(f"{path} holds a JSON {type(obj).__name__}, not an object; {fix}")
    return obj


#: What to do about a config.yaml that does not read (the end of each such RunFileError line).
_CONFIG_FIX = "expected the config.yaml a run writes at its start (restore it, or delete the run directory)"


@functools.lru_cache(maxsize=None)
def _yaml_loader():
    """OmegaConf's YAML loader (its implicit float and no-timestamp resolvers, its refusal of a
    repeated key) on libyaml's C parser where PyYAML has it: the analysis reads hundreds of
    config.yaml files, and the pure-Python parser was most of its time."""
    import yaml
    from omegaconf._utils import get_yaml_loader

    omegaconf_loader = get_yaml_loader()
    if not getattr(yaml, "__with_libyaml__", False):
        return omegaconf_loader
    from yaml.cyaml import CParser

    class _Loader(CParser, omegaconf_loader):
        def __init__(self, stream):
            CParser.__init__(self, stream)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)

    return _Loader


def _parse_config(path: Path) -> tuple[Any, str]:
    """A run's ``config.yaml`` parsed as ``OmegaConf.load`` parses it (the object, and the text
    it came from), or one ``RunFileError`` line."""
    import yaml

    try:
        if not _is_file(path):
            raise RunFileError(f"{path} does not exist; {_CONFIG_FIX}")
        text = Path(path).read_text(encoding="utf-8")
        return yaml.load(text, Loader=_yaml_loader()), text
    except RunFileError:
        raise
    except UnicodeDecodeError:
        raise RunFileError(f"{path} is not UTF-8 text; {_CONFIG_FIX}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise RunFileError(f"{path} is not valid YAML ({problem}{where}); {_CONFIG_FIX}") from None
    except OSError as exc:
        raise RunFileError(f"cannot read {path} ({exc.strerror}); {_CONFIG_FIX}") from None


def _as_config(obj: Any, path: Path):
    from omegaconf import DictConfig, OmegaConf

    try:
        cfg = OmegaConf.create() if obj is None else OmegaConf.create(obj)
    except Exception as exc:  # OmegaConf's own errors (interpolations, keys)
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise RunFileError(f"{path} does not load as a config ({first}); {_CONFIG_FIX}") from None
    if not isinstance(cfg, DictConfig):
        raise RunFileError(f"{path} holds a YAML {type(cfg).__name__}, not a mapping; {_CONFIG_FIX}")
    return cfg


def read_config(path: Path):
    """A run's ``config.yaml`` as an OmegaConf ``DictConfig``, or one ``RunFileError`` line."""
    path = Path(path)
    return _as_config(_parse_config(path)[0], path)


def _plain(obj: Any) -> bool:
    """Whether ``obj`` is a tree of string-keyed mappings, lists and scalars: what OmegaConf's
    ``to_container`` gives back unchanged (when no string holds an interpolation)."""
    if isinstance(obj, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in obj.items())
    if isinstance(obj, list):
        return all(_plain(v) for v in obj)
    return obj is None or isinstance(obj, (str, int, float))


def _config_dict(path: Path) -> dict:
    """A run's ``config.yaml`` as plain containers, interpolations resolved (what
    ``OmegaConf.to_container(read_config(path), resolve=True)`` gives), or one ``RunFileError``."""
    from omegaconf import OmegaConf

    path = Path(path)
    obj, text = _parse_config(path)
    if isinstance(obj, dict) and "${" not in text and _plain(obj):
        return obj  # the files runs write: nothing for OmegaConf to create or resolve
    try:
        return OmegaConf.to_container(_as_config(obj, path), resolve=True)
    except RunFileError:
        raise
    except Exception as exc:  # an interpolation that does not resolve
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise RunFileError(f"{path} does not resolve ({first}); expected the config.yaml a run writes") from None


# ----------------------------------------------------------------------------- typed files


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


KINDS = {  # kind -> (test, what is expected); None is always allowed (every field is optional)
    "str": (lambda x: isinstance(x, str), "a string"),
    "int": (_is_int, "an integer"),
    "number": (_is_number, "a number"),
    "bool": (lambda x: isinstance(x, bool), "true or false"),
    "units": (lambda x: isinstance(x, list) and bool(x) and all(_is_int(u) for u in x), "a list of integers"),
    "dict": (lambda x: isinstance(x, dict), "a mapping"),
    "dicts": (lambda x: isinstance(x, list) and all(isinstance(d, dict) for d in x), "a list of mappings"),
}


def _kind(kind: str) -> dict:
    return {"kind": kind}


def _typed(cls, data: dict, path: Path, fix: str = ""):
    """``cls`` (a dataclass whose fields carry a ``kind``) from ``data``, every field checked;
    keys it does not know are kept in ``extra``."""
    known = {f.name: f for f in fields(cls) if f.name not in ("extra", "present")}
    for name, f in known.items():
        value = data.get(name)
        test, expected = KINDS[f.metadata["kind"]]
        if value is not None and not test(value):
            raise RunFileError(f"{path}: {name} = {value!r}; expected {expected}{fix}")
    return cls(**{k: data.get(k) for k in known}, extra={k: v for k, v in data.items() if k not in known},
               present=frozenset(data))


def _as_dict(obj) -> dict:
    out = {f.name: getattr(obj, f.name) for f in fields(obj) if f.name not in ("extra", "present")}
    return {**obj.extra, **{k: v for k, v in out.items() if v is not None or k in obj.present}}


@dataclass
class Meta:
    """``meta.json``: written at a run's start, ``params`` added once the network is built, one
    ``resumes`` entry per resume."""

    seed: int | None = field(default=None, metadata=_kind("int"))
    run_name: str | None = field(default=None, metadata=_kind("str"))
    started: str | None = field(default=None, metadata=_kind("str"))
    command: str | None = field(default=None, metadata=_kind("str"))
    host: str | None = field(default=None, metadata=_kind("str"))
    versions: dict | None = field(default=None, metadata=_kind("dict"))
    code: dict | None = field(default=None, metadata=_kind("dict"))
    eval_mode: str | None = field(default=None, metadata=_kind("str"))
    params: int | None = field(default=None, metadata=_kind("int"))
    resumes: list | None = field(default=None, metadata=_kind("dicts"))
    extra: dict = field(default_factory=dict)
    present: frozenset = field(default=frozenset(), repr=False, compare=False)

    FIX = "; fix that key, or delete meta.json and rerun the run's command to write it again"  # noqa: RUF012

    @classmethod
    def from_dict(cls, data: dict, path: Path = Path(META)) -> Meta:
        return _typed(cls, data, path, cls.FIX)

    @classmethod
    def read(cls, path: Path, fix: bool = True) -> Meta | None:
        """``meta.json`` at ``path`` (None if there is none), or one line naming the file and key
        (with ``fix``: and what to do, for a training command)."""
        path = Path(path)
        if not _is_file(path):
            return None
        data = read_json_object(path, fix="expected the JSON object a run writes at its start" + (
            f": delete {path} and rerun to write it again" if fix else ""))
        return _typed(cls, data, path, cls.FIX if fix else "")

    def to_dict(self) -> dict:
        return _as_dict(self)

    def commits(self) -> tuple:
        """The distinct git commits the run ran on, in order: its start's, then each resume's."""
        codes = [self.code] + [r.get("code") for r in (self.resumes or [])]
        return tuple(dict.fromkeys(c.get("git_commit") for c in codes if isinstance(c, dict) and c.get("git_commit")))


@dataclass
class Summary:
    """``summary.json``: what a finished run writes last (``complete: true``)."""

    arch: str | None = field(default=None, metadata=_kind("str"))
    env: str | None = field(default=None, metadata=_kind("str"))
    size: str | None = field(default=None, metadata=_kind("str"))
    layers: int | None = field(default=None, metadata=_kind("int"))
    units: list | None = field(default=None, metadata=_kind("units"))
    params: int | None = field(default=None, metadata=_kind("int"))
    seed: int | None = field(default=None, metadata=_kind("int"))
    solved: bool | None = field(default=None, metadata=_kind("bool"))
    steps_to_solve: float | None = field(default=None, metadata=_kind("number"))
    best_eval_reward: float | None = field(default=None, metadata=_kind("number"))
    best_eval_iteration: float | None = field(default=None, metadata=_kind("number"))
    best_eval_goals: float | None = field(default=None, metadata=_kind("number"))
    final_eval_reward: float | None = field(default=None, metadata=_kind("number"))
    iterations: float | None = field(default=None, metadata=_kind("number"))
    max_iterations: int | None = field(default=None, metadata=_kind("int"))
    wall_time_s: float | None = field(default=None, metadata=_kind("number"))
    cpu_time_s: float | None = field(default=None, metadata=_kind("number"))
    episodes: int | None = field(default=None, metadata=_kind("int"))
    phase_s: dict | None = field(default=None, metadata=_kind("dict"))
    eval_mode: str | None = field(default=None, metadata=_kind("str"))
    complete: bool | None = field(default=None, metadata=_kind("bool"))
    extra: dict = field(default_factory=dict)
    present: frozenset = field(default=frozenset(), repr=False, compare=False)

    @classmethod
    def from_dict(cls, data: dict, path: Path = Path(SUMMARY)) -> Summary:
        fix = f"; fix that key, or delete {path} to resume the run from its checkpoint"
        return _typed(cls, data, path, fix)

    @classmethod
    def read(cls, path: Path, fix: bool = True) -> Summary | None:
        """``summary.json`` at ``path`` (None if there is none), every field checked."""
        path = Path(path)
        if not _is_file(path):
            return None
        data = read_json_object(path, fix="expected the JSON object a finished run writes" + (
            f": delete {path} to resume the run from its checkpoint (or fix the file)" if fix else ""))
        return cls.from_dict(data, path) if fix else _typed(cls, data, path)

    def to_dict(self) -> dict:
        return _as_dict(self)

    @property
    def missing(self) -> list[str]:
        """What a finished run's summary has and this one lacks ([] if it is one): ``complete: true``
        and the keys the analysis reads (:data:`SUMMARY_REQUIRED`)."""
        absent = [k for k in SUMMARY_REQUIRED if getattr(self, k) is None]
        return absent + ([] if self.complete is not False else ["complete: true"])

    @property
    def is_complete(self) -> bool:
        return not self.missing


def migrate(config: dict | None) -> dict | None:
    """``config.yaml`` of any layout this package ever wrote, in today's layout (a copy).

    The one place that knows old layouts: before ``eval`` and ``max_iterations`` had their own
    keys, runs wrote ``env.eval_every``, ``env.eval_episodes`` and ``env.max_iterations``.
    """
    if config is None:
        return None
    cfg = {**config}
    env = cfg.get("env") if isinstance(cfg.get("env"), dict) else {}
    evaluation = {**cfg["eval"]} if isinstance(cfg.get("eval"), dict) else {}
    for old, new in (("eval_every", "every"), ("eval_episodes", "episodes")):
        if evaluation.get(new) is None and env.get(old) is not None:
            evaluation[new] = env[old]
    if evaluation:
        cfg["eval"] = evaluation
    if cfg.get("max_iterations") is None and env.get("max_iterations") is not None:
        cfg["max_iterations"] = env["max_iterations"]
    return cfg


def _get(d: dict | None, dotted: str) -> Any:
    cur: Any = d
    for k in dotted.split("."):
        if not isinstance(cur, dict) or k not in cur:
            return None
        cur = cur[k]
    return cur


#: The keys of ``config.yaml`` the analysis reads (after :func:`migrate`), with their kinds.
CONFIG_FIELDS = {
    "arch": ("arch.name", "str"), "env": ("env.name", "str"), "layers": ("layers", "int"),
    "units": ("units", "units"), "seed": ("seed", "int"), "max_iterations": ("max_iterations", "int"),
    "solved_threshold": ("env.solved_threshold", "number"), "eval_every": ("eval.every", "int"),
    "eval_episodes": ("eval.episodes", "int"),
}


@dataclass(frozen=True)
class RunConfig:
    """What the analysis reads of ``config.yaml`` (any layout, :func:`migrate`), checked."""

    raw: dict
    arch: str | None = None
    env: str | None = None
    layers: int | None = None
    units: list | None = None
    seed: int | None = None
    max_iterations: int | None = None
    solved_threshold: float | None = None
    eval_every: int | None = None
    eval_episodes: int | None = None

    @classmethod
    def from_dict(cls, raw: dict, path: Path = Path(CONFIG)) -> RunConfig:
        cfg = migrate(raw)
        values = {}
        for name, (key, kind) in CONFIG_FIELDS.items():
            value = _get(cfg, key)
            test, expected = KINDS[kind]
            if value is not None and not test(value):
                raise RunFileError(f"{path}: {key} = {value!r}; expected {expected}")
            values[name] = value
        return cls(raw=cfg, **values)

    def identity(self) -> str:
        """A hash of what the run computes: the config but for the volatile keys."""
        return config_sha256(self.raw)


def config_sha256(config: dict) -> str:
    """sha256 of a config (a plain dict) without :data:`VOLATILE_KEYS`, keys sorted."""
    kept = {k: v for k, v in config.items() if k not in VOLATILE_KEYS}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, default=str).encode()).hexdigest()


# ----------------------------------------------------------------------------- meta.json writers


def package_versions() -> dict:
    versions = {"python": platform.python_version()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def command_as_typed() -> str:
    """The command line as the user typed it (``python -m qdrl_torchrl.train ...``)."""
    return shlex.join(getattr(sys, "orig_argv", sys.argv))


def code_version() -> dict:
    """The package version and, in a git checkout, its commit and whether the tree was dirty."""
    try:
        version = metadata.version("qdrl_torchrl")
    except metadata.PackageNotFoundError:
        version = None
    code = {"version": version, "git_commit": None, "git_dirty": None}
    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit:
        code["git_commit"] = commit.strip()
        status = git("status", "--porcelain", "--untracked-files=no")
        code["git_dirty"] = None if status is None else bool(status.strip())
    return code


def make_meta(seed: int, name: str, eval_mode: str, command: str | None = None) -> dict:
    """``meta.json`` at a run's start; ``command`` defaults to the command line as typed."""
    return {
        "seed": int(seed),
        "run_name": name,
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": command if command is not None else command_as_typed(),
        "host": platform.node(),
        "versions": package_versions(),
        "code": code_version(),
        "eval_mode": eval_mode,
        "cpu": kernels.cpu(),
    }


def add_to_meta(run_dir: Path, **fields_) -> None:
    """Add what is known only once the run is built (its parameter count) to ``meta.json``, so
    that a run still going, or stopped, shows it too."""
    meta = RunDir(run_dir).meta_fields()
    if any(meta.get(k) != v for k, v in fields_.items()):
        new = {**meta, **fields_}
        Meta.from_dict(new, Path(run_dir) / META)  # what is written is what a reader accepts
        write_json(Path(run_dir) / META, new)


def record_resume(run_dir: Path, iteration: int, command: str | None = None) -> None:
    """Append to ``meta.json``'s ``resumes`` list where the run went on from a checkpoint, with
    the code and versions that ran from there: ``code`` and ``versions`` at the top describe
    only the start, and a resumed run may run another commit (or a dirty tree)."""
    resume = {"iteration": int(iteration),
              "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "command": command if command is not None else command_as_typed(),
              "host": platform.node(), "versions": package_versions(), "code": code_version(),
              "cpu": kernels.cpu()}
    add_to_meta(run_dir, resumes=[*(RunDir(run_dir).meta_fields().get("resumes") or []), resume])


def symlinked_part(run_dir: Path) -> Path | None:
    """The first symbolic link inside ``run_dir`` (its path), None if there is none; links are
    not followed. (``run_dir`` itself may be a link: where a run lives is the user's choice.)"""
    for folder, dirs, files in os.walk(run_dir, followlinks=False):
        for name in sorted(dirs) + sorted(files):
            if os.path.islink(os.path.join(folder, name)):
                return Path(folder) / name
    return None


def _check_no_symlinks(run_dir: Path) -> None:
    """Refuse (one ``RunFileError`` line naming it) a run dir with a symbolic link inside: a run
    writes and deletes its files (``.lock``, ``curve.png``, the CSVs under ``scalars``), and must
    never do so through a link to somewhere outside it."""
    part = symlinked_part(Path(run_dir))
    if part is not None:
        raise RunFileError(f"{part} is a symbolic link (to {os.readlink(part)}); expected no links inside a run "
                           "directory, which a run writes and deletes in: put the file or folder itself there, or "
                           "remove the link, and rerun")


def remove_empty_dirs(run_dir: Path, names=("videos", "texts")) -> None:
    """Remove empty folders that TorchRL's ``CSVLogger`` made for media this package never logs."""
    for name in names:
        try:
            (Path(run_dir) / name).rmdir()
        except OSError:  # absent or not empty: leave it
            pass


# ----------------------------------------------------------------------------- scalars: reading


def read_scalars(path: str | Path):
    """The lines of one scalar CSV, in file order: a DataFrame with ``step`` (int64) and ``value``
    (float64). A missing or empty file gives an empty frame.

    A cut-short last line and malformed lines are dropped with a :class:`ScalarsWarning`; a step
    that appears twice raises :class:`ScalarsError` (one line).
    """
    import numpy as np
    import pandas as pd

    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        data = b""
    except IsADirectoryError:
        raise ScalarsError(f"{path} is a directory, not a scalar CSV") from None
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        warnings.warn(f"{path}: dropped the cut-short last line {data[cut:].decode(errors='replace')!r}",
                      ScalarsWarning, stacklevel=2)
        data = data[:cut]
    if not data.strip():
        return pd.DataFrame({"step": pd.Series(dtype="int64"), "value": pd.Series(dtype="float64")})
    frame = None
    if b"_" not in data:  # Python's int and float read 1_000; the careful reader does not
        # the common case, a well-formed file of "int,number" lines: parsed by Python's int and
        # float, several times faster than read_csv on files this small; anything else (a blank or
        # malformed line, a third field, a NaN) goes to the careful reader
        try:
            pairs = [line.split(b",") for line in data.split(b"\n")[:-1]]
            step = np.array([int(a) for a, _ in pairs], dtype=np.int64)
            value = np.array([float(b) for _, b in pairs], dtype=np.float64)
        except (ValueError, OverflowError):  # a line not of two fields, a field not a number, a step past int64
            pass
        else:
            if not np.isnan(value).any():
                frame = pd.DataFrame({"step": step, "value": value})
    if frame is None:
        frame = _read_line_by_line(path, data)
    steps = frame["step"].to_numpy()
    if len(steps) > 1 and not (np.diff(steps) > 0).all():
        dup = pd.Series(steps).duplicated(keep=False)
        if dup.any():
            first = int(steps[dup.to_numpy()][0])
            where = [i + 1 for i in np.flatnonzero(steps == first)]
            raise ScalarsError(f"{path}: step {first} appears {len(where)} times (entries {', '.join(map(str, where))}); "
                               "a run logs each step once, so this file was appended to by a restart or edited: "
                               "rerun the run in a new directory (or remove the stale lines)")
    return frame


def _read_line_by_line(path: Path, data: bytes):
    """The lines that are ``integer,number`` pairs, with a warning naming the others."""
    import pandas as pd

    text = data.decode("utf-8", errors="replace")
    # Read as text with a third column: a line with a third field is malformed, not a pair.
    raw = pd.read_csv(io.StringIO(text), header=None, names=["step", "value", "extra"], dtype=str,
                      keep_default_na=False, skip_blank_lines=True, on_bad_lines="skip")
    step = pd.to_numeric(raw["step"], errors="coerce")
    value = pd.to_numeric(raw["value"], errors="coerce")
    lower = raw["value"].str.strip().str.lower()
    good = (step.notna() & (step == step.round()) & raw["extra"].eq("")
            & (value.notna() | lower.isin(["nan", "-nan"])))
    if not good.all():
        bad = raw.loc[~good, ["step", "value"]].head(3).agg(",".join, axis=1).tolist()
        warnings.warn(f"{path}: dropped {int((~good).sum())} malformed line(s), e.g. {bad}", ScalarsWarning,
                      stacklevel=3)
    return pd.DataFrame({"step": step[good].astype("int64").to_numpy(),
                         "value": value[good].astype("float64").to_numpy()})


# ----------------------------------------------------------------------------- scalars: writing


_LIVE: weakref.WeakValueDictionary = weakref.WeakValueDictionary()  # run dir -> its ScalarFiles in this process


class ScalarFiles:
    """The scalar CSVs of one run, appended to line by line (TorchRL ``CSVExperiment``'s format).

    Keeps every line it wrote or found (a resume), so a file deleted or cut while the run goes is
    written again in full, with one warning line; a full disk is one ``RunFileError`` line.
    """

    def __init__(self, root: Path):
        self.root = Path(root)
        self.scalars = defaultdict(list)  # as CSVExperiment: name -> [(step, value)] of this process
        self.content: dict[str, bytearray] = {}
        self.fds: dict[str, tuple[int, int]] = {}  # name -> (fd, inode)
        self.log_dir = str(self.root.parent)
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise _write_error(self.root, exc, False) from None

    def _open(self, name: str) -> tuple[int, int]:
        path = self.root / f"{name}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        if name not in self.content:
            self.content[name] = bytearray(path.read_bytes() if path.is_file() else b"")
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        self.fds[name] = (fd, os.fstat(fd).st_ino)
        return self.fds[name]

    def _rewrite(self, name: str, why: str) -> None:
        path = self.root / f"{name}.csv"
        fd, _ = self.fds.pop(name)
        os.close(fd)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, bytes(self.content[name]))
        lines = self.content[name].count(b"\n")
        print(f"warning: {path} {why} while the run was writing it; written again in full from the run's "
              f"own record ({lines} lines)", file=sys.stderr, flush=True)
        self._open(name)

    def check(self, name: str) -> None:
        """Write ``name``'s file again if it was deleted, replaced or cut since this process wrote it."""
        fd, inode = self.fds[name]
        try:
            st = os.stat(self.root / f"{name}.csv")
        except FileNotFoundError:
            self._rewrite(name, "was deleted")
            return
        if st.st_ino != inode:
            self._rewrite(name, "was replaced")
        elif st.st_size != len(self.content[name]):
            self._rewrite(name, "was cut or changed")

    def add_scalar(self, name: str, value: float, global_step: int | None = None) -> None:
        if global_step is None:
            global_step = len(self.scalars[name])
        value = float(value)
        self.scalars[name].append((global_step, value))
        line = (",".join([str(global_step), str(value)]) + "\n").encode()
        try:
            if name in self.fds:
                self.check(name)
            fd, _ = self.fds[name] if name in self.fds else self._open(name)
            view = memoryview(line)
            while view:
                view = view[os.write(fd, view):]
        except RunFileError:
            raise
        except OSError as exc:
            path = self.root / f"{name}.csv"
            if _no_space(exc):
                raise RunFileError(f"no space left on {self.root.parent} while writing {path.relative_to(self.root.parent)}; "
                                   "free some space and rerun the same command to resume from the last "
                                   "checkpoint") from None
            raise RunFileError(f"cannot write {path} ({exc.strerror}); expected a writable run directory") from None
        self.content[name] += line

    def sync(self) -> None:
        """Every file as this process wrote it (called before a checkpoint records them)."""
        for name in list(self.fds):
            self.check(name)

    def close(self) -> None:
        for fd, _ in self.fds.values():
            os.close(fd)
        self.fds.clear()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


_CLASS = None


def _scalar_logger_class():
    """``ScalarLogger``, made on first use (TorchRL is heavy, and the analysis never writes)."""
    global _CLASS
    if _CLASS is None:
        from torchrl.record.loggers.csv import CSVLogger

        class ScalarLogger(CSVLogger):
            """The run's scalar logger, a TorchRL ``CSVLogger`` writing ``<run_dir>/scalars/<name>.csv``
            through :class:`ScalarFiles` (same bytes as TorchRL's ``CSVExperiment``).

            ``fresh``: the run starts from iteration 0 (no checkpoint), so CSVs left by an earlier
            start that never reached a checkpoint are removed first (:func:`start_scalars_afresh`);
            otherwise they are those :func:`truncate_scalars` checked against the checkpoint.
            """

            def __init__(self, run_dir: Path, *, fresh: bool):
                self.run_dir = Path(run_dir)
                if fresh:
                    start_scalars_afresh(self.run_dir)
                super().__init__(exp_name=".", log_dir=str(self.run_dir))

            def _create_experiment(self):
                files = ScalarFiles(self.run_dir / SCALARS)
                _LIVE[self.run_dir.absolute()] = files
                return files

            def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
                self.experiment.add_scalar(name, value, global_step=step)

            def close(self) -> None:
                self.experiment.close()

        ScalarLogger.__module__ = __name__
        _CLASS = ScalarLogger
    return _CLASS


def __getattr__(name: str):
    if name == "ScalarLogger":
        return _scalar_logger_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def start_scalars_afresh(run_dir: Path) -> list[str]:
    """Remove the scalar CSVs of a run that restarts from iteration 0 (no checkpoint: a kill or a
    full disk before the first one, a deleted checkpoint), so its CSVs are not appended to."""
    rd = RunDir(run_dir)
    rd.check_no_symlinks()  # never delete through a link
    removed = []
    for name in rd.scalar_names():
        rd.scalar_path(name).unlink()
        removed.append(name)
    if removed:
        print(f"starting afresh (no checkpoint): removed the {len(removed)} scalar CSVs of an earlier start "
              f"in {rd.scalars_path}", flush=True)
    return removed


def _scalar_record(run_dir: Path) -> dict:
    """What a checkpoint records of the scalar CSVs: per file (``eval/reward_mean.csv``) its lines
    and their sha256, so a resume can tell a file that lost lines or changed."""
    run_dir = Path(run_dir)
    live = _LIVE.get(run_dir.absolute())
    if live is not None:
        live.sync()
    base = run_dir / SCALARS
    record = {}
    if base.is_dir():
        for path in sorted(base.rglob("*.csv")):
            data = path.read_bytes()
            record[path.relative_to(base).as_posix()] = {"lines": data.count(b"\n"),
                                                          "sha256": hashlib.sha256(data).hexdigest()}
    return record


def _step_of(line: bytes) -> int | None:
    """The step of a ``step,value`` line; None if it does not parse."""
    step, sep, value = line.partition(b",")
    try:
        float(value)
        return int(step) if sep else None
    except ValueError:
        return None


def _line_ends(data: bytes, n: int) -> list[int]:
    """Offsets of the first ``n`` newlines of ``data``."""
    ends, at = [], -1
    while len(ends) < n:
        at = data.find(b"\n", at + 1)
        if at < 0:
            break
        ends.append(at)
    return ends


def truncate_scalars(scalars_dir: Path, last_step: int, record: dict | None = None) -> None:
    """Before a resume from the checkpoint at ``last_step``: check every CSV and drop what was
    logged after the checkpoint (the resumed run logs it again).

    With the checkpoint's ``record`` (:meth:`RunDir.scalar_record`), each file must still begin with the
    lines the checkpoint saw: a file deleted, cut or changed refuses the resume (one line with the
    fix), since the resumed run would have gaps. Without one (a checkpoint from before records),
    lines after ``last_step``, a cut-short last line and lines that do not parse are dropped.
    """
    scalars_dir = Path(scalars_dir)
    run_dir = scalars_dir.parent
    files = {p.relative_to(scalars_dir).as_posix(): p for p in scalars_dir.rglob("*.csv")} if scalars_dir.is_dir() else {}
    if record is None:
        for path in files.values():
            data = path.read_bytes()
            lines = data.split(b"\n")
            whole = lines[:-1]  # the part after the last newline is empty or cut short
            kept = [ln for ln in whole if (step := _step_of(ln)) is not None and step <= last_step]
            text = b"".join(ln + b"\n" for ln in kept)
            if text != data:
                write_atomic(path, text)
        return
    problems, keep = [], {}
    for name, rec in sorted(record.items()):
        path = files.get(name)
        if path is None:
            problems.append(f"{SCALARS}/{name} was deleted")
            continue
        data = path.read_bytes()
        ends = _line_ends(data, rec["lines"])
        if len(ends) < rec["lines"]:
            problems.append(f"{SCALARS}/{name} has {len(ends)} of the {rec['lines']} lines logged up to it")
            continue
        prefix = data[: ends[-1] + 1] if ends else b""
        if hashlib.sha256(prefix).hexdigest() != rec["sha256"]:
            problems.append(f"{SCALARS}/{name} differs from what was logged up to it")
            continue
        keep[name] = (path, prefix, data)
    if problems:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise RunFileError(f"cannot resume {run_dir} from its checkpoint at iteration {last_step}: {problems[0]}{more}; "
                           "the resumed run's logs would have gaps: restore the scalar files, or delete "
                           f"{run_dir} and rerun to train the run again from the start")
    for name, path in files.items():
        if name not in keep:  # first logged after the checkpoint: logged again by the resumed run
            path.unlink()
    for path, prefix, data in keep.values():
        if prefix != data:
            write_atomic(path, prefix)


# ----------------------------------------------------------------------------- what a checkpoint fits


def _trained_on(run_dir: Path, n_features: int, n_actions: int) -> dict:
    """What a checkpoint of ``run_dir`` is trained on: the world, the observation and action
    specs, and the run's config (without the volatile keys) and its sha256."""
    config = _config_dict(Path(run_dir) / CONFIG)
    env = config.get("env") if isinstance(config.get("env"), dict) else {}
    kept = {k: v for k, v in config.items() if k not in VOLATILE_KEYS}
    return {"env": {k: env.get(k) for k in ("name", "kind", "gym_id")},
            "observation_shape": [int(n_features)], "n_actions": int(n_actions),
            "config_sha256": config_sha256(config), "config": kept}


def _flat(d: Any, prefix: str = "") -> dict:
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def trained_on_mismatch(saved: dict, expected: dict) -> list[str]:
    """What differs between a checkpoint's :meth:`RunDir.trained_on` and the run's: ``key saved vs expected``."""
    out = []
    for key in ("env.name", "env.kind", "env.gym_id"):
        a, b = _get(saved, key), _get(expected, key)
        if a != b:
            out.append(f"{key} {a} (checkpoint) vs {b} (config.yaml)")
    for key in ("observation_shape", "n_actions"):
        if saved.get(key) != expected.get(key):
            out.append(f"{key} {saved.get(key)} (checkpoint) vs {expected.get(key)} (env)")
    if saved.get("config_sha256") != expected.get("config_sha256"):
        a, b = _flat(saved.get("config") or {}), _flat(expected.get("config") or {})
        keys = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k) and not k.startswith("env.")]
        if keys:
            out.append("config keys differ: " + ", ".join(keys[:5]) + (f" and {len(keys) - 5} more" if len(keys) > 5 else ""))
        elif not out:
            out.append("config.yaml differs from the one it was trained with")
    return out


# ----------------------------------------------------------------------------- one run directory


@dataclass
class RunRecord:
    """Everything a run directory holds but its checkpoint, read and checked (:meth:`RunDir.load`)."""

    path: Path
    config: RunConfig | None
    meta: Meta | None
    summary: Summary | None
    scalars: dict  # name -> pandas Series by step

    @property
    def complete(self) -> bool:
        return self.summary is not None and self.summary.is_complete


@dataclass(frozen=True)
class RunDir:
    """One run directory: where its files are, and their readers and writers."""

    path: Path

    def __post_init__(self):
        object.__setattr__(self, "path", Path(self.path))

    config_path = property(lambda self: self.path / CONFIG)
    meta_path = property(lambda self: self.path / META)
    summary_path = property(lambda self: self.path / SUMMARY)
    checkpoint_path = property(lambda self: self.path / CHECKPOINT)
    scalars_path = property(lambda self: self.path / SCALARS)
    lock_path = property(lambda self: self.path / LOCK)

    curve_path = property(lambda self: self.path / CURVE)

    def is_run(self) -> bool:
        """Whether the directory holds one of a run's marker files (meta, summary or config)."""
        return any((self.path / m).exists() for m in RUN_MARKERS)

    def scalar_path(self, name: str) -> Path:
        """The CSV of the scalar ``name`` (``eval/reward_mean`` -> ``scalars/eval/reward_mean.csv``)."""
        return self.scalars_path / f"{name}.csv"

    def scalar_names(self) -> list[str]:
        """The scalars the run logged: ``["eval/reward_mean", ...]`` (file names under ``scalars/``)."""
        base = self.scalars_path
        if not base.is_dir():
            return []
        return sorted(p.relative_to(base).with_suffix("").as_posix() for p in base.rglob("*.csv"))

    def read_config(self):
        """``config.yaml`` as OmegaConf read it (``RunFileError``, one line, if it does not read)."""
        return read_config(self.config_path)

    def read_meta(self, fix: bool = True) -> Meta | None:
        return Meta.read(self.meta_path, fix)

    def meta_fields(self) -> dict:
        """``meta.json``'s fields ({} if there is none yet), every one checked, or one line."""
        meta = self.read_meta()
        return {} if meta is None else meta.to_dict()

    def read_summary(self, fix: bool = True) -> Summary | None:
        return Summary.read(self.summary_path, fix)

    def complete_summary(self) -> dict | None:
        """The summary of a complete run, else None; ``RunFileError`` if it is unreadable."""
        summary = self.read_summary()
        return summary.to_dict() if summary is not None and summary.is_complete else None

    def check_no_symlinks(self) -> None:
        """Refuse a symbolic link inside the directory (one ``RunFileError`` line naming it)."""
        _check_no_symlinks(self.path)

    def scalar_record(self) -> dict:
        """What a checkpoint records of the scalar CSVs (:func:`_scalar_record`)."""
        return _scalar_record(self.path)

    def trained_on(self, n_features: int, n_actions: int) -> dict:
        """What a checkpoint of this run is trained on (:func:`_trained_on`)."""
        return _trained_on(self.path, n_features, n_actions)

    def read_scalar(self, name: str):
        """One scalar as a float pandas Series by step (sorted; a repeated step refused)."""
        import pandas as pd

        df = read_scalars(self.scalar_path(name))
        s = pd.Series(df["value"].to_numpy(), index=pd.Index(df["step"].to_numpy(), name="step"),
                      name=name.rsplit("/", 1)[-1])
        return s if s.index.is_monotonic_increasing else s.sort_index()

    def load(self, names=None) -> RunRecord:
        """Config (migrated), meta, summary and the scalars ``names`` (default: all) of this run;
        ``RunFileError`` naming the file (and key) when one does not read as what it claims."""
        cfg = None
        if _is_file(self.config_path):
            cfg = RunConfig.from_dict(_config_dict(self.config_path), self.config_path)
        names = self.scalar_names() if names is None else [n for n in names if self.scalar_path(n).is_file()]
        return RunRecord(self.path, cfg, self.read_meta(fix=False), self.read_summary(fix=False),
                         {n: self.read_scalar(n) for n in names})

    # writers (training)
    def write_config(self, text: str) -> None:
        write_atomic(self.config_path, text)

    def write_meta(self, meta: dict) -> None:
        write_json(self.meta_path, meta)

    def write_summary(self, summary: dict) -> None:
        Summary.from_dict(summary, self.summary_path)
        write_json(self.summary_path, summary)

    def add_to_meta(self, **fields_) -> None:
        add_to_meta(self.path, **fields_)

    def record_resume(self, iteration: int, command: str | None = None) -> None:
        record_resume(self.path, iteration, command)

    def logger(self, *, fresh: bool):
        return _scalar_logger_class()(self.path, fresh=fresh)

    def truncate_scalars(self, last_step: int, record: dict | None = None) -> None:
        truncate_scalars(self.scalars_path, last_step, record)

    def remove_empty_dirs(self) -> None:
        remove_empty_dirs(self.path)
