"""``simulate_chain`` and the small recipes built on it (one function each).

``simulate_chain(force, criterion=..., **options)`` builds the validated settings
(``SimulationSettings``) and the criterion's kernel (``kernel_for``: the criterion's own
``kernel(**params)`` hook, ``atlas.criteria.kernels`` the protocol), then runs the NumPy reference
engine or the compiled one (``engine="numba"``; ``"auto"``: compiled where the kernel has a
compiled form and the run needs nothing the compiled engine lacks: prescribed tip, snapshots).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import fields

import numpy as np

from atlas.criteria.base import Criterion
from atlas.criteria.registry import get_criterion, registered
from atlas.lattices.chain import CHAIN
from atlas.simulation.events import first_root
from atlas.simulation.settings import SimulationSettings, check_range
from atlas.simulation.stepper import SimulationResult, run_numpy, step_for_kernel
from atlas.steady.profile import profile

__all__ = [
    "check_lattice_speed",
    "kernel_for",
    "lattice_profile",
    "make_kernel",
    "prescribed_tip_profile",
    "run",
    "simulate_chain",
    "simulated_criteria",
    "simulator_lattice",
    "single_bond_failure_time",
]


#: the options of ``simulate_chain`` beyond its own keywords: the fields of SimulationSettings
SETTING_NAMES = frozenset(f.name for f in fields(SimulationSettings)) - {"force", "load", "engine"}


def simulated_criteria() -> tuple[str, ...]:
    """The registered criteria that provide a simulator kernel (``Criterion.kernel``)."""

    return tuple(n for n in registered() if type(get_criterion(n)).kernel is not Criterion.kernel)


def kernel_for(criterion, **params):
    """The simulator kernel of ``criterion`` (a registered name, ``module:attribute``,
    ``file.py:attribute`` or a ``Criterion``) at ``params``: its ``kernel(**params)`` hook.

    Parameters that are None are dropped. Unknown criterion or parameters, or a criterion
    without a kernel: a ValueError naming it.
    """

    params = {k: v for k, v in params.items() if v is not None}
    crit = get_criterion(criterion)
    own = crit.kernel(**params)
    if own is None:
        raise ValueError(
            f"criterion={crit.name!r} provides no simulator kernel (kernel() returned None); "
            f"criteria with kernels: {list(simulated_criteria())}"
        )
    for attr in ("name", "build"):
        if not hasattr(own, attr):
            raise ValueError(f"criterion {crit.name!r}: its kernel() lacks {attr!r}")
    return own


def make_kernel(
    criterion="brittle", *, tau=None, D=None, p=None, d=None, psi=None, pseudo_span=None
):
    """The kernel spec of a criterion from the simulator's keyword arguments (None: not given;
    ``psi`` and ``pseudo_span`` are options of the pseudo-instantaneous IT scheme)."""
    return kernel_for(criterion, tau=tau, D=D, p=p, d=d, psi=psi, pseudo_span=pseudo_span)


def run(settings: SimulationSettings, kernel, past=None) -> SimulationResult:
    """Run ``settings`` with ``kernel`` (dt reduced to fit the kernel's step multiple);
    ``past(t, n)``: the displacements before t = 0 for the criterion state (None: rest)."""
    dt = step_for_kernel(settings.dt, kernel)
    if dt != settings.dt:
        settings = settings.with_dt(dt)
    engine = settings.engine
    compiled = getattr(kernel, "compiled_state", None)
    numpy_only = settings.prescribed_speed is not None or bool(settings.snapshot_times)
    if engine == "auto":
        engine = "numba" if compiled is not None and not numpy_only else "numpy"
    if engine == "numba":
        if compiled is None:
            raise ValueError(
                f"engine='numba': criterion {kernel.name!r} has no compiled kernel; "
                "use engine='numpy' or 'auto'"
            )
        if numpy_only:
            raise ValueError(
                "engine='numba' does not run prescribed_speed or snapshot_times; use 'numpy'"
            )
        # lazy: cycle: atlas.simulation.numba_kernels imports atlas.simulation.api
        from atlas.simulation.numba_kernels import run_numba

        return run_numba(settings, kernel, past)
    return run_numpy(settings, kernel, past)


def simulate_chain(
    force: float,
    *,
    criterion="brittle",
    load: str = "remote_point_force",
    tau: float | None = None,
    D: float | None = None,
    p: float | None = None,
    d: float | None = None,
    psi: Callable | None = None,
    pseudo_span: int | None = None,
    kernel=None,
    engine: str = "numpy",
    past: Callable | None = None,
    **options,
) -> SimulationResult:
    """Simulate the chain with a running crack and return the failure history.

    Parameters
    ----------
    force : float
        F/(k u_s) for ``remote_point_force`` and ``far_field_tension``; the strain amplitude
        a/u_s of the incident step wave for ``incident_wave`` (reported as force = k a).
    criterion : str or Criterion
        Any criterion whose ``kernel(**params)`` returns a kernel spec (``atlas.criteria.kernels``;
        ``simulated_criteria()`` lists the registered ones), named as for ``get_criterion``.
    tau, D, p, d : float
        Criterion parameters: incubation time tau (incubation*, structural_temporal), damage
        threshold D and exponent p (tuler_butcher, generalised_tuler_butcher), structural length
        d (structural_temporal). Times in 1/v_c, d in lattice spacings. For the ring-buffer
        criteria dt is reduced to tau/ceil(tau/dt).
    psi : callable or (v_grid, psi_values)
        incubation_pseudo: ``psi(v, tau)`` or a table from ``psi_table`` (default: the atlas's
        Psi of Slepyan's chain, ``atlas.psi``, tabulated once per tau and process).
    pseudo_span : int
        incubation_pseudo: the crack-speed estimate over this many failure intervals (default
        1, the paper's).
    kernel : kernel spec, optional
        Use this kernel instead of looking one up from ``criterion``.
    engine : {"numpy", "numba", "auto"}
        The NumPy reference engine, the compiled one, or compiled where possible.
    past : callable, optional
        ``past(t, n)``: the displacements at t <= 0 that the criterion state (IT window, TB
        damage, structural-temporal integrals) is built from, e.g. ``steady_past(v, u0, n0)``
        with ``steady_initial_state(v, n, n0, u0)`` as the initial arrays (a steady start with
        its past). None: the chain rested at the initial displacement before t = 0.
    **options
        Chain, load, integrator and stopping options: the fields of ``SimulationSettings``
        (n_masses, n0, load_site, dt in (0, 0.1], t_end, max_failures, stop_margin,
        left_layer[_strength], right_layer[_strength], initial ("rest" | "static"),
        initial_displacement, initial_velocity, tension_end ("matched" | "free"),
        prescribed_speed, prescribed_start, window, snapshot_times, lattice (any lattice with
        ``time_domain_model()``, e.g. ``atlas.chain(gamma, beta)`` or ``atlas.strip(N)``, or an
        ``atlas.lattices.time_domain.TimeDomainModel``; default Slepyan's chain), early_stop
        (default False; True ends a run once it has settled or arrested,
        ``atlas.simulation.stopping``) with settle_tol (1e-4), settle_min_failures (80) and
        arrest_quiet (100)). ``settings["stop_reason"]`` says why a run ended.

    Returns
    -------
    SimulationResult
    """
    unknown = sorted(set(options) - SETTING_NAMES)
    if unknown:
        raise ValueError(
            f"unknown option {unknown[0]!r}: valid {sorted(SETTING_NAMES)} (a lattice's "
            "parameters go with it: lattice=atlas.chain(gamma, beta))"
        )
    settings = SimulationSettings(force=force, load=load, engine=engine, **options)
    if kernel is None:
        kernel = make_kernel(criterion, tau=tau, D=D, p=p, d=d, psi=psi, pseudo_span=pseudo_span)
    return run(settings, kernel, past)


def simulator_lattice(lattice=None):
    """The lattice of a steady-start recipe (``steady_initial_state``, ``steady_past``,
    ``prescribed_tip_profile``, ``point_force_left_state``): None -> Slepyan's chain
    ``atlas.lattices.chain.CHAIN``; a lattice of the chain family as it is: its time-domain
    model is one row of unit masses with springs of stiffness 1 at offset 1 and gamma at offset
    2, bonded to the substrate (``chain_gamma``). The recipes' formulas are the chain's (the
    point load's static correction, the Wiener-Hopf profile of one row); any lattice runs in
    ``simulate_chain`` itself, through its time-domain model."""

    if lattice is None:
        return CHAIN
    chain_gamma(lattice)
    return lattice


def chain_gamma(lattice) -> float:
    """gamma of a lattice of the chain family, read from its time-domain model (module
    ``atlas.lattices.time_domain``); ValueError naming the lattice for any other."""
    make = getattr(lattice, "time_domain_model", None)
    model = make() if callable(make) and hasattr(lattice, "c") else None
    springs = dict(model.springs[0]) if model is not None and model.rows == 1 else {}
    if (
        model is None
        or model.rows != 1
        or model.masses != (1.0,)
        or model.bond[1] is not None
        or springs.get(1) != 1.0
        or not set(springs) <= {1, 2}
    ):
        raise ValueError(
            f"lattice={lattice!r}: the steady-start recipes take the chain family only (one row "
            "on a substrate); valid: atlas.lattices.chain.chain(gamma, beta)"
        )
    return float(springs.get(2, 0.0))


def check_lattice_speed(v, lattice) -> float:
    """v for a simulator recipe on ``lattice``: 0 < v <= c (ValueError naming v otherwise; the
    profile then refuses v = c and anything outside the lattice's supported range)."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = float("nan")
    if not (math.isfinite(x) and 0.0 < x <= lattice.c):
        raise ValueError(
            f"v={v!r} out of range for {lattice.label}: valid (0, c = {lattice.c:g}] "
            "(subsonic; units of sqrt(k/M))"
        )
    return x


def lattice_profile(lattice):
    """The Wiener-Hopf profile callable ``profile(v, eta, derivative=0)`` of ``lattice``."""

    def lattice_w(v, eta, derivative=0):
        return profile(v, eta, derivative=derivative, lattice=lattice)

    return lattice_w


def prescribed_tip_profile(
    v: float, n_masses: int = 800, n0: int = 50, half_width: float = 30.0, *, lattice=None
):
    """Time-domain steady profile: bond i fails at t_i = t_a + (i - n0)/v under an incident
    step wave (t_a = n0/c, the wave's arrival at the first intact bond); late in the run the
    displacements normalised by the opening at the last failure are w(eta),
    eta = i - n0 - v (t - t_a). Returns (eta, w, mass_steps) for |eta| <= half_width.

    ``lattice``: an ``atlas.lattices.chain.chain(gamma, beta)`` (default Slepyan's chain, c = 1; the
    strip is refused): the simulated chain gets its next-nearest springs gamma and substrate
    beta, 0 < v < c. Accuracy against the Wiener-Hopf profile at N = 800, dt = 0.01: 1.2e-4
    (v = 0.3), 3.7e-4 (v = 0.5) for the chain; chain(0.2, 0.7) at v/c = 0.5, 0.7 see
    tests/simulation/test_simulation_lattice_starts.py.
    """
    lat = simulator_lattice(lattice)
    v = check_lattice_speed(v, lat)
    big = n_masses > 300  # small chains (benchmark scaling) need a shorter run and layer
    t_arrival = n0 / lat.c  # the incident wave runs at c (n0 for Slepyan's chain, exactly)
    T = (n_masses - (150 if big else 60) - n0) / v + t_arrival
    r = simulate_chain(
        1.0,
        load="incident_wave",
        n_masses=n_masses,
        n0=n0,
        dt=0.01,
        t_end=T,
        prescribed_speed=v,
        left_layer=30 if big else 15,
        stop_margin=10,
        lattice=lat,
        prescribed_start=t_arrival,
    )
    eta = np.arange(n_masses) - n0 - v * (r.t_end - t_arrival)
    sel = np.abs(eta) <= half_width
    return eta[sel], r.u[sel] / r.opening[-1], r.mass_steps


def single_bond_failure_time(
    criterion: str,
    rate: float,
    *,
    tau: float | None = None,
    D: float | None = None,
    p: float | None = None,
    dt: float = 0.01,
    t_max: float | None = None,
) -> float:
    """Failure time of one bond with the prescribed ramp u = rate * t (u = 0 for t < 0).

    ``criterion``: any criterion with a simulator kernel whose rule is one bond's own (not the
    crack-speed estimates of the pseudo-instantaneous and structural-temporal kernels). Runs the
    simulator's criterion kernels (ring buffer, damage integral, Hermite event
    location) on a single bond. Closed forms (paper introduction; u_s = 1):
    brittle t_f = 1/r; incubation t_f = 1/r + tau/2 if r < 2/tau, else sqrt(2 tau / r);
    Tuler-Butcher, from eq:TBcrit0, int_{1/r}^{t} (r theta - 1)^2 dtheta = (r t - 1)^3/(3 r) = D,
    t_f = 1/r + (3 D / r^2)^(1/3) (the paper prints (3 D^2/r^2)^(1/3), which is not even
    dimensionally consistent); exponent p: t_f = 1/r + ((p + 1) D / r^p)^(1/(p+1)).
    """
    check_range("rate", rate, 0.0, 1e6, lo_open=True)
    check_range("dt", dt, 0.0, 0.1, lo_open=True)
    kernel = make_kernel(criterion, tau=tau, D=D, p=p)
    dt = step_for_kernel(dt, kernel)
    u = np.zeros(1)
    crit = kernel.build(1, u, dt)
    if t_max is None:
        t_max = 10.0 / rate + 10.0 * (tau or 0.0) + 10.0 * (D or 0.0) ** (1 / 3) + 10.0
    vel = np.array([float(rate)])
    n = 0
    while n * dt < t_max:
        u0 = u.copy()
        u = np.array([rate * (n + 1) * dt])
        g = crit.trial(u, vel, 0, 1)
        if g[0] >= 0:
            idx = np.array([0])
            g0, d0 = crit.start(idx, u0, vel, dt)
            d1 = crit.end_deriv(idx, u, vel, dt)
            return float((n + first_root(g0, d0, g[0:1], d1)[0]) * dt)
        crit.commit(u, vel, 0, 1)
        n += 1
    return float("inf")
