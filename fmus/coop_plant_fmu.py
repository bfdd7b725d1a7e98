"""CoopArmsPlant: two arms and an object with relative motion (Ge, Huang & Lee 2000, section 4).

Thin adapter over ``armcosim_models.coop``. A two-link arm (manipulator 1, vertical plane)
keeps its tip on the line x_co = y_co (101) drawn on an object that a prismatic
manipulator 2 moves horizontally; the contact force is the multiplier lambda of (101).

Drift control: independent coordinates. Only (theta1, theta2, theta1', theta2') are
integrated (fixed-step RK4, ``n_substeps`` per communication step, inputs held); the object
position is computed from (109), so (101) holds to rounding. Each evaluation solves the three
equations of (112) for (theta1'', theta2'', lambda) together. ``phi``, ``dphi``, ``ddphi`` and
``dyn_residual`` report what is left of the constraint and of the unreduced equations (16).

Parameters: ``use_paper_P`` chooses the paper's printed P = [0.6 0.04 0.3 0.44 0.15 0.06
0.06] (then the masses/inertias below are not used, M2 = p6/d1) or the P computed from
m1, m2, I1, I2, l1, l2, M2, g. The initial state (theta0, dtheta0, x0, dx0) must satisfy
(101) and its rate to 1e-9, or initialisation fails with the values required.
"""
import math

from armcosim_fmu_support import DeclaringSlave, indexed
from armcosim_models import coop
from armcosim_models.coop_trajectory import desired_joint_trajectory


