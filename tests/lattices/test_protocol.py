"""The lattice protocol (atlas.lattices.base): what every lattice supplies, what the base
derives, and that nothing outside atlas/lattices/ asks which lattice it has.

Every built-in lattice is checked the same way: its branches against its own equations of
motion (det of the dynamic matrices), its real roots against dense sampling, G/G0 by the closed
form against the numerical factorisation and the energy balance, the tail means against a
finer quadrature, its identity through the configuration, the hash and the cube attributes.
Units: spacing 1, k = M = 1, speeds in units of v_c.
"""

from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

import atlas
from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN, chain
from atlas.lattices.registry import (
    builtin_names,
    get_lattice_class,
    lattice_from_json,
    lattice_from_mapping,
)
from atlas.lattices.strip import strip

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "atlas"

#: one instance of every built-in lattice (and a few parameter sets), named in the test ids
LATTICES = [
    CHAIN,
    chain(0.2, 0.7),
    chain(-0.1, 2.0),
    chain(0.5, 4.0),
    strip(1),
    strip(3, 2.0),
    strip(5),
    strip(20, 0.5),
]
IDS = [lat.label for lat in LATTICES]


# ---------------------------------------------------------------------------------------------
# nothing outside atlas/lattices/ branches on the lattice
# ---------------------------------------------------------------------------------------------
def _concrete_lattice_names() -> set[str]:
    names = {get_lattice_class(n).__name__ for n in builtin_names()}
    return names | {"CHAIN"}


def _offences(tree: ast.AST, lattice_names: set[str], classes: set[str]) -> list[str]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in ("is_slepyan", "is_product"):
            out.append(f"line {node.lineno}: .{node.attr}")
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            names = [o for o in operands if isinstance(o, ast.Attribute) and o.attr == "name"]
            strings = [
                o for o in operands if isinstance(o, ast.Constant) and o.value in lattice_names
            ]
            if names and strings:
                out.append(f"line {node.lineno}: compares a .name with {strings[0].value!r}")
            for o in operands:
                if isinstance(o, ast.Name) and o.id in classes:
                    out.append(f"line {node.lineno}: compares with {o.id}")
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("isinstance", "issubclass")
            and len(node.args) == 2
        ):
            targets = node.args[1].elts if isinstance(node.args[1], ast.Tuple) else [node.args[1]]
            for t in targets:
                tid = t.id if isinstance(t, ast.Name) else getattr(t, "attr", None)
                if tid in classes:
                    out.append(f"line {node.lineno}: isinstance(..., {tid})")
    return out


def test_no_lattice_branches_outside_the_lattices():
    """The solver, the steady layer and everything above speak only the protocol: no access to
    ``is_slepyan`` / ``is_product``, no comparison of a ``.name`` with a lattice's name, no
    isinstance or equality test against a concrete lattice class or Slepyan's chain."""
    lattice_names = set(builtin_names())
    classes = _concrete_lattice_names()
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if (PACKAGE / "lattices") in path.parents:
            continue
        bad = _offences(ast.parse(path.read_text()), lattice_names, classes)
        if bad:
            found[str(path.relative_to(ROOT))] = bad
    assert not found, found


def test_the_ast_check_catches_each_kind():
    # the check is not vacuous: each kind of offence in a snippet is reported
    src = (
        "if lat.is_slepyan: pass\n"
        "x = lat.is_product\n"
        "if lattice.name == 'strip': pass\n"
        "if isinstance(lat, Strip): pass\n"
        "if lat == CHAIN: pass\n"
    )
    bad = _offences(ast.parse(src), {"chain", "strip"}, {"Strip", "Chain", "CHAIN"})
    assert len(bad) == 5, bad


