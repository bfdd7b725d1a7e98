"""An oracle for the Ge 2000 adaptation law (42) that does not use the model's Lyapunov function.

V = ½ rᵀ M_L r + ½ P̃ᵀ Γ⁻¹ P̃ (43) is built here from the arm written with its masses and
inertias (section 4 data, textbook two-link arm, the object as a point mass M2 moving with
the third row of L), not from ``coop_control.lyapunov``; dV/dt is formed analytically
(ṙ = q̈_r - q̈ from the constrained plant, Ṁ_L by a central difference along q̇) and must
equal -rᵀKr (47) for random states, desired motions, estimates and force integrals. The
force term of (34) drops out by property 1 (Lᵀ J^{1T} n_c = 0), so λ_d and z are random too.
"""
import math

import numpy as np
import pytest

from armcosim.models import coop
from armcosim.models.coop import CoopGeometry, CoopInertia
from armcosim.models.coop_control import PAPER_GAINS, CoopGains, adaptation_rate, adaptive_control

pytestmark = pytest.mark.unit
GEOM = CoopGeometry()


def _M_L(q):
    """Lᵀ blkdiag(M_arm, M2) L with M_arm from the masses (not from P)."""
    m1, m2, I1, I2, l1, l2, M2, _ = CoopInertia()
    d1 = GEOM.d1
    c2 = math.cos(q[1])
    M11 = I1 + m1 * l1 ** 2 + I2 + m2 * (d1 ** 2 + l2 ** 2 + 2 * d1 * l2 * c2)
    M12 = I2 + m2 * (l2 ** 2 + d1 * l2 * c2)
    M22 = I2 + m2 * l2 ** 2
    M = np.array([[M11, M12, 0.0], [M12, M22, 0.0], [0.0, 0.0, M2]])
    L = coop.L_matrix(q, GEOM)
    return L.T @ M @ L


@pytest.mark.parametrize("gamma", [PAPER_GAINS.Gamma, (3.0, 7.0, 15.0, 1.0, 40.0, 2.0, 9.0)])
def test_dV_dt_is_minus_rT_K_r_with_an_independent_V(gamma):
    gains = CoopGains(Gamma=tuple(gamma))
    P = coop.physical_P()            # the parameters that the textbook arm above has
    rng = np.random.default_rng(21)
    for _ in range(40):
        q = np.array([rng.uniform(0.5, 2.0), rng.uniform(0.2, 2.5)])
        qd = rng.normal(size=2)
        qd_d, q_d = qd + rng.normal(scale=0.3, size=2), q + rng.normal(scale=0.05, size=2)
        qdd_d = rng.normal(size=2)
        P_hat = P + rng.normal(scale=0.1, size=7)
        ctl = adaptive_control(q, qd, q_d, qd_d, qdd_d, P_hat, rng.normal(), lambda_d=rng.uniform(0, 5),
                               gains=gains, geometry=GEOM)
        a1, a2, _ = coop.constrained_dynamics(q, qd, ctl.tau, P, GEOM)
        r = ctl.r
        rdot = ctl.qddr - np.array([a1, a2])
        h = 1e-6
        MLdot = (_M_L(q + h * qd) - _M_L(q - h * qd)) / (2 * h)
        Pt = P - P_hat
        Pt_dot = -adaptation_rate(ctl.Psi_r, ctl.L, r, gains)
        Vdot = r @ _M_L(q) @ rdot + 0.5 * r @ MLdot @ r + Pt @ (Pt_dot / np.array(gamma))
        expected = -(np.array(gains.K) * r) @ r
        # central difference O(h²) on O(1) entries plus rounding 1e-16/h: 1e-8 absolute
        assert Vdot == pytest.approx(expected, abs=1e-8, rel=1e-7)
        # the cross term that (42) cancels is not trivially small here
        assert abs(Pt @ (Pt_dot / np.array(gamma))) > 1e-4
