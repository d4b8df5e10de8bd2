"""The time-domain model of a lattice: what the simulator integrates (``atlas.simulation``).

A lattice is R rows of masses per site (a column); site i = 0..N-1 runs along the crack line.
Row r has masses m_r, springs to the masses of the same row at offsets d (stiffness k_(r,d)), and
intact springs to other rows of the same column (stiffness k_(r,r')). Each site has one
breakable bond: between row a and row b of the column, or between row a and the rigid
substrate (b = None), stiffness kappa. The equations of motion (k = M = spacing = 1 for the
reference row)::

    m_r x_(r,i)'' = sum_d k_(r,d) (x_(r,i+d) + x_(r,i-d) - 2 x_(r,i))
                    + sum_r' k_(r,r') (x_(r',i) - x_(r,i))
                    - [r = a] kappa b_i w_i + [r = b] kappa b_i w_i + loads,

with w_i = x_(a,i) - x_(b,i) (x_(b,i) = 0 for the substrate) the bond elongation that every
criterion reads, and b_i = 1 while bond i is intact. Examples: chain(gamma, beta) is one row
with springs at offsets 1 (k = 1) and 2 (gamma) and substrate bonds beta; the strip of N rows
is N unit rows coupled by unit springs between neighbouring rows, row 0 bonded to the symmetry
line (beta); the dissimilar double chain is two rows (m_1 = k_1 = 1; m_2, k_2) joined by bonds
kappa.

A lattice of the protocol (``atlas.lattices.base.Lattice``) gets its model from the equations it
declares (``Lattice.system``, an ``EquationSystem``): ``from_equation_system`` reads the row
masses, the springs along each row (a spring from a component to itself at an offset), the
springs within a column (between two components at offset 0) and the bond vector (w = u_a or
w = u_a - u_b). A lattice whose equations are outside that (springs between rows at an offset,
ground springs, another bond vector) overrides ``time_domain_model()``.

Each load case applies the run's force F to the rows with a weight per row (``load_rows``): the
point force F w_r at one site of each row, the far-field tension F w_r at the free end, the
incident step wave of strain F w_r on each row (a row takes the force 2 K_r a - Z_r x' at its
end, K_r = sum_d d^2 k_(r,d) its long-wave stiffness, Z_r = sqrt(K_r m_r) its impedance). A
lattice whose loads depend on more than a weight (the double chain's balanced forces depend on
the speed: its ``load_components``) gives no weights: the run then names one force per row.
Otherwise the point force and the tension are shared as a uniform strain shares them, row r
taking K_r/sum K (a chain: all of it; the strip of N equal rows: F/N), and the incident wave
carries the strain F in every row.

Units: lattice spacing 1, k = M = 1 of the reference row, v_c = 1; displacements in u_s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = ["LOAD_CASES", "TimeDomainModel", "from_equation_system", "single_row"]

#: the load cases a time-domain model applies (the simulator's ``load``)
LOAD_CASES = ("remote_point_force", "far_field_tension", "incident_wave")


def _positive(name, x) -> float:
    try:
        val = float(x)
    except (TypeError, ValueError):
        val = math.nan
    if not (math.isfinite(val) and val > 0):
        raise ValueError(f"{name}={x!r} out of range: valid (0, inf)")
    return val


@dataclass(frozen=True)
class TimeDomainModel:
    """R rows of masses per site, their springs, the breakable bond and the loads (module
    docstring). ``label`` names the lattice in the run's settings."""

    masses: tuple[float, ...]
    #: per row: ((offset d >= 1, stiffness k_(r,d)), ...)
    springs: tuple[tuple[tuple[int, float], ...], ...]
    #: the breakable bond: (row a, row b or None for the substrate, stiffness kappa)
    bond: tuple[int, int | None, float]
    #: intact springs within a column: ((row r, row r', stiffness), ...), each pair once
    couplings: tuple[tuple[int, int, float], ...] = ()
    #: per load case the weight of the run's force on each row (None: one force per row needed)
    load_rows: Mapping[str, tuple[float, ...] | None] = field(default_factory=dict)
    label: str = "lattice"

    def __post_init__(self):
        masses = tuple(_positive(f"masses[{r}]", m) for r, m in enumerate(self.masses))
        if not masses:
            raise ValueError("masses must name at least one row")
        R = len(masses)
        if len(self.springs) != R:
            raise ValueError(f"springs must give one tuple per row ({R}), got {len(self.springs)}")
        springs = []
        for r, row in enumerate(self.springs):
            out = []
            for d, k in row:
                if not (float(d).is_integer() and d >= 1):
                    raise ValueError(f"springs[{r}]: offset {d!r} must be an integer >= 1")
                kk = float(k)
                if not math.isfinite(kk):
                    raise ValueError(f"springs[{r}]: stiffness {k!r} must be finite")
                out.append((int(d), kk))
            springs.append(tuple(out))
        a, b, kappa = self.bond
        if not (0 <= int(a) < R) or (b is not None and not (0 <= int(b) < R and b != a)):
            raise ValueError(f"bond rows ({a}, {b}) out of range: valid rows 0..{R - 1}, a != b")
        couplings = []
        for r, s, k in self.couplings:
            if not (0 <= r < R and 0 <= s < R and r != s):
                raise ValueError(f"coupling rows ({r}, {s}) out of range: valid 0..{R - 1}")
            couplings.append((int(r), int(s), _positive("coupling stiffness", k)))
        load_rows = {}
        for load, w in dict(self.load_rows).items():
            if load not in LOAD_CASES:
                raise ValueError(f"load_rows: unknown load {load!r}; valid {LOAD_CASES}")
            if w is not None:
                w = tuple(float(x) for x in w)
                if len(w) != R:
                    raise ValueError(f"load_rows[{load!r}] must give {R} weights")
            load_rows[load] = w
        object.__setattr__(self, "masses", masses)
        object.__setattr__(self, "springs", tuple(springs))
        object.__setattr__(
            self, "bond", (int(a), None if b is None else int(b), _positive("bond", kappa))
        )
        object.__setattr__(self, "couplings", tuple(couplings))
        object.__setattr__(self, "load_rows", load_rows)

    @property
    def rows(self) -> int:
        return len(self.masses)

    @property
    def reach(self) -> int:
        """The longest spring offset (how far a disturbance moves per force evaluation)."""
        return max((d for row in self.springs for d, _ in row), default=1)

    def stiffness(self, r: int) -> float:
        """Long-wave stiffness of row r along the crack line, K_r = sum_d d^2 k_(r,d)."""
        return sum(d * d * k for d, k in self.springs[r])

    def wave_speed(self, r: int) -> float:
        """Long-wave speed of row r detached, sqrt(K_r/m_r)."""
        return math.sqrt(self.stiffness(r) / self.masses[r])

    def impedance(self, r: int) -> float:
        """Long-wave impedance of row r, sqrt(K_r m_r) (the absorbing end's dashpot)."""
        return math.sqrt(self.stiffness(r) * self.masses[r])

    @property
    def max_wave_speed(self) -> float:
        """The fastest row's long-wave speed: how soon a load front or an echo can arrive."""
        return max(self.wave_speed(r) for r in range(self.rows))

    def row_forces(self, load: str, force) -> tuple[float, ...]:
        """The force (point force, tension) or strain (incident wave) on each row for the run's
        ``force``: a number (times the load's row weights) or one value per row."""
        try:
            values = [float(x) for x in force]
        except TypeError:
            weights = self.load_rows.get(load, (1.0,) + (0.0,) * (self.rows - 1))
            if weights is None:
                raise ValueError(
                    f"force: {self.label} needs one force per row ({self.rows}) for load={load!r}"
                ) from None
            return tuple(float(force) * w for w in weights)
        if len(values) != self.rows:
            raise ValueError(f"force must give {self.rows} values (one per row), got {values}")
        return tuple(values)


