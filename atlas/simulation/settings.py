"""Validated, frozen settings of one simulation (everything but the criterion kernel).

The lattice is the run's own: ``lattice`` is any lattice with ``time_domain_model()``
(``atlas.lattices``; default Slepyan's chain) or a ``TimeDomainModel`` itself
(``atlas.lattices.time_domain``); ``model`` is that model.

Units: lattice spacing 1, k = M = 1, v_c = 1; times in 1/v_c; displacements in u_s; forces
F/(k u_s) (incident_wave: the strain amplitude a/u_s). Every bad value raises a ValueError that
names the parameter and its valid range.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from atlas.lattices.chain import CHAIN
from atlas.lattices.time_domain import TimeDomainModel

__all__ = ["ENGINES", "LOADS", "SimulationSettings", "check_range", "time_domain_model_of"]

LOADS = ("remote_point_force", "far_field_tension", "incident_wave")
ENGINES = ("numpy", "numba", "auto")


def time_domain_model_of(lattice) -> TimeDomainModel:
    """The run's time-domain model: of ``lattice`` (None: Slepyan's chain) or ``lattice``
    itself if it is one."""
    if lattice is None:
        return _SLEPYAN
    if isinstance(lattice, TimeDomainModel):
        return lattice
    make = getattr(lattice, "time_domain_model", None)
    if not callable(make):
        raise ValueError(
            f"lattice={lattice!r}: valid a lattice with time_domain_model() (atlas.lattices) or "
            "an atlas.lattices.time_domain.TimeDomainModel"
        )
    return make()


_SLEPYAN = CHAIN.time_domain_model()


def check_range(name, value, lo, hi, *, lo_open=False, integer=False):
    """ValueError naming ``name`` unless lo (<) <= value <= hi (and an integer if asked)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    ok = np.isfinite(x) and (x > lo if lo_open else x >= lo) and x <= hi
    if integer:
        ok = ok and float(x).is_integer()
    if not ok:
        br = "(" if lo_open else "["
        kind = " (integer)" if integer else ""
        raise ValueError(f"{name}={value!r} out of range: valid {br}{lo}, {hi}]{kind}")


