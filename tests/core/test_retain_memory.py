"""A worker's allocator keeps freed memory (``atlas.core.parallel.retain_freed_memory``): an
array allocated again after a free does not page-fault again.

Units: bytes and minor page faults (getrusage).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import resource, sys
import numpy as np
from atlas.core.parallel import retain_freed_memory
ok = retain_freed_memory() if sys.argv[1] == "1" else False
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
out = []
for _ in range(3):
    f0 = faults()
    a = np.ones(3 << 20)  # 24 MB: above glibc's starting mmap threshold
    del a
    out.append(faults() - f0)
print(int(ok), *out)
"""


def _run(flag: str, env=None) -> list[int]:
    """The probe in a fresh process; by default with this environment less its MALLOC_*
    settings (a ``distributed.LocalCluster`` started earlier in the test process sets
    MALLOC_TRIM_THRESHOLD_ in it for its workers, and the environment wins)."""
    if env is None:
        env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
    p = subprocess.run(
        [sys.executable, "-c", PROBE, flag], capture_output=True, text=True, check=True, env=env
    )
    return [int(x) for x in p.stdout.split()]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_second_array_of_the_size_reuses_the_freed_memory():
    ok, *retained = _run("1")
    _, *default = _run("0")
    assert ok == 1
    # the default allocator maps the second array afresh (its threshold adapts only after the
    # first free), the retaining one reuses the heap: no faults from the second array on
    assert default[1] > 100
    assert retained[1] < 20 and retained[2] < 20


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_the_environment_settings_win():
    env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="131072")
    ok, *_ = _run("1", env)
    assert ok == 0
