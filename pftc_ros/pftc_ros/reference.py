"""The operator's reference (the controller's reference_source:=topic): what the controller
accepts, checked in one place for the controller node and the pftc-reference command.

A reference is [alpha, beta] in rad from trim, both finite and within +-REFERENCE_LIMIT; the
controller refuses any other (logged) and keeps the reference in use.
"""
from __future__ import annotations

import math

import numpy as np

#: rad: the largest |alpha| and |beta| from trim a reference may ask for (20 deg)
REFERENCE_LIMIT = math.radians(20.0)


def check_reference(alpha, beta) -> np.ndarray:
    """[alpha, beta] (rad from trim) as a float array, or ValueError naming the value refused
    and what is accepted."""
    value = []
    for name, v in (('alpha', alpha), ('beta', beta)):
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f'{name}: a number of rad from trim is expected, got '
                             f'{v!r:.40}') from None
        if not math.isfinite(v) or abs(v) > REFERENCE_LIMIT:
            raise ValueError(f'{name} {v:g} rad ({math.degrees(v):g} deg) from trim: finite '
                             f'values within +-{REFERENCE_LIMIT:.3f} rad '
                             f'({math.degrees(REFERENCE_LIMIT):g} deg) are accepted')
        value.append(v)
    return np.array(value)
