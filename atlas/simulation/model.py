"""The lattice model of one run: a lattice's time-domain model (``atlas.lattices.time_domain``)
laid out on N sites, with its loads, absorbing layers and bond states (NumPy arrays (R, N)).

Equation of motion of row r at site i (k = M = 1 of the reference row, spacing 1)::

    m_r x_(r,i)'' = diag_(r,i) x_(r,i) + sum_d k_(r,d) (x_(r,i-d) + x_(r,i+d))
                    + sum_r' k_(r,r') x_(r',i) + [two-row bond] kappa b_i x_(other row, i)
                    + loads - dashpots,

diag collecting every spring and intact bond acting on the mass. Slepyan's chain (one row,
springs (1, 1), substrate bonds 1) gives bit for bit the runs of the original simulator. The left
end is free (a mass has no spring to the missing masses on its left), the right end is tied to a
fixed wall (x_(r,N) = x_(r,N+1) = ... = 0). The bond elongation w_i = x_(a,i) - x_(b,i) (x_a for
the substrate bond) is what the criteria read.

Loads (F/(k u_s); units u_s), per row r with the force F_r = F w_r of the model's row weights
(or the run's own per-row forces):

- ``remote_point_force``: constant force F_r at site ``load_site``; a dashpot of impedance
  Z_r = sqrt(K_r m_r) (the row's long-wave impedance, K_r = sum_d d^2 k_(r,d)) at site 0
  absorbs the half of the load wave that runs left.
- ``far_field_tension``: force F_r at the free left end; ``matched`` adds the dashpot Z_r and
  raises the force with the crack speed (F_r (1 + v), the steady far-field velocity).
- ``incident_wave``: dashpot end fed by a step wave of strain a_r = F_r: the end mass gets
  2 K_r a_r - Z_r x', exactly what a semi-infinite string carrying the incoming long wave exerts.

Absorbing layers: a graded Kelvin-Voigt layer (dashpots between neighbouring masses of a row; they
do not act on a uniform motion or strain, so the load is not disturbed) at the left end against
the waves radiated behind the tip; graded dashpots to the ground at the right end, where the
lattice is at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atlas.simulation.settings import SimulationSettings

__all__ = ["LatticeModel", "static_initial_state"]


def _diagonal(model, r: int, intact: np.ndarray) -> np.ndarray:
    """The coefficient of x_(r,i) in its own force: -(springs along the row, the couplings and
    the intact bond), the springs to missing masses left of site d removed (free end). For
    Slepyan's chain the operations of the original simulator, in its order."""
    a, b, kappa = model.bond
    bonded = r == a or r == b
    springs = model.springs[r]
    (d1, k1), rest = springs[0], springs[1:]
    if bonded:
        diag = -(2.0 * k1 + (intact.astype(float) if kappa == 1.0 else kappa * intact))
    else:
        diag = np.full(intact.size, -2.0 * k1)
    diag[:d1] += k1  # no mass d1 to the left of the first d1 sites
    for d, k in rest:
        diag -= 2.0 * k
        diag[:d] += k
    for p, q, k in model.couplings:
        if r in (p, q):
            diag -= k
    return diag


