"""EllipseTrajectory: the desired elliptical tip path of Fotouhi 1999 eq. (36) in joint space.

Thin adapter over ``armcosim_models.kinematics``: exact φ_d, φ̇_d, φ̈_d through the
Jacobian (section 4.1 inverse kinematics, elbow branch selectable). Outputs depend on time
only. An ellipse that leaves the workspace fails at initialisation with the time, the point
and the reach.
"""
from armcosim_fmu_support import TrajectorySlave
from armcosim_models import kinematics


class EllipseTrajectory(TrajectorySlave):
    author = "armcosim"
    description = "Elliptical task-space trajectory and exact inverse kinematics, Fotouhi 1999 eq. (36)"
    caches = TrajectorySlave.caches + ("_args",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.p = {"y0": 0.5, "z0": 0.5, "a": 0.5, "b": 0.23, "theta": 0.7853981633974483,
                  "omega": 0.5, "l1": 1.0, "l2": 1.0}
        self.q = [0.0] * 8        # phi1, phi2, dphi1, dphi2, ddphi1, ddphi2, y, z
        self._args = None         # the ellipse's parameters in the order of ellipse_joint_trajectory
        self.state_fields = ("p", "elbow", "time", "q", "initialized")
        self.keyed_parameters("p", (("y0", "m", "ellipse centre, y"),
                                    ("z0", "m", "ellipse centre, z"),
                                    ("a", "m", "semi-axis along the rotated y axis"),
                                    ("b", "m", "semi-axis along the rotated z axis"),
                                    ("theta", "rad", "rotation of the ellipse from the y axis"),
                                    ("omega", "rad/s", "manoeuvre frequency"),
                                    ("l1", "m", "length of the shoulder link"),
                                    ("l2", "m", "length of the elbow link")),
                              nonnegative=("a", "b", "l1", "l2"))
        self.parameter("elbow", lambda: self.elbow, self.attr_setter("elbow", convert=int), unit="1", type_name="Integer",
                       minimum=-1, maximum=1,
                       description="elbow branch: +1 gives phi2 >= 0 (paper), -1 the mirrored branch")
        for k, (name, unit, desc) in enumerate((("phi_d", "rad", "desired angle of joint {j}"),
                                                ("dphi_d", "rad/s", "desired angular velocity of joint {j}"),
                                                ("ddphi_d", "rad/s2", "desired angular acceleration of joint {j}"))):
            self.vector_output(name, 2, lambda i, k=k: self._qget(2 * k + i), unit=unit, description=desc)
        self.output("y_d", self._qget(6), unit="m", description="desired tip position, y")
        self.output("z_d", self._qget(7), unit="m", description="desired tip position, z")

    def _values(self, t):
        args = self._args        # dropped by every parameter's setter (caches)
        if args is None:
            p = self.p
            args = self._args = (p["y0"], p["z0"], p["a"], p["b"], p["theta"], p["omega"], p["l1"],
                                 p["l2"], self.elbow)
        return list(kinematics.ellipse_joint_trajectory(t, *args))

    def exit_initialization_mode(self):
        p = self.p
        self._check_elbow()
        try:
            kinematics.check_ellipse_reachable(p["y0"], p["z0"], p["a"], p["b"], p["theta"],
                                               p["l1"], p["l2"], omega=p["omega"] or 1.0)
            self._evaluate(self.time)
        except ValueError as exc:
            self.fail(f"EllipseTrajectory: {exc}")
            raise
        self.initialized = True
