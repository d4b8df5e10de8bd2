"""Numbers as text for people: an estimate and its interval to the digits they need."""

from __future__ import annotations

import math

__all__ = ["format_interval"]


def format_interval(value, lo, hi, min_digits: int = 3, max_digits: int = 12):
    """(value, lo, hi) as text, to as many significant digits as the interval needs: one
    twentieth of its width shows (at least ``min_digits``), the ends rounded outwards (the
    printed interval holds the computed one, 2.995 is never printed as 3) and the value to
    nearest."""
    xs = [float(x) for x in (value, lo, hi)]
    top = max(abs(x) for x in xs) or 1.0
    width = hi - lo
    step = width / 20.0 if width > 0 else top * 10.0 ** (-max_digits)
    digits = int(math.floor(math.log10(top)) - math.floor(math.log10(step)) + 1)
    digits = min(max(digits, min_digits), max_digits)
    quantum = 10.0 ** (math.floor(math.log10(top)) - digits + 1)
    down = math.floor(_snap(lo / quantum)) * quantum
    up = math.ceil(_snap(hi / quantum)) * quantum
    near = round(value / quantum) * quantum
    return tuple(f"{x:.{digits}g}" for x in (near, down, up))


def _snap(k: float) -> float:
    """k, or the integer it differs from by round-off only (2.8/0.001 = 2799.9999999999995)."""
    r = round(k)
    return float(r) if abs(k - r) <= 1e-9 * max(1.0, abs(k)) else k
