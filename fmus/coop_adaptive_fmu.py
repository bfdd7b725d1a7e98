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

from armcosim_fmu_support import DeclaringSlave, indexed
from armcosim_models import coop, coop_control as cc

_P_UNITS = ("kg.m2", "kg.m2", "kg.m2", "N.m", "N.m", "kg.m", "kg.m")
_P_DESC = ("I1 + m1 l1^2 + I2 + m2 (d1^2 + l2^2)", "m2 d1 l2", "I2 + m2 l2^2",
           "(m1 l1 + m2 d1) g", "m2 l2 g", "M2 d1", "M2 d2")


class CoopAdaptiveController(DeclaringSlave):
    author = "armcosim"
    caches = ("_out",)
    description = "Model-based adaptive motion/force controller, Ge, Huang & Lee 2000 eqs. (34), (42), (43)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        g0, k0 = coop.CoopGeometry(), cc.PAPER_GAINS
        self.Ke = list(k0.Ke)
        self.K = list(k0.K)
        self.k_lambda = k0.k_lambda
        self.Gamma = list(k0.Gamma)
        self.p_hat0 = list(coop.PAPER_P_HAT0)
        self.p_true = list(coop.PAPER_P)
        self.geom = [g0.d1, g0.d2]
        # theta1 theta2 dtheta1 dtheta2 theta_d1 theta_d2 dtheta_d1 dtheta_d2 ddtheta_d1 ddtheta_d2 lambda lambda_d
        self.inp = [0.0] * 12
        self.p_hat = list(self.p_hat0)
        self.z = 0.0
        self.time = 0.0
        self._out = None
        self.state_fields = ("Ke", "K", "k_lambda", "Gamma", "p_hat0", "p_true", "geom", "inp",
                             "p_hat", "z", "time")

        for j in (1, 2):
            self.parameter(indexed("Ke", j), self.item_getter("Ke", j - 1), self.item_setter("Ke", j - 1),
                           unit="1/s", minimum=0.0, description=f"diagonal entry {j} of K_e, eqs. (31)-(32)")
        for j in (1, 2):
            self.parameter(indexed("K", j), self.item_getter("K", j - 1), self.item_setter("K", j - 1),
                           unit="N.m.s/rad", minimum=0.0, description=f"diagonal entry {j} of K, eq. (34)")
        self.parameter("k_lambda", lambda: self.k_lambda, self.attr_setter("k_lambda"), unit="1/s",
                       minimum=0.0, description="force-error integral gain k_lambda, eq. (34)")
        for k in range(1, 8):
            i = k - 1
            self.parameter(indexed("Gamma", k), self.item_getter("Gamma", i), self.item_setter("Gamma", i), unit="1",
                           minimum=0.0, description=f"diagonal entry {k} of the adaptation gain Gamma, eq. (42)")
            self.parameter(indexed("p_hat0", k), self.item_getter("p_hat0", i), self.item_setter("p_hat0", i),
                           unit=_P_UNITS[i], description=f"initial estimate of p{k} = {_P_DESC[i]}")
            self.parameter(indexed("p_true", k), self.item_getter("p_true", i), self.item_setter("p_true", i),
                           unit=_P_UNITS[i], tunable=True,
                           description=f"true p{k}, for the Lyapunov function V (43) only")
        for i, name in enumerate(("d1", "d2")):
            self.parameter(name, self.item_getter("geom", i), self.item_setter("geom", i), unit="m", minimum=0.0,
                           description=f"link length {name} of manipulator 1 (known to the controller)")

        labels = (("theta", "rad", "measured angle"), ("dtheta", "rad/s", "measured angular velocity"),
                  ("theta_d", "rad", "desired angle"), ("dtheta_d", "rad/s", "desired angular velocity"),
                  ("ddtheta_d", "rad/s2", "desired angular acceleration"))
        for b, (name, unit, desc) in enumerate(labels):
            for j in (1, 2):
                self.input(indexed(name, j), self.item_getter("inp", 2 * b + j - 1),
                           self._set_input(2 * b + j - 1), unit=unit,
                           description=f"{desc} of joint {j} of manipulator 1")
        self.input("lambda", self.item_getter("inp", 10), self._set_input(10), unit="N",
                   description="measured contact force lambda")
        self.input("lambda_d", self.item_getter("inp", 11), self._set_input(11), unit="N",
                   description="desired contact force lambda_d")

        pos = [indexed(n, j) for n in ("theta", "theta_d") for j in (1, 2)]
        vel = [indexed(n, j) for n in ("dtheta", "dtheta_d") for j in (1, 2)]
        tau_deps = pos + vel + [indexed("ddtheta_d", 1), indexed("ddtheta_d", 2), "lambda_d"]
        for j in (1, 2):
            self.output(indexed("tau", j), self._out_get(j - 1), unit="N.m", depends=tau_deps,
                        description=f"torque command of joint {j} of manipulator 1, eq. (34)")
        self.output("f2", self._out_get(2), unit="N", depends=tau_deps,
                    description="force command of manipulator 2, eq. (34)")
        for k in range(1, 8):
            self.output(indexed("p_hat", k), self.item_getter("p_hat", k - 1), unit=_P_UNITS[k - 1],
                        description=f"estimate of p{k} = {_P_DESC[k - 1]}, eq. (42)")
        for j in (1, 2):
            self.output(indexed("e", j), self._out_get(2 + j), unit="rad",
                        depends=(indexed("theta", j), indexed("theta_d", j)),
                        description=f"tracking error e = theta_d - theta of joint {j}, eq. (29)")
        for j in (1, 2):
            self.output(indexed("r", j), self._out_get(4 + j), unit="rad/s",
                        depends=(indexed("theta", j), indexed("theta_d", j),
                                 indexed("dtheta", j), indexed("dtheta_d", j)),
                        description=f"filtered error r = de + K_e e of joint {j}, eq. (31)")
        self.output("e_lambda", lambda: self.inp[11] - self.inp[10], unit="N",
                    depends=("lambda", "lambda_d"), description="force error lambda_d - lambda, eq. (30)")
        self.output("force_integral", lambda: self.k_lambda * self.z, unit="N",
                    description="k_lambda times the integral of the force error e_lambda, eq. (34)")
        self.output("lambda_cmd", self._out_get(7), unit="N", depends=("lambda_d",),
                    description="force the law asks for, lambda_d + k_lambda z")
        self.output("V", self._out_get(8), unit="J", depends=pos + vel,
                    description="Lyapunov function (43), with p_true")

    # -- plumbing -----------------------------------------------------------------------------
    def _set_input(self, i):
        # _evaluate (34) uses lambda_d and the integral z, not the measured lambda (index 10),
        # which the master sets after reading the commands: setting it keeps the outputs
        return self.item_setter("inp", i, clears=() if i == 10 else None)

    def _out_get(self, i):
        return self.cached_getter("_out", self._evaluate, i)

    def _gains(self):
        return cc.CoopGains(Ke=tuple(self.Ke), K=tuple(self.K), k_lambda=self.k_lambda,
                            Gamma=tuple(self.Gamma))

    def _control(self):
        u = self.inp
        geo = coop.CoopGeometry(d1=self.geom[0], d2=self.geom[1])
        return cc.adaptive_control((u[0], u[1]), (u[2], u[3]), (u[4], u[5]), (u[6], u[7]),
                                   (u[8], u[9]), self.p_hat, self.z, lambda_d=u[11],
                                   gains=self._gains(), geometry=geo)

    def _evaluate(self):
        """(tau1, tau2, f2, e1, e2, r1, r2, lambda_cmd, V, control) at the current inputs."""
        c = self._control()
        geo = coop.CoopGeometry(d1=self.geom[0], d2=self.geom[1])
        V = cc.lyapunov((self.inp[0], self.inp[1]), c.r, self.p_true, self.p_hat,
                        self._gains(), geo)
        return (float(c.tau[0]), float(c.tau[1]), float(c.tau[2]), float(c.e[0]), float(c.e[1]),
                float(c.r[0]), float(c.r[1]), float(c.lambda_cmd), V, c)

    # -- FMI ------------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def exit_initialization_mode(self):
        try:
            cc.check_gains(self._gains())
            if not (self.geom[0] > 0 and self.geom[1] > 0):
                raise ValueError(f"d1, d2 must be > 0, got {self.geom}")
            if not all(math.isfinite(v) for v in self.p_hat0):
                raise ValueError(f"p_hat0 must be finite, got {self.p_hat0}")
        except ValueError as exc:
            msg = f"CoopAdaptiveController: {exc}"
            self.fail(msg)
            raise ValueError(msg) from exc
        self.p_hat = list(self.p_hat0)
        self.z = 0.0
        self._out = None

    def do_step(self, current_time, step_size):
        out = self._out if self._out is not None else self._evaluate()
        c = out[9]
        rate = cc.adaptation_rate(c.Psi_r, c.L, c.r, self._gains())
        p_hat = [p + step_size * float(d) for p, d in zip(self.p_hat, rate)]
        z = self.z + step_size * (self.inp[11] - self.inp[10])
        if not (all(math.isfinite(v) for v in p_hat) and math.isfinite(z)):
            return self.fail(f"CoopAdaptiveController: non-finite estimates after the step from "
                             f"t = {current_time:.9g} s: p_hat = {p_hat}, z = {z}")
        self.p_hat = p_hat
        self.z = z
        self.time = current_time + step_size
        self._out = None
        return True
