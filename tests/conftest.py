"""Shared test configuration.

Hypothesis runs derandomized (a fixed example sequence) so that a CI run is reproducible:
a property failure shows up on every run, not by chance. Set HYPOTHESIS_PROFILE=explore to
search new examples locally.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# One BLAS/OpenMP thread, as `make test` (OMP_NUM_THREADS=1) and `atlas run`
# (atlas.core.parallel.pin_blas_threads) use: a few solver steps go through BLAS, whose reductions
# round differently with other thread counts (up to ~1e-11 in w at v = 0.05), and the frozen
# solver reference (tests/data/solver_reference.npz) is compared to 1e-12.
import numpy  # noqa: E402, F401  (load its BLAS first: the limits apply to loaded libraries)
from threadpoolctl import threadpool_limits  # noqa: E402

threadpool_limits(limits=1)


# --- how `make test` shares work between its pytest-xdist workers (`--dist loadgroup`) ---------
# A test without a group goes to whichever worker is free. A group runs whole on one worker, so
# that expensive set-up is done once per run, not once per worker:
#: modules that compile the simulator's engine for the structural-temporal criterion (numba,
#: ~170 s of CPU on a fresh clone: the engine's pieces are inlined at numba's IR level) or load
#: it: two workers would each compile it at the same moment
COMPILED_ENGINE_MODULES = (
    "tests/cli/test_simulate.py",
    "tests/simulation/test_simulate.py",
    "tests/simulation/test_simulation_engines.py",
    "tests/simulation/test_simulation_kernels.py",
    "tests/simulation/test_simulation_past.py",
)
#: modules that read the tiny atlas of tests/pipeline/test_pipeline.py (built once per worker)
TINY_ATLAS_MODULES = (
    "tests/pipeline/test_pipeline.py",
    "tests/cli/test_cli.py",
    "tests/cubes/test_cf.py",
    "tests/cubes/test_zarr.py",
    "tests/analysis/test_accessor.py",
    "tests/plotting/test_plot_helpers.py",
    "tests/test_bad_input.py",
)


def _xdist_group(item) -> str | None:
    path = item.nodeid.split("::", 1)[0]
    if path in COMPILED_ENGINE_MODULES:
        return "compiled-engine"
    if path in TINY_ATLAS_MODULES:
        return "tiny-atlas"
    # a module-scoped fixture (a wheel, a docs site, a profiles cube...) is built by every
    # worker that runs one of the module's tests: keep such a module on one worker
    fixtures = getattr(item, "_fixtureinfo", None)
    for name in fixtures.names_closure if fixtures else ():
        for definition in fixtures.name2fixturedefs.get(name, ()):
            if definition.scope in ("module", "session") and definition.baseid:
                return path
    return None


def pytest_collection_modifyitems(config, items):
    import pytest  # noqa: PLC0415  (the hook runs after collection; pytest is loaded)

    for item in items:
        group = _xdist_group(item)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
