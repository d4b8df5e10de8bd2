"""Rebuild stages of an existing atlas from its cubes on disk, many times in one process.

``python rebuild_driver.py CONFIG OUT SCHEDULER REPEATS FIGURES [PLANS]`` runs ``atlas run
--stages SUBSET admissibility`` for every subset of the configured criteria (what make plans
after editing criterion modules: each stale criterion cube plus the admissibility summary), each
REPEATS times, with the executor SCHEDULER (processes, threads or serial) and with
``--figures`` when FIGURES is 1. PLANS, a JSON list of subsets, runs those subsets only. Exits
non-zero at the first failed run (or at a subset that is not one of the configured criteria); a
crash inside HDF5 kills the process (the test sees a signal). Prints one line: the number of
runs.
"""

import itertools
import json
import sys

import tqdm

from atlas.cli.commands import main as atlas_main

SCHEDULERS = {
    "processes": ["--processes", "2"],
    "threads": ["--threads", "2"],
    "serial": ["--serial"],
}


def run(
    config: str, out: str, scheduler: str, repeats: int, figures: bool, plans: list | None = None
) -> int:
    from atlas.pipeline.config import load_config
    from atlas.pipeline.runner import default_config_path

    names = [c.name for c in load_config(config, default=default_config_path()).cube_criteria]
    subsets = [list(c) for r in range(len(names) + 1) for c in itertools.combinations(names, r)]
    if plans is not None:
        unknown = [p for p in plans if p not in subsets]
        if unknown:
            print(f"plans {unknown} are not subsets of {names} in their order", file=sys.stderr)
            return 1
        subsets = plans
    n = 0
    for subset in subsets:
        for _ in range(repeats):
            argv = [
                "run",
                "--config",
                config,
                "--output-dir",
                out,
                *SCHEDULERS[scheduler],
                "--stages",
                *subset,
                "admissibility",
                *(["--figures"] if figures else []),
            ]
            status = atlas_main(argv)
            if status != 0:
                print(f"atlas {' '.join(argv)} exited {status}", file=sys.stderr)
                return 1
            n += 1
    print(f"{n} runs")
    return 0


if __name__ == "__main__":
    # tqdm's monitor thread would outlive the first run; with a second thread alive the next
    # run's pool could not be forked (atlas.core.parallel.pool_context) and would be spawned, which
    # a one-shot `atlas run` never does
    tqdm.tqdm.monitor_interval = 0
    config, out, scheduler, repeats, figures = sys.argv[1:6]
    plans = json.loads(sys.argv[6]) if len(sys.argv) > 6 else None
    sys.exit(run(config, out, scheduler, int(repeats), figures == "1", plans))
