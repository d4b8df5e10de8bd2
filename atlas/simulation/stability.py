"""Stability of steady crack states, measured in the simulator by perturbing them.

A steady state (criterion, parameters, load, speed v, lattice) is started with its past at the
instant a bond fails, once as it is (the *reference*) and once perturbed; the failure times of
the two runs, bond by bond, give the perturbation's effect on every failure interval, and its
growth or decay over K failures decides the label.

**The state** (``state_tasks``): the Wiener-Hopf state of ``steady_state.steady_initial_state``
at phase 1 (eta_i = i - n0 + 1: bond n0 - 1 meets the tip at t = 0; the model's first intact
bond is n0) with its past (``links.steady_past``: the IT window, the TB damage, the
structural-temporal integrals), its wave train behind the tip faded out as a moving packet on
the masses [left_layer + 10, load site) (the layer must not see waves: it reflects them), and
below the tangency speed the waves ahead faded out over 150 masses from 40 ahead of the tip.
The chain's left part n0 (``left_part``) keeps everything the left end sends back away from the
tip for the K failures: a long wave reflected at t = 0, back after n0/(c - v), and, where
trailing waves run left faster than the tip moves (group velocity c_g < -v: below v ~ 0.44 on
Slepyan's chain), their reflection. Measured before this rule: departures moved with n0
(n ~ 0.2-0.4 n0 at IT tau = 5, v = 0.1375, 0.15 and TB D = 0.1, v = 0.2). The right part
(``right_part``) does the same for the waves radiated ahead (below the tangency speed they
outrun the tip), which the right layer reflects.

**Perturbations** (no change to any kernel; ``PERTURBATIONS``):

- ``advance``: bond n0 - 1 fails delta = eps/v early (eps = ``ADVANCE`` = 1e-2 of an interval).
  At that instant the rest of the chain is in the steady state of time -delta: the start at
  phase 1 + eps, every displacement, velocity and past of the intact bonds shifted by v delta.
  Without any response every later failure would come delta late.
- ``advance_half``: the same with eps/2 (the linearity check).
- ``kick``: phase 1, the first intact mass n0 displaced by ``KICK`` u0 = 1e-3 u0 at t = 0 (its
  past unchanged: the IT window's newest sample is the kicked value); delta = KICK/v.

**Response** (``response``): Delta t_n = t_n(perturbed) - t_n(reference) over the bonds both
runs broke in sequence from n0 (an arrest ends the comparison); D_n = Delta t_{n+1} -
Delta t_n is the perturbation's change of the n-th failure interval and r_n = D_n/delta its
linear response. Subtracting the reference removes the base state's own discretisation
deviation from 1/v (1e-5 to 4e-5 at v >= 0.25, <= 2e-4 at the low-speed states that hold).

**Law** (``decay_fit``): the envelope e_j (block maxima of |r_n|, blocks of 10 on the tail
[50, K), of 5 on the early window [3, 43)) is fitted both ways: geometric log e = a + n log mu
(multiplier mu per failure with its standard error) and algebraic log e = a - alpha log n
(exponent alpha with its error); ``law`` is the one with the smaller rms residual. The period of
the dominant mode is that of the periodogram peak of r over the window (1 = monotone,
2 = alternation). Measured on 28 states (brittle, IT, TB, generalised TB, structural-temporal,
v = 0.14-0.85): no slow discrete mode; after a fast early decay (early mu 0.92-0.95) the
response decays algebraically with alpha = 1.1-1.7 (close to 3/2): the chain radiates, and the
continuous spectrum dominates (at brittle v = 0.5 the fitted mu drifts with the window, 0.9886
on [50, 200), 0.9968 on [200, 790), while alpha stays at 1.35-1.47). The tail's period is the
per-failure phase of the continuum's dominant frequency, not a mode of the crack.

**States that do not hold** (the reference leaves its interval by more than ``HOLD_TOL``, or
arrests, within K failures) are seeded by the start's own ~1e-5 numerical error: their growth
(``reference_growth``) is fitted on the reference's d_n = interval v - 1 from where |d_n| first
exceeds 1e-4 to where it first exceeds 3e-3: geometric, with period 2 just above the lowest
admissible speed (brittle 0.28: ratio ~ -3.1 per failure; IT tau = 1, 0.245: 1.023 +- 0.0025).

**Label** (``classify``; ``LABELS``):

- ``unstable``: the reference does not hold, or the tail grows geometrically,
  mu - 1 > max(3 SE, ``GROWTH_MIN`` = 2e-3);
- ``stable``: the reference holds and the tail decays: alpha - 3 SE > ``STABLE_EXPONENT`` = 0.5
  or mu + 3 SE < ``STABLE_MULTIPLIER`` = 0.998;
- ``marginal``: anything else.

Linearity (``linearity``): delta and delta/2 agree if their tail multipliers agree within 3 SE
and max |r(delta) - r(delta/2)| / max |r(delta)| <= ``LINEAR_TOL`` = 5 %.

Every run is a task of ``atlas.simulation.campaign`` (a pure function of its dict), so a state's
numbers are the same bytes serially and on a process pool. Units: k = M = 1, spacing 1,
v_c = 1; times in 1/v_c, tau and D in 1/v_c, d in lattice spacings, forces F/(k u_s).
"""

