"""The horizontal-link functionals (the criteria's ``link_demand`` on ``LinkHistory``'s
vectorised numerics, what the stages write as ``link_strength_needed``) against the slow
reference path (tests/links/oracle.py), an independent dense evaluation, and the brittle closed
route sup_eta |w(eta + 1) - w(eta)|.

Rows as the profiles stage stores them (default grid: eta on [-20, 40] at step 1/32), from
``atlas.profile_summary``. Units: eta in lattice spacings, delta in u0, rho in u_s, tau and D
in 1/v_c, d in lattice spacings.
"""

from __future__ import annotations

import numpy as np
import pytest

import atlas
import atlas.criteria.structural_temporal as structural_temporal
import atlas.links.strength as links
from atlas.links.strength import (
    history_from_rows,
    link_demand,
    link_strength_needed_from_rows,
    link_strength_rows,
)
from tests.links import former, oracle

SPEEDS = (0.03, 0.14, 0.22, 0.275, 0.5, 0.92)
ETA = np.arange(-20.0, 40.0 + 1e-9, 1.0 / 32.0)
GRIDS = {
    "incubation": {"tau": np.array([0.05, 0.5, 1.0, 2.0, 5.0, 10.0])},
    "tuler_butcher": {"D": np.array([0.005, 0.03, 0.1, 0.5, 1.0])},
    "generalised_tuler_butcher": {
        "D": np.array([0.005, 0.03, 0.1, 1.0]),
        "p": np.array([1.0, 1.5, 2.0, 3.0]),
    },
    "structural_temporal": {
        "tau": np.array([0.05, 1.0, 5.0, 10.0]),
        "d": np.array([0.25, 0.5, 1.0, 2.0]),
    },
}


@pytest.fixture(scope="module")
def rows():
    s = atlas.profile_summary(np.array(SPEEDS), ETA)
    return s


def _history(s, i):
    return history_from_rows(
        SPEEDS[i],
        ETA,
        s["w"][i],
        s["B"][i],
        s["wave_number_ahead"][i],
        s["wave_amplitude_ahead"][i],
        s["wave_number_behind"][i],
        s["wave_amplitude_behind"][i],
    )


@pytest.mark.parametrize(
    "name", ["brittle", "incubation", "tuler_butcher", "generalised_tuler_butcher"]
)
def test_link_demand_equals_the_reference_path(rows, name):
    # Same spline (the batched not-a-knot solve per unit cell gives the reference's
    # coefficients), same screening rule and refinement: only rounding differs, and the golden
    # section stops at a bracket of 6e-7 screening steps (value error ~1e-15). Measured:
    # <= 6e-13 relative (IT), <= 3e-15 (TB), 0 to 3e-16 (brittle, generalised TB); 1e-10 leaves
    # room for the order of floating-point sums.
    grid = GRIDS.get(name, {})
    for i in range(len(SPEEDS)):
        ref = oracle.reference_link_demand(name, _history(rows, i), grid)
        fast = link_demand(name, _history(rows, i), grid)
        np.testing.assert_allclose(fast, ref, rtol=1e-10, err_msg=f"{name} v={SPEEDS[i]}")


def test_generalised_tb_at_p_2_is_tb(rows):
    # (1/v) int (|delta|/x - 1)_+^p = D at p = 2 is TB's link equation: the general-p bisection
    # (direct sums) and TB's (cumulative sums of |delta|, |delta|^2) differ by rounding only
    for i in range(len(SPEEDS)):
        D = GRIDS["generalised_tuler_butcher"]["D"]
        g = link_demand(
            "generalised_tuler_butcher", _history(rows, i), {"D": D, "p": np.array([2.0])}
        )[:, 0]
        tb = link_demand("tuler_butcher", _history(rows, i), {"D": D})
        np.testing.assert_allclose(g, tb, rtol=1e-12)


def _dense_double_mean_sup(h, tau, d, sub=16):
    """sup |(1/(L d)) int_0^L int_0^d delta(eta + eta' + s) ds d eta| by the trapezoid rule on
    the spline at step h/sub (cumulative sums), the window end by linear interpolation of the
    twice-integrated delta, and the far field (waves times both sinc factors)."""
    hf = h.step / sub
    x = np.arange(h.eta0, h.end + 0.5 * hf, hf)
    f = oracle.spline(h)(x)
    intf = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * hf)])
    out = np.empty((tau.size, d.size))
    for b, dd in enumerate(d):
        q = int(round(dd / hf))
        smooth = (intf[q:] - intf[:-q]) / dd
        K = np.concatenate([[0.0], np.cumsum(0.5 * (smooth[1:] + smooth[:-1]) * hf)])
        xs = x[: smooth.size]
        far = h.smoothed(float(dd)).far_sup(h.v * tau)
        for a, L in enumerate(h.v * tau):
            ok = xs + L <= xs[-1]
            m = np.abs(np.interp(xs[ok] + L, xs, K) - K[ok]) / L
            out[a, b] = max(float(m.max()), float(far[a]))
    return out