class CoopArmsPlant(DeclaringSlave):
    author = "armcosim"
    caches = ("_P", "_acc")
    description = ("Two arms and an object with relative motion, Ge, Huang & Lee 2000 "
                   "eqs. (98)-(112), independent coordinates")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        g0, m0 = coop.CoopGeometry(), coop.CoopInertia()
        des = desired_joint_trajectory(0.0)
        self.geom = {"d1": g0.d1, "d2": g0.d2, "a": g0.a, "b": g0.b}
        self.mass = {"m1": m0.m1, "m2": m0.m2, "I1": m0.I1, "I2": m0.I2, "l1": m0.l1,
                     "l2": m0.l2, "M2": m0.M2, "g": m0.g}
        self.use_paper_P = True
        self.theta0 = [float(des.q[0]), float(des.q[1])]
        self.dtheta0 = [float(des.qd[0]), float(des.qd[1])]
        self.obj0 = [float(des.x), float(des.xd)]            # x0, dx0
        self.n_substeps = 1
        self.tau = [0.0, 0.0, 0.0]                            # tau[1], tau[2] (N.m), f2 (N)
        self.x = [self.theta0[0], self.theta0[1], self.dtheta0[0], self.dtheta0[1]]
        self.time = 0.0
        self._P = None
        self._acc = None
        self.state_fields = ("geom", "mass", "use_paper_P", "theta0", "dtheta0", "obj0",
                             "n_substeps", "tau", "x", "time")

        self.keyed_parameters("geom", (
            ("d1", "length of link 1 of manipulator 1"), ("d2", "length of link 2 of manipulator 1"),
            ("a", "horizontal offset of manipulator 1's base from the world origin, eq. (98)"),
            ("b", "height of the object frame origin, eq. (100)")), unit="m", nonnegative=("d1", "d2"))
        self.keyed_parameters("mass", (("l1", "m", "distance of link 1's mass centre from its joint"),
                                       ("l2", "m", "distance of link 2's mass centre from its joint"),
                                       ("m1", "kg", "mass of link 1"), ("m2", "kg", "mass of link 2"),
                                       ("I1", "kg.m2", "inertia of link 1 about its mass centre"),
                                       ("I2", "kg.m2", "inertia of link 2 about its mass centre"),
                                       ("M2", "kg", "mass of manipulator 2 with the object"),
                                       ("g", "m/s2", "gravitational acceleration (along -y)")),
                              suffix=" (used when use_paper_P = false)", nonnegative=True)
        self.parameter("use_paper_P", lambda: self.use_paper_P, self._set_paper, unit="",
                       type_name="Boolean",
                       description="true: the paper's printed P = [0.6 0.04 0.3 0.44 0.15 0.06 0.06]; "
                                   "false: P computed from the masses and inertias")
        self.vector_parameter("theta0", 2, unit="rad", description="initial angle of joint {j} of manipulator 1")
        self.vector_parameter("dtheta0", 2, unit="rad/s",
                              description="initial angular velocity of joint {j} of manipulator 1")
        self.parameter("x0", self.item_getter("obj0", 0), self.item_setter("obj0", 0), unit="m",
                       description="initial object position q2; must equal eq. (109) at theta0 (1e-9 m)")
        self.parameter("dx0", self.item_getter("obj0", 1), self.item_setter("obj0", 1), unit="m/s",
                       description="initial object velocity; must equal L3 dtheta0, eq. (18) (1e-9 m/s)")
        self.parameter("n_substeps", lambda: self.n_substeps, self.attr_setter("n_substeps", convert=int, clears=()), unit="1",
                       type_name="Integer", minimum=1, description="RK4 sub-steps per communication step")

        self.vector_input("tau", 2, "tau", self._set_tau, unit="N.m",
                          description="torque at joint {j} of manipulator 1")
        self.input("f2", self.item_getter("tau", 2), self._set_tau(2), unit="N",
                   description="force of manipulator 2 (prismatic joint)")
        ins = (indexed("tau", 1), indexed("tau", 2), "f2")

        self.joint_outputs(("theta", "dtheta", "ddtheta"), (
            "angle of joint {j} of manipulator 1 (joint 1 from the x axis)",
            "angular velocity of joint {j} of manipulator 1",
            "angular acceleration of joint {j} at the current inputs, eq. (112)"), depends=ins)
        self.output("x", lambda: self._kin()[0], unit="m",
                    description="object position q2 (manipulator 2 joint), eq. (109)")
        self.output("dx", lambda: self._kin()[1], unit="m/s", description="object velocity, eq. (18)")
        self.output("ddx", self._acc_getter(3), unit="m/s2", depends=ins,
                    description="object acceleration at the current inputs, eq. (19)")
        self.output("tip_x", lambda: self._kin()[2], unit="m",
                    description="tip of manipulator 1 in world coordinates, x, eq. (98)")
        self.output("tip_y", lambda: self._kin()[3], unit="m",
                    description="tip of manipulator 1 in world coordinates, y, eq. (98)")
        self.output("tip_xo", lambda: self._kin()[4], unit="m",
                    description="tip in the object frame, x_co, eq. (99)")
        self.output("tip_yo", lambda: self._kin()[5], unit="m",
                    description="tip in the object frame, y_co, eq. (99)")
        self.output("lambda", self._acc_getter(2), unit="N", depends=ins,
                    description="contact force multiplier lambda (f_c = n_c lambda), eqs. (11), (112)")
        self.output("phi", lambda: self._kin()[6], unit="m",
                    description="constraint residual Phi = x_co - y_co, eq. (101)")
        self.output("dphi", lambda: self._kin()[7], unit="m/s",
                    description="velocity-level constraint residual dPhi/dt")
        self.output("ddphi", self._acc_getter(4), unit="m/s2", depends=ins,
                    description="acceleration-level constraint residual at the current inputs")
        self.output("dyn_residual", self._acc_getter(5), unit="1", depends=ins,
                    description="max-norm of the unreduced equations (16) at the solved motion (N.m or N)")
        self.output("energy", self._energy, unit="J",
                    description="kinetic plus potential energy (potential zero at y = 0)")

    # -- variable plumbing --------------------------------------------------------------------

    def _set_paper(self, value):
        self.use_paper_P = bool(value)
        self._P = None
        self._acc = None

    def _set_tau(self, j):
        return self.item_setter("tau", j, clears=("_acc",))

    def _geometry(self):
        g = self.geom
        return coop.CoopGeometry(d1=g["d1"], d2=g["d2"], a=g["a"], b=g["b"])

    def _params(self):
        if self._P is None:
            m = self.mass
            inertia = coop.CoopInertia(m1=m["m1"], m2=m["m2"], I1=m["I1"], I2=m["I2"],
                                       l1=m["l1"], l2=m["l2"], M2=m["M2"], g=m["g"])
            self._P = tuple(float(v) for v in coop.plant_P(
                parameter_set="paper" if self.use_paper_P else "physical",
                inertia=inertia, geometry=self._geometry()))
        return self._P

    def _kin(self):
        """(x, dx, tip_x, tip_y, tip_xo, tip_yo, phi, dphi) from the state."""
        geo = self._geometry()
        q, w = (self.x[0], self.x[1]), (self.x[2], self.x[3])
        x = coop.object_from_arm(q, geo)
        xd = coop.object_rates(q, w, (0.0, 0.0), geo)[0]
        xc, yc = coop.tip_position(q, geo)
        xco, yco = coop.tip_in_object(q, x, geo)
        phi, dphi, _ = coop.constraint_residuals(q, w, (0.0, 0.0), x, xd, 0.0, geo)
        return (x, xd, xc, yc, xco, yco, phi, dphi)

    def _acc_getter(self, i):
        def get():
            if self._acc is None:
                self._acc = self._accelerations()
            return self._acc[i]
        return get

    def _accelerations(self):
        """(ddtheta1, ddtheta2, lambda, ddx, ddphi, dyn_residual) at the state and inputs."""
        geo, P = self._geometry(), self._params()
        q, w = (self.x[0], self.x[1]), (self.x[2], self.x[3])
        a1, a2, lam = coop.constrained_dynamics(q, w, self.tau, P, geo)
        x = coop.object_from_arm(q, geo)
        xd, xdd = coop.object_rates(q, w, (a1, a2), geo)
        ddphi = coop.constraint_residuals(q, w, (a1, a2), x, xd, xdd, geo)[2]
        res = coop.dynamics_residual(q, w, (a1, a2), lam, self.tau, P, geo)
        return (a1, a2, lam, xdd, ddphi, float(max(abs(v) for v in res)))

    def _energy(self):
        return coop.mechanical_energy((self.x[0], self.x[1]), (self.x[2], self.x[3]),
                                      self._params(), self._geometry())

    # -- FMI ------------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def exit_initialization_mode(self):
        try:
            geo = self._geometry()
            if not (geo.d1 > 0 and geo.d2 > 0):
                raise coop.CoopParameterError(f"d1, d2 must be > 0, got {geo.d1}, {geo.d2}")
            coop.check_P(self._params(), geo)
            coop.check_consistent_state(self.theta0, self.dtheta0, self.obj0[0], self.obj0[1], geo)
        except ValueError as exc:
            msg = f"CoopArmsPlant: {exc}"
            self.fail(msg)
            raise ValueError(msg) from exc
        self.x = [self.theta0[0], self.theta0[1], self.dtheta0[0], self.dtheta0[1]]
        self._acc = None

    def do_step(self, current_time, step_size):
        n = max(1, self.n_substeps)
        h = step_size / n
        tau = tuple(self.tau)
        P, geo = self._params(), self._geometry()
        x = tuple(self.x)
        try:
            for _ in range(n):
                x = coop.plant_rk4_step(x, h, tau, P, geo)
        except (ValueError, ZeroDivisionError, OverflowError) as exc:
            return self.fail(f"CoopArmsPlant: step from t = {current_time:.9g} s failed: {exc}")
        if not all(math.isfinite(v) for v in x):
            return self.fail(f"CoopArmsPlant: non-finite state after the step from t = "
                             f"{current_time:.9g} s with tau = {tau}: {x}")
        self.x = [float(v) for v in x]
        self.time = current_time + step_size
        self._acc = None
        return True