from __future__ import annotations

import math

import numpy as np

from atlas.simulation.api import simulator_lattice
from atlas.simulation.steady_state import force_curve
from atlas.steady.energy import radiated_waves

__all__ = [
    "ADVANCE",
    "KICK",
    "LABELS",
    "PERTURBATIONS",
    "aligned",
    "chain_settings",
    "classify",
    "decay_fit",
    "left_part",
    "linearity",
    "measure_state",
    "reference_growth",
    "reference_holds",
    "response",
    "right_part",
    "sized_start",
    "spectral_period",
    "state_tasks",
    "waves_return",
]

#: failures tracked per run
N_FAILURES = 200
#: the time step of the stability runs, halved for the states that are not stable at it
#: (``REFINE``): the response's tail is ~1e-4 after 200 failures, where the time
#: discretisation shows. Brittle v = 0.35 over 600 failures: at dt = 0.02 the response falls
#: to 2e-4 by failure 150 and then grows by 1.002 per failure; at dt = 0.01 it decays to 2.5e-5
#: (alpha 1.4). Marginal at dt = 0.02, stable at 0.01: TB D = 0.1 at v = 0.9 (alpha 0.24 ->
#: 1.36, 1.36 at 0.005), D = 0.01 at 0.73, IT tau = 3 at 0.23; generalised TB (0.05, 1) at
#: 0.49 needs dt = 0.005 (alpha 0.00, 0.49, 1.11 at dt = 0.02, 0.01, 0.005)
DT = 0.01
#: the advance eps (of one interval: delta = eps/v) and the kick (units of u0)
ADVANCE = 1e-2
KICK = 1e-3
PERTURBATIONS = ("advance", "advance_half", "kick")
#: the reference holds if every interval is within HOLD_TOL of 1/v (relative)
HOLD_TOL = 1e-2
#: windows of the fits (first failure, last failure or None = all, block)
EARLY_WINDOW = (3, 43, 5)
TAIL_WINDOW = (50, None, 10)
#: thresholds of the label (module docstring)
SIGMAS = 3.0
GROWTH_MIN = 2e-3
STABLE_EXPONENT = 0.5
STABLE_MULTIPLIER = 0.998
LINEAR_TOL = 0.05
#: the reference's growth window: from |d| > GROWTH_START to |d| > GROWTH_END
GROWTH_START = 1e-4
GROWTH_END = 3e-3
#: the lowest speed a chain is sized for (``left_part``, ``right_part``): at v = 0.02, 200
#: failures need a chain of ~13,500 masses and 5e5 steps per run (2.7e10 mass-steps per state
#: of four runs, three quarters of the whole map's work at 14 such states)
SIZED_MIN_SPEED = 0.05
#: flag values of the label
LABELS = ("stable", "marginal", "unstable")
#: chain sizes: absorbing layers, the margin kept between the tip and the right layer, the
#: masses over which the waves ahead fade out, and the fade's distance from the left layer
LEFT_LAYER = 20
RIGHT_LAYER = 30
STOP_MARGIN = 200
AHEAD_FADE = 150
AHEAD_CLEARANCE = 40
FADE_CLEARANCE = 10


