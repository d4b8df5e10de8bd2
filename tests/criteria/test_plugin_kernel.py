"""A plug-in criterion with a kernel is simulated and linked exactly as a built-in is.

The plug-in is the worked example of docs/criteria.md (Novozhilov's spatial mean) with the
second block of that page appended (its simulator kernel, NumPy and compiled, and its link
functional), loaded from a file as a user would ("novozhilov.py:NOVOZHILOV").

Units: k = M = 1, spacing 1, v_c = 1, u_s = 1; d in lattice spacings.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
import xarray as xr

import atlas
from atlas.criteria.registry import get_criterion
from atlas.links.strength import link_strength_needed_from_rows
from atlas.simulation import simulate_chain
from tests.criteria.test_registry import DOC, doc_example, run, write_config

QUICK = dict(
    n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40, t_end=300.0
)


def kernel_block() -> str:
    """The python block of the 'worked example, simulated' section of docs/criteria.md."""
    text = DOC.read_text()
    section = text[text.index("### The worked example, simulated") :]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "docs/criteria.md lost the simulated worked example"
    return match.group(1)


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    d = tmp_path_factory.mktemp("plugin")
    path = d / "novozhilov.py"
    path.write_text(doc_example() + "\n\n" + kernel_block())
    return f"{path}:NOVOZHILOV"


def test_the_two_engines_give_the_same_failures(plugin):
    # the compiled state is the NumPy state's rule operation for operation (the same sums in
    # the same order): the same bonds fail at the same times, bit for bit
    a = simulate_chain(3.0, criterion=plugin, d=0.5, engine="numpy", **QUICK)
    b = simulate_chain(3.0, criterion=plugin, d=0.5, engine="numba", **QUICK)
    assert a.settings["engine"] == "numpy" and b.settings["engine"] == "numba"
    assert a.settings["criterion"] == "novozhilov" and a.fail_index.size > 50
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_array_equal(a.fail_time, b.fail_time)
    # engine="auto" picks the compiled engine for it, as for a built-in
    c = simulate_chain(3.0, criterion=plugin, d=0.5, engine="auto", **QUICK)
    assert c.settings["engine"] == "numba"


def test_the_brittle_limit(plugin):
    # d -> 0: g = (1 - d/2) u_i + (d/2) u_(i+1) - u_s -> u_i - u_s, the brittle rule: the same
    # bonds fail and the failure times converge linearly in d. Each functional moves by
    # (d/2)(u_(i+1) - u_i); the shifts add up along the run: measured max |dt| = 1.0 d over
    # the first 5 failures and 47.9 d over all 207 at d = 1e-9 and 1e-11 alike. Asserted: the
    # same failures, max |dt| < 100 d, and the two maxima in the ratio of the d's to 5 %
    brittle = simulate_chain(3.0, engine="numba", **QUICK)
    worst = []
    for d in (1e-9, 1e-11):
        mean = simulate_chain(3.0, criterion=plugin, d=d, engine="numba", **QUICK)
        np.testing.assert_array_equal(mean.fail_index, brittle.fail_index)
        worst.append(float(np.max(np.abs(mean.fail_time - brittle.fail_time))))
        assert worst[-1] < 100 * d
    assert worst[0] / worst[1] == pytest.approx(100.0, rel=0.05)


def test_link_functional_in_the_cube(plugin, tmp_path, monkeypatch):
    # the generic criterion stage adds link_strength_needed for the plug-in as for a built-in;
    # the mean of delta over d ahead of a link is the incubation-time window of length
    # v tau = d, and Psi_N(v, d) = Psi(v, d/v): rho* must equal the IT criterion's at
    # tau = d/v on the same profiles rows. Both are window sups of the same pieces, screened
    # at strides 1 and 2 (the refined maxima agree to ~1e-9, tests/links/test_links_fast.py):
    # tolerance 1e-7
    monkeypatch.setenv("ATLAS_FIGURE_PROCESSES", "1")
    (tmp_path / "novozhilov.py").write_text(doc_example() + "\n\n" + kernel_block())
    cfg = write_config(tmp_path, '"novozhilov.py:NOVOZHILOV"')
    out = tmp_path / "out"
    assert run("run", "--config", cfg, "--output-dir", out, "--serial") == 0
    ds = xr.open_dataset(out / "novozhilov.nc").load()
    prof = xr.open_dataset(out / "profiles.nc").load()
    rho = ds["link_strength_needed"].transpose("v", "d").values
    ratio = ds["Psi_N"].transpose("v", "d").values
    assert np.all(np.isfinite(rho))
    for i, v in enumerate(ds["v"].values):
        p = prof.isel(v=i)
        it = link_strength_needed_from_rows(
            "incubation",
            {"tau": ds["d"].values / float(v)},
            ratio[i],
            float(v),
            prof["eta"].values,
            p["w"].values,
            float(p["far_field_slope"]),
            p["wave_number_ahead"].values,
            p["wave_amplitude_ahead"].values,
            p["wave_number_behind"].values,
            p["wave_amplitude_behind"].values,
        )
        np.testing.assert_allclose(rho[i], it, rtol=1e-7, err_msg=f"v={v}")


def test_a_kernel_from_a_file_is_named_in_errors(plugin):
    crit = get_criterion(plugin)
    with pytest.raises(ValueError, match="d"):
        crit.kernel(d=-1.0)
    assert atlas.simulation.kernel_for(crit, d=0.5).params == {"d": 0.5}
