"""CoopAdaptiveController: model-based adaptive motion/force controller of Ge, Huang & Lee
2000, section 3.1, for the two-arm example of section 4.

Thin adapter over ``armcosim_models.coop_control``: control law (34) with L^{-T} read as
L (L^T L)^-1, adaptation law (42) for P_hat (sign/hat misprint corrected), the integral z
of the force error e_lambda = lambda_d - lambda, and the Lyapunov function (43) (from
``p_true``, for monitoring only). Over a communication step P_hat and z advance by explicit
Euler with the inputs held (the only information a sampled controller has).

The three actuator commands are ``tau[1]``, ``tau[2]`` (N.m, manipulator 1) and ``f2``
(N, manipulator 2). Gains default to section 4.1: K_e = 20 I, K = 15 I, k_lambda = 15,
Gamma = 15 I_7; P_hat(0) = [0.2 0.01 0.4 0.4 0.1 0.2 0.2].
"""
import math

from armcosim_fmu_support import indexed
from armcosim_models import coop, coop_control as cc
from coop_controller import P_DESC, P_UNITS, CoopController


class CoopAdaptiveController(CoopController):
    author = "armcosim"
    description = "Model-based adaptive motion/force controller, Ge, Huang & Lee 2000 eqs. (34), (42), (43)"
    law = "(34)"
    estimates = "p_hat"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.init_interface(cc.PAPER_GAINS)
        self.Gamma = list(cc.PAPER_GAINS.Gamma)
        self.p_hat0 = list(coop.PAPER_P_HAT0)
        self.p_true = list(coop.PAPER_P)
        self.p_hat = list(self.p_hat0)
        self.state_fields = ("Ke", "K", "k_lambda", "Gamma", "p_hat0", "p_true", "geom", "inp",
                             "p_hat", "z", "time")

        self.declare_tracking_gains()
        self.declare_force_gain()
        for k in range(1, 8):
            i = k - 1
            self.parameter(indexed("Gamma", k), self.item_getter("Gamma", i), self.item_setter("Gamma", i), unit="1",
                           minimum=0.0, description=f"diagonal entry {k} of the adaptation gain Gamma, eq. (42)")
            self.parameter(indexed("p_hat0", k), self.item_getter("p_hat0", i), self.item_setter("p_hat0", i),
                           unit=P_UNITS[i], description=f"initial estimate of p{k} = {P_DESC[i]}")
            self.parameter(indexed("p_true", k), self.item_getter("p_true", i), self.item_setter("p_true", i),
                           unit=P_UNITS[i], tunable=True,
                           description=f"true p{k}, for the Lyapunov function V (43) only")
        self.declare_geometry()
        pos, vel = self.declare_inputs()
        self.declare_commands(pos, vel)
        for k in range(1, 8):
            self.output(indexed("p_hat", k), self.item_getter("p_hat", k - 1), unit=P_UNITS[k - 1],
                        description=f"estimate of p{k} = {P_DESC[k - 1]}, eq. (42)")
        self.declare_errors()
        self.output("V", self._out_get(8), unit="J", depends=pos + vel,
                    description="Lyapunov function (43), with p_true")

    # -- the model-based law --------------------------------------------------------------------
    def _gains(self):
        return cc.CoopGains(Ke=tuple(self.Ke), K=tuple(self.K), k_lambda=self.k_lambda,
                            Gamma=tuple(self.Gamma))

    def _control(self):
        u = self.inp
        return cc.adaptive_control((u[0], u[1]), (u[2], u[3]), (u[4], u[5]), (u[6], u[7]),
                                   (u[8], u[9]), self.p_hat, self.z, lambda_d=u[11],
                                   gains=self._gains(), geometry=self._geometry())

    def _evaluate(self):
        """(tau1, tau2, f2, e1, e2, r1, r2, lambda_cmd, V, control) at the current inputs."""
        c = self._control()
        V = cc.lyapunov((self.inp[0], self.inp[1]), c.r, self.p_true, self.p_hat,
                        self._gains(), self._geometry())
        return (float(c.tau[0]), float(c.tau[1]), float(c.tau[2]), float(c.e[0]), float(c.e[1]),
                float(c.r[0]), float(c.r[1]), float(c.lambda_cmd), V, c)

    def _check(self):
        cc.check_gains(self._gains())
        self._check_geometry()
        if not all(math.isfinite(v) for v in self.p_hat0):
            raise ValueError(f"p_hat0 must be finite, got {self.p_hat0}")

    def _start(self):
        self.p_hat = list(self.p_hat0)

    def _next_estimates(self, out, step_size):
        c = out[9]
        rate = cc.adaptation_rate(c.Psi_r, c.L, c.r, self._gains())
        return [p + step_size * float(d) for p, d in zip(self.p_hat, rate)]

    def _not_finite(self, p_hat, z, t):
        if all(math.isfinite(v) for v in p_hat) and math.isfinite(z):
            return None
        return f"non-finite estimates after the step from t = {t:.9g} s: p_hat = {p_hat}, z = {z}"
