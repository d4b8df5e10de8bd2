"""Stage ``tuler_butcher``: the Tuler-Butcher criterion on every (v, D) -> ``tuler_butcher.nc``.

Reads ``profiles.nc`` and evaluates, per speed and damage parameter (paper eq:tbcr, eq:lambda,
eq:TBforce):

    Lambda(v, D) = u_s/u0, the root of (1/(v D)) int_0^inf (w - Lambda)_+^2 d eta = Lambda^2,
    opening = 1/Lambda,  force = force_ratio/Lambda,  admissible = root exists and Lambda <= 1,
    D_star(v) = J(v)/v,  J = int_0^inf (w - 1)_+^2 d eta  (admissible iff D >= D_star).

The criterion functions run on the stored samples (``atlas.criteria.tuler_butcher_from_samples``),
so the profile is never recomputed. Work is chunked along v.
"""

from __future__ import annotations

import sys

import numpy as np

from atlas.criteria import tuler_butcher_from_samples
from atlas.io import ahead_step, make_cube, sample_arrays, samples_from_rows
from atlas.parallel import map_speeds

NAME = "tuler_butcher"
INPUTS: tuple[str, ...] = ("profiles",)


def compute_chunk(v, w, W, tip, wk, wa, rb, step: float, D: np.ndarray) -> dict:
    lam = np.empty((v.size, D.size))
    adm = np.empty((v.size, D.size), dtype=bool)
    dstar = np.empty(v.size)
    for i in range(v.size):
        s = samples_from_rows(v[i], w[i], W[i], tip[i], wk[i], wa[i], rb[i], step)
        lam[i], adm[i], dstar[i] = tuler_butcher_from_samples(s, D)
    return {"Lambda": lam, "admissible": adm, "D_star": dstar}


def build(config, inputs, ex):
    prof = inputs["profiles"]
    D = config.D
    data = map_speeds(
        ex, compute_chunk, config.chunk_v, sample_arrays(prof), (ahead_step(prof), D), desc=NAME
    )
    lam = data["Lambda"]
    fr = prof["force_ratio"].values
    numerics = {
        "method": "Lambda by vectorised bisection (60 halvings) of F(Lambda)/(v D) - Lambda^2, "
        "F by the trapezoid rule on the stored samples with the far field from the waves ahead "
        "(atlas.criteria.tuler_butcher)",
        "ahead_step": ahead_step(prof),
        "ahead_extent": float(prof["eta_ahead"].values[-1]),
        "n_infinite_D_star": int(np.count_nonzero(np.isinf(data["D_star"]))),
        # bisection to 2^-60 of the bracket; the profile's own error bound carries over
        "Lambda_bisection_tolerance": 2.0**-60,
        "w_error_estimate_max": float(np.max(prof["w_error_estimate"].values)),
        "chunk_v": config.chunk_v,
    }
    return make_cube(
        NAME,
        coords={"v": config.v, "D": D, "load": list(config.loads)},
        variables={
            "Lambda": lam,
            "opening": 1.0 / lam,  # eq:lambda: u0/u_s
            "force": fr[:, None, :] / lam[:, :, None],  # eq:TBforce
            "admissible": data["admissible"],
            "D_star": data["D_star"],
        },
        config=config,
        inputs=[prof],
        numerics=numerics,
        detail=f"{int(data['admissible'].sum())} of {data['admissible'].size} (v, D) admissible",
    )


def main(argv: list[str] | None = None) -> int:
    from atlas.cli import main as cli_main

    return cli_main(["stage", NAME, *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
