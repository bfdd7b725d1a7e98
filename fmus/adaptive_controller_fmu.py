"""AdaptiveComputedTorque: the adaptive computed-torque controller of Fotouhi et al. 1999.

Thin adapter over ``armcosim_models.adaptive`` and ``gains``: control law (5)-(6), filtered
error (14) with ψ of eq. (29) unless given, update law (31) with M̂⁻¹ and the measured
acceleration, resets (32)-(33), constant Γ or Γ(t) of eq. (34) with saturation, error norms
e_x and e_Φ of eq. (17).

Estimated-parameter slots k = 1..10 follow ``tlrm.LINEAR_PARAMETERS``:
m_a, m_b, m1, m2, I1, I2, fv1, fv2, fc1, fc2. ``estimate[k]`` selects which are estimated;
for the others ``p_hat0[k]`` is the controller's known value and ``p_hat[k]`` stays at it.
Over a communication step the estimates advance by explicit Euler with the inputs held
(the only information a sampled controller has).
"""
import math

from armcosim_fmu_support import DeclaringSlave, indexed, indexed_names
from armcosim_models import adaptive, gains, tlrm

_NAMES = tlrm.LINEAR_PARAMETERS
_UNITS = tlrm.LINEAR_UNITS
_DEFAULT_P = (4.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


class AdaptiveComputedTorque(DeclaringSlave):
    author = "armcosim"
    caches = ("_out", "_psi_cache", "_est_cache", "_gm_cache", "_ephi_cache", "_ptrue_est")
    description = "Adaptive computed-torque controller with payload identification, Fotouhi 1999"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        n = len(_NAMES)
        self.kp = [225.0, 225.0]
        self.kv = [30.0, 30.0]
        self.psi_given = [0.0, 0.0]
        self.geom = [1.0, 1.0, 0.5, 0.5]
        self.g = 9.81
        self.alpha = 0.0
        self.delta = 0.1
        self.estimate = [True, True] + [False] * (n - 2)
        self.p_hat0 = [3.0, 1.5] + [0.0] * (n - 2)
        self.p_low = [2.0, 1.0] + [0.0] * (n - 2)
        self.p_high = [6.0, 3.0] + [1e3] * (n - 2)
        self.gamma0 = [400.0, 180.0] + [100.0] * (n - 2)
        self.r1 = [0.0] * n
        self.gamma_max = [1e9] * n
        self.p_true = list(_DEFAULT_P)
        self.inp = [0.0] * 12       # phi1 phi2 dphi1 dphi2 ddphi1 ddphi2 phid1 phid2 dphid1 dphid2 ddphid1 ddphid2
        self.theta = list(self.p_hat0)
        self.time = 0.0
        self.resets = 0
        self._out = None
        self._invalidate_parameters()
        self.state_fields = ("kp", "kv", "psi_given", "geom", "g", "alpha", "delta", "estimate",
                             "p_hat0", "p_low", "p_high", "gamma0", "r1", "gamma_max", "p_true",
                             "inp", "theta", "time", "resets")

        self.vector_parameter("kp", 2, unit="1/s2", minimum=0.0, description="position gain of joint {j}, eq. (6)")
        self.vector_parameter("kv", 2, unit="1/s", minimum=0.0, description="velocity gain of joint {j}, eq. (6)")
        self.vector_parameter("psi", 2, attr="psi_given", unit="1/s", minimum=0.0,
                              description="filtered-error gain of joint {j}, eq. (14); 0 means eq. (29): kv/(1+kp)")
        for i, (name, desc) in enumerate((("l1", "length of the shoulder link"),
                                          ("l2", "length of the elbow link"),
                                          ("lc1", "centre of mass of the shoulder link"),
                                          ("lc2", "centre of mass of the elbow link"))):
            self.parameter(name, self.item_getter("geom", i), self.item_setter("geom", i), unit="m", minimum=0.0,
                           description=desc + " (known to the controller)")
        self.parameter("g", lambda: self.g, self.attr_setter("g"), unit="m/s2",
                       description="gravitational acceleration known to the controller")
        self.parameter("alpha", lambda: self.alpha, self.attr_setter("alpha"), unit="1/s", minimum=0.0,
                       description="rate of the time-varying gain, eq. (34); 0 gives constant Gamma")
        self.parameter("delta", lambda: self.delta, self.attr_setter("delta"), unit="1", minimum=0.0,
                       description="reset margin delta of eqs. (13), (32)-(33), in the unit of each parameter")
        for k in range(1, n + 1):
            i = k - 1
            nm, un = _NAMES[i], _UNITS[i]
            self.parameter(indexed("estimate", k), self.item_getter("estimate", i), self.item_setter("estimate", i),
                           unit="", type_name="Boolean", description=f"estimate {nm} (slot {k})")
            self.parameter(indexed("p_hat0", k), self.item_getter("p_hat0", i), self.item_setter("p_hat0", i),
                           unit=un, description=f"initial estimate (or known value) of {nm}")
            self.parameter(indexed("p_low", k), self.item_getter("p_low", i), self.item_setter("p_low", i),
                           unit=un, description=f"lower bound p_l of {nm}, eq. (32)")
            self.parameter(indexed("p_high", k), self.item_getter("p_high", i), self.item_setter("p_high", i),
                           unit=un, description=f"upper bound p_h of {nm}, eq. (33)")
            self.parameter(indexed("gamma0", k), self.item_getter("gamma0", i), self.item_setter("gamma0", i),
                           unit="", minimum=0.0, description=f"adaptation gain gamma_{k}(0) for {nm}, eq. (31)/(34)")
            self.parameter(indexed("R1", k), self.item_getter("r1", i), self.item_setter("r1", i),
                           unit="", minimum=0.0, description=f"diagonal entry {k} of R1 in eq. (34)")
            self.parameter(indexed("gamma_max", k), self.item_getter("gamma_max", i), self.item_setter("gamma_max", i),
                           unit="", minimum=0.0, description=f"saturation of gamma_{k}(t)")
            self.parameter(indexed("p_true", k), self.item_getter("p_true", i), self.item_setter("p_true", i),
                           unit=un, tunable=True,
                           description=f"true value of {nm}, for the monitoring norm e_Phi only")

        labels = (("phi", "rad", "measured angle"), ("dphi", "rad/s", "measured angular velocity"),
                  ("ddphi", "rad/s2", "measured angular acceleration"),
                  ("phi_d", "rad", "desired angle"), ("dphi_d", "rad/s", "desired angular velocity"),
                  ("ddphi_d", "rad/s2", "desired angular acceleration"))
        for b, (name, unit, desc) in enumerate(labels):
            self.vector_input(name, 2, "inp", self._set_input, first=2 * b, unit=unit,
                              description=desc + " of joint {j}")
        ph = [indexed(n, j) for n in ("phi", "phi_d") for j in (1, 2)]
        vel = [indexed(n, j) for n in ("dphi", "dphi_d") for j in (1, 2)]
        tau_deps = ph + vel + [indexed("ddphi_d", 1), indexed("ddphi_d", 2)]
        self.vector_output("tau", 2, self._out_get, unit="N.m", depends=tau_deps,
                           description="control torque of joint {j}, eq. (5)")
        for k in range(1, n + 1):
            self.output(indexed("p_hat", k), self.item_getter("theta", k - 1), unit=_UNITS[k - 1],
                        description=f"estimate of {_NAMES[k - 1]}")
        for k in range(1, n + 1):
            self.output(indexed("gamma", k), self._gamma_get(k - 1), unit="",
                        description=f"adaptation gain gamma_{k}(t) of {_NAMES[k - 1]}")
        self.vector_output("e", 2, lambda i: self._out_get(2 + i), unit="rad",
                           depends=lambda j: indexed_names(j, "phi", "phi_d"),
                           description="tracking error phi_d - phi of joint {j}, eq. (3)")
        self.vector_output("de", 2, lambda i: self._out_get(4 + i), unit="rad/s",
                           depends=lambda j: indexed_names(j, "dphi", "dphi_d"),
                           description="velocity error of joint {j}")
        self.vector_output("e_f", 2, lambda i: self._out_get(6 + i), unit="rad/s",
                           depends=lambda j: indexed_names(j, "phi", "phi_d", "dphi", "dphi_d"),
                           description="filtered error of joint {j}, eq. (14)")
        self.output("e_x", self._out_get(8), unit="", depends=ph + vel,
                    description="tracking error norm x' Omega x, eq. (17)")
        self.output("e_Phi", self._ephi, unit="",
                    description="parameter error norm Phi' Gamma^-1 Phi, eq. (17), from p_true")
        self.output("resets", lambda: float(self.resets), unit="1",
                    description="number of parameter resets (32)-(33) so far")

    # -- plumbing -----------------------------------------------------------------------------
    def _invalidate_parameters(self):
        """Drop the caches derived from parameters (outputs, psi, est, Gamma, e_Phi)."""
        for name in self.caches:
            setattr(self, name, None)

    def _set_input(self, i):
        # the measured acceleration enters only the update law (do_step), not the outputs of
        # _evaluate: setting it keeps them (saves one evaluation per step)
        return self.item_setter("inp", i, clears=() if i in (4, 5) else ("_out",))

    def _out_get(self, i):
        return self.cached_getter("_out", self._evaluate, i)

    def _gamma_get(self, i):
        source = self.__dict__.get("_gammas_now")
        if source is None:
            source = self._gammas_now = lambda: self._gammas(self.time)
        get = lambda: self._gammas(self.time)[i]     # noqa: E731
        get.armcosim_part = (source, i)              # the ten read as one slice by get_real
        return get

    def _psi(self):
        psi = self._psi_cache
        if psi is None:
            psi = self._psi_cache = [self.psi_given[j] if self.psi_given[j] > 0.0
                                     else gains.default_psi(self.kp[j], self.kv[j]) for j in (0, 1)]
        return psi

    def _est(self):
        est = self._est_cache
        if est is None:
            est = self._est_cache = tuple(i for i, on in enumerate(self.estimate) if on)
        return est

    def _gammas(self, t):
        # Gamma(t) of eq. (34) is read by ten outputs and by the step: evaluate it once per
        # time. With alpha = 0 it does not depend on t (adaptive.gamma_at returns gamma0,
        # saturated), so one evaluation serves the whole run.
        key = t if self.alpha != 0.0 else None
        cached = self._gm_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        gm = [adaptive.gamma_at(t, self.gamma0[i], self.r1[i], self.alpha, self.gamma_max[i])
              for i in range(len(_NAMES))]
        self._gm_cache = (key, gm, [gm[i] for i in self._est()])
        return gm

    def _gammas_estimated(self, t):
        """The entries of :meth:`_gammas` of the estimated parameters, in order (kept with it)."""
        self._gammas(t)
        return self._gm_cache[2]

    def _evaluate(self):
        """(tau1, tau2, e1, e2, de1, de2, ef1, ef2, e_x, m11, m12, m22) at the current inputs."""
        u = self.inp
        e1, e2 = u[6] - u[0], u[7] - u[1]
        de1, de2 = u[8] - u[2], u[9] - u[3]
        psi = self._psi()
        tau1, tau2, m11, m12, m22 = adaptive.computed_torque(
            u[0], u[1], u[2], u[3], e1, e2, de1, de2, u[10], u[11], self.kp, self.kv,
            self.theta, self.geom, self.g)
        ef1, ef2 = de1 + psi[0] * e1, de2 + psi[1] * e2
        ex = gains.tracking_norm((e1, e2), (de1, de2), self.kp, self.kv, psi)
        return (tau1, tau2, e1, e2, de1, de2, ef1, ef2, ex, m11, m12, m22)

    def _ephi(self):
        if self._ephi_cache is None:
            est = self._est()
            p_true = self._ptrue_est
            if p_true is None:
                p_true = self._ptrue_est = [self.p_true[i] for i in est]
            self._ephi_cache = adaptive.estimation_norm(
                p_true, [self.theta[i] for i in est], self._gammas_estimated(self.time))
        return self._ephi_cache

    # -- FMI ------------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time
        self._ephi_cache = None

    def exit_initialization_mode(self):
        problems = []
        for i, on in enumerate(self.estimate):
            if on and not self.p_low[i] <= self.p_high[i]:
                problems.append(f"p_low[{i + 1}] = {self.p_low[i]} > p_high[{i + 1}] = {self.p_high[i]}")
            if on and not self.gamma0[i] > 0.0:
                problems.append(f"gamma0[{i + 1}] must be > 0 for an estimated parameter, got {self.gamma0[i]}")
        for j in (0, 1):
            if not (self.kp[j] > 0.0 and self.kv[j] > 0.0):
                problems.append(f"kp[{j + 1}], kv[{j + 1}] must be > 0, got {self.kp[j]}, {self.kv[j]}")
        if problems:
            msg = "AdaptiveComputedTorque: " + "; ".join(problems)
            self.fail(msg)
            raise ValueError(msg)
        self.theta = list(self.p_hat0)
        self.resets = 0
        self._out = None
        self._invalidate_parameters()

    def do_step(self, current_time, step_size):
        out = self._out if self._out is not None else self._evaluate()
        u = self.inp
        est = self._est()
        try:
            rates = adaptive.parameter_rate(u[0], u[1], u[2], u[3], u[4], u[5], out[6], out[7],
                                            out[9], out[10], out[11], self._gammas_estimated(current_time),
                                            est, self.geom, self.g)
        except ValueError as exc:
            return self.fail(f"AdaptiveComputedTorque: at t = {current_time:.9g} s: {exc}")
        theta = list(self.theta)
        resets = self.resets
        for k, i in enumerate(est):
            value, was_reset = adaptive.reset(theta[i] + step_size * rates[k], self.p_low[i],
                                              self.p_high[i], self.delta)
            theta[i] = value
            resets += was_reset
        if not all(map(math.isfinite, theta)):
            return self.fail(f"AdaptiveComputedTorque: non-finite estimates after the step from "
                             f"t = {current_time:.9g} s: {theta}")
        self.theta = theta
        self.resets = resets
        self.time = current_time + step_size
        self._out = None
        self._ephi_cache = None
        return True
