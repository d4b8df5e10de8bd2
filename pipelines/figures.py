"""Entry point of stage ``figures``, run from the repository root as
``python -m pipelines.figures [options]``. The logic lives in ``atlas.stages.figures``,
which the installed package carries."""

import sys

from atlas.stages.figures import main

if __name__ == "__main__":
    sys.exit(main())
