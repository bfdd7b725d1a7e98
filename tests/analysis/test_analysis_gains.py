"""Gain design report, Fotouhi 1999 eqs. (19)-(30), against hand-derived values."""
import numpy as np
import pytest

from armcosim.papers.fotouhi1999.analysis.gains import design_report

pytestmark = pytest.mark.unit

KP, KV = 225.0, 30.0
PSI = 30.0 / 226.0                      # eq. (29): kv / (1 + kp)


def test_case1_gains_psi_omega_r():
    rep = design_report(KP, KV)
    # ψ: the same single division as eq. (29); exact in floating point
    assert rep.psi == (PSI, PSI) and rep.psi_source == "eq29"
    # Ω of eq. (30) by hand: kp + ψ kv = 225 + 900/226; a few flops -> 1e-14 relative
    o11 = 225.0 + 900.0 / 226.0
    block = np.array([[o11, PSI], [PSI, 1.0]])
    expected = np.zeros((4, 4))
    expected[:2, :2] = expected[2:, 2:] = block
    np.testing.assert_allclose(rep.omega, expected, rtol=1e-14, atol=0)
    # R of eq. (26) diagonal and, by eq. (28), all four entries equal 2 kp ψ = 2 (kv - ψ) = 13500/226
    assert rep.r_diagonal
    assert np.count_nonzero(rep.r - np.diag(np.diag(rep.r))) == 0
    np.testing.assert_allclose(np.diag(rep.r), [13500.0 / 226.0] * 4, rtol=1e-14)
    assert np.all(rep.r_eigenvalues > 0) and np.all(rep.omega_eigenvalues > 0)
    # (19) involves only copies of ψ and 1: exact. (21): sums of a few products of
    # numbers ~ 225, relative roundoff 1e-15 -> bound 1e-14
    assert rep.residual_19 == 0.0
    assert rep.residual_21 <= 1e-14
    assert rep.valid and rep.problems == []


@pytest.mark.parametrize("kp, kv, psi", [(225.0, 30.0, None), (100.0, 12.0, None), ((225.0, 400.0), (30.0, 45.0), None),
                                         (225.0, 30.0, 2.0), (50.0, 3.0, (1.0, 2.5))])
def test_omega_from_lyap_equals_eq30(kp, kv, psi):
    rep = design_report(kp, kv, psi=psi)
    # control.lyap (SLICOT/scipy Bartels-Stewart) for the R of eq. (26): backward stable, so the
    # relative error is ~ cond * eps; the issue asks for 1e-9 relative
    assert rep.lyap_relative_error is not None and rep.lyap_relative_error <= 1e-9
    assert rep.valid


def test_failing_set_says_which_joint_and_equation():
    rep = design_report(225.0, (30.0, 25.0), psi=(0.0, 40.0))   # joint 1 eq. (29), joint 2 ψ > kv
    assert not rep.valid
    text = " ".join(rep.problems)
    assert "joint 2" in text and "joint 1" not in text
    assert "eq. (27)" in text and "r44 = 2 (kv - psi) = -30" in text
    # Ω is still computed and (21) still holds as an identity (R is simply not positive)
    assert rep.residual_21 <= 1e-14
    assert rep.to_dict()["valid"] is False


def test_undefined_eq29_is_an_error_not_a_crash():
    with pytest.raises(ValueError, match=r"kp\[1\] = -1"):
        design_report(-1.0, 30.0)
    with pytest.raises(ValueError, match="kp: expected one value or one per joint"):
        design_report([1.0, 2.0, 3.0], 30.0)
