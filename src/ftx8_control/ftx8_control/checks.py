"""Input checks shared by every control block: a NaN or Inf at a block's entry is an error.

Numpy only.
"""
from __future__ import annotations

import numpy as np

__all__ = ["BadInputError", "check_finite"]


class BadInputError(ValueError):
    """A NaN or Inf reached a control block's entry; the message names the block and the input."""


def check_finite(block: str, **arrays) -> None:
    """Raise :class:`BadInputError` if any named input holds a NaN or Inf.

    The blocks' compiled kernels do the cheap part themselves (one ``math.isfinite`` over the sum
    of their inputs: any NaN or Inf makes the sum non-finite) and the step function calls this only
    when it fails, to name the offending input; a sum that merely overflowed passes here. The
    init functions call it directly.
    """
    for name, value in arrays.items():
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise BadInputError(f"{block}: input {name!r} is not finite: {arr.tolist()}")
    return
