"""Independent physics for the tests: the exact Euler-Bernoulli frequency
equations and a tight ODE reference of the assumed-modes model.

Written separately from the FMU's C code and in a different formulation:
the classic cos/sin/cosh/sinh eigenfunctions, evaluated with mpmath at 50
significant digits (where cosh(beta L) would swamp double precision), and
roots bracketed on a fine grid, then polished with mpmath's findroot.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

import mpmath as mp
import numpy as np
from scipy.integrate import solve_ivp

mp.mp.dps = 50


@dataclass(frozen=True)
class Arm:
    """Physical parameters in SI units, defaults = the paper's Table 1."""

    L: float = 0.48
    d: float = 0.005
    rho_l: float = 0.45
    E: float = 7.0e10
    J_hub: float = 0.17
    m_tip: float = 0.1
    J_tip: float = 0.021
    zeta: float = 0.01
    b_hub: float = 0.0
    hub_coulomb: float = 0.0
    coulomb_speed: float = 0.01
    tau_max: float = 0.0

    @property
    def EI(self) -> float:
        return self.E * np.pi * self.d ** 4 / 64.0

    def fmu_parameters(self) -> dict[str, float]:
        return dict(self.__dict__)

    def with_(self, **changes: float) -> "Arm":
        return replace(self, **changes)


TABLE1 = Arm()
"""The paper's arm (Table 1, E = 70 GPa)."""

OTHER = Arm(L=0.9, d=0.008, rho_l=1.2, E=2.1e11, J_hub=0.05, m_tip=0.6, J_tip=0.004)
"""A second, quite different arm: longer steel link, light hub, heavy payload."""

HEAVY = Arm(L=0.3, d=0.002, rho_l=0.02, E=7e10, J_hub=5.0, m_tip=50.0, J_tip=2.0)
"""An extreme payload (2500 times the link's mass): very low first mode."""


def _tip_rows(arm: Arm, lam):
    """Rows of the tip conditions EI Y'' - J w^2 Y' = 0, EI Y''' + m w^2 Y = 0
    as coefficients of (cos, sin, cosh, sinh), divided by EI beta^2 / beta^3."""
    L = mp.mpf(arm.L)
    jt = mp.mpf(arm.J_tip) / (mp.mpf(arm.rho_l) * L ** 3)
    mt = mp.mpf(arm.m_tip) / (mp.mpf(arm.rho_l) * L)
    c, s, ch, sh = mp.cos(lam), mp.sin(lam), mp.cosh(lam), mp.sinh(lam)
    y = [c, s, ch, sh]
    y1 = [-s, c, sh, ch]
    y2 = [-c, -s, ch, sh]
    y3 = [s, -c, sh, ch]
    r_moment = [y2[k] - jt * lam ** 3 * y1[k] for k in range(4)]
    r_shear = [y3[k] + mt * lam * y[k] for k in range(4)]
    return r_moment, r_shear


def clamped_characteristic(arm: Arm, lam):
    """Determinant for the link clamped at the hub: Y(0) = Y'(0) = 0 leave
    Y = A (cos - cosh) + B (sin - sinh)."""
    rm, rs = _tip_rows(arm, lam)
    a = [rm[0] - rm[2], rm[1] - rm[3]]
    b = [rs[0] - rs[2], rs[1] - rs[3]]
    return (a[0] * b[1] - a[1] * b[0]) / mp.cosh(lam) ** 2


def free_characteristic(arm: Arm, lam):
    """Determinant for the hub free to turn: Y(0) = 0 and
    EI Y''(0) + J_hub w^2 Y'(0) = 0, in unknowns (A, B, D) with C = -A."""
    rm, rs = _tip_rows(arm, lam)
    jh = mp.mpf(arm.J_hub) / (mp.mpf(arm.rho_l) * mp.mpf(arm.L) ** 3)
    hub = [-2, jh * lam ** 3, jh * lam ** 3]  # (A, B, D) after dividing by EI beta^2
    m = mp.matrix([hub,
                   [rm[0] - rm[2], rm[1], rm[3]],
                   [rs[0] - rs[2], rs[1], rs[3]]])
    return mp.det(m) / mp.cosh(lam) ** 2


def _roots(f, count: int, start: float = 1e-4) -> list:
    """First ``count`` roots of f, scanning up from ``start`` in steps of
    1 % (at most 0.02)."""
    roots, lo = [], mp.mpf(start)
    flo = f(lo)
    while len(roots) < count:
        hi = lo + min(mp.mpf("0.02"), lo / 100)
        fhi = f(hi)
        if mp.sign(flo) != mp.sign(fhi):
            roots.append(mp.findroot(f, (lo, hi), solver="anderson"))
        lo, flo = hi, fhi
    return roots


def _to_hz(arm: Arm, lam) -> float:
    beta = lam / mp.mpf(arm.L)
    return float(beta ** 2 * mp.sqrt(mp.mpf(arm.EI) / mp.mpf(arm.rho_l)) / (2 * mp.pi))


@lru_cache(maxsize=None)
def _clamped_roots(arm: Arm, count: int) -> tuple:
    return tuple(_roots(lambda x: clamped_characteristic(arm, x), count))


