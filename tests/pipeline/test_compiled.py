"""``python -m atlas.pipeline.compiled``: the kernel warm-up of ``make venv``, whole or in parts
(``--part K/N``; make runs the two halves at once)."""

from __future__ import annotations

import pytest

from atlas.pipeline import compiled


def test_the_parts_warm_every_kernel_once_between_them():
    whole = compiled.warm_up()
    halves = [compiled.warm_up((k, 2)) for k in (1, 2)]
    assert halves[0] and halves[1] and not set(halves[0]) & set(halves[1])
    assert {**halves[0], **halves[1]} == whole
    thirds = [compiled.warm_up((k, 3)) for k in (1, 2, 3)]
    assert sorted(n for t in thirds for n in t) == sorted(whole)


def test_a_part_out_of_range_is_refused(capsys):
    with pytest.raises(ValueError, match=r"part=3/2 out of range"):
        compiled.warm_up((3, 2))
    for bad, match in (("0/2", "out of range"), ("1-2", "is not K/N")):
        assert compiled.main(["--part", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert (
            len(err) == 1
            and err[0].startswith("atlas.pipeline.compiled: error: ")
            and match in err[0]
        )
    assert compiled.main(["--parts", "1/2"]) == 2
    assert "usage:" in capsys.readouterr().err
