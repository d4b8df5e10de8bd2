"""The stability map (pipelines.stability, ``make stability-quick``): the quick map's labels
(measured), its CF flags, the same bytes serially and on a process pool, resume, the regime
atlas cross-check on a constructed regime dataset, and the figure over admissibility maps.
Units: speeds v_c, forces F/(k u_s).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from atlas.simulation.stability import LABELS


def stored(path) -> dict:
    """The bytes of every variable's values and the text of every attribute of a cube (the
    HDF5 container's own object timestamps differ between any two writes, of any cube)."""
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        out = {f"attr {k}": str(nc.getncattr(k)) for k in nc.ncattrs()}
        for name, var in nc.variables.items():
            out[name] = np.asarray(var[...]).tobytes()
            out.update({f"{name} {k}": str(var.getncattr(k)) for k in var.ncattrs()})
    return out


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    from pipelines import stability

    base = tmp_path_factory.mktemp("stability")
    out = base / "stability.nc"
    argv = ["--quick", "--serial", "--out", str(out), "--regimes", "none"]
    assert stability.main([*argv, "--admissibility", "none"]) == 0
    return base, out


@pytest.mark.slow
def test_quick_map_labels_and_flags(quick):
    base, out = quick
    ds = xr.open_dataset(out).load()
    assert ds.attrs["atlas_stage"] == "stability"
    for name, flags in (
        ("stability", "stable marginal unstable"),
        ("law", "undecided geometric algebraic"),
        ("holds", "does_not_hold holds"),
        ("linear", "not_checked nonlinear linear"),
        ("regime_outcome", "not_run holds leaves"),
    ):
        assert ds[name].attrs["flag_meanings"] == flags
        assert list(ds[name].attrs["flag_values"]) == list(range(len(flags.split())))
    for name, var in ds.variables.items():
        assert "long_name" in var.attrs, name
    label = {
        (str(c), str(p), round(float(v), 4), str(r)): LABELS[int(s)]
        for c, p, v, r, s in zip(
            ds.criterion.values,
            ds.parameters.values,
            ds.speed.values,
            ds.role.values,
            ds.stability.values,
            strict=True,
        )
    }
    # measured (K = 200, dt = 0.01): brittle 0.28 (0.006 above the brittle minimum) arrests
    # after 6 failures, its start error growing x3.2 +- 0.14 per failure with alternating
    # sign; the others hold and decay with tail exponents 1.49-1.57 (+-0.12-0.15)
    assert label == {
        ("brittle", "", 0.28, "map"): "unstable",
        ("brittle", "", 0.5, "map"): "stable",
        ("incubation", "tau=1", 0.5, "map"): "stable",
        ("tuler_butcher", "D=0.1", 0.3, "map"): "stable",
        ("generalised_tuler_butcher", "D=0.05,p=1", 0.49, "map"): "stable",
        ("brittle", "", 0.7, "law"): "stable",
    }
    low = ds.speed.values == 0.28
    assert ds.period.values[low] == 2.0 and 2.0 < float(ds.multiplier.values[low][0]) < 4.5
    assert ds.holds.values[low] == 0 and ds.reference_failures.values[low] < 20
    # the refinement: generalised TB (0.05, 1) at 0.49 is marginal at dt = 0.01 (tail exponent
    # 0.49 +- 0.08, not > 0.5 + 3 SE) and stable at dt/2 (1.11 +- 0.15); the others are
    # stable at the base step and keep it
    gtb = ds.criterion.values == "generalised_tuler_butcher"
    assert LABELS[int(ds.coarse_stability.values[gtb][0])] == "marginal"
    assert float(ds.dt.values[gtb][0]) == 0.005
    assert np.all(ds.dt.values[~gtb] == 0.01)
    assert np.all(ds.coarse_stability.values[~gtb] == ds.stability.values[~gtb])
    law = ds.role.values == "law"  # K = 300: long enough to call the tail algebraic
    assert int(ds.law.values[law][0]) == 2
    assert 1.2 < float(ds.exponent.values[law][0]) < 1.7
    held = ds.holds.values == 1
    assert np.all(ds.reference_deviation.values[held] < 1e-4)
    # the linearity check on every state that holds and has a delta/2 run: delta and delta/2
    # give the same tail multiplier and exponent within 3 SE (measured: <= 0.2 SE apart) and
    # responses within 5 % of the largest (measured 0.9-3.1 %)
    checked = held & (ds.role.values == "map")
    assert checked.sum() == 4 and np.all(ds.linear.values[checked] == 2)
    for a, b, se in (
        ("multiplier", "multiplier_half", "multiplier_error"),
        ("exponent", "exponent_half", "exponent_error"),
    ):
        gap = np.abs(ds[a].values[checked] - ds[b].values[checked])
        assert np.all(gap <= 3 * ds[se].values[checked]), (a, gap)
    assert np.all(ds.linearity_deviation.values[checked] < 0.05)
    # the kick is the second perturbation: the same tail multiplier within 3 SE
    kick = np.abs(ds.kick_multiplier.values[checked] - ds.multiplier.values[checked])
    assert np.all(kick <= 3 * ds.multiplier_error.values[checked])
    assert np.all(ds.regime_outcome.values == 0)  # no regime atlas given
    assert (base / "figures" / "stability_map.png").is_file()


