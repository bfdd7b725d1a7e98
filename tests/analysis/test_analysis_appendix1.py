"""Γ estimate of Appendix 1, eq. (41), reduced to U0ᵀ Γ U0 = (4/t_x²) I (see appendix1's docstring)."""
import numpy as np
import pytest

from armcosim.papers.fotouhi1999.analysis.appendix1 import estimate_gamma, gamma_for_scenario, initial_state
from armcosim.models import gains as model_gains, tlrm


@pytest.mark.unit
def test_orthogonal_u0_is_matched_exactly():
    # rows u_i orthogonal with norms 2 and 0.5: U0ᵀ diag(γ) U0 = (4/tx²) I has the exact diagonal
    # solution γ_i = 4/(tx² |u_i|²); NNLS on 3 equations recovers it to roundoff (1e-12 relative)
    c, s = np.cos(0.3), np.sin(0.3)
    U0 = np.array([[2 * c, 2 * s], [-0.5 * s, 0.5 * c]])
    est = estimate_gamma(U0, 0.5, names=("m_a", "m_b"))
    np.testing.assert_allclose(est.gamma, [4 / (0.25 * 4.0), 4 / (0.25 * 0.25)], rtol=1e-12)
    assert est.residual <= 1e-12
    np.testing.assert_allclose(est.gamma_full, np.diag(est.gamma), rtol=1e-12, atol=1e-12)


@pytest.mark.unit
def test_gamma_scales_as_one_over_tx_squared_and_remainder_is_eq30():
    U0 = np.array([[1.6, -1.2], [1.6, -1.8]])
    a = estimate_gamma(U0, 0.5)
    b = estimate_gamma(U0, 1.0)
    np.testing.assert_allclose(a.gamma, 4.0 * b.gamma, rtol=1e-12)     # linear problem, exact scaling
    # Ω - CᵀC = diag(kp + ψ kv - ψ², 0, ...), eq. (30): entries ~ 229, roundoff 1e-13
    psi = 30.0 / 226.0
    np.testing.assert_allclose(np.diag(a.omega_remainder), [225 + psi * 30 - psi ** 2, 0, 225 + psi * 30 - psi ** 2, 0],
                               rtol=1e-13, atol=1e-13)
    assert np.count_nonzero(a.omega_remainder - np.diag(np.diag(a.omega_remainder))) == 0
    # the position-direction reduction is larger by (kp + ψ kv)/ψ² per joint
    p = estimate_gamma(U0, 0.5, match="position")
    np.testing.assert_allclose(p.target, a.target * (225 + psi * 30) / psi ** 2, rtol=1e-13)
    with pytest.raises(ValueError, match="tx: expected an identification time > 0"):
        estimate_gamma(U0, 0.0)


@pytest.mark.fmu
def test_case1_initial_state_u0_from_the_models(fmu_dir, scenarios_dir):
    st = initial_state(scenarios_dir / "fotouhi_case1.toml")
    assert st.names == ("m_a", "m_b") and st.p_hat0 == (3.0, 1.5)
    # recomputation from the same model functions (an adapter check of the wiring, not an
    # independent oracle: the regressor itself is checked against a Lagrangian derivation in
    # tests/unit/test_fotouhi_oracles.py): M^ with the estimates, W of eq. (35) at the
    # acceleration the plant answers with; the same float operations -> 1e-12 relative
    arm = tlrm.ArmParameters()
    hat = arm.replace(m_a=3.0, m_b=1.5)
    Mh, _ = tlrm.inertia_and_bias(st.phi, st.dphi, hat)
    np.testing.assert_allclose(st.m_hat, Mh, rtol=1e-12)
    W = tlrm.regressor_matrix(st.phi, st.dphi, st.ddphi, arm)
    np.testing.assert_allclose(st.w, W, rtol=1e-12, atol=1e-12)
    assert st.w[1, 0] == 0.0                                  # eq. (35): w21 = 0
    est = gamma_for_scenario(scenarios_dir / "fotouhi_case1.toml", 0.5)
    np.testing.assert_allclose(est.u0, W.T @ np.linalg.inv(Mh), rtol=1e-12)
    assert est.scenario_gamma == (400.0, 180.0)
    assert np.all(est.gamma > 0)
    assert est.to_dict()["reduction"].startswith("U0^T Gamma U0 = (4/tx^2) I")
