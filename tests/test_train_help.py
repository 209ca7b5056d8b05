"""``train --help`` ends with every key of the typed schema and the comment the schema gives it."""
from __future__ import annotations

import dataclasses
import re
import typing

from support import run_module
from qdrl_torchrl.config import Config
from qdrl_torchrl.schema_help import key_comments


def _leaf_keys(cls, prefix=""):
    """The schema's keys, walked on their own: every field that is not a section (a dataclass,
    or an Optional of one)."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        section = hint if dataclasses.is_dataclass(hint) else next(
            (a for a in typing.get_args(hint) if dataclasses.is_dataclass(a)), None)
        if section is not None:
            yield from _leaf_keys(section, prefix + f.name + ".")
        else:
            yield prefix + f.name


def test_every_key_of_the_schema_has_a_comment():
    rows = key_comments(Config)
    keys = [k for k, t, _ in rows if t != "section"]
    assert keys == list(_leaf_keys(Config))
    assert [k for k, _, c in rows if not c] == []


def test_train_help_shows_each_keys_comment(tmp_path):
    proc = run_module("qdrl_torchrl.train", "--help", cwd=tmp_path, timeout=180)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    start = lines.index("Keys (the typed schema, qdrl_torchrl/config.py; set any as key=value):")
    shown = {m.group(1): (m.group(2), m.group(3)) for ln in lines[start + 1:]
             if (m := re.match(r"  (\S+)\s+(section|\S+(?: \| \S+)*)\s+(.+)$", ln))}
    for key, tp, comment in key_comments(Config):
        assert shown[key] == (tp, comment), key
    assert shown["env.solved_threshold"] == ("float | null", "null: no solve criterion, the full budget runs")
    assert shown["run_dir"][1] == "null: ${out_dir}/<env>-<arch>-<size>-seed<seed>"  # a $ shown as written
