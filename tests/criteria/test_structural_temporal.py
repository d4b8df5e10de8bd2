"""Structural-temporal criterion (Petrov & Morozov): Psi_ST(v; tau, d) and its admissibility.

Units: k = M = 1, spacing 1, v_c = 1; tau in 1/v_c, d in lattice spacings; Psi = u_s/u0.

Independent references used here:
- the incubation-time criterion (d -> 0) and Novozhilov's spatial mean W(d)/d (tau -> 0);
- a 1-D quad of w against the exact kernel of the double mean: int_0^L int_0^d w(eta + s)
  = int w(x) K(x) dx with K(x) = min(x, L, d, L + d - x)_+ (a trapezoid), w from the
  Wiener-Hopf solution (never the samples, W or Q);
- brute-force double means from the closed-form W (steady_state(v).integral) with Gauss-Legendre
  in eta, for the admissibility margin;
- a single wave A cos(k eta + phi), whose double mean has the closed-form sup
  A |sinc(k L/2)| |sinc(k d/2)|.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import atlas
from atlas.criteria import get_criterion
from atlas.criteria.incubation import incubation_from_samples, psi_from_samples
from atlas.criteria.structural_temporal import (
    STRUCTURAL_TEMPORAL,
    _double_mean,
    _Q_table,
    _screen_double_means,
    double_mean_excess,
    far_double_mean_sup,
    structural_temporal_from_samples,
)
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.samples import AheadSamples, ahead_samples

TAU = np.arange(0.05, 10.0 + 1e-9, 0.05)
D_VALUES = np.array([0.25, 0.5, 1.0, 2.0])


def _psi_kernel_quad(v, tau, d):
    """(1/(L d)) int w(x) K(x) dx, K = min(x, L, d, L + d - x)_+, by quad on the exact w,
    split at the kernel's corners and at the integers (w'' jumps there, eq:orig)."""
    st = steady_state(v)
    L = v * tau
    top = L + d
    pts = sorted({min(L, d), max(L, d)} | {float(k) for k in range(1, int(top) + 1) if k < top})

    def f(x):
        return float(st.w(np.array([x]))[0]) * max(0.0, min(x, L, d, L + d - x))

    val = quad(f, 0.0, top, points=pts, epsabs=1e-13, epsrel=1e-12, limit=400)[0]
    return val / (L * d)


@pytest.mark.parametrize(
    ("v", "tau", "d"),
    [(0.14, 5.0, 0.5), (0.2, 3.0, 2.0), (0.3, 0.5, 0.25), (0.6, 7.0, 1.0), (0.05, 17.0, 0.25)],
)
def test_psi_against_kernel_quadrature(v, tau, d):
    """Psi_ST from the Hermite-cell Q of the samples against a 1-D quad of the exact w with
    the double mean's kernel. Both use the same Wiener-Hopf solution (its own < 1e-7 error
    cancels); they differ by the cubic-Hermite error of W between samples, <= step^4
    max|w'''|/384 ~ 1e-11 per unit w''', and quad's 1e-12: measured <= 4.3e-10 (v = 0.05,
    where w''' is largest); 2e-9."""
    got = structural_temporal_from_samples(ahead_samples(v), [tau], [d])[0][0, 0]
    np.testing.assert_allclose(got, _psi_kernel_quad(v, tau, d), rtol=0, atol=2e-9)


@pytest.mark.parametrize("v", (0.05, 0.14, 0.2, 0.3, 0.6))
def test_d_to_zero_gives_incubation_time(v):
    """d -> 0: Psi_ST -> Psi (eq:itchain), with |Psi_ST - Psi| <= d sup|w| / L (Psi_ST is the
    mean over s in [0, d] of window means shifted by s, each moving at rate
    |w(L + s) - w(s)|/L <= 2 sup|w|/L); and the same masks away from tau*."""
    s = ahead_samples(v)
    d = 1e-4
    got, ok = structural_temporal_from_samples(s, TAU, [d])
    psi, ok_it = incubation_from_samples(s, TAU)
    bound = d * 1.3 / (v * TAU)  # sup|w| <= 1.3 at these speeds (peak_ahead)
    assert np.all(np.abs(got[:, 0] - psi) <= bound + 1e-12)
    # masks: the same except within the O(d) shift of the admissibility edge tau*
    t_star = float(atlas.tau_star(v))
    far_from_edge = np.abs(TAU - t_star) > 0.05
    np.testing.assert_array_equal(ok[far_from_edge, 0], ok_it[far_from_edge])


