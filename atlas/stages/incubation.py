"""Stage ``incubation``: the incubation-time criterion on every (v, tau) -> ``incubation.nc``.

Reads ``profiles.nc`` (w and W = int_0 w sampled ahead of the tip, tip slope, waves ahead,
force relations) and evaluates, per speed and incubation time (paper eq:itchain, eq:uous,
eq:itforce):

    Psi(v, tau) = W(v tau)/(v tau) = u_s/u0,   opening = u0/u_s = 1/Psi,
    force = F/(k u_s) = force_ratio/Psi,       admissible = Psi > 0 and every window mean of w
                                               over (eta', eta' + v tau), eta' > 0, below Psi.

The criterion functions run on the stored samples (``atlas.criteria.incubation_from_samples``),
so the profile is never recomputed. Work is chunked along v.
"""

from __future__ import annotations

import sys

import numpy as np

from atlas.criteria import incubation_from_samples
from atlas.io import ahead_step, make_cube, sample_arrays, samples_from_rows
from atlas.parallel import map_speeds

NAME = "incubation"
INPUTS: tuple[str, ...] = ("profiles",)


def compute_chunk(v, w, W, tip, wk, wa, rb, step: float, tau: np.ndarray) -> dict:
    psi = np.empty((v.size, tau.size))
    adm = np.empty((v.size, tau.size), dtype=bool)
    for i in range(v.size):
        s = samples_from_rows(v[i], w[i], W[i], tip[i], wk[i], wa[i], rb[i], step)
        psi[i], adm[i] = incubation_from_samples(s, tau)
    return {"Psi": psi, "admissible": adm}


def build(config, inputs, ex):
    prof = inputs["profiles"]
    tau = config.tau
    data = map_speeds(
        ex, compute_chunk, config.chunk_v, sample_arrays(prof), (ahead_step(prof), tau), desc=NAME
    )
    psi = data["Psi"]
    fr = prof["force_ratio"].values  # (v, load)
    # eq:uous, eq:itforce; Psi <= 0: no positive opening meets the criterion -> +inf
    positive = psi > 0
    with np.errstate(divide="ignore"):
        opening = np.where(positive, 1.0 / np.where(positive, psi, 1.0), np.inf)
        force = np.where(
            positive[:, :, None], fr[:, None, :] / np.where(positive, psi, 1.0)[:, :, None], np.inf
        )
    numerics = {
        "method": "Psi = W(v tau)/(v tau) with W by cubic Hermite on the stored samples; window "
        "means screened and refined by golden section, far field from the waves ahead "
        "(atlas.criteria.incubation)",
        "ahead_step": ahead_step(prof),
        "ahead_extent": float(prof["eta_ahead"].values[-1]),
        "n_nonpositive_psi": int(np.count_nonzero(~positive)),
        # Psi is a window mean of w, so |error in Psi| <= sup |error in w| (plus the cubic
        # Hermite error of W between samples, ~1e-11 at step 1/128: atlas/samples.py)
        "Psi_error_estimate_max": float(np.max(prof["w_error_estimate"].values)),
        "chunk_v": config.chunk_v,
    }
    return make_cube(
        NAME,
        coords={"v": config.v, "tau": tau, "load": list(config.loads)},
        variables={
            "Psi": psi,
            "opening": opening,
            "force": force,
            "admissible": data["admissible"],
        },
        config=config,
        inputs=[prof],
        numerics=numerics,
        detail=f"{int(data['admissible'].sum())} of {data['admissible'].size} (v, tau) admissible",
    )


def main(argv: list[str] | None = None) -> int:
    from atlas.cli import main as cli_main

    return cli_main(["stage", NAME, *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
