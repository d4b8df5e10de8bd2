"""Regenerate tests/data/solver_reference.npz (the solver's numbers frozen before a refactor).

First written at commit 04d3708 (main before the low-speed method and the lattice family);
regenerated once when Slepyan's chain moved onto the lattice protocol's general path (no branch
of its own in the solver): against the previous reference w moved by <= 1.6e-12, W by
<= 2.7e-11, G/G0 by <= 3.9e-15 (closed form) and 5.7e-14 (numeric), relative to max(1, |x|).
Regenerated once more for the solver's half-spectrum transforms (real DCT/DST projections,
Hermitian pairs in one FFT, S+ at all the complex poles in one sum): w moved by <= 3.4e-13,
W by <= 6.4e-12, B by <= 3.5e-15, C by <= 3.5e-14, G/G0 by 0 (closed form) and <= 7.1e-15
(numeric), with one BLAS thread (with several, the same code differs from itself by ~1e-12).
Regenerated once more for the compiled solver (atlas/solver/_compiled.py: the remainder
inverted from the half grid by DCT-II/DST-II, compiled analytic parts, bump transforms and
subtraction): w moved by <= 3.1e-13, W by <= 4.6e-12 (the 1/k of its transform near k = 0),
the tip slope, B, C, G/G0 (both routes) and the waves by 0.
One BLAS thread (OMP_NUM_THREADS=1, as make test and tests/conftest.py pin it), run as
`.venv/bin/python tests/data/make_solver_reference.py`.
tests/solver/test_wiener_hopf.py::test_frozen_reference compares the current code with it to 1e-12:
re-running this script overwrites the reference and is only legitimate for a
deliberate change of the numbers, stated in the commit message.

Contents (u0 = 1, eta in lattice spacings, v in units of v_c): for each speed in `v`,
w and W on `eta` (step 1/8 on [-20, 40], eta = 0 included), the tip slope, B, C, G/G0 by the
closed form and by the far field, and the waves (wavenumber, amplitude, side +1 behind / -1
ahead), padded with NaN along the wave axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import atlas

SPEEDS = np.array([0.02, 0.05, 0.1, 0.157, 0.2, 0.3, 0.5, 0.9, 0.98])
ETA = np.arange(-20.0, 40.0 + 1e-12, 0.125)
NWAVE = 64


def main() -> None:
    out = dict(v=SPEEDS, eta=ETA)
    rows = {
        k: []
        for k in (
            "w",
            "W",
            "tip_slope",
            "B",
            "C",
            "G_closed",
            "G_numeric",
            "wave_k",
            "wave_amp",
            "wave_side",
        )
    }
    for v in SPEEDS:
        s = atlas.steady_state(float(v))
        rows["w"].append(s.w(ETA))
        rows["W"].append(s.integral(ETA))
        rows["tip_slope"].append(s.tip_slope)
        rows["B"].append(s.B)
        rows["C"].append(s.C)
        rows["G_closed"].append(float(atlas.energy_ratio(float(v))))
        rows["G_numeric"].append(s.energy_ratio_numeric)
        k = np.full(NWAVE, np.nan)
        a = np.full(NWAVE, np.nan)
        sd = np.full(NWAVE, np.nan)
        waves = s.waves
        assert len(waves) <= NWAVE
        for i, p in enumerate(waves):
            k[i], a[i], sd[i] = p.p, 2.0 * abs(p.residue), p.side
        rows["wave_k"].append(k)
        rows["wave_amp"].append(a)
        rows["wave_side"].append(sd)
    out.update({k: np.array(val) for k, val in rows.items()})
    np.savez_compressed(Path(__file__).with_name("solver_reference.npz"), **out)


if __name__ == "__main__":
    main()