@pytest.mark.parametrize("v", (0.14, 0.3, 0.6))
@pytest.mark.parametrize("d", (0.25, 1.0, 2.0))
def test_tau_to_zero_gives_novozhilov_mean(v, d):
    """tau -> 0: Psi_ST -> W(d)/d (Novozhilov's spatial mean; W = atlas.profile_integral),
    with the first correction (L/(2d)) (w(d) - 1): the remainder is O(L^2 sup|w'|/d)."""
    L = v * np.array([1e-3, 1e-2])
    got = structural_temporal_from_samples(ahead_samples(v), L / v, [d])[0][:, 0]
    W_d = float(atlas.profile_integral(v, [d])[0])
    w_d = float(atlas.profile(v, [d])[0])
    taylor = W_d / d + L / (2 * d) * (w_d - 1.0)
    # |w'| <= 2 at these speeds; rounding of the Q combination ~1e-15 * 3 / (L d) <= 1e-11
    np.testing.assert_allclose(got, taylor, rtol=0, atol=np.max(2.0 * L**2 / d) + 1e-10)
    # and the limit itself: the first-order term is what separates them
    assert np.all(np.abs(got - W_d / d) <= L / (2 * d) * abs(w_d - 1.0) + 2.0 * L**2 / d + 1e-10)


def _exact_margin(v, tau, d):
    """max over a 1/256 grid of eta' in (0, 30] of the double mean minus Psi_ST, from the
    closed-form W with 16-point Gauss-Legendre in eta (W is smooth there to ~1e-12); and the
    tip slope m'(0+) = [W(L + d) - W(L) - W(d)]/(L d), whose sign decides just ahead."""
    st = steady_state(v)
    L = v * tau
    x, wq = np.polynomial.legendre.leggauss(16)
    cells = max(1, int(np.ceil(L / 0.25)))
    a = np.linspace(0.0, L, cells + 1)
    nodes = (0.5 * (a[1:] - a[:-1])[:, None] * (x[None, :] + 1) + a[:-1, None]).ravel()
    weights = (0.5 * (a[1:] - a[:-1])[:, None] * wq[None, :]).ravel()
    e = np.arange(0.0, 30.0, 1.0 / 256.0)
    pts = e[:, None] + nodes[None, :]
    inner = (st.integral((pts + d).ravel()) - st.integral(pts.ravel())).reshape(pts.shape)
    m = inner @ weights / (L * d)
    slope = float(
        st.integral(np.array([L + d]))[0]
        - st.integral(np.array([L]))[0]
        - st.integral(np.array([d]))[0]
    ) / (L * d)
    return float(np.max(m[1:]) - m[0]), slope


@pytest.mark.parametrize(
    ("v", "tau", "d"),
    [
        (0.14, 2.0, 0.25),
        (0.14, 5.0, 0.25),
        (0.2, 1.0, 0.25),
        (0.2, 3.0, 0.5),
        (0.05, 5.0, 0.5),
        (0.3, 2.0, 1.0),
    ],
)
def test_admissibility_sign_matches_exact_double_means(v, tau, d):
    """double_mean_excess decides admissibility by its sign: it agrees with brute-force double
    means from the exact W (far field aside: the windows here stay inside eta < 30 + L + d and
    the waves' far-field bound is checked separately)."""
    s = ahead_samples(v)
    psi, ok = structural_temporal_from_samples(s, [tau], [d])
    margin, slope = _exact_margin(v, tau, d)
    exact_ok = (psi[0, 0] > 0) and margin < 0 and slope < 0
    far = far_double_mean_sup(s, [v * tau], [d])[0]
    # margins here are > 1e-4 in size (checked), far above the 1/256 grid's O(step^2 m'') and
    # the profile's 1e-7, so the sign is unambiguous
    assert abs(margin) > 1e-4
    assert bool(ok[0, 0]) == (exact_ok and far < psi[0, 0])


