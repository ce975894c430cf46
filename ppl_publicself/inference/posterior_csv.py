"""Reading a posterior CSV (:meth:`~ppl_publicself.inference.Posterior.to_csv`) back, checked.

:func:`read_posterior_columns` needs the standard library and numpy only (``publicself plot``
starts without pandas, torch or Pyro); :func:`read_posterior_csv` gives the same columns as a
pandas DataFrame."""

from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["read_posterior_columns", "read_posterior_csv"]

_HOW = "give a CSV written by `publicself infer`"
_INT = re.compile(r"\s*[-+]?\d+\s*$")


def read_posterior_csv(path: str | os.PathLike):
    """Read a posterior CSV written by :meth:`Posterior.to_csv` (a pandas DataFrame), checked as
    :func:`read_posterior_columns` checks it."""
    import pandas as pd

    return pd.DataFrame(read_posterior_columns(path))


def read_posterior_columns(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A posterior CSV's columns by name (numbers as float arrays, whole numbers as int64, others
    as strings), refused with an :class:`~ppl_publicself.errors.InputError`: a missing or
    non-regular file, bytes that are not UTF-8 text (a binary file), an empty file or one without
    rows, a row of another length than the header, missing columns ``t, p_apple, p_pear``, any
    value in those columns (or in ``se``) that is not a number; ``t`` must be finite and strictly
    increasing, the probabilities in [0, 1] and summing to 1, ``se`` finite and >= 0 (or empty)."""
    src = str(Path(path))
    header, rows = _rows(Path(path), src)
    missing = [c for c in ("t", "p_apple", "p_pear") if c not in header]
    if missing:
        raise InputError("columns", header, f"a posterior CSV needs columns t, p_apple, p_pear (missing {missing})",
                         source=src)
    if not rows:
        raise InputError("posterior", src, f"has a header but no rows; {_HOW}")
    cols = {name: _column(name, [r[j] for r in rows], src) for j, name in enumerate(header)}
    _check_values(cols, src)
    _check_rows(cols, src)
    return cols


def _rows(p: Path, src: str) -> tuple[list[str], list[list[str]]]:
    if p.exists() and not p.is_file():
        raise InputError("posterior", src, f"is not a regular file; {_HOW}")
    if not p.is_file():
        raise InputError("posterior", src, "no such file; write one with `publicself infer ... --out FILE.csv`")
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError("posterior", f"byte {e.start}", f"not UTF-8 text (a binary file?); {_HOW}", source=src) from None
    if "\x00" in text:
        raise InputError("posterior", f"byte {text.index(chr(0))}", f"holds a NUL byte (a binary file?); {_HOW}",
                         source=src)
    try:
        table = [r for r in csv.reader(io.StringIO(text), strict=True) if r]
    except csv.Error as e:
        raise InputError("posterior", src, f"not a readable CSV ({e})") from None
    if not table:
        raise InputError("posterior", src, f"the file is empty; {_HOW}")
    header = [h.strip() for h in table[0]]
    for i, r in enumerate(table[1:], 2):
        if len(r) != len(header):
            raise InputError("posterior", src, f"not a readable CSV (expected {len(header)} fields in line {i}, "
                             f"saw {len(r)})")
    return header, table[1:]


def _float(v: str) -> float | None:
    """``v`` as a number (empty: NaN, as a missing value), None where it is not one."""
    v = v.strip()
    if v == "" or v.lower() in ("nan", "na", "null"):
        return float("nan")
    try:
        return float(v)
    except (ValueError, OverflowError):
        return None


def _column(name: str, values: list[str], src: str) -> np.ndarray:
    nums = [_float(v) for v in values]
    bad = [i for i, x in enumerate(nums) if x is None]
    if bad and name in ("t", "p_apple", "p_pear", "se"):
        raise InputError(f"{name}[{bad[0]}]", values[bad[0]], "not a number; every value in this column must be "
                         "numeric", source=src)
    if bad:
        return np.array(values, dtype=object)
    if name not in ("t", "p_apple", "p_pear", "se") and all(_INT.match(v) for v in values):
        return np.array([int(v) for v in values], dtype=np.int64)
    return np.array(nums, dtype=float)


def _check_values(cols: dict, src: str) -> None:
    checks = [("t", np.isfinite(cols["t"]), "a finite step number"),
              ("p_apple", (cols["p_apple"] >= 0) & (cols["p_apple"] <= 1), "a probability in [0, 1]"),
              ("p_pear", (cols["p_pear"] >= 0) & (cols["p_pear"] <= 1), "a probability in [0, 1]")]
    if "se" in cols:  # empty (NaN) is a missing error; a given one is finite and >= 0
        se = cols["se"]
        checks.append(("se", np.isnan(se) | (np.isfinite(se) & (se >= 0)), "a finite standard error >= 0 (or empty)"))
    for c, ok, want in checks:
        bad = np.flatnonzero(~ok)
        if len(bad):
            raise InputError(f"{c}[{bad[0]}]", float(cols[c][bad[0]]), f"expected {want}", source=src)


def _check_rows(cols: dict, src: str) -> None:
    """What a posterior's rows promise together: steps strictly increasing, and P(apple) + P(pear) = 1."""
    t = cols["t"]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        raise InputError(f"t[{i}]", float(t[i]), f"after t = {t[i - 1]:g}: the steps must increase strictly (no step "
                         f"repeated or out of order); {_HOW}", source=src)
    total = cols["p_apple"] + cols["p_pear"]
    bad = np.flatnonzero(np.abs(total - 1) > 1e-6)
    if len(bad):
        i = int(bad[0])
        raise InputError(f"p_apple[{i}] + p_pear[{i}]", float(total[i]), f"the two probabilities must sum to 1; {_HOW}",
                         source=src)