def left_part(v: float, n_failures: int, *, lattice=None, minimum=60, margin=40) -> int:
    """n0 such that nothing the left end sends back reaches the tip within ``n_failures``
    failures (T = n_failures/v): a long wave reflected by the left end at t = 0 (c the
    lattice's long-wave speed) reaches the tip after n0/(c - v), so n0 >= T (c - v); a
    trailing wave with group velocity c_g < -v (it runs left faster than the tip runs right)
    comes back from the left end at |c_g| and needs n0 >= T (|c_g| - v), implied by the first
    (|c_g| <= c on the chains). Slepyan's chain's dashpot end absorbs the load's left-running
    wave exactly (half the bound, for the perturbation's echo, sufficed there); chain(0.2, 0.7)'s
    does not: at v/c = 0.6 with n0 = 107 the reflected far field reached the tip after
    n0/(c - v) = 199 and the reference left its interval (by 9e-3) after ~140 failures, while
    n0 = 300 kept it within 8e-6 for 200. Lattice spacings."""
    lat = simulator_lattice(lattice)
    T = float(n_failures) / float(v)
    need = T * (lat.c - v)
    waves = radiated_waves(float(v), lattice=lat)
    for cg, side in zip(waves.group_velocity, waves.side, strict=True):
        if side == "behind" and -cg > v:
            need = max(need, T * (-cg - v))
    return int(max(minimum, math.ceil(need) + margin))


def right_part(v: float, n_failures: int, *, lattice=None, margin=40) -> int:
    """The stop margin (masses between the tip after ``n_failures`` failures and the right
    layer) such that no wave radiated ahead comes back from the right layer within the
    failures: below the tangency speed the intact chain's waves ahead outrun the tip (group
    velocity c_g > v, at most 0.618 on Slepyan's chain); one emitted at t = 0 meets the tip
    again after 2 L/(c_g + v), L the distance to the layer, so L >= T (c_g + v)/2,
    T = n_failures/v. At least STOP_MARGIN. Measured at IT tau = 10, v = 0.08 (waves ahead
    with c_g = 0.207 and 0.607): with the margin 200 the reference left its interval (by
    1e-3) after 185 of 200 failures and after 341 of 500; with this rule (699 and 1686) it
    holds all of them within 3.5e-5."""
    waves = radiated_waves(float(v), lattice=simulator_lattice(lattice))
    T = float(n_failures) / float(v)
    need = 0.0
    for cg, side in zip(waves.group_velocity, waves.side, strict=True):
        if side == "ahead" and cg > v:
            need = max(need, T * (cg + v) / 2.0)
    return int(max(STOP_MARGIN, math.ceil(need) + margin - int(n_failures)))


def chain_settings(
    v: float, *, n_failures: int = N_FAILURES, lattice=None, memory=0.0, dt: float = DT
) -> dict:
    """The simulator settings of a stability run at speed v (a campaign task's ``sim``): the
    left part of ``left_part``, the point force at n0 // 2, K = ``n_failures`` failures, the
    tip kept ``right_part`` masses from the right layer, time step ``dt``, the compiled
    engine, no early stop (a settled run would stop before the tail). ``memory``: the
    criterion's incubation time (the run may need it once more before its first failure)."""
    n0 = left_part(v, n_failures, lattice=lattice)
    margin = right_part(v, n_failures, lattice=lattice)
    n = n0 + int(n_failures) + RIGHT_LAYER + margin + 10
    sim = {
        "n_masses": n,
        "n0": n0,
        "load_site": n0 // 2,
        "dt": float(dt),
        "left_layer": LEFT_LAYER,
        "right_layer": RIGHT_LAYER,
        "stop_margin": margin,
        "max_failures": int(n_failures),
        "t_end": (int(n_failures) + 2) / float(v) + 4.0 * float(memory) + 20.0,
        "pseudo_span": 2,
        "engine": "auto",
    }
    return sim