def test_far_field_bound_is_the_sup_for_one_wave():
    """A cos(k eta + phi) averaged over a window L and a length d: the double mean is
    A sinc(kL/2) sinc(kd/2) cos(k (eta' + (L + d)/2) + phi), whose sup over eta' is
    A |sinc(kL/2)| |sinc(kd/2)| (far_double_mean_sup, zero remainder)."""
    k, A = 7.455, 0.2136  # the wave ahead at v = 0.2
    step = 1.0 / 256.0
    eta = np.arange(0, int(60 / step) + 1) * step
    phi = 0.3
    w = A * np.cos(k * eta + phi)
    W = A / k * (np.sin(k * eta + phi) - np.sin(phi))
    s = AheadSamples(0.2, step, w, W, -A * k * np.sin(phi), np.array([k]), np.array([A]), 0.0)
    q = _Q_table(s)
    for L, d in ((0.3, 0.25), (1.0, 0.5), (2.5, 2.0)):
        e = np.arange(0.0, 20.0, 1e-3)
        m = _double_mean(q, e, L, d)
        bound = far_double_mean_sup(s, [L], [d])[0]
        # the grid in eta' (1e-3) resolves the max to A k^2 (1e-3)^2 / 8 ~ 1e-6; Q exact to
        # the Hermite error ~step^4 A k^4 / 384 ~ 1e-11
        np.testing.assert_allclose(np.max(m), bound, rtol=0, atol=2e-6)


def test_structural_length_smooths_the_overshoot():
    """What d changes: at v = 0.05 (brittle- and, for tau < 17.4, IT-rejected: w overshoots
    1 in a narrow zone and short waves run ahead) d = 1 admits every tau of the default grid,
    while d = 0.25 admits none; at v = 0.3 (brittle-admissible) every (tau, d) is admitted."""
    _, ok = structural_temporal_from_samples(ahead_samples(0.05), TAU, D_VALUES)
    assert not ok[:, 0].any() and ok[:, 2].all() and ok[:, 3].all()
    _, ok = structural_temporal_from_samples(ahead_samples(0.3), TAU, D_VALUES)
    assert ok.all()


def test_window_must_fit_in_the_samples():
    """v tau + d beyond extent - 10: a ValueError naming tau and d (never a clipped W)."""
    s = ahead_samples(0.5)  # extent 60: v tau + d <= 50
    structural_temporal_from_samples(s, [95.0], [2.0])  # 47.5 + 2 fits
    with pytest.raises(ValueError, match=r"tau = 100.*d = 2"):
        structural_temporal_from_samples(s, [100.0], [2.0])
    with pytest.raises(ValueError, match=r"\bd\b"):
        atlas.psi_structural(0.5, 1.0, 0.0)
    with pytest.raises(ValueError, match=r"\btau\b"):
        atlas.psi_structural(0.5, -1.0, 1.0)


def test_criterion_interface():
    """Registered; shapes (ntau, nd); Psi may be <= 0 (declared); d <= 0 refused by the grid."""
    crit = get_criterion("structural_temporal")
    assert crit is STRUCTURAL_TEMPORAL and crit.ratio_may_be_nonpositive
    grid = crit.validate_grid({"tau": [0.5, 1.0, 2.0], "d": [0.25, 1.0]})
    ev = crit.evaluate(ahead_samples(0.2), grid)
    assert ev.ratio.shape == ev.admissible.shape == (3, 2)
    np.testing.assert_allclose(
        ev.ratio, atlas.psi_structural(0.2, [0.5, 1.0, 2.0], [0.25, 1.0])[0], rtol=1e-14
    )
    with pytest.raises(ValueError, match=r"\bd\b"):
        crit.validate_grid({"tau": [1.0], "d": [0.0]})


