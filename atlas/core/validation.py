"""Validation of physical inputs. Every error names the argument and its valid range.

Units: speeds in units of v_c = sqrt(k/M) = 1; lengths in lattice spacings; tau and D in units
of 1/v_c (spacing / v_c).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

__all__ = [
    "as_derivative_order",
    "as_finite",
    "as_increasing",
    "as_mask",
    "as_positive",
    "as_positive_scalar",
    "as_sampling",
    "as_speed",
    "as_speed_bracket",
    "as_speeds",
    "check_broadcast",
    "check_speed",
    "check_window",
    "FAST_SPEED",
    "MAX_WINDOW",
    "MIN_SPEED",
    "SLOW_SPEED",
    "squeeze_grid",
]

#: the lowest supported crack speed (units of v_c). Down to it the steady state meets the
#: accuracy contract (w within 1e-6 on eta in [-20, 40]) in about 1 s and 0.2 GB; below it the
#: kernel's ~0.6/v real roots and its scale v make the transform grow like 1/v^2 in time, so
#: smaller speeds are refused up front (ValueError) rather than left to run for minutes.
MIN_SPEED = 0.005
#: above FAST_SPEED results stay valid but the kernel's scale 1/(1 - v) makes the transform
#: expensive (a RuntimeWarning says so). SLOW_SPEED was the low-side counterpart; since the
#: low-speed method (atlas.solver.wiener_hopf.Resolution.low_speed) every MIN_SPEED <= v < 0.02
#: costs under a second, so it no longer warns; the constant stays for callers that import it.
SLOW_SPEED = 0.01
FAST_SPEED = 0.995


#: longest incubation window v*tau (lattice spacings) the public functions accept: the samples
#: ahead of the tip reach atlas.steady.samples.EXTENT = 60 and the far-field check needs the last 10
MAX_WINDOW = 50.0


def _kind_name(arr: np.ndarray) -> str:
    return {
        "b": "booleans",
        "U": "strings",
        "S": "bytes",
        "O": "objects",
        "c": "complex numbers",
        "M": "datetimes",
        "m": "timedeltas",
        "V": "records",
    }.get(arr.dtype.kind, str(arr.dtype))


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
    """A real array (0-d or 1-D): numbers only, never strings, booleans or None (not coerced)."""
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise ValueError(f"{name} must be a real number or a 1-D array of real numbers") from exc
    if raw.dtype.kind not in "iuf":
        raise ValueError(
            f"{name} must be a real number or a 1-D array of real numbers, got "
            f"{_kind_name(raw)} ({type(x).__name__} {_short(x)})"
        )
    arr = raw.astype(float)
    if arr.ndim > 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    return arr


#: public name of the real-array check (the lattices' speed checks use it)
as_float_array = _as_float_array


def _short(x) -> str:
    text = repr(x)
    return text if len(text) <= 40 else text[:37] + "..."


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


def as_speed(v, name: str = "v") -> float:
    """One crack speed 0 < v < 1 (units of v_c) as a float; arrays are refused (one solve)."""
    arr = as_speeds(v, name)
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a single speed (a scalar), got shape {arr.shape}")
    return float(arr)


def as_positive_scalar(x, name: str, unit: str = "1/v_c") -> float:
    """One strictly positive finite number (a setting such as a step or a tolerance)."""
    arr = as_positive(x, name, unit)
    if arr.ndim != 0:
        raise ValueError(f"{name} must be a single number > 0 ({unit}), got shape {arr.shape}")
    return float(arr)


def as_increasing(x, name: str) -> np.ndarray:
    """A finite, 1-D, strictly increasing grid (e.g. the speeds a mask is defined on)."""
    arr = np.atleast_1d(as_finite(x, name))
    if arr.size > 1 and not np.all(np.diff(arr) > 0):
        i = int(np.flatnonzero(np.diff(arr) <= 0)[0])
        raise ValueError(
            f"{name} must be strictly increasing; got {name}[{i}] = {arr[i]} >= "
            f"{name}[{i + 1}] = {arr[i + 1]}"
        )
    return arr


def as_mask(mask, name: str, ndim: int, rows: int | None = None, rows_name: str = "v"):
    """A boolean mask of ``ndim`` dimensions (bool or 0/1 integers, nothing else).

    ``rows`` is the required length of the first axis (the speed grid ``rows_name``).
    """
    try:
        raw = np.asarray(mask)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a {ndim}-D boolean array") from exc
    if raw.ndim != ndim:
        want = "(len(v),)" if ndim == 1 else "(len(v), n_parameter)"
        raise ValueError(f"{name} must be a {ndim}-D boolean array {want}, got shape {raw.shape}")
    if raw.dtype.kind in "iu" and raw.size and not np.all((raw == 0) | (raw == 1)):
        raise ValueError(f"{name} must hold booleans or 0/1, got values {np.unique(raw)[:5]}")
    if raw.dtype.kind not in "biu":
        raise ValueError(f"{name} must hold booleans or 0/1, got {_kind_name(raw)}")
    if rows is not None and raw.shape[0] != rows:
        raise ValueError(
            f"{name} has {raw.shape[0]} rows but {rows_name} has {rows} points; the first axis "
            f"of {name} runs over {rows_name}"
        )
    return raw.astype(bool)


def check_broadcast(**arrays) -> None:
    """The named arrays must broadcast together (scalars or equal lengths)."""
    shapes = {k: np.shape(a) for k, a in arrays.items()}
    try:
        np.broadcast_shapes(*shapes.values())
    except ValueError:
        text = ", ".join(f"{k} {s}" for k, s in shapes.items())
        raise ValueError(f"arguments of mismatched lengths: {text}") from None


def check_window(v, tau, limit: float = MAX_WINDOW) -> None:
    """The incubation window v*tau (lattice spacings) must fit in the samples: v*tau <= limit.

    ``psi`` and ``incubation_admissible`` share this bound, so both accept the same (v, tau).
    """
    vmax = float(np.max(v))
    tmax = float(np.max(tau))
    if vmax * tmax > limit:
        raise ValueError(
            f"v*tau must be <= {limit:g} lattice spacings (window of the samples ahead of the "
            f"tip); got v = {vmax:g}, tau = {tmax:g}: v*tau = {vmax * tmax:g}"
        )


def as_sampling(step, extent, names=("ahead_step", "ahead_extent")) -> tuple[float, float]:
    """Sampling ahead of the tip: 0 < step <= 0.25 and extent/step an integer >= 2 (spacings).

    ``names`` are the caller's argument names, for the messages.
    """
    sname, ename = names
    step = as_positive_scalar(step, sname, "lattice spacings")
    extent = as_positive_scalar(extent, ename, "lattice spacings")
    if step > 0.25:
        raise ValueError(f"{sname} must be in (0, 0.25] lattice spacings, got {step}")
    n = extent / step
    if n < 2 or abs(n - round(n)) > 1e-9 * n:
        raise ValueError(f"{ename} / {sname} must be an integer >= 2, got {extent} / {step}")
    return step, extent


def as_derivative_order(n, allowed=(0, 1, 2)) -> int:
    """A derivative order among ``allowed`` (an integer, not a bool or a string)."""
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n not in allowed:
        raise ValueError(f"derivative must be one of {allowed}; got {n!r}")
    return int(n)


def as_speed_bracket(lo, hi) -> tuple[float, float]:
    """A bracket of speeds 0 < lo < hi < 1 (units of v_c) for a root search."""
    lo, hi = as_speed(lo, "lo"), as_speed(hi, "hi")
    if not lo < hi:
        raise ValueError(f"lo must be < hi (a bracket of speeds); got lo = {lo}, hi = {hi}")
    return lo, hi


def squeeze_grid(out: np.ndarray, vv: np.ndarray, pp: np.ndarray) -> np.ndarray:
    """Drop the axes of a (speeds, parameters) result whose input was a scalar."""
    if vv.ndim == 0 and pp.ndim == 0:
        return out[0, 0]
    if vv.ndim == 0:
        return out[0]
    if pp.ndim == 0:
        return out[:, 0]
    return out
