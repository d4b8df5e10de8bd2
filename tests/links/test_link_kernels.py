"""The compiled link windows (atlas.links.kernels) against the NumPy code they replaced.

The kernel must give the same numbers bit for bit (assert_array_equal, no tolerance): it
performs the same IEEE operations in the same order and skips only refinements whose bound
proves they cannot change the maximum, so any difference is a bug (a reordered sum, a fused
multiply-add, another tie rule, a pruning that is not exact), not rounding. The NumPy form is
the former ``_window_sup_fast`` (tests/links/former.py).
"""

from __future__ import annotations

import numpy as np
import pytest

import atlas
import atlas.links.strength as links
from atlas.links.strength import _Pieces
from tests.links import former


def _pieces(rng, n=400, deg=4, h=1.0 / 32):
    value = np.cumsum(rng.normal(size=n)) * h
    coef = rng.normal(size=(deg, n)) * h
    coef[:, -1] = 0.0
    return _Pieces(-3.0, h, value, coef)


@pytest.mark.parametrize("stride", [1, 2, 3])
@pytest.mark.parametrize("deg", [3, 4, 5])
@pytest.mark.parametrize("with_floor", [False, True])
def test_window_sup_equals_the_former_numpy_form(stride, deg, with_floor):
    # random pieces of every degree the kernel writes out (4, 5) and one it loops over (3); a
    # floor near the best of the rows, so that some rows are skipped, some refine a few
    # candidates and some none
    rng = np.random.default_rng(10 * stride + deg)
    pc = _pieces(rng, deg=deg)
    L = rng.uniform(0.05, 8.0, size=60)
    second = float(np.max(np.abs(2.0 * pc.coef[1, :-1])))
    floor = None
    if with_floor:
        best = former.window_sup(pc, L, second, None, stride, golden_steps=0)
        floor = best * rng.uniform(0.98, 1.02, size=L.size)
    for steps in (0, 14, 24):
        want = former.window_sup(pc, L, second, floor, stride, golden_steps=steps)
        got = links._window_sup_fast(pc, L, second, floor, stride, golden_steps=steps)
        np.testing.assert_array_equal(got, want)


def test_window_sup_on_link_histories_equals_the_former_numpy_form():
    # the real shapes: the windows of the IT link (delta's antiderivative, degree 4) and of the
    # structural-temporal one (a smoothed history's, degree 5) at a slow speed with waves on
    # both sides and a fast one, with the far field as the floor
    eta = np.arange(-12.0, 20.0 + 1e-9, 1.0 / 32)
    speeds = np.array([0.08, 0.6])
    s = atlas.profile_summary(speeds, eta)
    for i, v in enumerate(speeds):
        hist = links.history_from_rows(
            v,
            eta,
            s["w"][i],
            s["B"][i],
            s["wave_number_ahead"][i],
            s["wave_amplitude_ahead"][i],
            s["wave_number_behind"][i],
            s["wave_amplitude_behind"][i],
        )
        L = v * np.arange(1, 201) * 0.05
        for h in (hist, hist.smoothed(1.0)):
            F = h.pieces.integral()
            for steps in (14, 24):
                args = (F, L, h.curvature, h.far_sup(L), 2)
                want = former.window_sup(*args, golden_steps=steps)
                got = links._window_sup_fast(*args, golden_steps=steps)
                np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("stride", [1, 2, 3])
@pytest.mark.parametrize("deg", [3, 4, 5])
def test_curvature_window_equals_the_former_numpy_form(stride, deg):
    # random pieces of each degree, a spacing that is not a power of two (h^p rounds), and
    # the real ones: a link history's antiderivative (degree 4) and a smoothed one's (5)
    rng = np.random.default_rng(7 * stride + deg)
    pc = _pieces(rng, deg=deg, h=0.03)
    np.testing.assert_array_equal(
        links._curvature_window(pc, stride), former.curvature_window(pc, stride)
    )
    eta = np.arange(-12.0, 20.0 + 1e-9, 1.0 / 32)
    s = atlas.profile_summary(np.array([0.08]), eta)
    hist = links.history_from_rows(
        0.08, eta, s["w"][0], s["B"][0], *(s[k][0] for k in links_wave_rows())
    )
    for F in (hist.pieces.integral(), hist.smoothed(0.5).pieces.integral()):
        np.testing.assert_array_equal(
            links._curvature_window(F, stride), former.curvature_window(F, stride)
        )


def links_wave_rows():
    return (
        "wave_number_ahead",
        "wave_amplitude_ahead",
        "wave_number_behind",
        "wave_amplitude_behind",
    )


def test_warm_up_compiles_what_the_stages_call():
    # `make venv` runs atlas.pipeline.compiled so that the first `make atlas` loads every kernel
    # instead of compiling it in each worker: that only works if the warm-up's argument types are
    # the stages' own. After it, building real cubes must add no compiled signature.
    from atlas.core.parallel import executor
    from atlas.pipeline import compiled
    from atlas.pipeline.config import config_from_mapping, load_config, merge_config
    from atlas.pipeline.runner import default_config_path
    from atlas.pipeline.stages import criterion, profiles

    warmed = compiled.warm_up()
    assert all(len(sigs) >= 1 for sigs in warmed.values()), warmed
    base = load_config(None, default=default_config_path()).to_mapping()
    base.pop("criteria")
    base["grid"] = {k: g for k, g in base["grid"].items() if k in ("v", "eta", "tau", "D")}
    small = {
        "grid": {
            "v": {"values": [0.2, 0.6]},
            "eta": {"start": -4.0, "stop": 8.0, "step": 0.0625},
            "tau": {"values": [0.5, 2.0]},
            "D": {"values": [0.01, 0.1]},
            "d": {"values": [0.25, 1.0]},
        },
        "criteria": ["incubation", "structural_temporal", "generalised_tuler_butcher"],
        "numerics": {"chunk_v": 2},
    }
    config = config_from_mapping(merge_config(base, small))
    with executor(serial=True) as ex:
        prof = profiles.build(config, {}, ex)
        for crit in config.cube_criteria:
            cube = criterion.build(config, {"profiles": prof}, ex, crit)
            assert np.all(np.isfinite(cube["link_strength_needed"].values))
    assert compiled.warm_up() == warmed