def test_structural_temporal_against_a_dense_double_mean(rows):
    # Independent route: the double mean by cumulative trapezoid sums at step 1/512 (no
    # screening, no refinement). Its own error: the trapezoid rule across the spline's
    # derivative jumps at the cell ends and the linear interpolation, measured 2e-5 relative
    # at v = 0.03 (1e-5 at 0.05, <= 5e-6 from 0.14 up) by halving the step; 5e-5 covers it.
    for i in (0, 1, 3, 4):
        h = _history(rows, i)
        g = GRIDS["structural_temporal"]
        fast = link_demand("structural_temporal", _history(rows, i), g)
        dense = _dense_double_mean_sup(h, g["tau"], g["d"])
        np.testing.assert_allclose(fast, dense, rtol=5e-5, err_msg=f"v={SPEEDS[i]}")


def test_structural_temporal_off_the_grid_step(rows):
    # d not a multiple of the step (1/32): the smoothed history is resampled at the grid
    # points and splined per cell (LinkHistory.smoothed), against the reference path's
    # smoothing by the scipy antiderivative and its stride-1, 40-step window sup. Measured
    # <= 4.0e-9 relative over the six speeds (the golden sections' different step counts, 14
    # against 40, and the screening strides: as on the grid step,
    # test_screening_stride_changes_the_work_not_the_answer); tolerance 1e-7.
    g = {"tau": np.array([0.05, 1.0, 5.0]), "d": np.array([0.3, 1.01])}
    for i in (1, 3, 4):
        h = _history(rows, i)
        got = link_demand("structural_temporal", h, g)
        ref = oracle.reference_link_demand("structural_temporal", h, g)
        np.testing.assert_allclose(got, ref, rtol=TOL_OFF_GRID, err_msg=f"v={SPEEDS[i]}")


TOL_OFF_GRID = 1e-7


def test_screening_stride_changes_the_work_not_the_answer(rows, monkeypatch):
    # Every screened local maximum within (stride h)^2 max|m''|/8 of the best is refined by
    # golden section on a bracket of two screening steps. The default stride (2) and stride 1
    # refine to the same maxima up to the refinement's accuracy: LINK_GOLDEN_STEPS = 14 leaves
    # <= 7.4e-9 relative (measured against 24 steps on the default grid), and the strides'
    # own difference on the default grid is <= 2.9e-8 absolute (~2e-8 relative at rho ~ 1.5);
    # tolerance 5e-8. (At stride 4 the lowest speeds' brackets can hold several maxima: low
    # by up to 1.8e-3 at v = 0.02; docs/accuracy.md, criteria.)
    g = GRIDS["structural_temporal"]
    for i in (0, 2, 4):
        base = link_demand("structural_temporal", _history(rows, i), g)
        monkeypatch.setattr(structural_temporal, "LINK_STRIDE", 1)
        fine = link_demand("structural_temporal", _history(rows, i), g)
        monkeypatch.setattr(structural_temporal, "LINK_STRIDE", 2)
        np.testing.assert_allclose(base, fine, rtol=5e-8)


def _vertex(y, i):
    a, b, c = y[i - 1], y[i], y[i + 1]
    den = a - 2 * b + c
    return b if den == 0 else b - 0.125 * (c - a) ** 2 / den


@pytest.mark.parametrize("v", [0.3, 0.5, 0.7, 0.9])
def test_brittle_rho_from_the_stage_rows_is_the_dense_sup(v):
    # The closed route: rho*_brittle = sup_eta |w(eta + 1) - w(eta)|, from atlas.profile
    # directly at step 1/1024 on [-200, 60] (the waves' crests behind reach the far-field sup
    # B + 2A|sin(k/2)| every period; parabolic vertex, error ~1e-7), against the profiles
    # stage's route (rows at step 1/32 on [-20, 40], per-cell spline, far field from the
    # stored amplitudes and the tail remainder bound). Measured <= 3e-7; tolerance 1e-6.
    e = np.arange(-200.0, 60.0, 1.0 / 1024.0)
    y = np.abs(atlas.profile(v, e + 1.0) - atlas.profile(v, e))
    i = int(np.argmax(y))
    dense = _vertex(y, i)
    s = atlas.profile_summary(np.array([v]), ETA)
    rho = link_strength_rows(
        "brittle",
        {},
        np.ones(1),
        np.array([v]),
        ETA,
        s["w"],
        s["B"],
        s["wave_number_ahead"],
        s["wave_amplitude_ahead"],
        s["wave_number_behind"],
        s["wave_amplitude_behind"],
    )
    assert float(rho[0]) == pytest.approx(dense, abs=1e-6)


