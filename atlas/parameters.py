"""Validation of physical inputs. Every error names the argument and its valid range.

Units: speeds in units of v_c = sqrt(k/M) = 1; lengths in lattice spacings; tau and D in units
of 1/v_c (spacing / v_c).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

__all__ = [
    "as_speeds",
    "as_positive",
    "as_finite",
    "check_speed",
    "squeeze_grid",
    "MIN_SPEED",
    "SLOW_SPEED",
    "FAST_SPEED",
]

#: the lowest supported crack speed (units of v_c). Down to it the steady state meets the
#: accuracy contract (w within 1e-6 on eta in [-20, 40]) in about 1 s and 0.2 GB; below it the
#: kernel's ~0.6/v real roots and its scale v make the transform grow like 1/v^2 in time, so
#: smaller speeds are refused up front (ValueError) rather than left to run for minutes.
MIN_SPEED = 0.005
#: above FAST_SPEED results stay valid but the kernel's scale 1/(1 - v) makes the transform
#: expensive (a RuntimeWarning says so). SLOW_SPEED was the low-side counterpart; since the
#: low-speed method (atlas.wiener_hopf.Resolution.low_speed) every MIN_SPEED <= v < 0.02 costs
#: under a second, so it no longer warns; the constant stays for callers that import it.
SLOW_SPEED = 0.01
FAST_SPEED = 0.995


def _speed_range_error(name: str, bad: float) -> ValueError:
    if 0.0 < bad < MIN_SPEED:
        return ValueError(
            f"{name} = {bad} is below the lowest supported speed MIN_SPEED = {MIN_SPEED} "
            f"(units of v_c); valid speeds: {MIN_SPEED} <= {name} < 1"
        )
    return ValueError(
        f"{name} must lie in the open interval (0, 1) (units of v_c = sqrt(k/M)), and be at "
        f"least MIN_SPEED = {MIN_SPEED}; got {bad}"
    )


def check_speed(v: float, name: str = "v") -> float:
    """One speed for the solver: a float with MIN_SPEED <= v < 1, else ValueError (no work)."""
    x = float(v)
    if not (math.isfinite(x) and MIN_SPEED <= x < 1.0):
        raise _speed_range_error(name, x)
    return x


def _as_float_array(x, name: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a real number or an array of real numbers") from exc
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    return arr


def as_speeds(v, name: str = "v") -> np.ndarray:
    """Validate crack speeds MIN_SPEED <= v < 1 (units of v_c); a float array (0-d or 1-D).

    Checked before any work is done, so a speed below MIN_SPEED costs nothing.
    """
    arr = _as_float_array(v, name)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite and in the open interval (0, 1) (units of v_c)")
    out = (arr < MIN_SPEED) | (arr >= 1.0)
    if np.any(out):
        raise _speed_range_error(name, float(arr[out].ravel()[0]))
    if np.any(arr > FAST_SPEED):
        warnings.warn(
            f"{name} above {FAST_SPEED}: the profile's scale 1/(1-v) makes the transform "
            "expensive; accuracy is still checked",
            RuntimeWarning,
            stacklevel=3,
        )
    return arr


def as_positive(x, name: str, unit: str = "1/v_c") -> np.ndarray:
    """Validate a strictly positive, finite parameter (tau or D, units of 1/v_c)."""
    arr = _as_float_array(x, name)
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be finite and > 0 (units of {unit}); got {arr.ravel()}")
    return arr


def as_finite(x, name: str) -> np.ndarray:
    """Validate a finite coordinate array (e.g. eta, lattice spacings)."""
    arr = _as_float_array(x, name)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (any real value, lattice spacings)")
    return arr


def squeeze_grid(out: np.ndarray, vv: np.ndarray, pp: np.ndarray) -> np.ndarray:
    """Drop the axes of a (speeds, parameters) result whose input was a scalar."""
    if vv.ndim == 0 and pp.ndim == 0:
        return out[0, 0]
    if vv.ndim == 0:
        return out[0]
    if pp.ndim == 0:
        return out[:, 0]
    return out
