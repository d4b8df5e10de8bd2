"""A test-only lattice for the generic paths no built-in lattice exercises yet: a speed axis
with a band where no steady state exists between two supported bands, and two load
components. The physics is chain(gamma, beta)'s (so every number has a reference); the band and
the second force are declared, not derived: ``BandedChain`` is a plug-in that says "no steady
state on (0.4, 0.45)" and "my load has two components", and the cubes must carry both.
Loaded as a plug-in file (``[lattice] name = "<this file>:BandedChain"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from atlas.lattices.base import SpeedBand
from atlas.lattices.chain import Chain

BAND = (0.4, 0.45)


@dataclass(frozen=True)
class BandedChain(Chain):
    """chain(gamma, beta) with a declared forbidden band (0.4, 0.45) and two forces: the chain's
    force on the "upper" component and minus it on the "lower" one."""

    name = "banded_chain"
    load_components = ("upper", "lower")

    @cached_property
    def speed_bands(self) -> tuple[SpeedBand, ...]:
        c = self.c
        lo, hi = BAND
        return (
            SpeedBand(0.0, lo, "slow", True, "0 < v < 0.4", supported=(0.02 * c, lo)),
            SpeedBand(lo, hi, "test band", False, "declared for the test: no steady state"),
            SpeedBand(hi, c, "fast", True, "0.45 < v < c", supported=(hi, c)),
            SpeedBand(c, math.inf, "supersonic", False, "index -1 above c"),
        )

    def force_ratio(self, v, load, energy_ratio):
        one = super().force_ratio(v, load, energy_ratio)
        return np.stack([one, -one], axis=-1)
