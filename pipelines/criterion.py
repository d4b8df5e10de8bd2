"""Entry point of the generic criterion stage, run from the repository root as
``python -m pipelines.criterion NAME [options]`` (NAME: any configured criterion, e.g.
``incubation``). The logic lives in ``atlas.stages.criterion``, which the installed package
carries; ``atlas stage NAME`` is the same."""

import sys

from atlas.cli import main

if __name__ == "__main__":
    sys.exit(main(["stage", *sys.argv[1:]]))
