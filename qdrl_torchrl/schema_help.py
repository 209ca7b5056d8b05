"""The key reference of ``python -m qdrl_torchrl.train --help``: every key of the typed schema
(:class:`qdrl_torchrl.config.Config` and its sections) with its type and the comment the schema
gives it, read from the schema's source so that the help and the schema cannot disagree.

A field's comment is the one on its line (``solved_threshold: ... = None  # null: ...``), else the
comment lines right above it; a section's is the one on its line, else the first sentence of its
docstring.

The schema class is an argument (``keys_help(Config)``): this module imports nothing of the
package, so that ``config.py`` can import it (a default of ``Config`` made the two import each
other).

>>> from qdrl_torchrl.config import Config
>>> print(keys_help(Config).splitlines()[0])
Keys (the typed schema, qdrl_torchrl/config.py; set any as key=value):
"""
from __future__ import annotations

import dataclasses
import inspect
import re
import typing

__all__ = ["key_comments", "keys_help"]


def _field_comments(cls) -> dict[str, tuple[str, str]]:
    """Field name -> (its comment on its line, the comment lines right above it) in ``cls``'s source."""
    lines = inspect.getsource(cls).splitlines()
    out: dict[str, tuple[str, str]] = {}
    for i, line in enumerate(lines):
        m = re.match(r"\s+([A-Za-z_]\w*)\s*:\s*[^=#]+(?:=[^#]*)?(?:#\s*(.*))?$", line)
        if not m or m.group(1) in out:
            continue
        above = []
        for prev in reversed(lines[:i]):
            if not prev.strip().startswith("#"):
                break
            above.insert(0, prev.strip().lstrip("#").strip())
        out[m.group(1)] = ((m.group(2) or "").strip(), " ".join(above))
    return out


def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return " | ".join(_type_name(a) for a in args) + " | null"
    if origin in (list, typing.List):
        return f"list[{', '.join(_type_name(a) for a in typing.get_args(tp))}]"
    if origin in (dict, typing.Dict):
        return "mapping"
    if tp is typing.Any:
        return "any"
    return getattr(tp, "__name__", str(tp))


def _first_sentence(doc: str | None) -> str:
    text = " ".join((doc or "").split())
    return text.split(". ")[0].rstrip(".") if text else ""


def key_comments(cls, prefix: str = "") -> list[tuple[str, str, str]]:
    """``(key, type, comment)`` for every key of the schema dataclass ``cls``, sections before their keys."""
    hints = typing.get_type_hints(cls)
    comments = _field_comments(cls)
    rows = []
    for f in dataclasses.fields(cls):
        key, tp = prefix + f.name, hints[f.name]
        inner = [a for a in typing.get_args(tp) if a is not type(None)] or [tp]
        section = next((a for a in inner if dataclasses.is_dataclass(a)), None)
        trailing, above = comments.get(f.name, ("", ""))
        if section is not None:  # a section: its own comment, else its docstring's first sentence
            rows.append((key, "section", trailing or _first_sentence(section.__doc__)))
            rows += key_comments(section, key + ".")
        else:
            rows.append((key, _type_name(tp), trailing or above))
    return rows


def keys_help(cls) -> str:
    """The key reference of the schema dataclass ``cls`` as text, one key a line (type, then its comment)."""
    rows = key_comments(cls)
    width = max(len(k) for k, _, _ in rows)
    type_width = max(len(t) for _, t, _ in rows)
    lines = ["Keys (the typed schema, qdrl_torchrl/config.py; set any as key=value):"]
    lines += [f"  {k:<{width}}  {t:<{type_width}}  {c}".rstrip() for k, t, c in rows]
    return "\n".join(lines)