@dataclass(eq=False)
class LatticeModel:
    """Arrays of one run (module docstring): coefficients, bond states, load; ``forces``,
    ``substep``, ``break_bond``. ``bond_b`` is None for the substrate bond."""

    diag: np.ndarray  # (R, N)
    springs: tuple  # per row: ((offset, stiffness), ...)
    couplings: tuple  # ((row, row, stiffness), ...)
    bond_a: int
    bond_b: int | None
    kappa: float
    bondk: np.ndarray  # (N,) kappa b_i: the two-row bond's coupling (unused for the substrate)
    intact: np.ndarray  # (N,) bool bond states
    inv_mass: np.ndarray  # (R,)
    ground_index: np.ndarray  # sites with an (implicit) dashpot to the ground
    ground_coef: np.ndarray  # (R, G): dashpot coefficients over the row's mass
    kv: np.ndarray  # Kelvin-Voigt dashpot between sites j, j+1 of every row for j < len(kv)
    load_site: int
    load_force: np.ndarray  # (R,): mutable, the matched tension end adapts it
    matched: bool
    base_force: np.ndarray  # (R,)
    wave_speed: float  # the fastest row's long-wave speed

    @property
    def rows(self) -> int:
        return self.diag.shape[0]

    @classmethod
    def from_settings(cls, s: SimulationSettings) -> LatticeModel:
        m = s.model
        N, n0, R = s.n_masses, s.n0, m.rows
        intact = np.zeros(N, dtype=bool)
        intact[n0:] = True
        diag = np.array([_diagonal(m, r, intact) for r in range(R)])
        a, b, kappa = m.bond
        masses = np.array(m.masses)
        forces = np.array(m.row_forces(s.load, s.force), dtype=float)
        matched = s.load == "far_field_tension" and s.tension_end == "matched"
        ground = {}
        impedance = np.array([m.impedance(r) for r in range(R)])
        if s.load == "remote_point_force":
            site, value = s.load_site, forces
            ground[0] = impedance
        elif s.load == "far_field_tension":
            site, value = 0, forces
            if matched:
                ground[0] = impedance
        else:
            stiffness = np.array([m.stiffness(r) for r in range(R)])
            site, value = 0, 2.0 * forces * stiffness
            ground[0] = impedance
        if s.right_layer > 0:
            x = (np.arange(N - s.right_layer, N) - (N - s.right_layer) + 1) / s.right_layer
            for i, c in zip(
                range(N - s.right_layer, N), s.right_layer_strength * x**2, strict=True
            ):
                ground[i] = ground.get(i, 0.0) + float(c)
        g_idx = np.array(sorted(ground), dtype=np.int64)
        g_c = np.empty((R, g_idx.size))
        for j, i in enumerate(g_idx):
            g_c[:, j] = np.broadcast_to(ground[int(i)], (R,)) / masses
        L = int(s.left_layer)
        kv = s.left_layer_strength * ((L - np.arange(L)) / L) ** 2 if L > 0 else np.zeros(0)
        return cls(
            diag=diag,
            springs=m.springs,
            couplings=m.couplings,
            bond_a=a,
            bond_b=b,
            kappa=float(kappa),
            bondk=np.where(intact, float(kappa), 0.0) if b is not None else np.zeros(N),
            intact=intact,
            inv_mass=1.0 / masses,
            ground_index=g_idx,
            ground_coef=g_c,
            kv=np.asarray(kv, dtype=float),
            load_site=int(site),
            load_force=np.array(value, dtype=float),
            matched=matched,
            base_force=forces,
            wave_speed=float(m.max_wave_speed),
        )

    # ---- the bond elongation the criteria read ----------------------------------------------
    def elongation(self, u, out=None):
        """w = x_a - x_b (the substrate bond: x_a itself, a view)."""
        if self.bond_b is None:
            return u[self.bond_a]
        return np.subtract(u[self.bond_a], u[self.bond_b], out=out)

    # ---- the equations of motion ------------------------------------------------------------
    def forces(self, u, vh, out):
        """Spring, bond, load and Kelvin-Voigt accelerations (vh: the half-step velocities)."""
        for r in range(self.rows):
            o = out[r]
            np.multiply(self.diag[r], u[r], out=o)
            for d, k in self.springs[r]:
                if k == 1.0:
                    o[d:] += u[r, :-d]
                    o[:-d] += u[r, d:]
                else:
                    o[d:] += k * u[r, :-d]
                    o[:-d] += k * u[r, d:]
        for p, q, k in self.couplings:
            out[p] += k * u[q]
            out[q] += k * u[p]
        if self.bond_b is not None:
            out[self.bond_a] += self.bondk * u[self.bond_b]
            out[self.bond_b] += self.bondk * u[self.bond_a]
        out[:, self.load_site] += self.load_force
        L = self.kv.size
        if L:
            fk = self.kv * (vh[:, 1 : L + 1] - vh[:, :L])  # relative velocity across dashpot j
            out[:, :L] += fk
            out[:, 1 : L + 1] -= fk
        for r in range(self.rows):
            if self.inv_mass[r] != 1.0:
                out[r] *= self.inv_mass[r]
        return out

    def initial_acceleration(self, u, v):
        a = np.empty(u.shape)
        self.forces(u, v, a)
        g = self.ground_index
        a[:, g] -= self.ground_coef * v[:, g]
        return a

    def substep(self, u, v, a, tmp, h):
        """One velocity-Verlet (kick-drift-kick) step of length h; ground dashpots implicit."""
        hh = 0.5 * h
        np.multiply(a, hh, out=tmp)
        v += tmp  # v -> v_{n+1/2}
        np.multiply(v, h, out=tmp)
        u += tmp
        self.forces(u, v, a)
        np.multiply(a, hh, out=tmp)
        v += tmp
        # implicit ground dashpots: v_new (1 + hh c) = v_half + hh f
        g = self.ground_index
        vg = v[:, g] / (1.0 + hh * self.ground_coef)
        v[:, g] = vg
        a[:, g] -= self.ground_coef * vg

    def break_bond(self, i, u, a):
        """Bond i fails: its stiffness leaves the diagonal (and the coupling), and its force
        leaves the acceleration computed at this instant."""
        self.intact[i] = False
        ra, rb, kappa = self.bond_a, self.bond_b, self.kappa
        self.diag[ra, i] += kappa
        if rb is None:
            a[ra, i] += kappa * u[ra, i] * self.inv_mass[ra]
            return
        w = u[ra, i] - u[rb, i]
        self.diag[rb, i] += kappa
        self.bondk[i] = 0.0
        a[ra, i] += kappa * w * self.inv_mass[ra]
        a[rb, i] -= kappa * w * self.inv_mass[rb]

    def restore_bond(self, i):
        self.intact[i] = True
        self.diag[self.bond_a, i] -= self.kappa
        if self.bond_b is not None:
            self.diag[self.bond_b, i] -= self.kappa
            self.bondk[i] = self.kappa


def static_initial_state(n_masses: int, n0: int, force: float) -> np.ndarray:
    """Static equilibrium of Slepyan's pre-cracked chain under a force at its free left end.

    Solves (2 + b_i) u_i - u_{i-1} - u_{i+1} = F delta_{i0}, free left end (mass 0 has one
    neighbour), fixed beyond the right end. The tip displacement is F/((1 + sqrt 5)/2) for a
    long chain (the static lattice-trapping value).
    """
    from scipy.linalg import solve_banded

    b = np.zeros(n_masses)
    b[n0:] = 1.0
    diag = 2.0 + b
    diag[0] -= 1.0  # free end
    ab = np.zeros((3, n_masses))
    ab[0, 1:] = -1.0
    ab[1] = diag
    ab[2, :-1] = -1.0
    rhs = np.zeros(n_masses)
    rhs[0] = force
    return solve_banded((1, 1), ab, rhs)
