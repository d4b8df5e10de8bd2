"""Answers carry their lattice: every path of ``atlas query`` and ``atlas fit`` on chain(gamma,
beta) and the strip, against that lattice's own physics.

For each lattice a small atlas is built by ``atlas run`` (IT and TB cubes). Then:
- a cube answer's force is the cube's own force variable (on a node) and the lattice's force
  relation over the interpolated ratio (off a node), never Slepyan's chain's (the strip of 3
  rows at v = 0.5 gave 1.8667 where the cube holds 3.1987; chain(-0.1, 2) gave 2.7788 instead
  of 3.996);
- off-node answers lie within their error estimate of the exact solve on that lattice;
- a speed off the cube's range is solved exactly on the cube's lattice; a speed at or above
  the lattice's c is refused (it used to be solved on Slepyan's chain, exit 0);
- a lattice asked for that is not the cube's is refused, naming both; --exact takes
  --lattice or --config;
- ``atlas fit`` on data made with the lattice's physics recovers the parameters with
  --lattice, and the fit reports its lattice.

``LATTICES`` lists the lattices tested; every lattice the registry knows must be in it (a new
lattice fails ``test_every_registered_lattice_is_tested`` until it is added here).
"""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
import xarray as xr

import atlas
from atlas.analysis.lattices import lattice_mapping, parse_lattice
from atlas.analysis.query import query
from atlas.cli import commands as cli
from atlas.lattices.chain import chain
from atlas.lattices.double_chain import double_chain
from atlas.lattices.strip import strip

#: the lattices every query and fit path is tested on (label -> lattice, its TOML table)
LATTICES = {
    "chain(gamma=-0.1, beta=2)": (chain(-0.1, 2.0), 'name = "chain"\ngamma = -0.1\nbeta = 2.0'),
    "strip(rows=3)": (strip(3), 'name = "strip"\nrows = 3'),
    "double_chain(k2=4, m2=1, kappa=1)": (
        double_chain(4.0, 1.0, 1.0),
        'name = "double_chain"\nk2 = 4.0\nm2 = 1.0\nkappa = 1.0',
    ),
}

CONFIG = """
title = "lattice query test"
criteria = ["incubation", "tuler_butcher"]
loads = ["remote_point_force", "incident_wave"]
[lattice]
{lattice}
[grid.v]
start = 0.3
stop = 0.75
step = 0.05
[grid.eta]
start = -10.0
stop = 20.0
step = 0.0625
[grid.tau]
values = [0.5, 1.0, 1.5, 2.0]
[grid.D]
values = [0.05, 0.1, 0.15, 0.2]
"""


def _quiet(argv):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        status = cli.main(argv)
    return status, out.getvalue(), err.getvalue().strip()


@pytest.fixture(scope="module", params=list(LATTICES), ids=list(LATTICES))
def atlas_on(request, tmp_path_factory):
    """(lattice, its cube directory, its configuration file)."""
    lat, table = LATTICES[request.param]
    root = tmp_path_factory.mktemp("lattice")
    cfg = root / "lattice.toml"
    cfg.write_text(CONFIG.format(lattice=table))
    out = root / "cubes"
    status, _, err = _quiet(["run", "--config", str(cfg), "--output-dir", str(out), "--serial"])
    assert status == 0, err
    return lat, out, cfg


def per_component(lat, value) -> dict:
    """A force as {component: F}: one entry per load component on a lattice with several forces
    (the double chain's chain1, chain2; an answer's dict, or the last axis of the lattice's force
    relation and of the cube's force), else the one force under the key ''."""
    if isinstance(value, dict):
        return {c: float(x) for c, x in value.items()}
    comps = tuple(getattr(lat, "load_components", ())) or ("",)
    return dict(zip(comps, np.ravel(np.asarray(value, dtype=float)).tolist(), strict=True))


def test_every_registered_lattice_is_tested():
    """Every built-in lattice of the registry (plug-ins registered by other tests aside), but
    those listed in NOT_YET_TESTED."""
    from atlas.lattices.registry import builtin_names

    tested = {lattice_mapping(lat)["name"] for lat, _ in LATTICES.values()}
    missing = set(builtin_names()) - {"chain"} - tested
    assert not missing, sorted(missing)


