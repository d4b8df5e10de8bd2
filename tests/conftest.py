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
#: it: two workers would each compile it at the same moment. The double chain's stability map
#: runs the engine for a two-row lattice, as the CLI's lattice test does: in the other worker
#: the two compiled the same signature at once (12.3 and 16.5 CPU s, numba's compile events)
COMPILED_ENGINE_MODULES = (
    "tests/cli/test_simulate.py",
    "tests/pipelines/test_stability_double_chain.py",
    "tests/simulation/test_simulate.py",
    "tests/simulation/test_simulation_engines.py",
    "tests/simulation/test_simulation_kernels.py",
    "tests/simulation/test_simulation_past.py",
)
#: modules that read the tiny atlas of tests/pipeline/test_pipeline.py (``make cubes``, built once
#: per process that asks for it)
TINY_ATLAS_MODULES = (
    "tests/pipeline/test_pipeline.py",
    "tests/cli/test_cli.py",
    "tests/cubes/test_cf.py",
    "tests/cubes/test_zarr.py",
    "tests/analysis/test_accessor.py",
    "tests/plotting/test_plot_helpers.py",
    "tests/test_bad_input.py",
)


def _shared_fixtures(item) -> list[str]:
    """The module- or session-scoped fixtures of the test's own directory tree that the test
    uses (directly or through other fixtures), as "module path::fixture name"."""
    path = item.nodeid.split("::", 1)[0]
    info = getattr(item, "_fixtureinfo", None)
    names = []
    for name in info.names_closure if info else ():
        for definition in info.name2fixturedefs.get(name, ()):
            if definition.scope in ("module", "session") and definition.baseid:
                names.append(f"{path}::{name}")
    return names


def pytest_collection_modifyitems(config, items):
    import pytest  # noqa: PLC0415  (the hook runs after collection; pytest is loaded)

    # a module-scoped fixture (a wheel, a docs site, a profiles cube...) is built by every worker
    # that runs one of its tests: the tests that share one (directly or through another test's
    # fixture of the same module) form one group
    parent: dict[str, str] = {}

    def root(key: str) -> str:
        while parent.setdefault(key, key) != key:
            key = parent[key]
        return key

    shared = {}
    for item in items:
        keys = shared[item.nodeid] = _shared_fixtures(item)
        for other in keys[1:]:
            parent[root(other)] = root(keys[0])
    for item in items:
        path = item.nodeid.split("::", 1)[0]
        if path in COMPILED_ENGINE_MODULES:
            group = "compiled-engine"
        elif path in TINY_ATLAS_MODULES:
            group = "tiny-atlas"
        elif shared[item.nodeid]:
            group = root(shared[item.nodeid][0])
        else:
            continue
        item.add_marker(pytest.mark.xdist_group(group))
