"""Stage ``figures``: render the atlas figures from the cubes (entry point; rendering pending).

Contract for the figures engineer: this stage reads cubes only, through ``atlas.io.read_cube``
(which checks stage, schema and grids), and never calls the physics; plotting code lives in
``atlas/plotting``. Figures go to ``<output-dir>/figures/``. The Makefile target
``$(OUT)/figures/.stamp`` depends on every cube, this file and ``atlas/plotting``.

Until the figures issue lands, the stage only opens and checks every cube and reports that no
figure renderers are registered: it writes nothing.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from atlas import metadata as md
from atlas.io import read_cube

NAME = "figures"
INPUTS: tuple[str, ...] = md.STAGES

# name -> callable(cubes: dict[str, xr.Dataset], out_dir: Path) -> list[Path]; filled by the
# figures issue.
RENDERERS: dict = {}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pipelines.figures", description=__doc__)
    p.add_argument("--output-dir", type=Path, default=Path("outputs"))
    args = p.parse_args(argv)
    try:
        cubes = {s: read_cube(args.output_dir / f"{s}.nc", s) for s in INPUTS}
    except ValueError as exc:
        print(f"figures: error: {exc}", file=sys.stderr)
        return 2
    out = args.output_dir / "figures"
    written = []
    for name, render in RENDERERS.items():
        written += render(cubes, out)
        print(f"figures: {name} done", file=sys.stderr)
    if not RENDERERS:
        print("figures: no figure renderers registered yet; cubes checked", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