def test_on_a_node_the_force_is_the_cubes_own(atlas_on):
    lat, out, _ = atlas_on
    with xr.open_dataset(out / "incubation.nc") as ds:
        v = float(ds.v.values[4])
        stored = per_component(lat, ds.force.sel(v=v, tau=1.0, load="remote_point_force").values)
    r = query(v, "incubation", cube_dir=out, tau=1.0, load="remote_point_force")
    assert r.source == "cube" and r.lattice == lattice_mapping(lat)
    got = per_component(lat, r.force["remote_point_force"])
    assert got == pytest.approx(stored, rel=1e-10)
    # the command line prints each force with its component's name (one line each)
    status, text, err = _quiet(
        [
            "query",
            "--v",
            f"{v!r}",
            "--tau",
            "1",
            "--cube-dir",
            str(out),
            "--load",
            "remote_point_force",
        ]
    )
    assert status == 0, err
    for comp, f in got.items():  # "remote_point_force [component] F description"
        head = ["remote_point_force", comp] if comp else ["remote_point_force"]
        (line,) = [ln for ln in text.splitlines() if ln.split()[: len(head)] == head]
        assert float(line.split()[len(head)]) == pytest.approx(f, rel=1e-6)  # 7 digits printed


@pytest.mark.parametrize(
    ("crit", "params"), [("incubation", {"tau": 1.3}), ("tuler_butcher", {"D": 0.12})]
)
def test_between_nodes_the_answer_is_the_lattices_within_its_estimate(atlas_on, crit, params):
    lat, out, _ = atlas_on
    with xr.open_dataset(out / f"{crit}.nc") as ds:
        v = float(ds.v.values[5])  # a speed of the cube, the parameter between its nodes
    c = query(v, crit, cube_dir=out, **params)
    e = query(v, crit, exact=True, lattice=lat, **params)
    assert c.source == "cube" and e.source == "exact"
    assert abs(c.ratio - e.ratio) <= c.error_estimate < 1e-2
    for load, f in c.force.items():  # the lattice's force relation, not Slepyan's chain's
        want = per_component(lat, atlas.force_ratio(v, load, lattice=lat) / c.ratio)
        assert per_component(lat, f) == pytest.approx(want, rel=1e-12)
    if lattice_mapping(lat) != lattice_mapping(chain()):
        slepyan = float(atlas.force_ratio(v, "remote_point_force")) / c.ratio
        first = next(iter(per_component(lat, c.force["remote_point_force"]).values()))
        assert abs(first - slepyan) > 1e-3 * slepyan


def test_the_reported_mismatches_are_gone(atlas_on):
    """The numbers of the report: at v = 0.5 (IT, tau = 1, point force) the answer (solved on
    the cube's lattice: 0.5 is between its speeds) is what the cube's forces say there."""
    lat, out, _ = atlas_on
    v = 0.5
    r = query(v, "incubation", cube_dir=out, tau=1.0, load="remote_point_force")
    with xr.open_dataset(out / "incubation.nc") as ds:
        f = ds.force.sel(tau=1.0, load="remote_point_force")
        between = per_component(lat, f.interp(v=v, method="cubic").values)
    assert per_component(lat, r.force["remote_point_force"]) == pytest.approx(between, rel=1e-3)


def test_speeds_off_the_cube_and_above_c(atlas_on):
    lat, out, _ = atlas_on
    below = 0.1 * lat.c  # the cube starts at 0.3 (0.39 c of chain(-0.1, 2), whose c = 0.775)
    r = query(below, "incubation", cube_dir=out, tau=1.0)
    e = query(below, "incubation", exact=True, lattice=lat, tau=1.0)
    assert r.source == "exact" and "outside" in r.note and r.ratio == e.ratio
    assert r.lattice == lattice_mapping(lat)
    # above the top speed (below 1 where it is: Slepyan's chain would answer there)
    above = min(0.5 * (lat.c + 1.0), 0.999) if lat.c < 1 else 1.0001 * max(lat.c, lat.top_speed)
    status, _, err = _quiet(["query", "--v", f"{above:.6g}", "--tau", "1", "--cube-dir", str(out)])
    assert status == 2 and len(err.splitlines()) == 1, err
    assert f"top speed {lat.top_speed:.10g} of {lat.label}" in err
    # in a band with no steady state below the top speed (the double chain's intersonic band)
    for band in (b for b in lat.speed_bands if not b.steady and b.hi < lat.top_speed):
        mid = 0.5 * (band.lo + band.hi)
        status, _, err = _quiet(
            ["query", "--v", f"{mid:.6g}", "--tau", "1", "--cube-dir", str(out)]
        )
        assert status == 2 and len(err.splitlines()) == 1, err
        assert f"lies in the band {band.name}" in err and lat.label in err