def clamped_frequencies(arm: Arm, count: int) -> np.ndarray:
    """Exact natural frequencies (Hz) of the link clamped at the hub."""
    return np.array([_to_hz(arm, r) for r in _clamped_roots(arm, count)])


@lru_cache(maxsize=None)
def free_frequencies(arm: Arm, count: int) -> np.ndarray:
    """Exact non-zero natural frequencies (Hz) of hub + link + payload."""
    return np.array([_to_hz(arm, r) for r in _roots(lambda x: free_characteristic(arm, x), count)])


class ModalReference:
    """The assumed-modes model of the design notes, built from the exact
    clamped eigenfunctions (mpmath), integrated with solve_ivp.

    Parameters
    ----------
    arm : Arm
    n_modes : int
    """

    def __init__(self, arm: Arm, n_modes: int):
        self.arm = arm
        L = mp.mpf(arm.L)
        lams = _clamped_roots(arm, n_modes)
        xg, wg = np.polynomial.legendre.leggauss(160)
        nodes = (xg + 1) * arm.L / 2
        weights = wg * arm.L / 2
        phis, tips, slopes, omegas = [], [], [], []
        for lam in lams:
            beta = lam / L
            rm, rs = _tip_rows(arm, lam)
            # (A, B) in the null space of the 2x2 tip system
            a_coef, b_coef = rm[1] - rm[3], -(rm[0] - rm[2])
            if abs(a_coef) + abs(b_coef) < mp.mpf(10) ** -30:
                a_coef, b_coef = rs[1] - rs[3], -(rs[0] - rs[2])

            def shape(x, k=0, a=a_coef, b=b_coef, beta=beta):
                u = beta * mp.mpf(x)
                vals = [[mp.cos(u) - mp.cosh(u), mp.sin(u) - mp.sinh(u)],
                        [-mp.sin(u) - mp.sinh(u), mp.cos(u) - mp.cosh(u)]][k]
                return (a * vals[0] + b * vals[1]) * beta ** k

            values = np.array([float(shape(x)) for x in nodes])
            tip, slope = float(shape(arm.L)), float(shape(arm.L, 1))
            mass = np.sum(weights * arm.rho_l * values ** 2) + arm.m_tip * tip ** 2 + arm.J_tip * slope ** 2
            s = 1.0 / np.sqrt(mass)
            phis.append(values * s)
            tips.append(tip * s)
            slopes.append(slope * s)
            omegas.append(float(beta ** 2 * mp.sqrt(mp.mpf(arm.EI) / mp.mpf(arm.rho_l))))
        phis = np.array(phis)
        self.phi_tip = np.array(tips)
        self.omega = np.array(omegas)
        n = n_modes
        c = phis @ (weights * arm.rho_l * nodes) + arm.m_tip * arm.L * self.phi_tip + arm.J_tip * np.array(slopes)
        jt = arm.J_hub + arm.rho_l * arm.L ** 3 / 3 + arm.m_tip * arm.L ** 2 + arm.J_tip
        M = np.eye(n + 1)
        M[0, 0] = jt
        M[0, 1:] = M[1:, 0] = c
        M[1:, 1:] = (phis * weights * arm.rho_l) @ phis.T + arm.m_tip * np.outer(self.phi_tip, self.phi_tip) \
            + arm.J_tip * np.outer(slopes, slopes)
        K = np.diag(np.r_[0.0, self.omega ** 2])
        D = np.diag(np.r_[arm.b_hub, 2 * arm.zeta * self.omega])
        Minv = np.linalg.inv(M)
        self.A = np.block([[np.zeros((n + 1, n + 1)), np.eye(n + 1)], [-Minv @ K, -Minv @ D]])
        self.B = np.r_[np.zeros(n + 1), Minv[:, 0]]
        self.n = n

    def outputs(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """Output signals from states (columns of z are samples)."""
        theta, q, dtheta = z[0], z[1:self.n + 1], z[self.n + 1]
        w = self.phi_tip @ q
        return {"tip_angle": theta + w / self.arm.L, "hub_angle": theta,
                "hub_speed": dtheta, "tip_deflection": w}

    def hub_torque(self, torque: float, hub_speed: float) -> float:
        """What acts on the hub: the motor's torque, saturated at +-tau_max
        when tau_max > 0, less the smooth Coulomb friction
        hub_coulomb tanh(hub_speed / coulomb_speed)."""
        arm = self.arm
        applied = min(max(torque, -arm.tau_max), arm.tau_max) if arm.tau_max > 0 else torque
        return applied - arm.hub_coulomb * np.tanh(hub_speed / arm.coulomb_speed)

    def simulate(self, times: np.ndarray, torque: np.ndarray) -> dict[str, np.ndarray]:
        """Outputs at ``times`` with ``torque[k]`` held on [times[k], times[k+1])."""
        z = np.zeros(2 * (self.n + 1))
        states = [z]
        for k in range(len(times) - 1):
            sol = solve_ivp(lambda t, x: self.A @ x + self.B * self.hub_torque(torque[k], x[self.n + 1]),
                            (times[k], times[k + 1]), z, method="DOP853", rtol=1e-12, atol=1e-15)
            z = sol.y[:, -1]
            states.append(z)
        return self.outputs(np.array(states).T)