def _has_waves_ahead(v, lattice) -> bool:
    waves = radiated_waves(float(v), lattice=simulator_lattice(lattice))
    return bool(np.any(waves.side == "ahead"))


def waves_return(v: float, *, lattice=None) -> bool:
    """Whether a chain's ends send the steady state's radiated waves back to the tip: a
    trailing wave with c_g < -v (reflected by the left end, it catches the tip) or a wave
    ahead with c_g > v (reflected by the right end). On Slepyan's chain below v ~ 0.44."""
    waves = radiated_waves(float(v), lattice=simulator_lattice(lattice))
    for cg, side in zip(waves.group_velocity, waves.side, strict=True):
        if (side == "behind" and cg < -v) or (side == "ahead" and cg > v):
            return True
    return False


def sized_start(v: float, *, n_failures: int, lattice=None, memory=0.0, dt: float = DT) -> dict:
    """The task entries of a steady start whose chain keeps the returning waves away for
    ``n_failures`` failures (``chain_settings``): ``sim``, ``start_state`` "faded",
    ``fade_start`` (the wave train kept out of the left layer) and, below the tangency speed,
    ``fade_ahead`` (the train ahead faded out close to the tip)."""
    sim = chain_settings(v, n_failures=n_failures, lattice=lattice, memory=memory, dt=dt)
    out = {"sim": sim, "start_state": "faded", "fade_start": LEFT_LAYER + FADE_CLEARANCE}
    if _has_waves_ahead(v, lattice):
        lo = sim["n0"] + AHEAD_CLEARANCE
        out["fade_ahead"] = (lo, min(lo + AHEAD_FADE, sim["n_masses"] - RIGHT_LAYER))
    return out


def state_tasks(
    criterion: str,
    params: dict,
    v: float,
    *,
    load: str = "remote_point_force",
    lattice=None,
    n_failures: int = N_FAILURES,
    advance: float = ADVANCE,
    kick: float = KICK,
    dt: float = DT,
) -> dict:
    """The campaign tasks of one state: ``reference`` and the ``PERTURBATIONS`` (module
    docstring), each a dict for ``atlas.simulation.campaign.run_task``. The force is the
    atlas force of the steady state at v (``force_curve``); a state that is not admissible
    (a bond ahead of the tip would meet the criterion first) is refused."""
    F, ok = force_curve(criterion, params, load, np.array([float(v)]), lattice=lattice)
    F = float(F[0])
    if not (bool(ok[0]) and math.isfinite(F) and F > 0):
        raise ValueError(
            f"v={v!r}: the {criterion} steady state {params} there is not admissible; "
            "valid: a speed where it is admissible (force_curve(...)[1])"
        )
    base = {
        "criterion": criterion,
        "params": dict(params),
        "load": load,
        "force": F,
        "start": "steady",
        "v_start": float(v),
        "psi_table": None,
        "phase": 1.0,
        # the run's lattice as its mapping (campaign.task_lattice; none for Slepyan's chain,
        # so its task keys stay those of before)
        **({} if lattice is None else {"lattice": lattice.to_mapping()}),
        **sized_start(
            v, n_failures=n_failures, lattice=lattice, memory=params.get("tau", 0), dt=dt
        ),
    }
    return {
        "reference": dict(base),
        "advance": {**base, "phase": 1.0 + float(advance)},
        "advance_half": {**base, "phase": 1.0 + 0.5 * float(advance)},
        "kick": {**base, "kick": float(kick)},
    }


