"""TwoLinkArm: the two-link rigid manipulator of Fotouhi et al. 1999 as an FMI 2.0 CS slave.

Thin adapter over ``armcosim_models.tlrm`` (eq. (1)-(2), Appendix 2). The state
(φ1, φ2, φ̇1, φ̇2) is integrated over each communication step with a fixed-step RK4 of
``n_substeps`` sub-steps, the torque held constant; the state advances only when the new
state is finite.

Outputs ``ddphi[i]`` are the accelerations at the current state *and the current torque
input* (direct feedthrough from ``tau``); ``ddphi_lag[i]`` are the accelerations at the
current state under the torque held over the last step (no feedthrough).
"""
import math

from armcosim_fmu_support import DeclaringSlave, indexed
from armcosim_models import tlrm


class TwoLinkArm(DeclaringSlave):
    author = "armcosim"
    caches = ("_p", "_acc", "_mq", "_tip_cache")
    description = "Two-link rigid manipulator, Fotouhi et al. 1999 eq. (2) and Appendix 2"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        d = tlrm.ArmParameters()
        self.geom = [d.l1, d.l2, d.lc1, d.lc2]
        self.mass = {"m1": d.m1, "m2": d.m2, "I1": d.I1, "I2": d.I2, "m_a": d.m_a, "m_b": d.m_b}
        self.g = d.g
        self.friction = [0.0, 0.0, 0.0, 0.0]          # fv1, fv2, fc1, fc2
        self.phi0 = [0.0, 0.0]
        self.dphi0 = [0.0, 0.0]
        self.n_substeps = 1
        self.tau = [0.0, 0.0]
        self.tau_held = [0.0, 0.0]
        self.x = [0.0, 0.0, 0.0, 0.0]
        self.time = 0.0
        self.ddphi_lag = [0.0, 0.0]
        self.initialized = False
        self._acc = None
        self._mq = None
        self._p = None
        self._tip_cache = None
        self.state_fields = ("geom", "mass", "g", "friction", "phi0", "dphi0", "n_substeps",
                             "tau", "tau_held", "x", "time", "ddphi_lag", "initialized")

        for i, (name, desc) in enumerate((("l1", "length of the shoulder link"),
                                          ("l2", "length of the elbow link"),
                                          ("lc1", "centre of mass of the shoulder link from its joint"),
                                          ("lc2", "centre of mass of the elbow link from its joint"))):
            self.parameter(name, self.item_getter("geom", i), self.item_setter("geom", i),
                           unit="m", description=desc, minimum=0.0)
        self.keyed_parameters("mass", (("m1", "kg", "mass of the shoulder link"),
                                       ("m2", "kg", "mass of the elbow link"),
                                       ("I1", "kg.m2", "inertia of the shoulder link about its centre of mass"),
                                       ("I2", "kg.m2", "inertia of the elbow link about its centre of mass"),
                                       ("m_a", "kg", "point mass at the elbow joint"),
                                       ("m_b", "kg", "payload: point mass at the tip")),
                              suffix=" (tunable)", tunable=True, nonnegative=True)
        self.parameter("g", lambda: self.g, self.attr_setter("g", clears=("_acc", "_mq")), unit="m/s2",
                       description="gravitational acceleration (along -z)")
        self.vector_parameter("fv", 2, attr="friction", unit="N.m.s/rad", tunable=True, minimum=0.0,
                              description="viscous friction coefficient of joint {j}")
        self.vector_parameter("fc", 2, attr="friction", first=2, unit="N.m", tunable=True, minimum=0.0,
                              description="Coulomb friction torque of joint {j}")
        for j in (1, 2):
            self.parameter(indexed("phi0", j), self.item_getter("phi0", j - 1),
                           self._initial_setter("phi0", j - 1, j - 1), unit="rad",
                           description=f"initial angle of joint {j}")
        for j in (1, 2):
            self.parameter(indexed("dphi0", j), self.item_getter("dphi0", j - 1),
                           self._initial_setter("dphi0", j - 1, j + 1), unit="rad/s",
                           description=f"initial angular velocity of joint {j}")
        self.parameter("n_substeps", lambda: self.n_substeps, self.attr_setter("n_substeps", convert=int, clears=()), unit="1",
                       type_name="Integer", minimum=1,
                       description="RK4 sub-steps per communication step")
        self.vector_input("tau", 2, "tau", self._set_tau, unit="N.m", description="torque of the motor at joint {j}")
        taus = (indexed("tau", 1), indexed("tau", 2))
        self.joint_outputs(("phi", "dphi", "ddphi"), (
            "angle of joint {j} (joint 1 from the y axis, joint 2 relative to link 1)",
            "angular velocity of joint {j}",
            "angular acceleration of joint {j} at the current torque input"), depends=taus)
        self.vector_output("ddphi_lag", 2, self._lag_getter, unit="rad/s2", initial_depends=taus,
                           description="angular acceleration of joint {j} under the torque of the last step")
        tip = self._tip
        tip_y, tip_z = (lambda: tip()[0]), (lambda: tip()[1])
        tip_y.armcosim_part, tip_z.armcosim_part = (tip, 0), (tip, 1)      # read as one slice by get_real
        self.output("tip_y", tip_y, unit="m", description="tip position, y")
        self.output("tip_z", tip_z, unit="m", description="tip position, z (up)")
        self.output("energy", self._energy, unit="J",
                    description="kinetic plus potential energy (potential zero at z = 0)")

    # -- variable plumbing --------------------------------------------------------------------

    def _initial_setter(self, attr, key, state_index):
        """Setter of an initial-state parameter: until initialisation ends the state follows
        it, so outputs read in initialisation mode are the initial values (FMI 2.0)."""
        plain = self.item_setter(attr, key)

        def set_value(value):
            plain(value)
            if not self.initialized:
                self.x[state_index] = value
        return set_value

    def _lag_getter(self, j):
        acc = self._acc_getter(j)
        # before initialisation ends there is no last step: the acceleration at the current torque
        get = lambda: self.ddphi_lag[j] if self.initialized else acc()     # noqa: E731
        get.armcosim_part = (self.item_source("ddphi_lag"), j)               # once initialised
        return get

    def _set_tau(self, j):
        return self.item_setter("tau", j, clears=("_acc",))

    def _acc_getter(self, j):
        get = lambda: self._accelerations()[j]      # noqa: E731
        source = self.__dict__.setdefault("_acc_source", self._accelerations)
        get.armcosim_part = (source, j)                 # the two read as one slice by get_real
        return get

    def _accelerations(self):
        """``tlrm.forward_dynamics`` at the current state and torque (the feedthrough outputs),
        from :meth:`_mass_and_bias`: the same operations."""
        if self._acc is None:
            m11, m12, m22, q1, q2 = self._mass_and_bias()
            self._acc = tlrm.solve2(m11, m12, m22, self.tau[0] - q1, self.tau[1] - q2)
        return self._acc

    def _mass_and_bias(self):
        """M and Q at the current state (``tlrm.mass_and_bias``): kept until the state, the
        parameters or g change, so that the feedthrough accelerations at a new torque, the
        energy and the end of a step share one evaluation (``_acc`` is
        ``tlrm.forward_dynamics`` at the current state and torque, computed from it: the same
        operations)."""
        if self._mq is None:
            x = self.x
            self._mq = tlrm.mass_and_bias(x[0], x[1], x[2], x[3], self._params(), self.g, self.friction)
        return self._mq

    def _params(self):
        if self._p is None:
            m = self.mass
            self._p = tlrm.base_parameters(tlrm.ArmParameters(
                l1=self.geom[0], l2=self.geom[1], lc1=self.geom[2], lc2=self.geom[3],
                m1=m["m1"], m2=m["m2"], I1=m["I1"], I2=m["I2"], m_a=m["m_a"], m_b=m["m_b"]))
        return self._p

    def _tip(self):
        # tip_y and tip_z are read together at every communication point: one evaluation
        if self._tip_cache is None:
            self._tip_cache = self._fk(self.x[0], self.x[1])
        return self._tip_cache

    def _fk(self, a, b):
        l1, l2 = self.geom[0], self.geom[1]
        return (l1 * math.cos(a) + l2 * math.cos(a + b), l1 * math.sin(a) + l2 * math.sin(a + b))

    def _energy(self):
        m11, m12, m22, _, _ = self._mass_and_bias()     # M depends on phi2 and p only
        return tlrm.energy_with_inertia(m11, m12, m22, self.x[0], self.x[1], self.x[2], self.x[3],
                                        self._params(), self.g)

    # -- FMI ------------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def exit_initialization_mode(self):
        self.x = [self.phi0[0], self.phi0[1], self.dphi0[0], self.dphi0[1]]
        self._acc = None
        self._mq = None
        self._tip_cache = None
        self.tau_held = list(self.tau)
        self.ddphi_lag = list(self._accelerations())
        self.initialized = True

    def do_step(self, current_time, step_size):
        n = max(1, self.n_substeps)
        h = step_size / n
        tau1, tau2 = self.tau
        p, g, fr = self._params(), self.g, self.friction
        x = tuple(self.x)
        k1 = self._acc      # forward_dynamics here at this torque, if the feedthrough output was read
        try:
            for i in range(n):
                x = tlrm.rk4_step(x, h, tau1, tau2, p, g, fr, k1 if i == 0 else None)
            # forward_dynamics at the new state, its M and Q kept for the outputs read next
            mq = tlrm.mass_and_bias(x[0], x[1], x[2], x[3], p, g, fr)
            acc = tlrm.solve2(mq[0], mq[1], mq[2], tau1 - mq[3], tau2 - mq[4])
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            return self.fail(f"TwoLinkArm: step from t = {current_time:.9g} s failed: {exc}")
        fin = math.isfinite
        if not (fin(x[0]) and fin(x[1]) and fin(x[2]) and fin(x[3]) and fin(acc[0]) and fin(acc[1])):
            return self.fail(f"TwoLinkArm: non-finite state after the step from t = "
                             f"{current_time:.9g} s with tau = ({tau1:.6g}, {tau2:.6g}) N.m: {x}")
        self.x = list(x)
        self.tau_held = [tau1, tau2]
        self.ddphi_lag = list(acc)
        self.time = current_time + step_size
        self._mq = mq
        self._acc = acc         # the new state under the torque held: until a torque is set
        self._tip_cache = None
        return True
