"""Entry point of stage ``profiles``, run from the repository root as
``python -m pipelines.profiles [options]``. The logic lives in ``atlas.stages.profiles``,
which the installed package carries."""

import sys

from atlas.stages.profiles import main

if __name__ == "__main__":
    sys.exit(main())
