"""Figures from the cubes: every figure renders, reads only the cubes, shows the right data,
is byte-identical on rerun, and matches its pytest-mpl baseline image.

The cubes come from a small fixed grid (``TEST_GRID``), built once per module by the stages
themselves (``build(config, inputs, executor)``; the criteria through the generic criterion
stage), so the figures are always drawn from real numbers with the contract's names.

Baselines: ``pytest --mpl-generate-path=tests/baseline -k baseline tests/plotting/test_figures.py``
(see docs/figures.md); ``make test`` compares with ``--mpl``.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import xarray as xr

matplotlib.use("Agg")

import atlas  # noqa: E402
from atlas.core.parallel import executor  # noqa: E402
from atlas.cubes import schema as md  # noqa: E402
from atlas.cubes.io import write_cube  # noqa: E402
from atlas.pipeline.config import config_from_mapping, load_config, merge_config  # noqa: E402
from atlas.plotting import FIGURES  # noqa: E402
from atlas.plotting import style as st  # noqa: E402
from atlas.plotting.registry import get  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DEFAULT = ROOT / "atlas" / "configs" / "default.toml"

# Speeds: a 0.03 grid over (0, 1) plus the paper's named speeds (0.14, 0.2 in fig:itdipara and
# fig:tbdipara; 0.2, 0.3, 0.47 in fig:dispb), so the nearest-value selections hit them exactly.
# tau and D contain every value of fig:admiss. 33 speeds keep the Wiener-Hopf solves within the
# steady_state cache (64) and the module under ~30 s.
_V = sorted({round(0.08 + 0.03 * i, 3) for i in range(30)} | {0.14, 0.2, 0.3, 0.47})
TEST_GRID = {
    "title": "figures test atlas (small grid)",
    "grid": {
        "v": {"values": _V},
        "eta": {"start": -10.0, "stop": 20.0, "step": 0.0625},
        "tau": {"start": 0.5, "stop": 10.0, "step": 0.5},
        "D": {"values": [0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.13, 0.2, 0.3, 0.5, 1.0]},
    },
    "numerics": {"chunk_v": 8},
}


def small_config():
    base = load_config(None, default=DEFAULT).to_mapping()
    return config_from_mapping(merge_config(base, TEST_GRID))


def _add_waves(prof: xr.Dataset) -> xr.Dataset:
    """Radiated-wave variables (ahead and behind) if the profiles stage does not write them yet."""
    waves = atlas.radiated_waves(prof["v"].values)
    out = prof
    for side in ("ahead", "behind"):
        if f"wave_amplitude_{side}" in prof:
            continue
        dim = "wave" if side == "ahead" else "wave_behind"
        n = max(1, max(int(np.sum(w.side == side)) for w in waves))
        amp = np.zeros((len(waves), n))
        k = np.zeros((len(waves), n))
        for i, w in enumerate(waves):
            sel = w.side == side
            amp[i, : sel.sum()] = w.amplitude[sel]
            k[i, : sel.sum()] = w.wavenumber[sel]
        out = out.assign(
            {
                f"wave_amplitude_{side}": (("v", dim), amp, {"units": "1"}),
                f"wave_number_{side}": (("v", dim), k, {"units": "1"}),
            }
        )
    return out


def build_test_cubes(config) -> dict[str, xr.Dataset]:
    """The cubes on ``config``'s grids, by the stages themselves: profiles, the generic
    criterion stage for every configured criterion, admissibility."""
    from atlas.pipeline.stages import admissibility, criterion, profiles

    with executor(serial=True) as ex:
        cubes = {"profiles": profiles.build(config, {}, ex)}
        for crit in config.cube_criteria:
            cubes[crit.name] = criterion.build(config, {"profiles": cubes["profiles"]}, ex, crit)
        cubes["admissibility"] = admissibility.build(config, cubes, ex)
    cubes["profiles"] = _add_waves(cubes["profiles"])
    return cubes


@pytest.fixture(scope="module")
def cubes():
    return build_test_cubes(small_config())


@pytest.fixture(scope="module")
def cube_dir(cubes, tmp_path_factory):
    """The test cubes on disk, as the figures stage reads them."""
    d = tmp_path_factory.mktemp("figcubes")
    for name, ds in cubes.items():
        extra = [n for n in ds.data_vars if n not in md.schema(name)["variables"]]
        if extra:  # variables beyond the schema (waves behind): plain write keeps them
            ds.to_netcdf(d / f"{name}.nc", engine="netcdf4")
        else:
            write_cube(ds, d / f"{name}.nc")
    return d


# --- baselines ----------------------------------------------------------------------------
# Tolerance: RMS difference 2 on the 0-255 scale (pytest-mpl's default). matplotlib is pinned
# (3.11.2, bundled FreeType), so the same data render to identical pixels (RMS 0 measured; the
# stage test below checks byte identity), and the tolerance only absorbs last-bit floating-point
# noise in the physics feeding the curves. Measured on these 340-px images: scaling a curve by
# 1 + 1e-6 gives RMS <= 0.014; by 1 + 1e-3, 0.9 (fvs1) to 1.5 (err1); by 1 + 5e-3, 6 to 7.
# So 2 passes rounding noise and fails on any change of a curve by more than ~0.2 % (about a
# pixel), a moved bar end, or changed text.
MPL_TOL = 2.0


@pytest.mark.parametrize("name", [f.name for f in FIGURES])
@pytest.mark.mpl_image_compare(tolerance=MPL_TOL, savefig_kwargs={"dpi": 100})
def test_baseline(cubes, name):
    return get(name).render(cubes)


# --- contents -----------------------------------------------------------------------------
#: the package's physics entry points: a figure that calls one instead of reading the cubes fails
PHYSICS = (
    "profile",
    "energy_ratio",
    "force_ratio",
    "psi",
    "lambda_",
    "D_star",
    "radiated_waves",
    "steady_state",
    "tau_star",
)


@pytest.fixture(scope="module")
def rendered(cubes):
    """Every figure rendered once, with the physics functions disabled, for the tests that read
    the figures' contents (each full set of renders costs ~5 CPU s)."""

    def boom(*a, **k):
        raise AssertionError("a figure called the physics")

    import atlas.solver.wiener_hopf as wh

    with pytest.MonkeyPatch.context() as mp:
        for name in PHYSICS:
            mp.setattr(atlas, name, boom)
        mp.setattr(wh, "steady_state", boom)
        return {spec.name: spec.render(cubes) for spec in FIGURES}


