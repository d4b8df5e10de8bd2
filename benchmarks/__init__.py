"""``make bench``: the benchmarks of the atlas, one module per topic (benchmarks/README.md).

- ``profiles``: one Wiener-Hopf profile (speeds, lattices, the strip) and its rivals
- ``stages``: the stages of ``make atlas`` (criteria, links, figures, writes) and the whole of it
- ``queries``: questions to the atlas (``atlas query``, ``atlas fit``) and the CLI's start-up
- ``simulation``: the time-domain simulator's kernels against a bare Verlet loop
- ``sweeps``: scaling with speeds and eta points, swept lattices, the regime atlas, executors
- ``suite``: the test suite's wall time

``harness`` holds the measuring tools and the registry, ``before_after`` the comparison with
the base commit, ``report`` the report writer, ``run`` the command (``python -m benchmarks``).
"""

#: the topic modules, in the order their benchmarks run
TOPICS = ("profiles", "queries", "stages", "simulation", "sweeps", "suite")

#: the commit measured as "before": the main branch's head when the compiled steady-state
#: solver and the compiled kernels were asked for (the targets' "today" figures were measured
#: on it); ``make bench BASE=REF`` chooses another
DEFAULT_BASE = "dc1dfce9a5eddc8f14e1b82b5635e0f41f793fc0"