@dataclass(frozen=True, eq=False)
class SimulationSettings:
    """One run's lattice, load, integrator and stopping rules (see ``simulate_chain``)."""

    force: Any  # a number, or one number per row of the lattice's model
    load: str = "remote_point_force"
    n_masses: int = 2000
    n0: int = 200
    load_site: int | None = None
    dt: float = 0.01
    t_end: float | None = None
    max_failures: int | None = None
    stop_margin: int = 80
    left_layer: int = 0
    left_layer_strength: float = 0.5
    right_layer: int = 40
    right_layer_strength: float = 0.5
    initial: str = "rest"
    initial_displacement: Any = None
    initial_velocity: Any = None
    tension_end: str = "matched"
    prescribed_speed: float | None = None
    prescribed_start: float | None = None
    window: int | None = 256
    snapshot_times: tuple = ()
    lattice: Any = None  # a lattice with time_domain_model(), or a TimeDomainModel; None: CHAIN
    engine: str = "numpy"
    # early stopping (atlas.simulation.stopping): off = every run to t_end (the old runs)
    early_stop: bool = False
    settle_tol: float = 1e-4  # relative change of the mean speed between failure quarters
    settle_min_failures: int = 80
    arrest_quiet: float = 100.0  # 1/v_c: minimum time without failure (plus tau) for arrest
    extras: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.load not in LOADS:
            raise ValueError(f"load={self.load!r}: valid {LOADS}")
        if self.engine not in ENGINES:
            raise ValueError(f"engine={self.engine!r}: valid {ENGINES}")
        object.__setattr__(self, "model", time_domain_model_of(self.lattice))
        if np.ndim(self.force) == 0:
            check_range("force", self.force, 0.0, 1e6)
        else:
            for f in np.ravel(self.force):
                check_range("force", f, -1e6, 1e6)
            object.__setattr__(self, "force", tuple(float(f) for f in np.ravel(self.force)))
        self.model.row_forces(self.load, self.force)  # one force per row where the model needs it
        check_range("n_masses", self.n_masses, 50, 10**7, integer=True)
        check_range("n0", self.n0, 1, self.n_masses - 10, integer=True)
        check_range("dt", self.dt, 0.0, 0.1, lo_open=True)
        if not isinstance(self.early_stop, (bool, np.bool_)):
            raise ValueError(f"early_stop={self.early_stop!r}: valid True or False")
        check_range("settle_tol", self.settle_tol, 0.0, 0.01, lo_open=True)
        check_range("settle_min_failures", self.settle_min_failures, 16, 10**7, integer=True)
        check_range("arrest_quiet", self.arrest_quiet, 0.0, 1e8, lo_open=True)
        if self.initial not in ("rest", "static"):
            raise ValueError(f"initial={self.initial!r}: valid ('rest', 'static')")
        if self.tension_end not in ("matched", "free"):
            raise ValueError(f"tension_end={self.tension_end!r}: valid ('matched', 'free')")
        if self.initial == "static" and self.load != "far_field_tension":
            raise ValueError("initial='static' is only defined for load='far_field_tension'")
        if self.initial == "static" and self.model != _SLEPYAN:
            raise ValueError("initial='static' needs Slepyan's chain (lattice=None)")
        if self.load == "remote_point_force":
            site = self.n0 // 2 if self.load_site is None else self.load_site
            check_range("load_site", site, 0, self.n0 - 1, integer=True)
            object.__setattr__(self, "load_site", int(site))
        if self.prescribed_speed is not None:
            # below the fastest long-wave speed of the lattice (c = 1: Slepyan's chain)
            check_range(
                "prescribed_speed", self.prescribed_speed, 0.0, self.wave_speed, lo_open=True
            )
        check_range("left_layer", self.left_layer, 0, self.n0, integer=True)
        check_range("right_layer", self.right_layer, 0, self.n_masses - self.n0 - 1, integer=True)
        check_range("stop_margin", self.stop_margin, 0, self.n_masses, integer=True)
        if self.window is not None:
            check_range("window", self.window, 1, 10**7, integer=True)
        if self.max_failures is not None:
            room = self.n_masses - self.n0 - self.right_layer - self.stop_margin
            check_range("max_failures", self.max_failures, 1, max(room, 1), integer=True)
        # the crack needs room to run: a chain whose free part is shorter than the layers and
        # the stopping margin would stop before its first failure
        if self.n_masses - self.right_layer - self.stop_margin <= self.n0:
            raise ValueError(
                f"n_masses={self.n_masses} is too short: it must exceed n0 + right_layer + "
                f"stop_margin = {self.n0 + self.right_layer + self.stop_margin}"
            )
        if self.t_end is not None:
            check_range("t_end", self.t_end, 0.0, 1e8, lo_open=True)
        shape = (self.n_masses,) if self.model.rows == 1 else (self.model.rows, self.n_masses)
        for name in ("initial_displacement", "initial_velocity"):
            arr = getattr(self, name)
            if arr is not None:
                arr = np.array(arr, dtype=float)
                if arr.shape != shape or not np.all(np.isfinite(arr)):
                    raise ValueError(f"{name} must be finite with shape {shape}")
                object.__setattr__(self, name, arr)
        object.__setattr__(self, "n_masses", int(self.n_masses))
        object.__setattr__(self, "n0", int(self.n0))
        object.__setattr__(self, "snapshot_times", tuple(float(x) for x in self.snapshot_times))

    @property
    def wave_speed(self) -> float:
        """The fastest long-wave speed of the detached lattice (sqrt((k + 4 gamma k)/M) for
        chain(gamma, beta)): how soon the load front and the end's echo arrive."""
        return self.model.max_wave_speed

    @property
    def load_arrival(self) -> float:
        """Time at which the load front reaches the first intact bond."""
        src = self.load_site if self.load == "remote_point_force" else 0
        return (self.n0 - src) / self.wave_speed

    @property
    def steps_end(self) -> float:
        return 4.0 * self.n_masses if self.t_end is None else float(self.t_end)

    def with_dt(self, dt: float) -> SimulationSettings:
        return replace(self, dt=dt)

    def record(self) -> dict:
        """Plain scalars for the run's ``settings`` dict (arrays omitted)."""
        out = {}
        for f in fields(self):
            val = getattr(self, f.name)
            if f.name in ("initial_displacement", "initial_velocity", "extras", "lattice"):
                continue
            out[f.name] = val
        out["lattice"] = self.model.label
        to_mapping = getattr(self.lattice, "to_mapping", None)
        if callable(to_mapping):
            out["lattice_mapping"] = to_mapping()
        return out