def test_a_lattice_that_is_not_the_cubes_is_refused(atlas_on):
    lat, out, _ = atlas_on
    other = "chain(gamma=0.2, beta=0.7)"
    status, _, err = _quiet(
        ["query", "--v", "0.4", "--tau", "1", "--cube-dir", str(out), "--lattice", other]
    )
    assert status == 2, err
    assert lat.label in err and "chain(gamma=0.2, beta=0.7)" in err
    # the cube's own lattice is accepted (its label round-trips)
    status, out_text, err = _quiet(
        [
            "query",
            "--v",
            "0.4",
            "--tau",
            "1",
            "--cube-dir",
            str(out),
            "--lattice",
            lat.label,
            "--json",
        ]
    )
    assert status == 0, err
    assert json.loads(out_text)["lattice"] == lattice_mapping(lat)


def test_the_accessor_answers_on_the_cubes_lattice(atlas_on):
    """``ds.atlas.query`` on a cube of the lattice: the lattice is the cube's, the answers are
    ``atlas.query``'s on that directory (a node: from the stored samples; between speeds and
    exact=True: solved on the cube's lattice)."""
    lat, out, _ = atlas_on
    with xr.open_dataset(out / "incubation.nc") as ds:
        assert lattice_mapping(ds.atlas.lattice) == lattice_mapping(lat)
        node = float(ds.v.values[3])
        for v, exact in ((node, False), (node + 0.013, False), (node, True)):
            mine = ds.atlas.query(v, tau=1.0, exact=exact)
            theirs = query(v, "incubation", exact=exact, cube_dir=out, lattice=lat, tau=1.0)
            assert mine.to_dict() == theirs.to_dict(), v
            assert mine.lattice == lattice_mapping(lat)
        assert ds.atlas.query(node, tau=1.0).source == "cube"
        assert ds.atlas.query(node + 0.013, tau=1.0).source == "exact"


def test_exact_takes_the_lattice_or_a_configuration(atlas_on):
    lat, _, cfg = atlas_on
    v = 0.61 * lat.c
    want = query(v, "incubation", exact=True, lattice=lat, tau=1.0)
    for flags in (["--lattice", lat.label], ["--config", str(cfg)]):
        status, text, err = _quiet(
            ["query", "--v", f"{v!r}", "--tau", "1", "--exact", "--json", *flags]
        )
        assert status == 0, err
        d = json.loads(text)
        assert d["lattice"] == lattice_mapping(lat) and d["ratio"] == want.ratio
    plain = query(v, "incubation", exact=True, tau=1.0)  # Slepyan's chain, a different answer
    assert plain.lattice == lattice_mapping(chain())
    if lattice_mapping(lat) != lattice_mapping(chain()):
        assert abs(plain.ratio - want.ratio) > 1e-6


def test_brittle_on_the_lattice(atlas_on):
    lat, out, _ = atlas_on
    with xr.open_dataset(out / "profiles.nc") as ds:  # the cube's speed nearest 0.7 c
        v = float(ds.v.values[np.argmin(np.abs(ds.v.values - 0.7 * lat.c))])
    r = query(v, cube_dir=out, load="remote_point_force")
    assert r.source == "cube" and r.ratio == 1.0 and r.lattice == lattice_mapping(lat)
    assert per_component(lat, r.force["remote_point_force"]) == pytest.approx(
        per_component(lat, atlas.force_ratio(v, "remote_point_force", lattice=lat)), rel=1e-12
    )
    assert r.admissible == bool(query(v, exact=True, lattice=lat).admissible)


def _components_of(lat):
    """The load components a fit can be of: the lattice's (several forces), else (None,)."""
    return tuple(getattr(lat, "load_components", ())) or (None,)


