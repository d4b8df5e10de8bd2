"""The early-stopping rule: end a run once it has *settled* (steady speed) or *arrested*.

Off by default (``SimulationSettings(early_stop=False)``: every run goes to t_end or to the right
end of the chain, bit for bit the runs of before); ``make verify`` and the regime atlas turn it on.
Both engines evaluate the same scalar arithmetic (these functions; the compiled engine compiles
the very same source with numba), so a stopped run ends at the same step in both.

**Settled** (checked after every step in which a bond failed, once ``n >= settle_min_failures``):
the failure history (bond index i_k, time t_k, k < n, in order of failure) is cut into quarters
of q = n // 4 failures; with the mean speeds s_j = (i_{b_j} - i_{b_{j-1}})/(t_{b_j} - t_{b_{j-1}})
over the last three quarters (b_j = n - 1 - (3 - j) q),

    |s_2 - s_1| < settle_tol s_2   and   |s_3 - s_2| < settle_tol s_3,

and the first of these failures, at bond i_{b_0}, came after the echo of the left end had
reached it: c t_{b_0} >= 2 n0 + i_{b_0} (c = sqrt(1 + 4 gamma), the long-wave speed; the load's
front reaches the tip at ~n0/c, its reflection is back at the left end at 2 n0/c and at the tip
(2 n0 + i)/c). Before that echo the crack runs in the steady state of a different problem (the
end's reflection has not arrived): brittle, point force 3, N = 2000, n0 = 100 runs at 0.73999
for t = 200-380, dips to 0.7383 and settles at the atlas speed 0.74066 (3.6e-6) after t ~ 540.

The observables (``crack_observables``, ``classify_regime``) fit the speed over the last half of the
failures, i.e. over the last two of these quarters: a run stopped here gives the speed of the full
run to about settle_tol (default 1e-4, fifty times below the 0.5 % acceptance of verify; measured in
tests/simulation/test_simulation_stopping.py). The quarters grow with the history, so a slow drift
(a crack leaving one steady branch for another) stops the run only if the drift over a quarter of
the run is below settle_tol.

**Arrested** (checked every ``ARREST_EVERY`` steps): with t_last the time of the last failure
(0 if none), quiet time Q = t - t_last, all of

1. Q >= arrest_quiet + tau (tau: the criterion's memory, the incubation time; 0 for brittle
   and TB). The default arrest_quiet = 100 is the time the slowest crack the atlas admits in the
   verify and regime ranges (v ~ 0.05) needs to cross five bonds;
2. Q > t_last / 3, i.e. the quiet part is more than a quarter of the run, and Q > 12 times the
   mean failure interval of the last half of the failures: the observables' own arrest rule
   (quiet > max(t_end/4, 10 mean intervals)) then classifies the stopped run as arrested;
3. the energy margin: max u_i over the intact bonds in [tip, tip + NEAR) plus sqrt(2 K) is
   below the lowest opening at which the criterion can fail (u_s; the pseudo-instantaneous IT:
   u_s/max Psi), K = (1/2) sum v_i^2 over [max(tip - NEAR, load_site + 1), tip + NEAR). A
   mode of the intact chain (frequencies >= sqrt(k/M) = 1: the substrate gap) of kinetic energy
   K has a displacement amplitude <= sqrt(2 K), so the tip bonds cannot reach u_s from the
   oscillations left near the tip (a bound for one harmonic, not a proof for the chain: the
   rule is validated on the arrests of the verify configuration, whose full runs have no
   failure after the stop).

Units: u_s, 1/v_c, lattice spacing.
"""

from __future__ import annotations

import math

__all__ = ["ARREST_EVERY", "NEAR", "STOP_REASONS", "arrested", "settled", "stop_parameters"]

ARREST_EVERY = 100  # steps between two arrest checks
NEAR = 40  # bonds on either side of the tip in the energy margin
#: stop codes of the engines -> the ``stop_reason`` of a run's settings record
STOP_REASONS = ("t_end", "right_end", "max_failures", "settled", "arrested")


def settled(fail_i, fail_t, n, tol, echo0, wave_speed):
    """True if the last three quarters of the n failures have the same mean speed to ``tol``
    and began after the left end's echo reached the tip (module docstring)."""
    q = n // 4
    if q < 2:
        return False
    b0 = n - 1 - 3 * q
    b1 = n - 1 - 2 * q
    b2 = n - 1 - q
    b3 = n - 1
    if fail_t[b0] * wave_speed < echo0 + fail_i[b0]:
        return False
    d1 = fail_t[b1] - fail_t[b0]
    d2 = fail_t[b2] - fail_t[b1]
    d3 = fail_t[b3] - fail_t[b2]
    if d1 <= 0.0 or d2 <= 0.0 or d3 <= 0.0:
        return False
    s1 = (fail_i[b1] - fail_i[b0]) / d1
    s2 = (fail_i[b2] - fail_i[b1]) / d2
    s3 = (fail_i[b3] - fail_i[b2]) / d3
    if s1 <= 0.0 or s2 <= 0.0 or s3 <= 0.0:
        return False
    return abs(s2 - s1) < tol * s2 and abs(s3 - s2) < tol * s3


def arrested(t, fail_t, n, u, v, intact, tip, site, quiet_min, u_fail):
    """True if the run is arrested at time t (module docstring, conditions 1-3)."""
    N = u.size
    t_last = fail_t[n - 1] if n > 0 else 0.0
    quiet = t - t_last
    if quiet < quiet_min or 3.0 * quiet <= t_last:
        return False
    if n >= 2:
        n_fit = max((n + 1) // 2, 4)
        if n_fit > n:
            n_fit = n
        mean_dt = (t_last - fail_t[n - n_fit]) / (n_fit - 1)
        if quiet <= 12.0 * mean_dt:
            return False
    if tip >= N:
        return False
    lo = max(tip - NEAR, site + 1)
    hi = min(N, tip + NEAR)
    K = 0.0
    for i in range(lo, hi):
        K += 0.5 * v[i] * v[i]
    um = -math.inf
    for i in range(tip, hi):
        if intact[i] and u[i] > um:
            um = u[i]
    return um + math.sqrt(2.0 * K) < u_fail


def stop_parameters(settings, kernel) -> tuple:
    """(quiet_min, u_fail, site, echo0, c) of a run: arrest_quiet + the criterion's memory
    (``kernel.memory``, tau; 0 if it declares none); the lowest opening at which the kernel can
    fail (``kernel.failure_opening_floor``; u_s = 1 if it declares none); the load site; the echo
    offset 2 n0 and the long-wave speed of the settle rule."""
    memory = float(getattr(kernel, "memory", 0.0) or 0.0)
    u_fail = getattr(kernel, "failure_opening_floor", None)
    u_fail = 1.0 if u_fail is None else u_fail
    site = settings.load_site if settings.load == "remote_point_force" else 0
    return (
        float(settings.arrest_quiet) + memory,
        float(u_fail),
        int(site),
        2.0 * float(settings.n0),
        float(settings.wave_speed),
    )
