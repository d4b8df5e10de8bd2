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

from atlas.simulation.events import first_root
from atlas.simulation.settings import SimulationSettings, check_range
from atlas.simulation.stepper import SimulationResult, run_numpy, step_for_kernel

__all__ = [
    "check_lattice_speed",
    "kernel_for",
    "lattice_profile",
    "make_kernel",
    "point_force_left_state",
    "prescribed_tip_profile",
    "run",
    "simulate_chain",
    "simulated_criteria",
    "simulator_lattice",
    "single_bond_failure_time",
    "steady_initial_state",
]


#: the options of ``simulate_chain`` beyond its own keywords: the fields of SimulationSettings
SETTING_NAMES = frozenset(f.name for f in fields(SimulationSettings)) - {"force", "load", "engine"}


def simulated_criteria() -> tuple[str, ...]:
    """The registered criteria that provide a simulator kernel (``Criterion.kernel``)."""
    from atlas.criteria.base import Criterion
    from atlas.criteria.registry import get_criterion, registered

    return tuple(n for n in registered() if type(get_criterion(n)).kernel is not Criterion.kernel)


def kernel_for(criterion, **params):
    """The simulator kernel of ``criterion`` (a registered name, ``module:attribute``,
    ``file.py:attribute`` or a ``Criterion``) at ``params``: its ``kernel(**params)`` hook.

    Parameters that are None are dropped. Unknown criterion or parameters, or a criterion
    without a kernel: a ValueError naming it.
    """
    from atlas.criteria.registry import get_criterion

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
    from atlas.lattices.chain import CHAIN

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
    from atlas.steady.profile import profile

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


def point_force_left_state(force: float, v: float, lattice=None):
    """What a point force F at a mass ``site`` leaves around it in the steady regime of
    chain(gamma, beta) (docs/lattices.md "Steady starts"): (eps_L, A, z).

    Units u_s, k = M = 1. Between the load and the tip the detached chain carries the far-field
    strain B = F/(c (c + v)) (eps = -(u_{i+1} - u_i)) and moves with the velocity v B; left of
    the load runs a wave of speed c whose strain must give the same velocity:
    eps_L = -v B/c = -F v/(c^2 (c + v)) (for the chain -F v/(1 + v)). The balance at the load:
    with a kink from slope eps_L to B at ``site`` a nearest bond and, with gamma != 0, two
    next-nearest bonds (site-1 to site+1 and the pairs ending at site) cross the load, and the
    static operator L = D^2 [1 + 2 gamma + gamma (E + 1/E)] (E the shift, D^2 = E - 2 + 1/E)
    gives sum of the forces = F - c^2 (B - eps_L) = 0, c^2 = 1 + 4 gamma: the relation
    F = c (c + v) B of ``Lattice.force_ratio``. But the kink alone is not balanced mass by mass
    when gamma != 0: mass ``site`` keeps 2 gamma F/c^2 and masses site +- 1 keep -gamma F/c^2
    each. The exact static correction is r_i = A z^|i - site| with z = (1 - c)/(1 + c) (the root
    |z| < 1 of gamma z^2 + (1 + 2 gamma) z + gamma = 0, the factor 1 + 2 gamma + gamma (E + 1/E))
    and A = gamma F/c^3 (from A (1 + 2 gamma + 2 gamma z) = gamma F/c^2 and
    1 + 2 gamma + 2 gamma z = c). It is static (the load does not move), decays by |z| per
    site (0.146 at gamma = 0.2) and vanishes for gamma = 0 (the chain's kink is balanced
    exactly). Returns eps_L, A and z.
    """
    lat = simulator_lattice(lattice)
    F, v = float(force), float(v)
    gamma = chain_gamma(lat)
    c = lat.c
    strain_left = -F * v / (_c2(lat) * (c + v))
    if gamma == 0.0:
        return strain_left, 0.0, 0.0
    return strain_left, gamma * F / c**3, (1.0 - c) / (1.0 + c)


def _c2(lattice) -> float:
    """c^2 of a chain-family lattice: the long-wave stiffness 1 + 4 gamma of its one row."""
    return lattice.time_domain_model().stiffness(0)


