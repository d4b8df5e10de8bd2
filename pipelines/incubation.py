"""Entry point of stage ``incubation``, run from the repository root as
``python -m pipelines.incubation [options]``. The logic lives in ``atlas.stages.incubation``,
which the installed package carries."""

import sys

from atlas.stages.incubation import main

if __name__ == "__main__":
    sys.exit(main())
