"""Stage ``profiles``: steady-state profiles and speed-only quantities -> ``profiles.nc``.

For every speed of the configuration: w(v, eta) = u/u0 (eq:orig, Wiener-Hopf), G/G0, the force
relations F/(k u0) of each load case, the tip slope u'(0)/u0, the peak of w ahead of the tip
(far field included) and the ideally brittle admissibility mask. Work is split into chunks of
speeds (``numerics.chunk_v``) run by the executor. No input cube.

Run it with ``atlas stage profiles`` or ``python -m pipelines.profiles``.
"""

from __future__ import annotations

import sys

import numpy as np

import atlas
from atlas.io import make_cube
from atlas.parallel import map_speeds
from atlas.wiener_hopf import DEFAULT_RESOLUTION, steady_state

NAME = "profiles"
INPUTS: tuple[str, ...] = ()


def compute_chunk(v: np.ndarray, eta: np.ndarray, loads: tuple[str, ...]) -> dict[str, np.ndarray]:
    """All profile-stage quantities for the speeds ``v`` (first axis of every result)."""
    return {
        "w": atlas.profile(v, eta),
        "energy_ratio": atlas.energy_ratio(v),
        "force_ratio": np.stack([atlas.force_ratio(v, load) for load in loads], axis=1),
        "tip_slope": atlas.tip_slope(v),
        "peak_ahead": atlas.peak_ahead(v),
        "brittle_admissible": atlas.brittle_admissible(v),
        # bound on |error in w| of the transform at each speed (spectral tail + aliasing)
        "error_estimate": np.array([steady_state(float(x)).error_estimate for x in v]),
    }


def build(config, inputs, ex):
    """The ``profiles`` cube for ``config`` (``inputs`` is empty)."""
    data = map_speeds(
        ex, compute_chunk, config.chunk_v, (config.v,), (config.eta, config.loads), desc=NAME
    )
    err = data.pop("error_estimate")
    worst = int(np.argmax(err))
    res = DEFAULT_RESOLUTION
    numerics = {
        "transform": "Wiener-Hopf factorisation L0 = S T, FFT inversion with analytic "
        "subtraction of the real poles, far field and tip jumps (atlas.wiener_hopf)",
        "resolution": ", ".join(f"{k}={getattr(res, k)}" for k in res.__dataclass_fields__),
        "w_error_estimate_max": float(err[worst]),
        "w_error_estimate_max_at_v": float(config.v[worst]),
        "w_error_estimate_median": float(np.median(err)),
        "chunk_v": config.chunk_v,
    }
    return make_cube(
        NAME,
        coords={"v": config.v, "eta": config.eta, "load": list(config.loads)},
        variables=data,
        config=config,
        numerics=numerics,
        detail=f"max estimated |error in w| {err[worst]:.2e}",
    )


def main(argv: list[str] | None = None) -> int:
    from atlas.cli import main as cli_main

    return cli_main(["stage", NAME, *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