def aligned(ref: dict, pert: dict):
    """(bonds, t_ref, t_pert): the first failure time of each bond that both runs broke, over
    the contiguous bonds from the first common one (an arrest ends the comparison)."""

    def first(run):
        out = {}
        for i, t in zip(run["fail_index"], run["fail_time"], strict=True):
            out.setdefault(int(i), float(t))
        return out

    a, b = first(ref), first(pert)
    common = sorted(set(a) & set(b))
    keep = []
    for j, bond in enumerate(common):
        if j and bond != common[j - 1] + 1:
            break
        keep.append(bond)
    return (
        np.array(keep, dtype=np.int64),
        np.array([a[k] for k in keep], dtype=float),
        np.array([b[k] for k in keep], dtype=float),
    )


def response(ref: dict, pert: dict, delta: float) -> np.ndarray:
    """r_n = (Delta t_{n+1} - Delta t_n)/delta, Delta t = t(pert) - t(ref) per bond
    (``aligned``): the perturbation's change of the failure intervals, per unit delta."""
    _, t_ref, t_pert = aligned(ref, pert)
    return np.diff(t_pert - t_ref) / float(delta)


def reference_holds(ref: dict, v: float, n_failures: int) -> tuple[bool, int, float]:
    """(holds, failures, max |interval v - 1|): the reference holds if it breaks all
    ``n_failures`` bonds with every interval within HOLD_TOL of 1/v."""
    t = np.asarray(ref["fail_time"], dtype=float)
    n = int(t.size)
    if n < 2:
        return False, n, math.inf
    dev = float(np.max(np.abs(np.diff(np.sort(t)) * float(v) - 1.0)))
    return bool(n >= n_failures and dev < HOLD_TOL), n, dev


def _envelope(r, start, stop, block):
    stop = min(r.size, stop)
    starts = range(start, stop - block + 1, block)
    n = np.array([j + 0.5 * (block - 1) for j in starts], dtype=float)
    e = np.array([np.max(np.abs(r[j : j + block])) for j in starts], dtype=float)
    return n, e


def _linfit(x, y):
    """(slope, its standard error) of a least-squares line."""
    A = np.vstack([x, np.ones_like(x)]).T
    coef = np.linalg.lstsq(A, y, rcond=None)[0]
    res = y - A @ coef
    s2 = float(np.sum(res * res)) / max(x.size - 2, 1)
    return float(coef[0]), math.sqrt(s2 / float(np.sum((x - x.mean()) ** 2)))


def spectral_period(r) -> float:
    """Period in failures of the strongest component of r (periodogram peak on [0, pi],
    Hann window, zero-padded 16x): 2 pi/theta for the per-failure phase theta, 1 for a peak at
    theta = 0 (monotone); NaN with fewer than 8 values."""
    x = np.asarray(r, dtype=float)
    if x.size < 8:
        return math.nan
    nfft = 16 * (1 << int(math.ceil(math.log2(x.size))))
    power = np.abs(np.fft.rfft(x * np.hanning(x.size), nfft)) ** 2
    theta = 2.0 * math.pi * int(np.argmax(power)) / nfft
    return 1.0 if theta < 2.0 * math.pi / x.size else 2.0 * math.pi / theta


_NO_FIT = dict(
    mu=math.nan,
    mu_se=math.nan,
    alpha=math.nan,
    alpha_se=math.nan,
    law="undecided",
    period=math.nan,
    decay=math.nan,
)