def test_figures_never_call_the_physics(rendered):
    """Every figure renders with the physics functions disabled: plotting reads cubes only. Each
    draws data: lines, collections or images on its axes."""
    assert list(rendered) == [spec.name for spec in FIGURES]
    for name, fig in rendered.items():
        drawn = [a for ax in fig.axes for a in (*ax.get_lines(), *ax.collections, *ax.images)]
        assert drawn, name


def _lines(fig):
    return [ln for ax in fig.axes for ln in ax.get_lines()]


def test_err1_plots_the_inverse_of_the_stored_energy_ratio(cubes, rendered):
    fig = rendered["err1"]
    line = _lines(fig)[0]
    prof = cubes["profiles"]
    # exact: the figure divides 1 by the stored G/G0, no other arithmetic
    np.testing.assert_allclose(line.get_ydata(), 1.0 / prof["energy_ratio"].values, rtol=0)
    # lattice trapping: G/G0 >= 1 (paper section 2), so the curve stays in (0, 1]
    assert np.all((line.get_ydata() > 0) & (line.get_ydata() <= 1.0))
    assert fig.axes[0].get_ylim()[0] == 0.0


def test_fvs1_draws_every_load_and_labels_the_paper_convention(cubes, rendered):
    fig = rendered["fvs1"]
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert len(labels) == cubes["profiles"].sizes["load"]
    assert any("paper" in t and "convention" in t for t in labels)
    # the dashed curve (thin + thick pieces) is exactly the stored paper_eq5 relation
    dashed = [
        np.asarray(ln.get_ydata(), dtype=float) for ln in _lines(fig) if ln.get_linestyle() == "--"
    ]
    assert len(dashed) == 2
    eq5 = cubes["profiles"]["force_ratio"].sel(load="paper_eq5").values
    drawn = np.where(np.isfinite(dashed[1]), dashed[1], dashed[0])
    np.testing.assert_array_equal(drawn, eq5)


