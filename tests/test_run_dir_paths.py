"""A run directory's paths are joined in one place: ``rundir.RunDir``.

Every module of ``qdrl_torchrl`` but ``rundir.py`` is parsed with ``ast`` and refused (naming the
file, line and what it spelled) where it

* imports or reads one of rundir's name constants (``CONFIG``, ``CHECKPOINT``, ``SCALARS``, ...:
  ``run_dir / CHECKPOINT`` is a path joined by hand, however it is spelled), or reads such a name
  off any module (``run_files.CONFIG``: a re-export);
* spells one of the names :data:`rundir.NAMES` as a path: the name as a string operand of ``/``
  or of ``Path``/``os.path.join``/``joinpath``/``open`` (``run_dir / "scalars"``), a string that
  begins with the name and a ``/`` (``"scalars/eval/x.csv"``), or an f-string piece with the name
  after a ``/`` (``f"{run_dir}/summary.json"``).

Docstrings, messages that name a file in a sentence (``"summary.json says ..."``) and a name as
a label (``{"summary.json": seed}``) are text, not paths, and pass.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from qdrl_torchrl import rundir

PACKAGE = Path(__file__).resolve().parents[1] / "qdrl_torchrl"
CONSTANTS = {"CONFIG", "META", "SUMMARY", "CHECKPOINT", "CURVE", "LOCK", "SCALARS", "RUN_MARKERS", "NAMES"}
PATH_CALLS = {"Path", "PurePath", "join", "joinpath", "open", "with_name"}

#: (file relative to the package, what it may spell) allowed, each with its reason.
ALLOWED = {
    # The package's own conf/config.yaml (Hydra's primary config), not a run directory's file.
    ("resources.py", '"config.yaml"'),
}


def _names_pattern(names) -> re.Pattern:
    return re.compile(r"(?:^|/)(?:%s)(?:/|$)" % "|".join(re.escape(n) for n in names))


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                ids.add(id(body[0].value))
    return ids


def hand_joined(tree: ast.AST, names=rundir.NAMES) -> list[tuple[int, str]]:
    """``(line, what)`` for every hand-joined run-dir path in a parsed module (see the module's doc)."""
    names = tuple(names)
    piece = _names_pattern(names)
    whole = re.compile(r"^(?:%s)(?:/\S*)?$" % "|".join(re.escape(n) for n in names))
    skip = _docstrings(tree)  # docstrings, and the pieces of f-strings (checked whole)
    found = []
    path_args = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):  # its pieces are checked as one f-string below
            skip |= {id(v) for v in node.values}
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            path_args |= {id(node.left), id(node.right)}
        elif isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            path_args.add(id(node.value))  # CURVE = "curve.png": a name of the layout, defined again
        elif isinstance(node, ast.Call):
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if called in PATH_CALLS:
                path_args |= {id(a) for a in node.args}
    imported = {}  # local name -> rundir's constant
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == "qdrl_torchrl.rundir":
            found += [(node.lineno, a.name) for a in node.names if a.name in CONSTANTS]
            imported.update({a.asname or a.name: a.name for a in node.names if a.name in CONSTANTS})
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in CONSTANTS and isinstance(node.value, ast.Name):
            # rundir.CONFIG, or the same name through a module that re-exports it (run_files.CONFIG)
            found.append((node.lineno, node.attr))
        elif isinstance(node, ast.Name) and node.id in imported:
            found.append((node.lineno, imported[node.id]))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            # a bare name is a path where it is joined ("scalars" is also a checkpoint's record key,
            # "summary.json" a label in a message); "scalars/eval/x.csv" is a path wherever it is
            if whole.match(node.value) and (id(node) in path_args or "/" in node.value):
                found.append((node.lineno, repr(node.value).replace("'", '"')))
        elif isinstance(node, ast.JoinedStr):
            parts = [v.value for v in node.values if isinstance(v, ast.Constant) and isinstance(v.value, str)]
            if any(piece.search(p) and "/" in p and " " not in p for p in parts):
                found.append((node.lineno, "f-string " + ast.unparse(node)))
    return sorted(set(found))


def test_no_run_dir_path_is_joined_outside_rundir():
    problems, allowed_seen = [], set()
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel == "rundir.py":
            continue
        for line, what in hand_joined(ast.parse(path.read_text(), filename=str(path))):
            if (rel, what) in ALLOWED:
                allowed_seen.add((rel, what))
            else:
                problems.append(f"qdrl_torchrl/{rel}:{line}: {what}")
    assert not problems, ("run-dir paths joined by hand; expected RunDir's properties and methods "
                          "(qdrl_torchrl/rundir.py):\n" + "\n".join(problems))
    stale = ALLOWED - allowed_seen
    assert not stale, f"allowed but no longer there (remove them from ALLOWED): {sorted(stale)}"


def test_the_check_finds_each_way_of_joining_by_hand():
    """It can fail: each spelling of a hand-joined path is found, and text naming a file is not."""
    source = '''
"""A docstring naming summary.json and scalars/eval/reward_mean.csv is text."""
import os
from pathlib import Path
from qdrl_torchrl import rundir
from qdrl_torchrl.rundir import CHECKPOINT, RunDir

def f(run_dir, name):
    a = run_dir / "config.yaml"
    b = os.path.join(run_dir, "summary.json")
    c = Path(run_dir) / CHECKPOINT
    d = run_dir / rundir.META
    e = run_dir / "scalars" / f"{name}.csv"
    g = f"{run_dir}/curve.png"
    h = open(f"scalars/{name}.csv")
    k = "scalars/eval/reward_mean.csv"
    record = {"scalars": 1, "summary.json": 2}  # a checkpoint's record key, a label: not paths
    raise ValueError(f"summary.json says solved, but scalars/eval/reward_mean.csv is missing in {run_dir}")
    return RunDir(run_dir).checkpoint_path

CURVE = "curve.png"
x = other.SUMMARY
'''
    found = hand_joined(ast.parse(source))
    assert [what for _, what in found] == [
        "CHECKPOINT", '"config.yaml"', '"summary.json"', "CHECKPOINT", "META", '"scalars"',
        "f-string f'{run_dir}/curve.png'", "f-string f'scalars/{name}.csv'", '"scalars/eval/reward_mean.csv"', '"curve.png"', "SUMMARY"]
    assert [line for line, _ in found] == [6, 9, 10, 11, 12, 13, 14, 15, 16, 21, 22]


def test_rundir_owns_every_name_of_its_layout():
    assert set(rundir.NAMES) == {"config.yaml", "meta.json", "summary.json", "checkpoint.pt", "curve.png",
                                 ".lock", "scalars"}
    rd = rundir.RunDir("/runs/r")
    paths = [rd.config_path, rd.meta_path, rd.summary_path, rd.checkpoint_path, rd.curve_path, rd.lock_path,
             rd.scalars_path]
    assert [p.name for p in paths] == list(rundir.NAMES)
    assert rd.scalar_path("eval/reward_mean") == Path("/runs/r/scalars/eval/reward_mean.csv")