# ---------------------------------------------------------------------------------------------
# what every lattice supplies
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_branches_are_the_eigenvalues_of_the_equations(lat):
    """prod_num f = det D/det M and prod_den f = det(D + bond e e^T)/det M, D = K(k) - v^2 k^2 M
    from the lattice's own springs (EquationSystem): the branches are its dispersion relations
    (measured <= 2e-12 relative for N = 20)."""
    v = 0.37 * lat.c
    sysm = lat.system
    detM = float(np.prod(sysm.masses))
    for k in (0.3, 1.1, 2.7, 5.0, 9.4):
        num = np.prod([b.f(np.array(k), v) for b in lat.numerator])
        den = np.prod([b.f(np.array(k), v) for b in lat.denominator])
        Db = np.linalg.det(sysm.dynamic_matrix(k, v, intact=False)) / detM
        Di = np.linalg.det(sysm.dynamic_matrix(k, v, intact=True)) / detM
        scale = np.prod([abs(b.omega2_max) + (v * k) ** 2 for b in lat.numerator])
        np.testing.assert_allclose(num, Db, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(den, Di, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(lat.kernel(np.array([k]), v)[0], Db / Di, rtol=1e-9)


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_component_numerators_solve_the_equations(lat):
    """U = -bond A^-1 e W+ (A = D(k)): the lattice's P_a/prod_num f is that column, and
    P_w = sum e_a P_a is 1 - 1/L times prod_num f (to rounding of the solve)."""
    v = 0.41 * lat.c
    sysm = lat.system
    e = np.asarray(sysm.bond)
    for k in (0.4, 1.7, 3.3, 7.9):
        A = sysm.dynamic_matrix(k, v, intact=False)
        want = -sysm.bond_stiffness * np.linalg.solve(A, e)
        Q = np.prod([b.f(np.array(k), v) for b in lat.numerator])
        got = np.array([lat.component_numerator(a, np.array(k), v) for a in range(sysm.n)]) / Q
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(
            lat.w_numerator(np.array(k), v) / Q,
            1.0 - 1.0 / lat.kernel(np.array([k]), v)[0],
            rtol=1e-9,
        )


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_real_roots_match_dense_sampling(lat):
    """Every root of every factor, found from the zeros of f'' (no sampling of f), equals a sign
    change of f on a dense grid (step 2e-4) and vice versa; sides are -sign f'(r)."""
    for frac in (0.1, 0.6):
        v = frac * lat.c
        r = lat.real_roots(v)
        k = np.arange(1e-4, lat.root_bound(v) + 2.0, 2e-4)
        for j, (b, _) in enumerate(lat.factors):
            y = b.f(k, v)
            i = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
            mine = np.sort(r.r[r.factor == j])
            np.testing.assert_allclose(0.5 * (k[i] + k[i + 1]), mine, rtol=0, atol=1.5e-4)
            np.testing.assert_array_equal(r.side[r.factor == j], -np.sign(b.df(mine, v)))
        assert r.index == 0.0  # zero index in a band with a steady state


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_tail_means_are_exact(lat):
    # <sum_f e_f Omega_f^2m> from 64 points against 4096 points (a trigonometric polynomial)
    k = (np.arange(4096) + 0.5) * (2.0 * np.pi / 4096)
    fine = [float(np.mean(sum(e * b.omega2(k) ** m for b, e in lat.factors))) for m in (1, 2, 3, 4)]
    np.testing.assert_allclose(lat.tail_means(), fine, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_energy_ratio_three_routes(lat):
    """G/G0 by the closed form over the signed roots, by the numerical factorisation
    (L0+(0)^2/L0(0)) and by the energy balance 1 + sum flux/G0 (the residues of every
    component): within 1e-9 (measured <= 1e-13)."""
    for frac in (0.2, 0.5, 0.85):
        v = frac * lat.c
        closed = lat.energy_ratio(v)
        np.testing.assert_allclose(atlas.energy_ratio_numeric(v, lat), closed, rtol=1e-9)
        waves = atlas.radiated_waves(v, lat)
        np.testing.assert_allclose(1.0 + waves.total_flux / lat.G0, closed, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# identity: one mapping for the configuration, its hash, the cubes and read_cube
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_mapping_round_trips(lat):
    m = lat.to_mapping()
    assert m["name"] == lat.name and set(m) == {"name", *lat.parameter_names()}
    assert lattice_from_mapping(m) == lat
    assert lattice_from_json(lat.to_json()) == lat
    assert lattice_from_json(lat.cube_attributes()["atlas_lattice"]) == lat
    assert json.loads(lat.to_json()) == m


def test_distinct_lattices_have_distinct_identities():
    lats = LATTICES + [strip(3), strip(4), chain(0.2, 0.70000001)]
    assert len({lat.sha256 for lat in lats}) == len({lat.to_json() for lat in lats}) == len(lats)


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_configuration_carries_the_lattice(lat):
    """The configuration's mapping, read back, gives the same lattice, speeds and hash; two
    lattices never share a hash (strip(3) and strip(5) once did)."""
    from atlas.pipeline.config import config_from_mapping

    data = {
        "grid": {"eta": {"start": -4.0, "stop": 8.0, "step": 0.25}},
        "criteria": ["incubation"],
        "lattice": lat.to_mapping(),
        "numerics": {"chunk_v": 8},
    }
    cfg = config_from_mapping(data)
    assert cfg.lattice == lat
    again = config_from_mapping(json.loads(cfg.to_json()))
    assert again.lattice == lat and again.sha256 == cfg.sha256
    np.testing.assert_array_equal(again.v, cfg.v)
    # the default speed grid covers the supported range: 0.02 c .. 0.98 c
    # (the grids' 12-decimal rounding: 5e-13)
    np.testing.assert_allclose(
        [cfg.v[0], cfg.v[-1]], [0.02 * lat.c, 0.98 * lat.c], rtol=0, atol=1e-12
    )
    assert cfg.v.size == 961
    other = config_from_mapping({**data, "lattice": {**lat.to_mapping(), "beta": 1.25}})
    assert other.sha256 != cfg.sha256


def test_strip_sweep_of_beta_has_every_point():
    """A beta sweep of the strip: one configuration per point, each its own lattice (it once
    crashed in lattice_points), rows in every point's mapping and hash."""
    from atlas.pipeline.config import config_from_mapping

    cfg = config_from_mapping(
        {
            "grid": {"eta": {"start": -4.0, "stop": 8.0, "step": 0.25}},
            "criteria": ["incubation"],
            "lattice": {"name": "strip", "rows": 3, "beta": {"values": [0.5, 2.0]}},
            "numerics": {"chunk_v": 8},
        }
    )
    points = cfg.lattice_points()
    assert [p[1].lattice for p in points] == [strip(3, 0.5), strip(3, 2.0)]
    assert len({p[1].sha256 for p in points}) == 2
    for _, pc in points:
        assert pc.to_mapping()["lattice"] == {"name": "strip", "rows": 3, "beta": pc.lattice.beta}
    rows = config_from_mapping(
        {
            "grid": {"eta": {"start": -4.0, "stop": 8.0, "step": 0.25}},
            "criteria": ["incubation"],
            "lattice": {"name": "strip", "rows": {"values": [2, 4]}},
        }
    )
    assert [p[1].lattice.rows for p in rows.lattice_points()] == [2, 4]


# ---------------------------------------------------------------------------------------------
# the registry: built-ins, plug-in files, entry points
# ---------------------------------------------------------------------------------------------
PLUGIN = '''
from dataclasses import dataclass
from atlas.lattices.chain import Chain


@dataclass(frozen=True)
class SoftChain(Chain):
    """chain(gamma, beta) under another name (a plug-in file)."""

    name = "soft_chain"
'''


def test_plugin_file_lattice(tmp_path):
    f = tmp_path / "soft.py"
    f.write_text(PLUGIN)
    cls = get_lattice_class(f"{f}:SoftChain")
    lat = lattice_from_mapping({"name": cls.name, "gamma": 0.1, "beta": 2.0})
    assert lat.label == "soft_chain(gamma=0.1, beta=2)"
    # the same physics as chain(0.1, 2): the solver reads nothing but the protocol
    ref = chain(0.1, 2.0)
    v = 0.4 * ref.c
    eta = np.linspace(-5.0, 10.0, 61)
    np.testing.assert_array_equal(
        atlas.profile(v, eta, lattice=lat), atlas.profile(v, eta, lattice=ref)
    )
    # registered by name from now on; getattr(atlas, name) gives the class
    assert get_lattice_class("soft_chain") is cls and atlas.soft_chain is cls


def test_registry_lists_the_builtins_and_refuses_in_one_line():
    # Slepyan's chain first (the default), the others by name
    names = builtin_names()
    assert names[0] == "chain" and "strip" in names and list(names[1:]) == sorted(names[1:])
    assert issubclass(get_lattice_class("strip"), Lattice)
    for bad, match in (
        ("honeycomb", r"lattice name must be one of \['chain', .*'strip'"),
        ("nofile.py:X", r"nofile\.py does not exist"),
        ("math:pi", r"is not an atlas\.lattices\.base\.Lattice subclass"),
    ):
        with pytest.raises(ValueError, match=match) as info:
            get_lattice_class(bad)
        assert "\n" not in str(info.value)
    with pytest.raises(
        ValueError,
        match=r"unknown keys \['gama'\] for chain \(valid: name, gamma, beta; "
        r"other lattices: .*strip\(rows, beta\)",
    ):
        lattice_from_mapping({"name": "chain", "gama": 0.1})
