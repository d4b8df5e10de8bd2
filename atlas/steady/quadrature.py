"""An independent route to the steady profile: direct quadrature of the Wiener-Hopf integrals.

This module shares no code path with `atlas.solver.wiener_hopf` (no FFT, no rational split of the
kernel, no use of `atlas.lattices.roots`); it exists to check that code and to benchmark it
Units: spacing 1, k = M = 1, v_c = 1, u normalised by u0 = u(0) = 1.

Method (physics.md, paper eq:orig):

1. L0(xi) = L (1 + xi^2)/xi^2, L = h/g. With the causal rule h, g -> h + i0 xi, g + i0 xi the
   boundary value on the real axis is ln L0 = m(xi) + i Arg(xi), m = ln|L0| even, and
   Arg = pi sign(xi) where h < 0 < g (0 elsewhere). For k off the real axis

       Phi(k) = (1/2 pi i) int ln L0(xi)/(xi - k) d xi,      ln L0+(k) = Phi(k)  (Im k > 0),
                                                            ln L0-(k) = -Phi(k) (Im k < 0).

   The Arg part is done in closed form, (1/2) [Log(b-k) - Log(a-k) - Log(-a-k) + Log(-b-k)] per
   interval (a, b); the modulus part, (k/(pi i)) int_0^inf m(xi)/(xi^2 - k^2) d xi, by composite
   Gauss-Legendre panels (width delta/4, geometrically graded onto the log singularities of m at
   the real roots) up to X plus the analytic tail m ~ c2/xi^2 + c4/xi^4.
2. U+(k) = L0+(k)/(1 - ik) on Im k = +delta (eta > 0) and U-(k) = -(1 + ik)/(k^2 L0-(k)) on
   Im k = -delta (eta < 0, below the double pole at k = 0). Their large-k behaviour is removed
   with functions of known transform: q = 1/(1 - ik) and p = 1/(1 + ik),

       q^n        <->  H(eta) eta^(n-1) e^(-eta)/(n-1)!,
       e^{ik} q^n <->  the same shifted to eta = 1 (the derivative jumps of u at eta = +-1
                       implied by eq:orig), and the mirror images with p for eta < 0.

   The first two coefficients are exact (u(0) = 1, u'(0) = A - 1 with A = (1/pi) int_0^inf m,
   computed here by adaptive quadrature); the others are fitted (real least squares) on
   k in [T, 4T]. The remainder decays like k^-7 and is integrated by Gauss-Legendre panels on
   [0, T] (the reflection U(-conj k) = conj U(k) folds the negative half).

Everything runs in double precision with no adaptive stopping rule hidden from the caller: the
returned `error_estimate` is the size of the fit residual at k = T times T (the truncated tail)
times the contour factor e^{delta |eta|}.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np
from scipy.integrate import quad
from scipy.optimize import brentq

from atlas.core.validation import as_finite, as_speeds

__all__ = [
    "kernel_log_modulus",
    "kernel_roots",
    "arg_intervals",
    "tip_slope_quad",
    "profile_quad",
    "QuadProfile",
]

_GL_N = 12
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_GL_N)


# ---------------------------------------------------------------------------------------------
# kernel on the real axis (written from the definitions, not imported)
# ---------------------------------------------------------------------------------------------
def _h_over_k2(x, v):
    s = np.sinc(np.asarray(x, dtype=float) / (2.0 * np.pi))  # sin(x/2)/(x/2)
    return s * s - v * v


def _g(x, v):
    x = np.asarray(x, dtype=float)
    return 1.0 + 4.0 * np.sin(0.5 * x) ** 2 - v * v * x * x


def kernel_log_modulus(xi, v: float) -> np.ndarray:
    """m(xi) = ln|L0(xi)| = ln|h/xi^2| - ln|g| + ln(1 + xi^2) (dimensionless, even in xi)."""
    xi = np.asarray(xi, dtype=float)
    return np.log(np.abs(_h_over_k2(xi, v))) - np.log(np.abs(_g(xi, v))) + np.log1p(xi * xi)


def kernel_roots(v: float, step: float = 1e-3) -> np.ndarray:
    """Positive real roots of h and g (sorted, merged) by sign changes on a grid of `step`.

    All roots lie below sqrt(5)/v (g <= 5 - v^2 xi^2). A tangent pair closer than `step` can be
    missed: fine for the generic speeds this module is used at (tests check the dispersion
    module separately).
    """
    xmax = np.sqrt(5.0) / v + 1.0
    x = np.arange(step, xmax + step, step)
    out = []
    for fn in (_h_over_k2, _g):
        y = fn(x, v)
        for i in np.flatnonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0):
            out.append(
                brentq(lambda t, f=fn: float(f(t, v)), x[i], x[i + 1], xtol=1e-15, rtol=1e-15)
            )
    return np.sort(np.array(out))


def arg_intervals(v: float, roots: np.ndarray | None = None) -> np.ndarray:
    """Intervals (a, b) of xi > 0 where h < 0 < g, i.e. Arg L0 = pi; shape (n, 2)."""
    r = kernel_roots(v) if roots is None else roots
    pts = np.concatenate([[0.0], r, [r[-1] + 1.0 if r.size else 1.0]])
    mid = 0.5 * (pts[1:] + pts[:-1])
    neg = (_h_over_k2(mid, v) < 0) & (_g(mid, v) > 0)
    return np.stack([pts[:-1][neg], pts[1:][neg]], axis=1)


def _tail_coefficients(v: float) -> tuple[float, float]:
    """m(xi) = c2/xi^2 + (c4 - 2 cos(xi)/v^4)/xi^4 + O(xi^-6) (expansion of the logs)."""
    return 1.0 + 1.0 / v**2, -0.5 + 2.5 / v**4


# ---------------------------------------------------------------------------------------------
# tip slope by adaptive quadrature
# ---------------------------------------------------------------------------------------------
def tip_slope_quad(v: float, *, x_max: float | None = None, epsabs: float = 1e-12) -> float:
    """u'(0)/u0 = (1/pi) int_0^inf ln|L0(xi)| d xi - 1 by scipy quad (physics.md).

    Breakpoints at the real roots (log singularities of the integrand) and at every multiple
    of pi (the integrand oscillates with period 2 pi); analytic tail beyond x_max from
    m ~ c2/xi^2 + (c4 - 2 cos xi / v^4)/xi^4; the default x_max = max(400, 60/v) keeps the
    neglected O(1/(v^6 x_max^5)) term below 1e-8.
    """
    if x_max is None:
        x_max = max(400.0, 60.0 / v)
    roots = kernel_roots(v)
    grid = np.unique(np.concatenate([[0.0], roots, np.arange(np.pi, x_max, np.pi), [x_max]]))
    total = 0.0
    for a, b in zip(grid[:-1], grid[1:], strict=True):
        val, _ = quad(
            lambda x: float(kernel_log_modulus(x, v)), a, b, epsabs=epsabs, epsrel=1e-12, limit=200
        )
        total += val
    c2, c4 = _tail_coefficients(v)
    # int_X^inf cos(x)/x^4 dx = -sin X/X^4 + O(X^-5)
    total += c2 / x_max + c4 / (3.0 * x_max**3) + 2.0 * np.sin(x_max) / (v**4 * x_max**4)
    return total / np.pi - 1.0


# ---------------------------------------------------------------------------------------------
# the Cauchy integral Phi(k) off the real axis
# ---------------------------------------------------------------------------------------------
def _panels(breaks: np.ndarray):
    a, b = breaks[:-1], breaks[1:]
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * _GL_X[None, :]
    weights = half[:, None] * _GL_W[None, :]
    return nodes.ravel(), weights.ravel()


def _xi_rule(v: float, roots: np.ndarray, x_max: float, width: float):
    """Composite Gauss-Legendre rule on [0, x_max], graded onto each root (log singularity)."""
    pts = [np.arange(0.0, x_max, width), [x_max], roots]
    grade = width * 0.2 ** np.arange(0, 24)
    for r in roots:
        # geometric grading onto the log singularity, down to panels of ~1e-12 r: the last
        # panel [r, r + 1e-12 r] is still integrated (GL error ~ 1e-14 r for ln), and its
        # nodes stay distinct from r in floating point (narrower panels would round onto r)
        gr = grade[grade > 1e-12 * max(r, 1.0)]
        pts.append(r - gr)
        pts.append(r + gr)
    br = np.unique(np.concatenate(pts))
    br = br[(br >= 0.0) & (br <= x_max)]
    return _panels(br)


@dataclass(frozen=True)
class _Kernel:
    v: float
    roots: np.ndarray
    intervals: np.ndarray
    xi: np.ndarray
    wm: np.ndarray  # weights * m(xi)
    x_max: float
    A: float  # (1/pi) int_0^inf m

    def phi(self, k: np.ndarray, chunk: int = 256) -> np.ndarray:
        """Phi(k) = (1/2 pi i) int ln L0(xi)/(xi - k) d xi for Im k != 0 (vectorised)."""
        k = np.asarray(k, dtype=complex)
        out = np.empty(k.shape, dtype=complex)
        c2, c4 = _tail_coefficients(self.v)
        X = self.x_max
        jj = np.arange(40)
        for s in range(0, k.size, chunk):
            kk = k[s : s + chunk]
            body = (1.0 / (self.xi[None, :] ** 2 - kk[:, None] ** 2)) @ self.wm
            # tail: int_X^inf (c2/x^2 + c4/x^4)/(x^2 - k^2) dx = sum_j k^2j [...] (|k| < X/2)
            z = (kk[:, None] / X) ** (2 * jj[None, :])
            tail = z @ (c2 / ((2 * jj + 3) * X**3)) + z @ (c4 / ((2 * jj + 5) * X**5))
            mod = kk / (np.pi * 1j) * (body + tail)
            arg = np.zeros(kk.shape, dtype=complex)
            for a, b in self.intervals:
                arg += 0.5 * (np.log(b - kk) - np.log(a - kk) - np.log(-a - kk) + np.log(-b - kk))
            out[s : s + chunk] = mod + arg
        return out


def _kernel(v: float, delta: float, k_fit_max: float) -> _Kernel:
    roots = kernel_roots(v)
    x_max = max(2.0 * k_fit_max + 20.0, 100.0)  # the tail series needs |k| < X/2
    # panels of width delta/2: the Cauchy kernel's pole sits >= delta away, i.e. >= 4 half-widths,
    # where 12-point Gauss-Legendre converges like (4 + sqrt 17)^-24 ~ 1e-22
    xi, w = _xi_rule(v, roots, x_max, width=delta / 2.0)
    m = kernel_log_modulus(xi, v)
    A = tip_slope_quad(v) + 1.0
    return _Kernel(v, roots, arg_intervals(v, roots), xi, w * m, x_max, A)


# ---------------------------------------------------------------------------------------------
# the profile
# ---------------------------------------------------------------------------------------------
def _basis(k: np.ndarray, side: int, n_pow, n_osc):
    """Columns q^n (side +1) or p^n (side -1), then e^{+-ik} q^n / p^n."""
    base = 1.0 / (1.0 - 1j * k) if side > 0 else 1.0 / (1.0 + 1j * k)
    ph = np.exp(1j * k) if side > 0 else np.exp(-1j * k)
    cols = [base**n for n in n_pow] + [ph * base**n for n in n_osc]
    return np.stack(cols, axis=1)


def _basis_eta(eta: np.ndarray, side: int, n_pow, n_osc) -> np.ndarray:
    """Inverse transforms of the basis columns at eta (on their side of the tip)."""
    x = eta if side > 0 else -eta
    cols = []
    for n in n_pow:
        cols.append(np.where(x > 0, x ** (n - 1) * np.exp(-x) / factorial(n - 1), 0.0))
    for n in n_osc:
        y = x - 1.0
        cols.append(
            np.where(y > 0, y ** (n - 1) * np.exp(-np.maximum(y, 0)) / factorial(n - 1), 0.0)
        )
    return np.stack(cols, axis=1)


def _U(ker: _Kernel, k: np.ndarray, side: int) -> np.ndarray:
    ph = ker.phi(k)
    if side > 0:
        return np.exp(ph) / (1.0 - 1j * k)  # U+ = L0+/(1 - ik)
    return -(1.0 + 1j * k) * np.exp(ph) / (k * k)  # U- = -(1 + ik)/(k^2 L0-), L0- = e^{-Phi}


@dataclass(frozen=True)
class QuadProfile:
    """Result of `profile_quad`: w(eta), the fitted asymptotic coefficients and an error bound."""

    v: float
    eta: np.ndarray
    w: np.ndarray
    tip_slope: float
    coefficients: dict
    error_estimate: float


N_POW = (1, 2, 3, 4, 5, 6, 7)
N_OSC = (5, 6, 7)


def _side(ker: _Kernel, eta: np.ndarray, side: int, delta: float, T: float, n_fit: int):
    A = ker.A
    exact = (1.0, A) if side > 0 else (1.0, 2.0 - A)  # u(0) = 1; u'(0+-) = A - 1
    # fit the remaining coefficients on k = t + i side delta, t in [T, 4T]
    t_fit = np.linspace(T, 4.0 * T, n_fit)
    k_fit = t_fit + 1j * side * delta
    Uf = _U(ker, k_fit, side)
    Bf = _basis(k_fit, side, N_POW, N_OSC)
    resid = Uf - Bf[:, :2] @ np.array(exact)
    M = Bf[:, 2:]
    # real coefficients (the profile is real: U(-conj k) = conj U(k)); rows weighted by t^5 so
    # that the far points (where the higher terms are small) count as much as the near ones
    wrow = (t_fit / T)[:, None] ** 5
    Ms = M * wrow
    rs = resid * wrow[:, 0]
    rows = np.concatenate([Ms.real, Ms.imag])
    rhs = np.concatenate([rs.real, rs.imag])
    col = np.linalg.norm(rows, axis=0)
    coef_s, *_ = np.linalg.lstsq(rows / col, rhs, rcond=None)
    coef = np.concatenate([exact, coef_s / col])
    fit_err = np.abs(Uf - Bf @ coef)
    # remainder on [0, T]
    width = min(delta / 2.0, 2.0 / max(1.0, float(np.max(np.abs(eta)))))
    tb = np.unique(np.concatenate([np.arange(0.0, T, width), [T]]))
    t, wt = _panels(tb)
    k = t + 1j * side * delta
    F = _U(ker, k, side) - _basis(k, side, N_POW, N_OSC) @ coef
    # u = (e^{delta |eta|}/pi) Re int_0^T F e^{-i t eta} dt + sum coef * basis(eta)
    phase = np.exp(-1j * np.outer(eta, t))
    integral = (phase @ (wt * F)).real / np.pi
    w = np.exp(delta * np.abs(eta)) * integral + _basis_eta(eta, side, N_POW, N_OSC) @ coef
    # truncation: the neglected tail is ~ |F(T)| T/6 (F ~ k^-7 beyond T)
    err = float(np.max(fit_err[: n_fit // 4]) * T / 6.0 * np.exp(delta * np.max(np.abs(eta))))
    return w, coef, err


def profile_quad(
    v: float, eta, *, delta: float | None = None, T: float = 40.0, n_fit: int = 96
) -> QuadProfile:
    """w(eta) = u/u0 by direct quadrature of the inverse Fourier integral (independent route).

    Parameters
    ----------
    v : speed in (0, 1), units of v_c.
    eta : positions (lattice spacings), nonzero (at eta = 0 a one-sided inverse transform
        returns the mean of the two limits); both signs allowed.
    delta : distance of the contours from the real axis; default min(1, 4/max|eta|) so the
        factor e^{delta |eta|} that multiplies the rounding error stays below e^4.
    T : the remainder is integrated on |Re k| < T; the fitted asymptotics cover beyond.

    Notes
    -----
    Cost: about a second per speed (a (n_k x n_xi) matrix of Cauchy kernels); no FFT.
    """

    v = float(as_speeds(v))
    eta = np.atleast_1d(as_finite(eta, "eta"))
    if np.any(eta == 0.0):
        raise ValueError("eta must be nonzero for profile_quad (lattice spacings)")
    if delta is None:
        delta = min(1.0, 4.0 / float(np.max(np.abs(eta))))
    ker = _kernel(v, delta, 4.0 * T)
    w = np.empty(eta.shape)
    coefs, err = {}, 0.0
    for side, sel in ((+1, eta > 0), (-1, eta < 0)):
        if np.any(sel):
            w[sel], c, e = _side(ker, eta[sel], side, delta, T, n_fit)
            coefs["ahead" if side > 0 else "behind"] = c
            err = max(err, e)
    return QuadProfile(v, eta, w, ker.A - 1.0, coefs, err)
