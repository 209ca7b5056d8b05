"""Reading TorchRL's CSV scalars: one headerless ``step,value`` line per logged point.

:func:`read_scalars` is the one reader of these files (the analysis and the run files use it).
A process killed while writing leaves the last line cut short (``300,4.`` with no newline):
a last line without its newline is dropped with a warning, never read as a number. Any other
line that is not ``integer,number`` is dropped with a warning too (``nan`` is a number: TorchRL
writes it for a NaN value).
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

COLUMNS = ("step", "value")


class ScalarsWarning(UserWarning):
    """A scalar file held a line that is not a complete ``step,value`` pair."""


def read_scalars(path: str | Path) -> pd.DataFrame:
    """The lines of one scalar CSV, in file order: columns ``step`` (int64) and ``value`` (float64).

    A missing or empty file gives an empty frame.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        data = b""
    if data and not data.endswith(b"\n"):
        cut = data.rfind(b"\n") + 1
        warnings.warn(f"{path}: dropped the cut-short last line {data[cut:].decode(errors='replace')!r}",
                      ScalarsWarning, stacklevel=2)
        data = data[:cut]
    if not data.strip():
        return pd.DataFrame({"step": pd.Series(dtype="int64"), "value": pd.Series(dtype="float64")})
    try:  # the common case, a well-formed file, parsed as numbers in one go (a third column catches
        # lines with a third field; a NaN, rare, sends the file to the careful reader)
        table = pd.read_csv(io.BytesIO(data), header=None, names=[*COLUMNS, "extra"], dtype="float64").to_numpy()
    except (ValueError, pd.errors.ParserError):
        table = None
    if table is not None:
        step, value, extra = table.T
        if np.isnan(extra).all() and not np.isnan(table[:, :2]).any() and (step == np.round(step)).all():
            return pd.DataFrame({"step": step.astype(np.int64), "value": value})
    return _read_line_by_line(path, data)


def _read_line_by_line(path: Path, data: bytes) -> pd.DataFrame:
    """The lines that are ``integer,number`` pairs, with a warning naming the others."""
    # Read as text with a third column: a line with a third field is malformed, not a pair.
    raw = pd.read_csv(io.BytesIO(data), header=None, names=[*COLUMNS, "extra"], dtype=str,
                      keep_default_na=False, skip_blank_lines=True, on_bad_lines="skip")
    step = pd.to_numeric(raw["step"], errors="coerce")
    value = pd.to_numeric(raw["value"], errors="coerce")
    text = raw["value"].str.strip().str.lower()
    good = (step.notna() & (step == step.round()) & raw["extra"].eq("")
            & (value.notna() | text.isin(["nan", "-nan"])))
    if not good.all():
        bad = raw.loc[~good, list(COLUMNS)].head(3).agg(",".join, axis=1).tolist()
        warnings.warn(f"{path}: dropped {int((~good).sum())} malformed line(s), e.g. {bad}", ScalarsWarning,
                      stacklevel=3)
    return pd.DataFrame({"step": step[good].astype("int64").to_numpy(),
                         "value": value[good].astype("float64").to_numpy()})
