"""The cubes as downstream tools read them: every number's scale (``units_scale``) from the one
table, the coordinates cf-xarray finds, the masks through their flags, and the CF checker.
"""

from __future__ import annotations

import re

import cf_xarray  # noqa: F401 - registers the .cf accessor
import numpy as np
import pytest
import xarray as xr

from atlas.criteria.registry import default_criteria, get_criterion
from atlas.cubes import schema as md
from tests.pipeline.test_pipeline import STAGES, tiny_atlas

CRITERIA = [get_criterion(n) for n in default_criteria()]
#: every stage the atlas writes: the steady-state stages of the default criteria and the
#: time-domain ones
ALL_STAGES = (*md.stage_names(CRITERIA), *md.TIME_DOMAIN_STAGES)


def _scale_symbols(scale: str) -> set[str]:
    """The symbols of a units_scale ("spacing / v_c" -> {spacing, v_c}; "1" -> {})."""
    tokens = re.split(r"[\s/*]+", scale.replace("^2", ""))
    return {t for t in tokens if t and t != "1"}


def test_every_number_of_every_cube_has_a_scale_in_the_vocabulary():
    seen = 0
    for stage in ALL_STAGES:
        for name, entry in md.stage_tables(stage, CRITERIA).entries.items():
            attrs = md.entry_attributes(entry)
            if entry["kind"] == "label":
                assert "units_scale" not in attrs and "units" not in attrs, (stage, name)
                continue
            scale = attrs["units_scale"]
            assert scale, (stage, name)
            assert _scale_symbols(scale) <= set(md.SCALE_SYMBOLS), (stage, name, scale)
            if entry["kind"] in ("mask", "count"):
                assert scale == "1", (stage, name)
            seen += 1
    assert seen > 150  # the tables of nine stages, not an empty loop


def test_a_number_without_a_scale_is_refused():
    with pytest.raises(ValueError, match="needs its scale"):
        md._var("a speed", "in units of v_c")


# the scales a reader relies on, stage by stage (the descriptions say the same in words)
EXPECTED = {
    ("profiles", "v"): "v_c",
    ("profiles", "eta"): "spacing",
    ("profiles", "w"): "u0",
    ("profiles", "w_integral_ahead"): "u0 spacing",
    ("profiles", "wave_number_ahead"): "1 / spacing",
    ("profiles", "energy_ratio"): "G0",
    ("profiles", "force_ratio"): "k u0",
    ("profiles", "link_strength_needed"): "u_s",
    ("incubation", "tau"): "spacing / v_c",
    ("incubation", "tau_star"): "spacing / v_c",
    ("incubation", "Psi"): "1",
    ("incubation", "opening"): "u_s",
    ("incubation", "force"): "k u_s",
    ("tuler_butcher", "D"): "spacing / v_c",
    ("tuler_butcher", "D_upper"): "spacing / v_c",
    ("tuler_butcher", "Lambda_root_exists"): "1",
    ("generalised_tuler_butcher", "p"): "1",
    ("generalised_tuler_butcher", "D_star"): "spacing / v_c",
    ("structural_temporal", "d"): "spacing",
    ("admissibility", "structural_temporal_d"): "spacing",
    ("admissibility", "v_min_incubation"): "v_c",
    ("admissibility", "incubation_interval_lo"): "v_c",
    ("admissibility", "incubation_interval_count"): "1",
    ("admissibility", "tau_star"): "spacing / v_c",
    ("admissibility", "D_upper"): "spacing / v_c",
    ("simulation", "force"): "k u_s",
    ("simulation", "simulated_time"): "spacing / v_c",
    ("regimes", "speed_min"): "v_c",
    ("regimes", "d"): "spacing",
}


@pytest.mark.parametrize(("stage", "name"), list(EXPECTED))
def test_scale_of(stage, name):
    assert md.attributes(stage, name, CRITERIA)["units_scale"] == EXPECTED[stage, name]


def test_declared_scales_agree_with_what_the_descriptions_say():
    """Two declarations of one fact: a parameter "in units of spacing/v_c" is a time, one "in
    lattice spacings" a length; the admissibility cube keeps its criterion's scale."""
    stored_as = md.admissibility_dims(CRITERIA)
    checked = 0
    for crit in CRITERIA:
        for par in crit.parameters:
            said = par.description
            want = "spacing / v_c" if "spacing/v_c" in said else None
            want = want or ("spacing" if "lattice spacings" in said else "1")
            assert par.scale == want, (crit.name, par.name)
            adm = md.attributes("admissibility", stored_as[crit.name, par.name], CRITERIA)
            assert adm["units_scale"] == want
            checked += 1
    assert checked >= 6


# --- the written cubes: cf-xarray and the CF checker ---------------------------------------


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return tiny_atlas(tmp_path_factory.getbasetemp() / "tiny")


@pytest.mark.parametrize("stage", STAGES)
def test_cf_xarray_reads_the_cubes(built, stage):
    out, _ = built
    with xr.open_dataset(out / f"{stage}.nc") as ds:
        axes = ds.cf.axes
        if stage == "profiles":
            # the positions along the chain are its x (the moving frame's, eta = x - v t)
            assert axes == {"X": ["eta", "eta_ahead"]}
            assert set(ds.cf[["X"]].coords) >= {"eta", "eta_ahead"}
        else:
            assert axes == {}  # speed and parameters: no CF axis type describes them
        masks = [n for n in ds.data_vars if "flag_meanings" in ds[n].attrs]
        assert masks
        for name in masks:
            flagged = (ds[name].cf == "admissible").values
            np.testing.assert_array_equal(flagged, ds[name].values == 1)
        for name, var in ds.variables.items():
            if var.dtype.kind not in "OSU":
                assert var.attrs["units"] == "1" and var.attrs["units_scale"], (stage, name)
        assert "units_scale" in ds.attrs["units_scale_convention"]