def test_psi_matches_psi_of_the_incubation_samples_route_at_small_d():
    """psi_from_samples (W_at) and the Q route share the samples: at d = 1e-6,
    Psi_ST = Psi + (d/(2L)) (w(L) - 1) + O(d^2) (differentiate the mean over the shift s);
    the Q combination's rounding is ~1e-16 Q(L + d)/(L d) <= 1e-9 here."""
    s = ahead_samples(0.3)
    tau = np.array([0.5, 2.0, 8.0])
    L, d = 0.3 * tau, 1e-6
    got = structural_temporal_from_samples(s, tau, [d])[0][:, 0]
    first_order = psi_from_samples(s, tau) + d / (2 * L) * (s.w_at(L) - 1.0)
    np.testing.assert_allclose(got, first_order, rtol=0, atol=1e-9)
    assert double_mean_excess(s, L, np.full(3, d), got).max() < 0


@pytest.mark.parametrize("v", (0.2, 0.26, 0.3, 0.6))
def test_brittle_limit_through_the_interface(v):
    """tau, d -> 0 (the declared brittle_limit) gives the brittle mask away from the
    threshold 0.2741 (at v = 0.2 and 0.26 w > 1 over 0.44 and ~0.1 spacings ahead, far longer
    than v tau + d = 2e-4; at 0.3, 0.6 w < 1 ahead)."""
    crit = STRUCTURAL_TEMPORAL
    assert crit.brittle_limit == {"tau": 0.0, "d": 0.0}
    ev = crit.evaluate(ahead_samples(v), crit.validate_grid({"tau": [1e-4], "d": [1e-4]}))
    assert bool(ev.admissible[0, 0]) == bool(atlas.brittle_admissible(v))
    np.testing.assert_allclose(ev.ratio[0, 0], 1.0, rtol=0, atol=1e-3)


# --- other lattices (every public function takes lattice=) ---------------------------------------
def test_public_functions_take_the_lattice():
    """chain(0.2, 0.7): Psi_ST against an independent double quadrature of the lattice's own
    profile (scipy dblquad on steady_state(v, lattice).w; agreement 2e-14 measured, tolerance
    1e-10 for the cubic-Hermite W of the samples, O(step^4)); d -> 0 gives the lattice's IT
    Psi (the O(d) term: |dPsi| <= d max|w'|, d = 1e-6, tolerance 1e-5); lattice=None is
    Slepyan's chain bit for bit; the masks come from the same samples."""
    from scipy.integrate import dblquad

    from atlas.criteria.incubation import psi
    from atlas.criteria.structural_temporal import psi_structural, structural_temporal_admissible
    from atlas.lattices.chain import chain
    from atlas.solver.wiener_hopf import steady_state

    lat = chain(0.2, 0.7)
    v, tau, d = 0.6, 1.5, 0.5
    s = steady_state(v, lattice=lat)
    L = v * tau
    val, _ = dblquad(
        lambda x, e: float(s.w(np.array([e + x]))[0]), 0, L, 0, d, epsabs=1e-12, epsrel=1e-12
    )
    assert abs(psi_structural(v, tau, d, lattice=lat)[0, 0, 0] - val / (L * d)) < 1e-10
    vv, tt = np.array([0.3, 0.6]), np.array([0.5, 2.0])
    assert (
        np.max(
            np.abs(psi_structural(vv, tt, 1e-6, lattice=lat)[:, :, 0] - psi(vv, tt, lattice=lat))
        )
        < 1e-5
    )
    assert np.array_equal(psi_structural(vv, tt, 0.5, lattice=None), psi_structural(vv, tt, 0.5))
    # the lattice is really used: chain(0.2, 0.7) is not Slepyan's chain
    assert (
        np.max(np.abs(psi_structural(vv, tt, 0.5, lattice=lat) - psi_structural(vv, tt, 0.5)))
        > 1e-2
    )
    mask = structural_temporal_admissible(vv, tt, [0.25, 1.0], lattice=lat)
    assert mask.shape == (2, 2, 2) and mask.dtype == bool
    with pytest.raises(ValueError, match="top speed 0.7694153625"):
        psi_structural(0.8, 1.0, 0.5, lattice=chain(-0.1, 2.0))