def test_rows_route_equals_the_per_speed_route(rows):
    # link_strength_rows (the stages) against link_strength_needed_from_rows (the per-speed
    # reference the stage used to call), with the criterion's ratio at those points
    tau = GRIDS["incubation"]["tau"]
    ratio = atlas.psi(np.array(SPEEDS), tau)
    fast = link_strength_rows(
        "incubation",
        {"tau": tau},
        ratio,
        np.array(SPEEDS),
        ETA,
        rows["w"],
        rows["B"],
        rows["wave_number_ahead"],
        rows["wave_amplitude_ahead"],
        rows["wave_number_behind"],
        rows["wave_amplitude_behind"],
    )
    assert fast.shape == (len(SPEEDS), tau.size)
    for i in range(len(SPEEDS)):
        ref = link_strength_needed_from_rows(
            "incubation",
            {"tau": tau},
            ratio[i],
            SPEEDS[i],
            ETA,
            rows["w"][i],
            rows["B"][i],
            rows["wave_number_ahead"][i],
            rows["wave_amplitude_ahead"][i],
            rows["wave_number_behind"][i],
            rows["wave_amplitude_behind"][i],
        )
        np.testing.assert_allclose(fast[i], ref, rtol=1e-10)


def test_nan_ratio_gives_nan_and_nonpositive_gives_inf():
    r = links.rho_from_demand(np.array([2.0, 2.0, 2.0]), np.array([np.nan, 0.0, 0.5]))
    assert np.isnan(r[0]) and np.isinf(r[1]) and r[2] == pytest.approx(4.0)


def _window_pieces(rows, i, d):
    """The structural-temporal window's antiderivative (of delta_d) at speed SPEEDS[i]."""
    pc = links._delta_pieces(_history(rows, i))
    return pc.integral().shift_difference(d).integral()


@pytest.mark.parametrize("i", [0, 3, 5])
def test_candidate_bound_holds_on_its_bracket(rows, i):
    # The pruning of window-maximum candidates (links._overshoot with links._local_curvature)
    # is only exact if the bound is: the dense maximum of |m| on each screened local maximum's
    # bracket of two screening steps never exceeds the sample plus the bound. Dense step
    # (4/32)/400, so the dense maximum is within ~1e-8 of the true one below it: the check
    # cannot pass by under-sampling a bound that is too small by more than that.
    stride = structural_temporal.LINK_STRIDE
    for d in (0.25, 2.0):
        F = _window_pieces(rows, i, d)
        L = SPEEDS[i] * np.array([0.05, 1.0, 5.0, 10.0])
        m, _ = former.shifted_difference(F, L, stride)
        m /= L[:, None]
        step = stride * F.h
        for j in range(L.size):
            row = m[j]
            ok = np.isfinite(row)
            cols = np.flatnonzero(ok[1:-1] & ok[2:] & ok[:-2]) + 1
            peak = cols[(row[cols] >= row[cols - 1]) & (row[cols] >= row[cols + 1])]
            assert peak.size
            sides = np.stack([row[peak - 1], row[peak + 1]])
            bound = row[peak] + links._overshoot(
                row[peak],
                sides,
                step,
                links._local_curvature(F, np.full(peak.size, L[j]), peak, stride),
            )
            for c, b in zip(peak, bound, strict=True):
                e = F.eta0 + np.linspace((c - 1) * step, (c + 1) * step, 801)
                dense = np.abs((F.at(e + L[j]) - F.at(e)) / L[j]).max()
                assert dense <= b + 1e-12, (d, L[j], c)


@pytest.mark.parametrize("seed", range(4))
def test_per_cell_spline_is_scipys_bit_for_bit(rows, seed):
    """The written-out not-a-knot spline of the history's cells is SciPy's CubicSpline, the
    same numbers bit for bit (the same operations in the same order, the same banded solve):
    on random columns of 4..40 points, uniform (the links' cells) and uneven, of magnitudes
    1e-8..1e2, and on every cell of a stored history."""
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(seed)
    for trial in range(25):
        n, k = int(rng.integers(4, 41)), int(rng.integers(1, 70))
        x = np.sort(rng.uniform(-5, 5, n)) if trial % 2 else -20.0 + np.arange(n) / 32.0
        y = rng.normal(size=(n, k)) * 10.0 ** rng.uniform(-8, 2)
        assert np.array_equal(links._not_a_knot(x, y), CubicSpline(x, y, axis=0).c)
    h = _history(rows, seed)
    m = 32
    ncell = (h.delta.size - 1) // m
    cols = np.arange(ncell)[None, :] * m + np.arange(m + 1)[:, None]
    whole = CubicSpline(h.eta[: m + 1], h.delta[cols], axis=0).c.reshape(4, -1, order="F")
    parts = [whole]
    if ncell * m < h.delta.size - 1:  # a short last cell
        parts.append(CubicSpline(h.eta[ncell * m :], h.delta[ncell * m :]).c)
    want = np.concatenate(parts, axis=1)
    assert np.array_equal(h.pieces.coef[:, :-1], want[2::-1])