def _law(n, le) -> str:
    """Which law the envelope follows: log e = a + b n + c log n fitted at once;
    "geometric" if b differs from 0 by more than SIGMAS SE and c does not, "algebraic" if c
    does and b does not, "undecided" otherwise. Over [50, 200) the two terms are nearly
    collinear (brittle v = 0.5: b = 0.008 +- 0.009, c = -2.3 +- 1.0); over [50, 600)
    they separate (b = -0.0001 +- 0.0006, c = -1.36 +- 0.14: algebraic)."""
    if n.size < 6:
        return "undecided"
    A = np.vstack([n, np.log(n), np.ones_like(n)]).T
    coef = np.linalg.lstsq(A, le, rcond=None)[0]
    res = le - A @ coef
    cov = float(np.sum(res * res)) / (n.size - 3) * np.linalg.inv(A.T @ A)
    (b, c), (sb, sc) = coef[:2], np.sqrt(np.diag(cov))[:2]
    geometric, algebraic = abs(b) > SIGMAS * sb, abs(c) > SIGMAS * sc
    if geometric and not algebraic:
        return "geometric"
    if algebraic and not geometric:
        return "algebraic"
    return "undecided"


def decay_fit(r, start: int, stop: int | None, block: int) -> dict:
    """Both laws fitted to the envelope of r on [start, stop) (module docstring): mu, mu_se
    (geometric), alpha, alpha_se (algebraic), law (``_law``: "geometric", "algebraic" or
    "undecided"; all NaN and "undecided" with fewer than 4 blocks or a zero block), period
    (``spectral_period`` of r on the window) and decay (last block over first)."""
    r = np.asarray(r, dtype=float)
    stop = r.size if stop is None else min(int(stop), r.size)
    n, e = _envelope(r, int(start), stop, int(block))
    if e.size < 4 or not np.all(e > 0):
        return dict(_NO_FIT)
    le = np.log(e)
    slope_g, se_g = _linfit(n, le)
    slope_a, se_a = _linfit(np.log(n), le)
    mu = math.exp(slope_g)
    return dict(
        mu=mu,
        mu_se=mu * se_g,
        alpha=-slope_a,
        alpha_se=se_a,
        law=_law(n, le),
        period=spectral_period(r[int(start) : stop]),
        decay=float(e[-1] / e[0]),
    )


def reference_growth(ref: dict, v: float) -> dict:
    """The growth of a reference that does not hold, from its own deviation
    d_n = interval_n v - 1 (seeded by the start's ~1e-5 numerical error): ``decay_fit`` on the
    window from the failure where |d| first exceeds GROWTH_START to where it first exceeds
    GROWTH_END (at least 40 failures back from there where the run allows; blocks of 5, or
    single failures on windows shorter than 20). ``mu`` is the growth per failure of |d|,
    ``period`` its period (2: alternation)."""
    t = np.sort(np.asarray(ref["fail_time"], dtype=float))
    d = np.diff(t) * float(v) - 1.0
    big = np.flatnonzero(np.abs(d) > GROWTH_START)
    a = int(big[0]) if big.size else 0
    end = np.flatnonzero(np.abs(d) > GROWTH_END)
    b = int(end[0]) + 1 if end.size else d.size
    if b - a < 30:
        a = max(0, b - 40)
    if b - a >= 20:
        return decay_fit(d, a, b, 5)
    return _short_growth(d[a:b])


def _short_growth(d) -> dict:
    """Growth over a few failures (a reference that arrests within ~10 failures: brittle 0.28
    breaks 4 bonds): the successive ratios q_n = d_{n+1}/d_n; mu = the geometric mean of |q|
    with its standard error, period 2 where the ratios are negative (alternation), else 1."""
    d = np.asarray(d, dtype=float)
    d = d[np.abs(d) > 0]
    if d.size < 3:
        return dict(_NO_FIT)
    q = d[1:] / d[:-1]
    lq = np.log(np.abs(q))
    mu = math.exp(float(np.mean(lq)))
    se = mu * float(np.std(lq, ddof=1)) / math.sqrt(lq.size) if lq.size > 1 else math.nan
    return dict(
        _NO_FIT,
        mu=mu,
        mu_se=se,
        law="geometric",
        period=2.0 if float(np.median(q)) < 0 else 1.0,
        decay=float(abs(d[-1] / d[0])),
    )