def test_force_figures_draw_the_maps_load(cubes, rendered):
    """One load in the figures (style.FIGURE_LOAD, the remote point force): a force_<name>
    figure's brittle curve is the stored relation of that load (F/(k u0), drawn exactly), its
    note names it, and so does every map's; the paper's fig:fvsit keeps eq:fove0 (it
    reproduces the paper's figure). A cube without the load draws its first; a load the cube
    lacks is refused."""
    want = cubes["profiles"]["force_ratio"].sel(load=st.FIGURE_LOAD).values
    for name in ("force_structural_temporal", "fvsit"):
        fig = rendered[name]
        texts = " ".join(t.get_text() for t in fig.findobj(matplotlib.text.Text))
        load = st.FIGURE_LOAD if name.startswith("force_") else "paper_eq5"
        label = "remote point force" if load == st.FIGURE_LOAD else "convention"
        assert "load: " in texts and label in texts, texts
        dashed = [ln for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "--"]
        drawn = np.concatenate([np.asarray(ln.get_ydata(), dtype=float) for ln in dashed])
        stored = cubes["profiles"]["force_ratio"].sel(load=load).values
        assert np.isfinite(drawn).sum() >= 10, name  # the brittle curve is drawn
        assert np.all(np.isin(drawn[np.isfinite(drawn)], stored)), name
        if load == st.FIGURE_LOAD:
            assert np.all(np.isin(drawn[np.isfinite(drawn)], want))
    ds = cubes["incubation"]
    assert st.figure_load(ds) == st.FIGURE_LOAD
    assert st.figure_load(ds.sel(load=["incident_wave", "paper_eq5"])) == "incident_wave"
    with pytest.raises(ValueError, match="load must be one of"):
        st.figure_load(ds.sel(load=["incident_wave"]), "remote_point_force")


def test_dispb_profiles_and_threshold(rendered):
    fig = rendered["dispb"]
    ax = fig.axes[0]
    assert ax.get_xlim() == (-10.0, 10.0)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    # brittle threshold v ~ 0.27 (paper section 2.1): 0.2 not admissible, 0.3 and 0.47 are
    assert "0.2$ (not admissible)" in texts[0]
    assert "0.3$ (admissible)" in texts[1] and "0.47$ (admissible)" in texts[2]
    w = _lines(fig)[0].get_ydata()
    assert np.max(np.asarray(w)[np.asarray(_lines(fig)[0].get_xdata()) > 0]) > 1.0


def test_admiss_bars_follow_the_masks(cubes, rendered):
    fig = rendered["admiss"]
    a = cubes["admissibility"]
    ax_it = fig.axes[1]
    # one grey and one blue collection per IT row; the blue runs cover exactly the admissible
    # grid cells (cell = midpoints to the neighbours)
    colls = ax_it.collections
    assert len(colls) == 2 * 6
    v = a["v"].values
    for i, tau in enumerate((0.5, 1.0, 2.0, 3.0, 5.0, 10.0)):
        blue = colls[2 * i + 1]
        covered = sum(p.get_extents().width for p in blue.get_paths())
        mask = a["incubation"].sel(tau=tau).values.astype(bool)
        expect = sum(w for _, w in st.mask_runs(mask, v))
        np.testing.assert_allclose(covered, expect, rtol=1e-12, atol=1e-12)
    assert np.allclose(
        matplotlib.colors.to_rgb(colls[1].get_facecolor()[0]),
        matplotlib.colors.to_rgb(st.COLORS["incubation"]),
    )
    assert np.allclose(
        matplotlib.colors.to_rgb(colls[0].get_facecolor()[0]),
        matplotlib.colors.to_rgb(st.COLORS["not_admissible"]),
    )


def test_mask_runs_cells():
    v = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    # runs {0.2, 0.3} -> [0.15, 0.35]; {0.5} -> [0.45, 0.5] (clipped at the grid end)
    runs = st.mask_runs([0, 1, 1, 0, 1], v)
    np.testing.assert_allclose(runs, [(0.15, 0.2), (0.45, 0.05)], rtol=0, atol=1e-15)
    assert st.mask_runs([0, 0, 0, 0, 0], v) == []
    with pytest.raises(ValueError, match="same shape"):
        st.mask_runs([1, 0], v)


def test_nearest_labels_the_value_used(cubes):
    sel, got = st.nearest(cubes["incubation"], tau=9.8)
    assert got == {"tau": 10.0}
    assert st.nearest_values(cubes["tuler_butcher"]["D"], [0.011, 0.012, 0.2]) == [0.01, 0.2]


def test_thick_lines_only_where_admissible(cubes, rendered):
    fig = rendered["usu0it"]
    inc = cubes["incubation"]
    thick = [ln for ln in _lines(fig) if ln.get_linewidth() > 1.0][1:]  # [0]: brittle reference
    for ln, tau in zip(thick, (0.5, 1.0, 2.0, 3.0, 5.0, 10.0), strict=True):
        y = np.asarray(ln.get_ydata(), dtype=float)
        adm = inc["admissible"].sel(tau=tau).values.astype(bool)
        assert np.array_equal(np.isfinite(y), adm & np.isfinite(inc["Psi"].sel(tau=tau).values))


