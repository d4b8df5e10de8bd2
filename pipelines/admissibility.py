"""Entry point of stage ``admissibility``, run from the repository root as
``python -m pipelines.admissibility [options]``. The logic lives in ``atlas.stages.admissibility``,
which the installed package carries."""

import sys

from atlas.stages.admissibility import main

if __name__ == "__main__":
    sys.exit(main())