def classify(holds: bool, tail: dict) -> str:
    """The label (module docstring) from whether the reference holds and the tail's fit."""
    if not holds:
        return "unstable"
    mu, mu_se, alpha, alpha_se = tail["mu"], tail["mu_se"], tail["alpha"], tail["alpha_se"]
    if math.isfinite(mu) and mu - 1.0 > max(SIGMAS * mu_se, GROWTH_MIN):
        return "unstable"
    decays = (math.isfinite(alpha) and alpha - SIGMAS * alpha_se > STABLE_EXPONENT) or (
        math.isfinite(mu) and mu + SIGMAS * mu_se < STABLE_MULTIPLIER
    )
    return "stable" if decays else "marginal"


def linearity(r_full, r_half, tail_full: dict, tail_half: dict) -> dict:
    """delta against delta/2: ``deviation`` = max |r(delta) - r(delta/2)| / max |r(delta)|
    over the failures n >= 3 both runs compared (the fits' windows: the first intervals carry
    the start's discretisation error, which depends on the phase and does not scale with
    delta: IT tau = 10, v = 0.08, r_0 = 0.011 against 0.020, the differences from n = 10 on
    <= 2e-4 of max |r| = 0.06); ``multiplier_sigmas`` = |mu(delta) - mu(delta/2)| / SE;
    ``linear`` if deviation <= LINEAR_TOL and the multipliers agree within SIGMAS SE."""
    first = EARLY_WINDOW[0]
    m = min(np.size(r_full), np.size(r_half))
    if m <= first:
        return dict(deviation=math.nan, multiplier_sigmas=math.nan, linear=False)
    a, b = np.asarray(r_full[first:m]), np.asarray(r_half[first:m])
    top = float(np.max(np.abs(a)))
    dev = float(np.max(np.abs(a - b)) / top) if top > 0 else math.nan
    se = tail_full["mu_se"]
    sig = abs(tail_full["mu"] - tail_half["mu"]) / se if se > 0 else math.nan
    return dict(
        deviation=dev,
        multiplier_sigmas=sig,
        linear=bool(dev <= LINEAR_TOL and sig <= SIGMAS),
    )


def measure_state(
    runs: dict,
    v: float,
    *,
    n_failures: int = N_FAILURES,
    advance: float = ADVANCE,
    kick: float = KICK,
) -> dict:
    """Every number of one state from its runs (``state_tasks``' keys -> ``run_task``
    results; "reference" and "advance" at least): whether the reference holds, the response
    fits of each perturbation run (early and tail; NaN for one not run), the growth of a
    reference that does not hold, the linearity check and the label. The reported law,
    multiplier, exponent and period are the advance's tail fit where the reference holds, else
    the reference's own growth."""
    v = float(v)
    ref = runs["reference"]
    holds, n_ref, dev = reference_holds(ref, v, n_failures)
    deltas = {"advance": advance / v, "advance_half": 0.5 * advance / v, "kick": kick / v}
    out = dict(holds=holds, reference_failures=n_ref, reference_deviation=dev)
    fits, resp = {}, {}
    for name, delta in deltas.items():
        r = response(ref, runs[name], delta) if name in runs else np.zeros(0)
        resp[name] = r
        start, stop, block = TAIL_WINDOW
        fits[name] = decay_fit(r, start, stop, block)
        out[f"{name}_compared"] = int(r.size)
        out[f"{name}_first"] = float(r[0]) if r.size else math.nan
        if name == "advance":
            out["early"] = decay_fit(r, *EARLY_WINDOW)
    out["tail"] = fits["advance"]
    out["tail_half"] = fits["advance_half"]
    out["tail_kick"] = fits["kick"]
    out["growth"] = dict(_NO_FIT) if holds else reference_growth(ref, v)
    out["linearity"] = linearity(
        resp["advance"], resp["advance_half"], fits["advance"], fits["advance_half"]
    )
    out["label"] = classify(holds, fits["advance"])
    out["law_fit"] = fits["advance"] if holds else out["growth"]
    return out
