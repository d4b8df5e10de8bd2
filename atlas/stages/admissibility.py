"""Stage ``admissibility``: the summary cube of all three criteria -> ``admissibility.nc``.

Reads ``profiles.nc``, ``incubation.nc`` and ``tuler_butcher.nc`` and writes, on the same grids:

- the masks ``brittle(v)``, ``incubation(v, tau)``, ``tuler_butcher(v, D)`` (unchanged copies);
- ``v_min_incubation(tau)``: the smallest admissible grid speed at each tau (+inf if none);
- ``tau_star(v)``: the smallest grid tau admitting v (+inf if none on the grid);
- ``D_star(v)`` = J(v)/v from the Tuler-Butcher stage (exact, not grid-limited);
- the admissible speed intervals of every criterion and parameter as padded arrays
  ``C_interval_lo/hi(..., C_interval)`` with ``C_interval_count(...)`` entries used and NaN
  beyond (layout in the global attribute ``intervals_layout``).

This stage only summarises masks (``atlas.admissibility``); it computes no physics.
"""

from __future__ import annotations

import sys

import numpy as np

from atlas.admissibility import admissible_intervals, first_true, v_min
from atlas.io import make_cube

NAME = "admissibility"
INPUTS: tuple[str, ...] = ("profiles", "incubation", "tuler_butcher")


def padded_intervals(mask: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """Intervals of each column of ``mask`` (nv, n) as (lo (n, m), hi (n, m), count (n,)).

    m is the largest number of intervals of any column (at least 1); unused entries are NaN.
    """
    lists = [admissible_intervals(mask[:, j], v) for j in range(mask.shape[1])]
    width = max(1, *(len(iv) for iv in lists)) if lists else 1
    lo = np.full((len(lists), width), np.nan)
    hi = np.full((len(lists), width), np.nan)
    for j, iv in enumerate(lists):
        for k, (a, b) in enumerate(iv):
            lo[j, k], hi[j, k] = a, b
    return lo, hi, np.array([len(iv) for iv in lists], dtype=np.int32)


def build(config, inputs, ex):
    prof, inc, tb = (inputs[s] for s in INPUTS)
    v = config.v
    brittle = prof["brittle_admissible"].values.astype(bool)
    incub = inc["admissible"].values.astype(bool)
    tuler = tb["admissible"].values.astype(bool)

    variables = {
        "brittle": brittle,
        "incubation": incub,
        "tuler_butcher": tuler,
        "v_min_incubation": v_min(incub, v),
        "tau_star": first_true(incub, config.tau, axis=1),
        "D_star": tb["D_star"].values,
    }
    lo, hi, n = padded_intervals(brittle[:, None], v)
    variables |= {
        "brittle_interval_lo": lo[0],
        "brittle_interval_hi": hi[0],
        "brittle_interval_count": np.int32(n[0]),
    }
    for crit, mask in (("incubation", incub), ("tuler_butcher", tuler)):
        lo, hi, n = padded_intervals(mask, v)
        variables |= {
            f"{crit}_interval_lo": lo,
            f"{crit}_interval_hi": hi,
            f"{crit}_interval_count": n,
        }
    numerics = {
        "tau_star_resolution": "grid: smallest configured tau that admits v",
        "v_min_resolution": "grid: smallest configured speed admitted at each tau",
        "D_star_source": "tuler_butcher.nc D_star = J(v)/v (independent of the D grid)",
    }
    return make_cube(
        NAME,
        coords={"v": v, "tau": config.tau, "D": config.D},
        variables=variables,
        config=config,
        inputs=[prof, inc, tb],
        numerics=numerics,
        detail="masks, v_min(tau), tau*(v), D*(v) and interval lists",
    )


def main(argv: list[str] | None = None) -> int:
    from atlas.cli import main as cli_main

    return cli_main(["stage", NAME, *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
