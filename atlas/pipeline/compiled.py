"""Compile the atlas stages' numba kernels once, ahead of the first run.

The kernels (``atlas.links.kernels``, the refinements of ``atlas.steady.samples``, the screening of
``atlas.criteria.structural_temporal``, the root solvers of ``atlas.criteria.tuler_butcher`` and
``atlas.criteria.generalised_tuler_butcher``, and the steady-state solver's loops,
``atlas.solver._compiled``) are ``cache=True``: compiled on first use and
stored in the package's ``__pycache__``, then loaded in ~0.2 s. Compiling them takes ~6 s per
process, and ``make atlas`` starts two worker processes, so ``make venv`` runs this module after
the install: the first ``make atlas`` on a fresh machine then loads the kernels like any later
run. (The simulator's kernels compile on their own first use, in ``make verify``.)

    python -m atlas.pipeline.compiled       # prints each kernel and its compiled signatures
    python -m atlas.pipeline.compiled --part 1/2   # every other kernel: two processes at once
                                                   # compile them all in about half the time
"""

from __future__ import annotations

import sys

import numpy as np


def warm_up(part: tuple[int, int] = (1, 1)) -> dict[str, list]:
    """Call every stage kernel on tiny inputs of the stages' argument types (float64 arrays,
    int64 indices), so each is compiled (or loaded) for exactly those types; returns the
    compiled signatures per kernel. ``part=(k, n)``: only the k-th of every n kernels (in the
    order below), so that n processes with k = 1..n compile each kernel once between them."""
    k, n = part
    if not 1 <= k <= n:
        raise ValueError(f"part={k}/{n} out of range: 1 <= k <= n")
    # lazy: keeps numba, scipy off this module's import
    from atlas.criteria import generalised_tuler_butcher as gtb

    # lazy: keeps numba, scipy off this module's import
    from atlas.criteria import structural_temporal as st

    # lazy: keeps numba, scipy off this module's import
    from atlas.criteria import tuler_butcher as tb
    from atlas.links import kernels as lk  # lazy: keeps numba, scipy off this module's import

    # lazy: keeps numba, scipy off this module's import
    from atlas.solver import _compiled as solver_kernels

    # lazy: keeps numba, scipy off this module's import
    from atlas.steady.samples import golden_window_means

    values = np.linspace(0.0, 1.0, 6)
    desc = values[::-1].copy()
    coef4 = np.zeros((4, 6))
    rows = np.arange(2, dtype=np.int64)
    counts = np.full(2, 3, dtype=np.int64)
    lo, hi = np.full(2, 0.1), np.full(2, 0.3)
    calls = {  # the kernel's dotted name: (kernel, arguments)
        "atlas.links.kernels.window_sup_rows": (
            lk.window_sup_rows,
            (
                values,
                coef4,
                0.0,
                0.2,
                lo,
                rows,
                lo,
                counts,
                2,
                lo,
                lo,
                values,
                2,
                0.618,
            ),
        ),
        "atlas.links.kernels.curvature_window": (
            lk.curvature_window,
            (coef4, np.array([2.0, 1.2, 0.4]), 6),
        ),
        "atlas.steady.samples.golden_window_means": (
            golden_window_means,
            (values, values, 0.2, lo, hi, lo, 2, 0.618),
        ),
        "atlas.criteria.structural_temporal._screen_double_means": (
            st._screen_double_means,
            (values, coef4, 0.2, rows, lo, lo),
        ),
        "atlas.criteria.structural_temporal._golden_double_means": (
            st._golden_double_means,
            (values, coef4, 0.2, lo, hi, lo, lo, 2, 0.618),
        ),
        "atlas.criteria.tuler_butcher._bisect_roots": (
            tb._bisect_roots,
            (desc, values, values, values, 1.0, -0.5, 0.0, 0.2, lo, 1.5),
        ),
        "atlas.criteria.generalised_tuler_butcher._solve_roots": (
            gtb._solve_roots,
            (
                desc,
                np.full(6, 0.2),
                desc,
                np.full(6, 0.1),
                0.2,
                -0.5,
                0.0,
                0.5,
                lo,
                1.5,
                np.linspace(0.25, 1.0, 5),
                10,
            ),
        ),
    }
    calls.update(solver_kernels.warm_up_calls())
    calls = {name: call for i, (name, call) in enumerate(calls.items()) if i % n == k - 1}
    for kernel, args in calls.values():
        kernel(*args)
    return {name: list(kernel.signatures) for name, (kernel, _) in calls.items()}


def _part(text: str) -> tuple[int, int]:
    """``"K/N"`` -> (K, N)."""
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise ValueError(f"--part={text!r} is not K/N with integers 1 <= K <= N") from None
    return k, n


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    part = (1, 1)
    if argv[:1] == ["--part"] and len(argv) == 2:
        try:
            part = _part(argv[1])
            if not 1 <= part[0] <= part[1]:
                raise ValueError(f"--part={argv[1]} out of range: 1 <= K <= N")
        except ValueError as e:
            print(f"atlas.pipeline.compiled: error: {e}", file=sys.stderr)
            return 2
    elif argv:
        print("usage: python -m atlas.pipeline.compiled [--part K/N]", file=sys.stderr)
        return 2
    for name, sigs in warm_up(part).items():
        print(f"{name}: {', '.join(str(s) for s in sigs)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
