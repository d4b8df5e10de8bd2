"""Steady-state predictions for the simulated criteria: u_s/u0, admissibility, force, speeds.

The simulator's runs are compared with these. Every criterion answers through its steady-state
functional (``Criterion.evaluate(samples, grid)``, one speed, the parameter point; a time-domain
variant of another criterion's rule through that criterion's, ``Criterion.steady_criterion``)
on the atlas profile samples (``atlas.steady.samples.ahead_samples``: w and W = int_0 w ahead of
the tip, the radiated waves beyond).

Start states (the Wiener-Hopf state a steady start begins in): ``steady_initial_state`` (the
displacements and velocities of the steady crack on the finite chain, with the point force's
left state, ``point_force_left_state``, and the radiated wave trains faded out towards the
chain's ends as wave packets).

Units: v in v_c, tau and D in 1/v_c, d and eta in lattice spacings, forces F/(k u_s).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from atlas.criteria.registry import get_criterion
from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN
from atlas.simulation.api import (
    chain_gamma,
    check_lattice_speed,
    lattice_profile,
    simulator_lattice,
)
from atlas.simulation.settings import check_range
from atlas.steady.energy import radiated_waves
from atlas.steady.loads import force_ratio
from atlas.steady.profile import far_field
from atlas.steady.samples import ahead_samples

__all__ = [
    "admissible_speeds",
    "force_curve",
    "point_force_left_state",
    "steady_initial_state",
    "steady_ratio",
]


@lru_cache(maxsize=512)
def _samples(v: float, lattice=None):
    """AheadSamples at one speed of ``lattice``, a ``_lattice_key`` (None: Slepyan's chain, the
    historical path; keyed by the callers, so the cache holds one entry per chain)."""

    return ahead_samples(float(v), lattice)


def _lattice_key(lattice):
    """The validated lattice (None: Slepyan's chain): any lattice of the protocol, whose profile
    samples the criteria evaluate."""
    if lattice is None:
        return CHAIN
    if not isinstance(lattice, Lattice):
        raise ValueError(f"lattice must be an atlas.lattices.base.Lattice; got {lattice!r}")
    return lattice


def steady_ratio(criterion, params: dict, v, *, lattice=None) -> tuple[np.ndarray, np.ndarray]:
    """(u_s/u0, admissible) along the speeds ``v`` for a criterion at one parameter point;
    ``lattice``: any lattice (None: Slepyan's chain), whose profile samples the criteria
    evaluate (speeds in its supported range)."""

    crit = get_criterion(criterion).steady_criterion
    lat = _lattice_key(lattice)
    vv = np.atleast_1d(np.asarray(v, dtype=float))
    ratio = np.empty(vv.size)
    adm = np.zeros(vv.size, dtype=bool)
    grid = {k: np.atleast_1d(float(params[k])) for k in crit.parameter_names}
    for j, x in enumerate(vv):
        ev = crit.evaluate(_samples(float(x), lat), grid)
        ratio[j] = float(np.ravel(ev.ratio)[0])
        adm[j] = bool(np.ravel(ev.admissible)[0])
    return ratio, adm


def force_curve(
    criterion: str, params: dict, load: str, v, *, lattice=None
) -> tuple[np.ndarray, np.ndarray]:
    """(F/(k u_s), admissible) of the steady states along ``v``: F = Phi_load(v) u_s/u0
    (eq:fove, eq:itforce, eq:TBforce); NaN where the ratio is not positive or not finite.
    ``lattice``: a lattice of one load component (None: Slepyan's chain): Phi_load is
    the lattice's own relation (``Lattice.force_ratio``, docs/lattices.md "Force against
    speed") and u_s/u0 comes from its profile."""

    lat = _lattice_key(lattice)
    vv = np.atleast_1d(np.asarray(v, dtype=float))
    ratio, adm = steady_ratio(criterion, params, vv, lattice=lat)
    phi = np.asarray(force_ratio(vv, load, lattice=lat), dtype=float).reshape(vv.shape)
    ok = np.isfinite(ratio) & (ratio > 0)
    F = np.where(ok, phi / np.where(ok, ratio, 1.0), np.nan)
    return F, adm & ok


def admissible_speeds(
    force: float,
    criterion: str,
    params: dict,
    load: str,
    curve_v,
    curve_force,
    *,
    refine: bool = True,
    lattice=None,
) -> list[tuple[float, bool]]:
    """Every steady speed whose force equals ``force`` on the tabulated curve, with its
    admissibility, highest first. Roots are bracketed on (curve_v, curve_force) and refined
    with brentq on the exact curve (xtol 1e-10); a root's admissibility is evaluated at it."""
    vg = np.asarray(curve_v, dtype=float)
    fc = np.asarray(curve_force, dtype=float) - force
    ok = np.isfinite(fc)
    out = []

    def f(x):
        return float(force_curve(criterion, params, load, x, lattice=lattice)[0][0]) - force

    for j in range(vg.size - 1):
        if not (ok[j] and ok[j + 1]) or fc[j] * fc[j + 1] > 0:
            continue
        if fc[j] == 0 and j > 0 and ok[j - 1] and fc[j - 1] * fc[j] <= 0:
            continue  # a grid point root already found from the left
        if fc[j] == fc[j + 1] or not refine:
            r = float(vg[j])
        else:
            r = brentq(f, vg[j], vg[j + 1], xtol=1e-10)
        out.append((float(r), bool(force_curve(criterion, params, load, r, lattice=lattice)[1][0])))
    return sorted(out, reverse=True)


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
    c = lat.c
    gamma = chain_gamma(lat)  # from the lattice's time-domain model
    strain_left = -F * v / (_c2(lat) * (c + v))
    if gamma == 0.0:
        return strain_left, 0.0, 0.0
    return strain_left, gamma * F / c**3, (1.0 - c) / (1.0 + c)


def _c2(lattice) -> float:
    """c^2 of a chain-family lattice: the long-wave stiffness 1 + 4 gamma of its one row."""
    return 1.0 + 4.0 * chain_gamma(lattice)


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
    fade=None,
    fade_ahead=None,
    phase: float = 0.5,
):
    """Displacements and velocities of the steady crack at speed v, tip between n0-1 and n0.

    u_i = u0 w(eta_i), du_i/dt = -v u0 w'(eta_i), eta_i = i - n0 + phase (default 1/2: half an
    interval after bond n0 - 1 failed), w = u/u0 the Wiener-Hopf profile (eq:orig;
    ``atlas.steady.profile`` of ``lattice`` by default, or a callable
    ``profile(v, eta, derivative=0|1)``). u0 = u_s for the brittle criterion, u_s/Psi (IT),
    u_s/Lambda (TB). Units: u_s, v_c, lattice spacing. Started this way, a run isolates the
    stability of the steady state from the transient that leads to it from rest. The integral
    criteria also need the state's past: pass ``past=steady_past(v, u0, n0, phase=phase,
    lattice=...)`` (``atlas.simulation.links``) to ``simulate_chain``.

    ``phase`` in (0, 2]: the state 1 - phase of an interval after bond n0 - 1 met the tip
    (phase = 1: the instant it fails; phase = 1 + v delta: it failed delta too early, the rest
    of the chain being in the steady state of time -delta, the stability map's perturbation).
    The model breaks the bonds i < n0 whatever the phase.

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
    long-wave pulse to the tip, which it overtakes at only c - v (regime atlas chain, N = 800,
    n0 = 60, site 30, brittle: the settled speed +4.3e-3, +2.0e-2, +3.2e-2 high at
    v = 0.8475, 0.875, 0.9; 4-18 % in 20-failure block speeds at v = 0.3-0.7). True: the exact
    superposition u = u_WH + delta, with delta the static response of the detached chain to the
    point force, delta_i = (F/c^2)(i - site) for i < site (slope F/c^2 = B - eps_L) plus
    A z^|i - site|, and du/dt = the Wiener-Hopf velocities everywhere (delta does not move):
    the radiated waves continue through the load, the chain is in its steady state at every
    mass, up to its ends (below).

    ``fade``: None (the waves reach the far left end), a number of masses k, 1 <= k <= n0, or
    a pair (a, k), 0 <= a < k <= n0: the wave part behind the tip, u0 [w - (C - B eta)] and its
    velocity, is faded to zero towards the left end by the envelope
    E_i = sin^2(pi (i - a)/(2 (k - a))) on a <= i < k (0 below a, 1 from k on), as a wave packet
    that moves with each wave's group velocity (``_fade``). The infinite chain's wave train, cut
    by the finite chain's left end (dashpot and Kelvin-Voigt layer), is not a state of that end:
    it sends a long-wave signal that reaches the tip at t = n0/(c - v) (-3.4e-3 at v = 0.9,
    +4.0e-3 at 0.85 in the crack speed, N = 1600, n0 = 60, whatever the layer). A crack that
    has run for a finite time carries a finite train: the faded state. Campaign steady starts
    use it (``atlas.simulation.campaign.START_STATES``). Needs the lattice's own profile
    (``profile=None``: its far field B, C) and, with a point force, ``left_waves=True``.

    ``fade_ahead``: None, or (lo, hi), n0 < lo < hi <= n_masses: the waves radiated ahead of the
    tip (below the tangency speed, 0.24441 on Slepyan's chain, where the intact chain's waves
    outrun the tip) faded from 1 at mass lo to 0 at mass hi and beyond, as a packet, so that the
    right absorbing layer does not meet (and reflect) them at t = 0.
    """
    lat = simulator_lattice(lattice)
    v = check_lattice_speed(v, lat)
    check_range("phase", phase, 0.0, 2.0, lo_open=True)
    check_range("n0", n0, 1, int(n_masses) - 1, integer=True)
    n0, n = int(n0), int(n_masses)
    point_force = load_site is not None and force is not None and load_site > 0
    spans = _fade_spans(
        fade,
        fade_ahead,
        n0,
        n,
        own_profile=profile is None,
        point_force=point_force,
        left_waves=left_waves,
    )
    if profile is None:
        profile = lattice_profile(lat)
    eta = np.arange(n) - n0 + float(phase)
    w = np.asarray(profile(float(v), eta), dtype=float).reshape(-1)
    dw = np.asarray(profile(float(v), eta, derivative=1), dtype=float).reshape(-1)
    u, vel = u0 * w, -float(v) * u0 * dw
    if point_force:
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
    for side, span in spans:
        _fade(u, vel, float(v), float(u0), eta, w, dw, span, side, lat)
    return u, vel


def _fade_spans(fade, fade_ahead, n0, n, *, own_profile, point_force, left_waves):
    """[(side, (lo, hi))] of ``steady_initial_state``'s ``fade`` and ``fade_ahead``, validated."""
    spans = []
    if fade is not None:
        lo, hi = (0, fade) if np.ndim(fade) == 0 else tuple(fade)
        check_range("fade", hi, 1, n0, integer=True)
        check_range("fade start", lo, 0, int(hi) - 1, integer=True)
        spans.append(("behind", (int(lo), int(hi))))
        if point_force and not left_waves:
            raise ValueError(
                "fade needs left_waves=True with a point force (the historical left state "
                "has no waves left of the load to fade)"
            )
    if fade_ahead is not None:
        lo, hi = tuple(fade_ahead)
        check_range("fade_ahead start", lo, n0 + 1, n - 1, integer=True)
        check_range("fade_ahead end", hi, int(lo) + 1, n, integer=True)
        spans.append(("ahead", (int(lo), int(hi))))
    if spans and not own_profile:
        raise ValueError(
            "fade and fade_ahead need the lattice's own profile (profile=None): the far "
            "field B, C and the radiated waves come from the lattice"
        )
    return spans


def _fade(u, vel, v, u0, eta, w, dw, span, side, lat):
    """Fade the waves of one ``side`` of the tip in place (``steady_initial_state``'s ``fade``
    and ``fade_ahead``): the wave part p_i (behind: u0 [w - (C - B eta)], exact: the profile
    behind the tip is its far field plus the waves of ``radiated_waves`` to ~1e-10; ahead:
    u0 w) becomes E_i p_i, with E = sin^2 rising from 0 at mass lo to 1 at mass hi (behind;
    0 below lo) or falling from 1 to 0 (ahead; 0 beyond hi).

    A faded train of the wave a cos(q eta + ph) is a packet that moves with the wave's group
    velocity c_g: u = E(x - c_g t) a cos(...), so its velocity is E times the wave's velocity
    minus c_g E' a cos(...). Without the second term the envelope's gradient excites the
    counter-propagating partner (group velocity -c_g), which reaches the tip where the
    trailing waves run left faster than the tip moves (c_g < -v: below v ~ 0.44 on Slepyan's
    chain, c_g = -0.707 at v = 0.3; 5e-4 to 2e-3 in the failure intervals, measured). The
    envelope's shape (sin^2, C^2, C^inf) made no difference."""
    lo, hi = span
    i = np.arange(lo if side == "ahead" else 0, hi if side == "behind" else u.size)
    x = np.clip((i - lo) / (hi - lo), 0.0, 1.0)
    rise = np.sin(0.5 * np.pi * x) ** 2
    slope = (0.5 * np.pi / (hi - lo)) * np.sin(np.pi * x)  # d rise / d i (0 outside [lo, hi])
    E, dE = (rise, slope) if side == "behind" else (1.0 - rise, -slope)
    e = eta[i]
    part_u, part_v = u0 * w[i], -v * u0 * dw[i]
    if side == "behind":
        B, C = far_field(v, lattice=lat)
        part_u = part_u - u0 * (C - B * e)
        part_v = part_v - u0 * v * B
    waves = radiated_waves(v, lattice=lat)
    moving = np.zeros(i.size)
    for q, a, ph, where, cg in zip(
        waves.wavenumber,
        waves.amplitude,
        waves.phase,
        waves.side,
        waves.group_velocity,
        strict=True,
    ):
        if where == side:
            moving += cg * a * np.cos(q * e + ph)
    u[i] -= (1.0 - E) * part_u
    vel[i] -= (1.0 - E) * part_v + dE * u0 * moving