def single_row(stencil, substrate: float, label: str) -> TimeDomainModel:
    """One row of unit masses with springs ``stencil`` ((offset, stiffness), ...) and substrate
    bonds of stiffness ``substrate``: the chain family. Every load acts on the one row."""
    ones = {load: (1.0,) for load in LOAD_CASES}
    return TimeDomainModel(
        masses=(1.0,),
        springs=(tuple(stencil),),
        bond=(0, None, substrate),
        load_rows=ones,
        label=label,
    )


def _bond_rows(bond) -> tuple[int, int | None]:
    """(a, b) of a bond vector e (w = sum e_r u_r): e = unit vector at a (w = u_a, a bond to the
    substrate: b = None), or +1 at a and -1 at b (w = u_a - u_b)."""
    nz = [(r, float(e)) for r, e in enumerate(bond) if e]
    if len(nz) == 1 and nz[0][1] == 1.0:
        return nz[0][0], None
    if len(nz) == 2 and sorted(e for _, e in nz) == [-1.0, 1.0]:
        a = next(r for r, e in nz if e == 1.0)
        b = next(r for r, e in nz if e == -1.0)
        return a, b
    raise ValueError(
        f"bond vector {tuple(bond)}: the time-domain model takes w = u_a (a bond to the "
        "substrate) or w = u_a - u_b; override time_domain_model() for another"
    )


def from_equation_system(system, *, label: str, several_forces: bool = False) -> TimeDomainModel:
    """The time-domain model of the equations ``system`` (an ``atlas.lattices.base.EquationSystem``:
    masses, springs (a, b, offset, stiffness), bond vector and bond stiffness, ground springs)
    of the lattice ``label``. ``several_forces``: the lattice's loads are one force per row (no
    weights, module docstring). ValueError for equations the model does not cover (module
    docstring)."""
    R = len(system.masses)
    along: list[dict[int, float]] = [{} for _ in range(R)]
    couplings: dict[tuple[int, int], float] = {}
    for s in system.springs:
        if s.a == s.b:
            if s.offset == 0:
                continue  # a spring from a mass to itself carries no force
            d = abs(int(s.offset))
            along[s.a][d] = along[s.a].get(d, 0.0) + float(s.stiffness)
        elif s.offset == 0:
            key = (min(s.a, s.b), max(s.a, s.b))
            couplings[key] = couplings.get(key, 0.0) + float(s.stiffness)
        else:
            raise ValueError(
                f"{label}: a spring between rows {s.a} and {s.b} at offset {s.offset} is outside "
                "the time-domain model (springs along a row, or within a column); override "
                "time_domain_model()"
            )
    if any(system.ground or ()):
        raise ValueError(
            f"{label}: ground springs are outside the time-domain model; override "
            "time_domain_model()"
        )
    springs = tuple(tuple(sorted(row.items())) for row in along)
    a, b = _bond_rows(system.bond)
    if several_forces:
        load_rows = {load: None for load in LOAD_CASES}
    else:
        K = [sum(d * d * k for d, k in row) for row in springs]
        total = sum(K)
        share = tuple(k / total for k in K) if R > 1 else (1.0,)
        load_rows = {
            "remote_point_force": share,
            "far_field_tension": share,
            "incident_wave": (1.0,) * R,
        }
    return TimeDomainModel(
        masses=tuple(float(m) for m in system.masses),
        springs=springs,
        bond=(a, b, float(system.bond_stiffness)),
        couplings=tuple((r, q, k) for (r, q), k in sorted(couplings.items())),
        load_rows=load_rows,
        label=label,
    )