def test_itdipara_window_is_v_tau(rendered):
    fig = rendered["itdipara"]
    spans = []
    for c in fig.axes[0].collections:
        x = np.concatenate([path.vertices[:, 0] for path in c.get_paths()])
        spans.append((x.min(), x.max()))
    # windows [0, v tau] at tau = 5 for v = 0.14 and 0.2, sampled on the eta grid (step 1/16)
    np.testing.assert_allclose(sorted(spans), [(0.0, 0.6875), (0.0, 1.0)], rtol=0, atol=1e-12)


def test_tbdipara_shades_only_overstretch_ahead(rendered):
    fig = rendered["tbdipara"]
    polys = fig.axes[0].collections
    assert polys, "no overstretch area drawn"
    for p in polys:
        xy = np.concatenate([path.vertices for path in p.get_paths()])
        assert xy[:, 0].min() >= -1e-12  # eta >= 0 only
        assert xy[:, 1].min() >= 1.0 - 1e-12  # above u = u_s


def test_waves_figure_needs_the_variable(cubes):
    prof = cubes["profiles"].drop_vars(["wave_amplitude_ahead", "wave_number_ahead"])
    with pytest.raises(ValueError, match="wave_amplitude_ahead"):
        get("waves").render({**cubes, "profiles": prof})


def test_labels_carry_symbols_and_units(rendered):
    for spec in FIGURES:
        fig = rendered[spec.name]
        xl = [ax.get_xlabel() for ax in fig.axes if ax.get_xlabel()]
        assert xl and all(("v/v_c" in x) or ("lattice spacings" in x) for x in xl), spec.name
        w, h = fig.get_size_inches()
        assert w == pytest.approx(st.COLUMN_WIDTH), spec.name  # the paper's column width
        # one panel: at most 4 in. Stacked panels (fig:admiss with one block per criterion, a
        # two-parameter criterion's figures with one panel per value of its second parameter;
        # four criteria) grow with their count, by at most 2 in per panel and
        # within the text height of a page (9 in)
        n = len(fig.axes)
        assert h <= 4.0 if n == 1 else (h <= 2.0 * n and h <= 9.0), (spec.name, n, h)