def test_fit_recovers_its_parameters_on_the_lattice(atlas_on, tmp_path):
    """Noise-free IT data (tau = 1.5, u_s = 0.8) made with the lattice's physics, for each of
    its load components (the double chain: chain1's forces, then the magnitudes of chain2's,
    which pushes back): the fit on that
    lattice and component recovers them to 1e-4 (API and ``atlas fit --component``); on
    Slepyan's chain it does not."""
    from atlas.analysis.fit import fit

    lat, _, _ = atlas_on
    v = lat.c * np.array([0.35, 0.45, 0.55, 0.65, 0.75, 0.85])
    tau, us = 1.5, 0.8
    ratio = np.array(
        [query(float(x), "incubation", exact=True, lattice=lat, tau=tau).ratio for x in v]
    )
    phi = np.asarray(atlas.force_ratio(v, "remote_point_force", lattice=lat))
    for j, comp in enumerate(_components_of(lat)):
        F = us * (phi if comp is None else np.abs(phi[:, j])) / ratio  # magnitudes (> 0)
        res, _ = fit(v, F, criterion="incubation", lattice=lat, component=comp, with_curve=False)
        assert res.lattice == lattice_mapping(lat) and res.component == comp
        assert res.value == pytest.approx(tau, rel=1e-4) and res.us == pytest.approx(us, rel=1e-4)
        data = tmp_path / f"data_{comp}.csv"
        data.write_text(
            "speed,force\n"
            + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(v, F, strict=True))
        )
        flags = [] if comp is None else ["--component", comp]
        status, text, err = _quiet(["fit", str(data), "--lattice", lat.label, "--json", *flags])
        assert status == 0, err
        d = json.loads(text)
        assert d["lattice"] == lattice_mapping(lat) and d["component"] == comp
        assert d["value"] == pytest.approx(tau, rel=1e-4)
        status, text, err = _quiet(["fit", str(data), "--lattice", lat.label, *flags])
        assert status == 0 and (comp is None or f"(forces of {comp})" in text), err
    if len(_components_of(lat)) > 1:  # chain2's data read as chain1's forces: another answer
        res, _ = fit(v, F, criterion="incubation", lattice=lat, with_curve=False)
        assert res.component == lat.load_components[0]
        assert abs(res.us - us) > 1e-2 * us or abs(res.value - tau) > 1e-2 * tau


def test_fit_component_is_one_of_the_lattices():
    from atlas.analysis.fit import fit

    v, F = [0.3, 0.4, 0.5, 0.6], [1.0, 1.1, 1.2, 1.4]
    with pytest.raises(ValueError, match=r"component must be one of \['chain1', 'chain2'\]"):
        fit(v, F, lattice=double_chain(4.0, 1.0, 1.0), component="chain3", with_curve=False)
    with pytest.raises(ValueError, match="component is for a lattice with several forces"):
        fit(v, F, component="chain1", with_curve=False)


def test_lattice_text_forms_agree():
    a = parse_lattice("chain(gamma=-0.1, beta=2)")
    b = parse_lattice("chain:gamma=-0.1,beta=2")
    assert lattice_mapping(a) == lattice_mapping(b) == lattice_mapping(chain(-0.1, 2.0))
    assert lattice_mapping(parse_lattice("strip(rows=3)")) == lattice_mapping(strip(3))
    for bad, match in [
        ("honeycomb", "lattice name must be one of"),
        ("chain(gamma=x)", "is not a number"),
        ("chain(gamma)", "is not KEY=VALUE"),
        ("chain(gama=0.1)", "unknown keys"),
    ]:
        with pytest.raises(ValueError, match=match):
            parse_lattice(bad)


def test_a_full_cube_cache_keeps_the_cubes_a_query_holds(atlas_on, monkeypatch):
    """A query on a node opens two cubes (its criterion's, then profiles.nc for the drift of
    the stored samples); with the cache at its limit the second open used to close the first,
    and the next read failed ("NetCDF: Not a valid ID"). The cache is trimmed between queries:
    the answer is the one an empty cache gives."""
    from atlas.analysis import query as q

    lat, out, _ = atlas_on
    with xr.open_dataset(out / "incubation.nc") as ds:
        v = float(ds.v.values[4])
    want = query(v, "incubation", cube_dir=out, tau=1.0).to_dict()

    class Other:  # another session's cube: closing it is all the cache does with it
        closed = 0

        def close(self):
            Other.closed += 1

    full = {("other", i): Other() for i in range(8)}
    monkeypatch.setattr(q, "_CACHE", dict(full))
    assert query(v, "incubation", cube_dir=out, tau=1.0).to_dict() == want
    assert Other.closed == 0 and len(q._CACHE) == 10  # both of this query's cubes added
    query(v, "incubation", cube_dir=out, tau=1.0)  # the next query trims first
    assert Other.closed == 8
