"""Ellipse (eq. 36), inverse kinematics (section 4.1) and gain design (eqs. 19-30)."""
import math

import numpy as np
import pytest

from armcosim.models import gains, kinematics as K

pytestmark = pytest.mark.unit
PAPER = dict(y0=0.5, z0=0.5, a=0.5, b=0.23, theta=math.pi / 4, omega=0.5)


@pytest.mark.parametrize("elbow", [1, -1])
def test_inverse_kinematics_round_trip(elbow):
    # FK(IK(p)) = p to 1e-12 m over a grid of reachable points, both branches
    for r in np.linspace(0.05, 1.95, 9):
        for ang in np.linspace(-3, 3, 13):
            y, z = r * math.cos(ang), r * math.sin(ang)
            q = K.inverse_kinematics(y, z, 1.0, 1.0, elbow)
            assert np.allclose(K.forward_kinematics(*q, 1.0, 1.0), (y, z), atol=1e-12)
            assert (q[1] >= 0) == (elbow > 0) or abs(q[1]) < 1e-12


def test_paper_ik_formula_branch():
    # elbow=+1 is the paper's printed formula: phi1 = atan(z/y) - chi, phi2 = acos(...)
    y, z = 0.8, 0.6
    l1 = l2 = 1.0
    chi = math.acos((y * y + z * z + l1 ** 2 - l2 ** 2) / (2 * l1 * math.hypot(y, z)))
    phi2 = math.acos((y * y + z * z - l1 ** 2 - l2 ** 2) / (2 * l1 * l2))
    assert K.inverse_kinematics(y, z, l1, l2, 1) == pytest.approx((math.atan(z / y) - chi, phi2), abs=1e-14)


@pytest.mark.parametrize("elbow", [1, -1])
def test_joint_rates_and_accelerations_are_exact(elbow):
    # against central differences of the IK of the ellipse in time, h = 1e-4 s:
    # truncation O(h^2) ~1e-8, rounding ~1e-16/h^2 = 1e-8 for the second derivative → 1e-6
    h = 1e-4
    for t in np.linspace(0, 4 * math.pi, 17):
        q = K.ellipse_joint_trajectory(t, **PAPER, l1=1.0, l2=1.0, elbow=elbow)
        qm = K.ellipse_joint_trajectory(t - h, **PAPER, l1=1.0, l2=1.0, elbow=elbow)
        qp = K.ellipse_joint_trajectory(t + h, **PAPER, l1=1.0, l2=1.0, elbow=elbow)
        for j in range(2):
            assert q[2 + j] == pytest.approx((qp[j] - qm[j]) / (2 * h), abs=1e-7)
            assert q[4 + j] == pytest.approx((qp[j] - 2 * q[j] + qm[j]) / h ** 2, abs=1e-5)
        assert np.allclose(K.forward_kinematics(q[0], q[1], 1, 1), q[6:8], atol=1e-12)


def test_ellipse_matches_eq_36():
    t = 1.234
    y1, z1 = 0.5 * math.cos(0.5 * t), 0.23 * math.sin(0.5 * t)
    y = 0.5 + y1 * math.cos(math.pi / 4) - z1 * math.sin(math.pi / 4)
    z = 0.5 + y1 * math.sin(math.pi / 4) + z1 * math.cos(math.pi / 4)
    assert K.ellipse(t, **PAPER)[:2] == pytest.approx((y, z), abs=1e-15)


def test_paper_ellipse_is_reachable_and_a_large_one_is_not():
    K.check_ellipse_reachable(0.5, 0.5, 0.5, 0.23, math.pi / 4, 1.0, 1.0)
    with pytest.raises(K.ModelDomainError) as info:
        K.check_ellipse_reachable(0.5, 0.5, 2.0, 0.23, math.pi / 4, 1.0, 1.0, omega=0.5)
    msg = str(info.value)
    assert "leaves the workspace at t = " in msg and "reach [0, 2] m" in msg and "(y, z)" in msg


KP, KV = 225.0, 30.0


def test_psi_eq_29_equalises_r():
    psi = gains.default_psi(KP, KV)
    assert psi == pytest.approx(30 / 226, rel=1e-15)
    R = gains.r_matrix((KP, KP), (KV, KV), (psi, psi))
    # eq. (28): r11 = r22 = 2 kp psi = 2 (kv - psi)
    assert R[0, 0] == pytest.approx(R[1, 1], rel=1e-14)
    assert np.all(np.diag(R) > 0)


@pytest.mark.parametrize("kp,kv,psi", [(225, 30, None), (100, 12, 3.0), (50, 5, 0.5)])
def test_omega_satisfies_eq_19_and_21(kp, kv, psi):
    psi = gains.default_psi(kp, kv) if psi is None else psi
    k = ((kp, kp * 0.8), (kv, kv * 1.1), (psi, psi))
    A, B, C = gains.error_system(*k)
    Om = gains.omega_matrix(*k)
    R = gains.r_matrix(*k)
    assert np.allclose(Om @ B, C.T, atol=1e-14)                       # eq. (19)
    assert np.allclose(A.T @ Om + Om @ A, -R, atol=1e-12 * kp)        # eq. (21) with (26)
    assert np.all(np.linalg.eigvalsh(Om) > 0)                         # eq. (30) is positive definite