@pytest.mark.slow
def test_same_bytes_serially_on_a_pool_and_resumed(quick, tmp_path, monkeypatch):
    from atlas.cubes.io import write_cube
    from pipelines import stability

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")  # the history line's timestamp
    files = []
    for name, executor in (("serial", {"serial": True}), ("pool", {"processes": 2})):
        ds = stability.run_stability(
            stability.QUICK_CONFIG, executor=executor, store=str(tmp_path / f"{name}_runs")
        )
        files.append(stored(write_cube(ds, tmp_path / f"{name}.nc")))
    assert files[0] == files[1]

    # resume: every run found in the store, none recomputed
    import atlas.simulation.campaign as campaign

    def no_run(task):
        raise AssertionError("a stored run was recomputed")

    monkeypatch.setattr(campaign, "run_task", no_run)
    ds = stability.run_stability(
        stability.QUICK_CONFIG, executor={"serial": True}, store=str(tmp_path / "serial_runs")
    )
    assert stored(write_cube(ds, tmp_path / "again.nc")) == files[0]


def _rows():
    def row(c, p, v, label, role="map"):
        return {
            "criterion": c,
            "params": p,
            "v": v,
            "role": role,
            "measured": {"label": label},
        }

    return [
        row("brittle", {}, 0.30, "stable"),
        row("brittle", {}, 0.28, "unstable"),
        row("incubation", {"tau": 1.0}, 0.245, "unstable"),
        row("incubation", {"tau": 1.0}, 0.2725, "marginal"),
        row("brittle", {}, 0.7, "stable", role="law"),
    ]


def test_regime_cross_check_counts_holds_and_leaves():
    from pipelines.stability import regime_outcomes

    runs = [  # criterion, parameters, load, start, start speed, regime, speed
        ("brittle", "", "remote_point_force", "steady", 0.30, 1, 0.30001),  # holds, stable
        ("brittle", "", "incident_wave", "steady", 0.30, 1, 0.30001),  # holds, stable
        ("brittle", "", "remote_point_force", "steady", 0.28, 0, 0.0),  # leaves, unstable
        ("incubation", "tau=1", "remote_point_force", "steady", 0.245, 1, 0.245),  # disagree
        ("incubation", "tau=1", "remote_point_force", "steady", 0.2725, 1, 0.30),  # left
        ("brittle", "", "remote_point_force", "rest", np.nan, 1, 0.7),  # not a steady start
        ("brittle", "", "remote_point_force", "steady", 0.7, 1, 0.7),  # a law state: skipped
    ]
    cols = list(zip(*runs, strict=True))
    ds = xr.Dataset(
        {
            name: ("run", np.array(col, dtype=object if isinstance(col[0], str) else None))
            for name, col in zip(
                ("criterion", "parameters", "load", "start", "start_speed", "regime", "speed"),
                cols,
                strict=True,
            )
        }
    )
    out = regime_outcomes(_rows(), ds)
    # 0.2725 moved to 0.30 (not within 0.5 % of its start): leaves, but labelled marginal
    assert out["outcome"] == [1, 2, 1, 2, 0]
    assert (out["agree"], out["compared"]) == (3, 5)
    assert regime_outcomes(_rows(), None) == dict(outcome=[0] * 5, agree=0, compared=0)


def test_figure_over_admissibility_maps(quick):
    from atlas.cubes.io import open_netcdf
    from atlas.plotting.stability import plot_stability_map

    _, out = quick
    ds = open_netcdf(out)
    v = np.round(np.arange(0.02, 0.981, 0.01), 4)
    tau = np.array([0.5, 1.0, 2.0])
    D = np.array([0.05, 0.1, 0.2])
    adm = xr.Dataset(
        {
            "brittle": ("v", (v > 0.2741).astype(np.int8)),
            "incubation": (
                ("v", "tau"),
                np.repeat((v > 0.25)[:, None], tau.size, 1).astype(np.int8),
            ),
            "tuler_butcher": (("v", "D"), np.ones((v.size, D.size), dtype=np.int8)),
        },
        coords={"v": v, "tau": tau, "D": D},
    )
    fig = plot_stability_map(ds, adm)
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert titles[:3] == ["brittle", "incubation", "tuler butcher"] and len(titles) == 4
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"admissible and stable", "admissible but unstable", "not admissible"} <= labels
    # brittle: one stable and one unstable point; the law state (v = 0.7) is not drawn
    drawn = [ln.get_xdata() for ln in fig.axes[0].get_lines()]
    assert sorted(float(x) for xs in drawn for x in xs) == [0.28, 0.5]
