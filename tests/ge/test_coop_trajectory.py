"""Desired paths (113)-(114) and inverse kinematics (102)-(107) of Ge et al. (2000).

Finite differences are used here only as the independent check of the analytic rates.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from armcosim.models import coop
from armcosim.models.coop import CoopGeometry
from armcosim.models.coop_trajectory import (CoopPath, UnreachablePathError,
                                             desired_joint_trajectory, desired_tip,
                                             inverse_kinematics, path_reach_report)

pytestmark = pytest.mark.unit

GEOM = CoopGeometry()


@pytest.mark.parametrize("elbow", [1.0, -1.0])
def test_ik_round_trip(elbow):
    """FK(IK(p)) = p to 1e-14 m (a few ulp of 0.5 m) over the reachable annulus."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        r = rng.uniform(0.05, 0.59)
        ang = rng.uniform(0.1, math.pi - 0.1)
        xc, yc = GEOM.a + r * math.cos(ang), r * math.sin(ang)
        q = inverse_kinematics(xc, yc, GEOM, elbow=elbow)
        assert math.copysign(1.0, math.sin(q[1])) == elbow
        assert coop.tip_position(q, GEOM) == pytest.approx((xc, yc), abs=1e-14)


def test_printed_107_is_a_misprint():
    """With (107) as printed (x_c - a and y_c swapped), s1^2 + c1^2 != 1 and the round trip
    fails; the corrected (107) satisfies both (to 1e-14)."""
    xc, yc = 0.15, 0.5
    X, Y = xc - GEOM.a, yc
    r2 = X * X + Y * Y
    c2 = (r2 - GEOM.d1 ** 2 - GEOM.d2 ** 2) / (2 * GEOM.d1 * GEOM.d2)
    s2 = math.sqrt(1 - c2 * c2)
    k1, k2 = GEOM.d1 + GEOM.d2 * c2, GEOM.d2 * s2
    s1 = (k1 * Y - k2 * X) / r2                        # (106)
    c1_printed = (k1 * Y + k2 * X) / r2                # (107) as printed
    c1 = (k1 * X + k2 * Y) / r2                        # (107) corrected
    assert abs(s1 * s1 + c1_printed ** 2 - 1) > 0.1
    assert abs(s1 * s1 + c1 ** 2 - 1) < 1e-14
    q_printed = (math.atan2(s1, c1_printed), math.atan2(s2, c2))
    assert np.hypot(*np.subtract(coop.tip_position(q_printed, GEOM), (xc, yc))) > 0.05
    q = (math.atan2(s1, c1), math.atan2(s2, c2))
    assert coop.tip_position(q, GEOM) == pytest.approx((xc, yc), abs=1e-14)


@pytest.mark.parametrize("elbow", [1.0, -1.0])
def test_ik_rates_against_finite_differences(elbow):
    """q_d', q_d'' (analytic, J1^-1) vs central differences of q_d(t) and q_d'(t).

    h = 1e-5 s: truncation h^2 q''' / 6 ~ 1e-10 * O(10), rounding 1e-16 / 1e-5 = 1e-11;
    tolerance 1e-7 (rad/s, rad/s^2).
    """
    path = CoopPath(elbow=elbow)
    h = 1e-5
    for t in np.linspace(0, 2 * math.pi, 37):
        d0 = desired_joint_trajectory(t, path, GEOM)
        dp = desired_joint_trajectory(t + h, path, GEOM)
        dm = desired_joint_trajectory(t - h, path, GEOM)
        np.testing.assert_allclose(d0.qd, (dp.q - dm.q) / (2 * h), rtol=0, atol=1e-7)
        np.testing.assert_allclose(d0.qdd, (dp.qd - dm.qd) / (2 * h), rtol=0, atol=1e-7)


def test_desired_path_is_on_the_constraint_and_matches_114():
    """(109) applied to q_d gives the object path (114), and the tip lies on (101): 1e-14 m."""
    for t in np.linspace(0, 2 * math.pi, 50):
        d = desired_joint_trajectory(t, CoopPath(), GEOM)
        assert coop.object_from_arm(d.q, GEOM) == pytest.approx(d.x, abs=1e-14)
        assert abs(coop.constraint(d.q, d.x, GEOM)) < 1e-14
        xco, yco = coop.tip_in_object(d.q, d.x, GEOM)
        assert xco == pytest.approx(d.tip_obj, abs=1e-14)
        # object velocity from L (18) equals the derivative of (114)
        assert coop.L_matrix(d.q, GEOM)[2] @ d.qd == pytest.approx(d.xd, abs=1e-13)
        p, pd, pdd = desired_tip(t)
        np.testing.assert_allclose(coop.arm_jacobian(d.q, GEOM) @ d.qd, pd, atol=1e-14)


def test_paper_path_is_reachable_with_margin():
    """Over one period 2 pi: distance in [0.4258, 0.5882] m < d1 + d2 = 0.6 m, |s2| >= 0.387."""
    rep = path_reach_report(2 * math.pi, CoopPath(), GEOM, n=4001)
    assert rep.max_distance < 0.59 and rep.min_distance > 0.42
    assert rep.min_abs_sin > 0.38


def test_unreachable_path_error_states_time_point_reach():
    far = CoopGeometry(b=0.7)          # object raised: the path leaves the 0.6 m reach
    with pytest.raises(UnreachablePathError) as info:
        path_reach_report(2 * math.pi, CoopPath(), far, n=2001)
    err = info.value
    assert isinstance(err, ValueError)
    msg = str(err)
    assert "t = " in msg and "(x_c, y_c)" in msg and "reach is [0, 0.6] m" in msg
    assert err.distance > 0.6 - 1e-3 and err.time is not None
    with pytest.raises(UnreachablePathError, match=r"t = 0 s"):
        desired_joint_trajectory(0.0, CoopPath(), far)
    with pytest.raises(UnreachablePathError, match="singular"):
        inverse_kinematics(GEOM.a + 0.6, 0.0, GEOM)    # fully stretched: s2 = 0