# --- files ---------------------------------------------------------------------------------
def _digest(paths):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def test_stage_writes_every_figure_and_index_identically(cube_dir, tmp_path):
    figs = cube_dir / "figures"

    def run(*args):
        r = subprocess.run(
            [sys.executable, "-m", "atlas.cli", "figures", "--output-dir", str(cube_dir), *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            env={
                "MPLBACKEND": "Agg",
                "PATH": "/usr/bin:/bin",
                "MPLCONFIGDIR": str(tmp_path / "mpl"),
            },
        )
        assert r.returncode == 0, r.stderr
        return _digest(sorted(figs.glob("*.p*")) + [figs / "index.md"])

    first = run()
    assert {f"{s.name}.{e}" for s in FIGURES for e in ("png", "pdf")} <= set(first)
    # rerun in a fresh process (the bars, a scatter, a rasterised map with contours, and the
    # index): identical bytes. Rendering all 13 again would only double the time.
    again = ("admiss", "waves", "map_tuler_butcher")
    for name in again:
        for ext in ("png", "pdf"):
            (figs / f"{name}.{ext}").unlink()
    second = run("--only", *again)
    assert second == first
    assert run("--index") == first
    pdf = (figs / "admiss.pdf").read_bytes()
    assert b"CreationDate" not in pdf and b"Producer" not in pdf
    assert b"matplotlib" not in (figs / "admiss.png").read_bytes().lower()
    index = (figs / "index.md").read_text()
    for spec in FIGURES:
        assert f"{spec.name}.png" in index
        if spec.paper:
            assert spec.paper in index
    assert "figures test atlas (small grid)" in index  # the configuration that made them


def test_stage_only_and_bad_input(cube_dir, tmp_path):
    from atlas.pipeline.stages import figures

    out = tmp_path / "o"
    out.mkdir()
    for path in cube_dir.glob("*.nc"):
        (out / path.name).symlink_to(path)
    assert figures.main(["--output-dir", str(out), "--only", "err1"]) == 0
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["err1.pdf", "err1.png"]
    assert figures.main(["--output-dir", str(out), "--only", "nope"]) == 2
    (out / "incubation.nc").unlink()
    # a figure whose cube is missing: clear error, nothing written
    assert figures.main(["--output-dir", str(out), "--only", "usu0it"]) == 2
    assert not (out / "figures" / "usu0it.png").exists()


def _pdf_objects(pdf: bytes) -> dict[int, bytes]:
    import re

    return {
        int(m.group(1)): m.group(2) for m in re.finditer(rb"(?s)\n(\d+) 0 obj\n(.*?)\nendobj", pdf)
    }


def _stream(obj: bytes) -> bytes:
    import zlib

    body = obj.split(b"stream\n", 1)[1].rsplit(b"endstream", 1)[0]
    return zlib.decompress(body) if b"/FlateDecode" in obj else body


def test_pdf_fonts_embed_outlines_without_layout_tables(tmp_path):
    """The PDFs' Type 42 fonts leave out the OpenType layout tables (st._lean_pdf_fonts) and
    keep what a viewer uses: every drawn glyph's outline equal to the installed font's, the
    metrics, and a ToUnicode map (the text stays text); fontTools is left as it was."""
    from io import BytesIO

    from fontTools import subset
    from fontTools.ttLib import TTFont
    from matplotlib import font_manager

    before = subset.Options
    with st.figure_style():
        fig, ax = st.new_figure()
        ax.plot([0, 1], [0, 1], label=r"$\tau v_c$ = 1")
        ax.set_xlabel("crack speed v")
        ax.legend()
        st.finish(fig)
    (pdf_path,) = st.save_figure(fig, tmp_path / "text", formats=("pdf",))
    assert subset.Options is before
    pdf = pdf_path.read_bytes()
    objects = _pdf_objects(pdf)
    fonts = [_stream(o) for o in objects.values() if b"/Length1" in o]
    assert fonts, "no embedded TrueType font"
    assert b"/FontType 42" not in pdf and b"/ToUnicode" in pdf and b"/FontFile2" in pdf
    regular = TTFont(font_manager.findfont("DejaVu Sans"))
    checked = 0
    for data in fonts:
        font = TTFont(BytesIO(data))
        assert not set(st.PDF_SKIPPED_FONT_TABLES) & set(font.keys())
        assert {"glyf", "loca", "hmtx", "head", "cmap"} <= set(font.keys())
        if font["name"].getDebugName(4) != regular["name"].getDebugName(4):
            continue
        for ch in "crack":  # same outline points and advance as the installed font
            name = regular.getBestCmap()[ord(ch)]
            sub = font.getBestCmap().get(ord(ch))
            assert sub is not None
            a, b = regular["glyf"][name], font["glyf"][sub]
            assert list(a.getCoordinates(regular["glyf"])[0]) == list(
                b.getCoordinates(font["glyf"])[0]
            )
            assert regular["hmtx"][name] == font["hmtx"][sub]
            checked += 1
    assert checked == 5


def test_pdf_font_subsets_are_made_once_and_embed_the_same_bytes(tmp_path, monkeypatch):
    """A font subset of glyphs already embedded in this process is taken from the cache
    (st._SUBSETS): the PDF is the same bytes as with a fresh subsetting, the subsetter runs
    once per (font, glyphs), and matplotlib's functions are restored after each save."""
    from matplotlib.backends import _backend_pdf_ps as pdf_ps

    made = pdf_ps.get_glyphs_subset
    calls = []

    def counted(fontfile, glyphs):
        calls.append((fontfile.path, frozenset(glyphs)))
        return made(fontfile, glyphs)

    monkeypatch.setattr(pdf_ps, "get_glyphs_subset", counted)

    def figure():
        with st.figure_style():
            fig, ax = st.new_figure()
            ax.plot([0, 1], [0, 1], label=r"$\tau v_c$ = 1")
            ax.set_xlabel("crack speed v")
            ax.legend()
            return st.finish(fig)

    monkeypatch.setattr(st, "_SUBSETS", {})
    (fresh,) = st.save_figure(figure(), tmp_path / "fresh", formats=("pdf",))
    first = len(calls)
    assert first >= 2 and len(set(calls)) == first  # two fonts at least (upright, italic)
    (again,) = st.save_figure(figure(), tmp_path / "again", formats=("pdf",))
    assert len(calls) == first  # every subset from the cache
    assert again.read_bytes() == fresh.read_bytes()
    assert pdf_ps.get_glyphs_subset is counted
