"""Checks of numbers at the public API's boundary.

Python and numpy numbers (and 0-d arrays or tensors) come in, plain ``int`` or ``float`` go out;
anything else (a bool, a string, an array, NaN, a value out of range) is an
:class:`~ppl_publicself.errors.InputError` naming the field, the value and what to pass.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from .errors import InputError

__all__ = ["whole", "real"]

SEED_MAX = 2**64 - 1  # torch.Generator.manual_seed takes 0 <= seed < 2**64 (and maps negative seeds onto those)


def _scalar(value) -> bool:
    return not isinstance(value, (bool, np.bool_, str, bytes)) and getattr(value, "ndim", 0) == 0


def whole(field: str, value, hint: str, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an ``int``: a Python or numpy integer (not a bool, not a float) in ``lo..hi``."""
    if _scalar(value):
        try:
            v = operator.index(value)
        except TypeError:
            pass
        else:
            if (lo is None or v >= lo) and (hi is None or v <= hi):
                return v
    raise InputError(field, value, hint)


def real(field: str, value, hint: str, lo: float | None = None, hi: float | None = None) -> float:
    """``value`` as a finite ``float`` in ``[lo, hi]``: a Python or numpy real number (not a bool)."""
    if _scalar(value):
        try:
            v = float(value)
        except (TypeError, ValueError, OverflowError):
            pass
        else:
            if math.isfinite(v) and (lo is None or v >= lo) and (hi is None or v <= hi):
                return v
    raise InputError(field, value, hint)
