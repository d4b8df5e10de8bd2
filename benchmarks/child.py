"""The child process of a before/after comparison (``benchmarks.before_after.run_child``):

    python -m benchmarks.child MODULE FUNCTION KWARGS_JSON RESULT_PATH

imports ``MODULE`` (a topic module of this checkout's ``benchmarks``), calls
``FUNCTION(**kwargs)`` (which imports ``atlas`` from the tree on ``PYTHONPATH``) and writes its
JSON result to ``RESULT_PATH``.
"""

from __future__ import annotations

import importlib
import json
import sys


def main(argv: list[str]) -> int:
    module, name, kwargs, path = argv
    func = getattr(importlib.import_module(module), name)
    result = func(**json.loads(kwargs))
    with open(path, "w", encoding="utf-8") as f:
        json.dump(result, f)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