def steady_initial_state(
    v: float,
    n_masses: int,
    n0: int,
    u0: float,
    *,
    profile=None,
    load_site: int | None = None,
    force: float | None = None,
    lattice=None,
    left_waves: bool = False,
):
    """Displacements and velocities of the steady crack at speed v, tip between n0-1 and n0.

    u_i = u0 w(eta_i), du_i/dt = -v u0 w'(eta_i), eta_i = i - n0 + 1/2 (half an interval after
    bond n0 - 1 failed), w = u/u0 the Wiener-Hopf profile (eq:orig; ``atlas.steady.profile`` of
    ``lattice`` by default, or a callable ``profile(v, eta, derivative=0|1)``). u0 = u_s for the
    brittle criterion, u_s/Psi (IT), u_s/Lambda (TB). Units: u_s, v_c, lattice spacing.
    Started this way, a run isolates the stability of the steady state from the transient
    that leads to it from rest. The integral criteria also need the state's past: pass
    ``past=steady_past(v, u0, n0, lattice=...)`` (``atlas.simulation.links``) to
    ``simulate_chain``.

    ``lattice``: ``atlas.lattices.chain.chain(gamma, beta)`` (default Slepyan's chain; the strip is
    refused: the 1-D simulator runs chains only); 0 < v < c. Run it with the same gamma, beta.

    With ``load_site`` and ``force`` (remote_point_force), the masses left of the load site
    get the state that the point force leaves there in the steady regime: a left-running wave
    of strain eps_L = -F v/(c^2 (c + v)) (chain: -F v/(1 + v); the force F = k c (c + v) B with
    B the strain between the load and the tip, velocity continuity v B = -c eps_L, and
    k c^2 (B - eps_L) = F at the load), moving with the velocity of the load site, and, for
    gamma != 0, the static correction A z^|i - site| that balances the two next-nearest bonds
    across the load mass by mass (``point_force_left_state`` derives it). Without it the
    Wiener-Hopf far field would be imposed behind the load too, and the mismatch at the load
    site sends a transient to the tip.

    ``left_waves``: False (default, the historical state): left of the load the far-field
    wave alone, u_i = u_site + eps_L (site - i), du_i/dt = du_site/dt; the waves that the
    steady crack radiated behind its tip stop at the load site, and that mismatch sends a
    transient to the tip (chain, v = 0.6, N = 800, n0 = 150, site 75: the mean speed of its
    580 failures is 3.4 % high, the crack ends 19 bonds ahead). True: the exact superposition
    u = u_WH + delta, with delta the static response of the detached chain to the point force,
    delta_i = (F/c^2)(i - site) for i < site (slope F/c^2 = B - eps_L) plus A z^|i - site|,
    and du/dt = the Wiener-Hopf velocities everywhere (delta does not move): the radiated
    waves continue through the load, the chain is in its steady state at every mass (same
    case: mean speed within 2.8e-4, the rest being the far left end; docs/lattices.md).
    """
    lat = simulator_lattice(lattice)
    v = check_lattice_speed(v, lat)
    if profile is None:
        profile = lattice_profile(lat)
    eta = np.arange(int(n_masses)) - int(n0) + 0.5
    w = np.asarray(profile(float(v), eta), dtype=float).reshape(-1)
    dw = np.asarray(profile(float(v), eta, derivative=1), dtype=float).reshape(-1)
    u, vel = u0 * w, -float(v) * u0 * dw
    if load_site is not None and force is not None and load_site > 0:
        site = int(load_site)
        strain_left, amp, z = point_force_left_state(force, v, lat)  # eps = -(u_{i+1} - u_i)
        i = np.arange(site)
        if left_waves:  # u_WH + the static point-force response (waves continue to the left)
            u[:site] += (float(force) / _c2(lat)) * (i - site)
        else:
            u[:site] = u[site] + strain_left * (site - i)
            vel[:site] = vel[site]
        if amp:
            u += amp * z ** np.abs(np.arange(u.size) - site)
    return u, vel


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
