"""Moved: the one reader of the CSV scalars is :func:`qdrl_torchrl.rundir.read_scalars`. These
names stay importable from here."""

from __future__ import annotations

from qdrl_torchrl.rundir import ScalarsError, ScalarsWarning, read_scalars  # noqa: F401

COLUMNS = ("step", "value")