def _screen_numpy(q, idx, L, d):
    """The former NumPy screening of double_mean_excess: (pairs x points) matrices."""

    def shifted(offset):  # Q(idx h + offset), shape (noffset, nidx)
        t = offset / q.step
        j = np.floor(t).astype(np.intp)
        u = (t - j)[:, None]
        i = np.minimum(idx[None, :] + j[:, None], q.coef.shape[1] - 1)
        u = np.where(i < idx[None, :] + j[:, None], 1.0, u)
        c = q.coef
        return q.nodes[i] + u * (c[0, i] + u * (c[1, i] + u * (c[2, i] + u * c[3, i])))

    m = (shifted(L + d) - shifted(d) - shifted(L) + q.nodes[idx][None, :]) / (L * d)[:, None]
    inner = (m[:, 1:-1] >= m[:, :-2]) & (m[:, 1:-1] >= m[:, 2:])
    cand = np.where(inner, m[:, 1:-1], -np.inf)
    jg = np.argmax(cand, axis=1) + 1
    return cand[np.arange(L.size), jg - 1], jg


@pytest.mark.parametrize("v", [0.02, 0.3, 0.9])
def test_compiled_screening_equals_the_numpy_form(v):
    # the compiled screening must give the NumPy form's numbers bit for bit (same operations
    # in the same order): exact equality, including the windows that reach the samples' end
    s = ahead_samples(v)
    q = _Q_table(s)
    L = np.repeat(v * TAU[::7], D_VALUES.size)
    d = np.tile(D_VALUES, TAU[::7].size)
    idx = np.arange(1, q.coef.shape[1], 4)  # to the end: windows past it take its last value
    got_best, got_at = _screen_double_means(q.nodes, q.coef, q.step, idx, L, d)
    want_best, want_at = _screen_numpy(q, idx, L, d)
    np.testing.assert_array_equal(got_at, want_at)
    np.testing.assert_array_equal(got_best, want_best)


def _golden_numpy(q, a, b, L, d, steps):
    """The former NumPy refinement of double_mean_excess (all brackets at once)."""
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    c, e = b - g * (b - a), a + g * (b - a)
    fc, fe = _double_mean(q, c, L, d), _double_mean(q, e, L, d)
    for _ in range(steps):
        left = fc > fe
        b = np.where(left, e, b)
        a = np.where(left, a, c)
        c, e = b - g * (b - a), a + g * (b - a)
        fc, fe = _double_mean(q, c, L, d), _double_mean(q, e, L, d)
    return np.maximum(fc, fe)


@pytest.mark.parametrize("v", [0.02, 0.3, 0.9])
def test_compiled_refinement_equals_the_numpy_form(v):
    # bit for bit, brackets anywhere in the samples (past the end Q takes its last cell)
    from atlas.criteria.structural_temporal import _golden_double_means

    s = ahead_samples(v)
    q = _Q_table(s)
    rng = np.random.default_rng(2)
    L = v * rng.uniform(0.05, 10.0, size=200)
    d = rng.choice(D_VALUES, size=200)
    mid = rng.uniform(0.02, s.extent - 0.02, size=200)
    a, b = mid - 1.0 / 64.0, mid + 1.0 / 64.0
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    got = _golden_double_means(q.nodes, q.coef, q.step, a, b, L, d, 40, g)
    np.testing.assert_array_equal(got, _golden_numpy(q, a, b, L, d, 40))
