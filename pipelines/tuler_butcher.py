"""Entry point of stage ``tuler_butcher``, run from the repository root as
``python -m pipelines.tuler_butcher [options]``. The logic lives in ``atlas.stages.tuler_butcher``,
which the installed package carries."""

import sys

from atlas.stages.tuler_butcher import main

if __name__ == "__main__":
    sys.exit(main())
