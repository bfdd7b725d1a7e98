"""Adaptive law pieces: control law (5)-(6), update law (31), resets (32)-(33), Γ(t) (34)."""
import math

import numpy as np
import pytest

from armcosim.models import adaptive, tlrm

pytestmark = pytest.mark.unit
ARM = tlrm.ArmParameters(m1=0.5, m2=0.3, I1=0.02, I2=0.01)
GEOM = (ARM.l1, ARM.l2, ARM.lc1, ARM.lc2)


def test_computed_torque_with_exact_parameters_gives_the_decoupled_error_dynamics():
    # eq. (7) with ΔM = ΔQ = 0: ë + kv ė + kp e = 0, i.e. φ̈ = φ̈_d + kv ė + kp e (1e-12)
    rng = np.random.default_rng(3)
    phi, dphi = rng.normal(size=2), rng.normal(size=2)
    e, de, ddd = rng.normal(size=2) * 0.01, rng.normal(size=2) * 0.01, rng.normal(size=2)
    kp, kv = (225.0, 100.0), (30.0, 20.0)
    tau1, tau2, *_ = adaptive.computed_torque(*phi, *dphi, *e, *de, *ddd, kp, kv,
                                              ARM.linear_values(), GEOM, ARM.g)
    dd = tlrm.forward_dynamics(*phi, *dphi, tau1, tau2, tlrm.base_parameters(ARM), ARM.g)
    assert np.allclose(dd, ddd + np.array(kv) * de + np.array(kp) * e, atol=1e-12)


def test_parameter_rate_is_gamma_wT_minv_ef():
    rng = np.random.default_rng(4)
    phi, dphi, dd, ef = (rng.normal(size=2) for _ in range(4))
    M, _ = tlrm.inertia_and_bias(phi, dphi, ARM)
    est = (0, 1, 4)
    gam = (400.0, 180.0, 10.0)
    rates = adaptive.parameter_rate(*phi, *dphi, *dd, *ef, M[0, 0], M[0, 1], M[1, 1], gam, est,
                                    GEOM, ARM.g)
    W = tlrm.regressor_matrix(phi, dphi, dd, ARM, ("m_a", "m_b", "I1"))
    expected = np.diag(gam) @ W.T @ np.linalg.solve(M, ef)
    assert np.allclose(rates, expected, rtol=1e-12)


def test_resets_follow_eqs_32_33():
    assert adaptive.reset(1.95, 2.0, 6.0, 0.1) == (1.95, False)      # inside the band
    assert adaptive.reset(1.9, 2.0, 6.0, 0.1) == (2.0, True)         # p <= p_l - δ
    assert adaptive.reset(6.1, 2.0, 6.0, 0.1) == (6.0, True)         # p >= p_h + δ
    assert adaptive.reset(6.09, 2.0, 6.0, 0.1) == (6.09, False)


def test_gamma_schedule_eq_34_with_saturation():
    # case 3 of the paper: γ(0) = 400, R1 = 400, α = 0.5, γ_max = 800
    assert adaptive.gamma_at(0.0, 400, 400, 0.5, 800) == 400
    assert adaptive.gamma_at(2.0, 400, 400, 0.5, 800) == pytest.approx(400 + (1 - math.exp(-1)) * 400)
    assert adaptive.gamma_at(2.0, 400, 400, 0.5, 500) == 500
    assert adaptive.gamma_at(5.0, 400, 400, 0.0, 800) == 400         # α = 0: constant Γ


def test_ellipse_distance_is_the_geometric_distance():
    # points pushed off the ellipse along its normal by a known distance d
    from armcosim.papers.fotouhi1999.metrics import ellipse_distance
    a, b, th, y0, z0 = 0.5, 0.23, math.pi / 4, 0.5, 0.5
    s = np.linspace(0, 2 * math.pi, 50)
    u, v = a * np.cos(s), b * np.sin(s)
    nu, nv = b * np.cos(s), a * np.sin(s)               # outward normal of the ellipse
    n = np.hypot(nu, nv)
    d = 1e-3 * np.sin(3 * s)                            # signed offsets up to 1 mm
    u2, v2 = u + d * nu / n, v + d * nv / n
    y = y0 + math.cos(th) * u2 - math.sin(th) * v2
    z = z0 + math.sin(th) * u2 + math.cos(th) * v2
    assert np.allclose(ellipse_distance(y, z, y0=y0, z0=z0, a=a, b=b, theta=th), np.abs(d), atol=1e-12)
