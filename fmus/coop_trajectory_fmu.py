"""CoopTrajectory: desired object path, tip path on the object, contact force and joint
trajectory of Ge, Huang & Lee 2000, section 4.

Thin adapter over ``armcosim_models.coop_trajectory``: object path (114)
x_o = c_o + A_o sin(w_o t + phi_o), tip path on the object (113)
x_co = y_co = A_co cos(w_co t + phi_co), lambda_d, and q_d, q_d', q_d'' from the inverse
kinematics (102)-(107) (with (107) corrected) and exact derivatives through the Jacobian.
Outputs depend on time only. A path that leaves the reach of manipulator 1 (or comes within
|sin theta2| < 1e-3 of its singular boundary) over [start, stop] fails at initialisation
with the time, the point and the reach.
"""
import math

from armcosim_fmu_support import TrajectorySlave
from armcosim_models import coop, coop_trajectory as ct


class CoopTrajectory(TrajectorySlave):
    author = "armcosim"
    description = "Object path (114), tip path on the object (113), lambda_d and inverse kinematics (102)-(107), Ge 2000"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        p0, g0 = ct.CoopPath(), coop.CoopGeometry()
        self.p = {k: float(getattr(p0, k)) for k in ct.CoopPath._fields
                  if k not in ("elbow", "lambda_d")}
        self.p["lambda_d0"] = float(p0.lambda_d)
        self.geom = {"d1": g0.d1, "d2": g0.d2, "a": g0.a, "b": g0.b}
        self.q = [0.0] * 17
        self.state_fields = ("p", "geom", "elbow", "time", "stop", "q", "initialized")
        self.keyed_parameters("p", (
                ("obj_offset", "m", "object path (114): offset c_o (paper 0.1)"),
                ("obj_amplitude", "m", "object path (114): amplitude A_o of the sine (paper -0.1)"),
                ("obj_omega", "rad/s", "object path (114): angular frequency w_o (paper 4)"),
                ("obj_phase", "rad", "object path (114): phase phi_o (paper 12)"),
                ("tip_amplitude", "m", "tip path on the object (113): amplitude A_co of the cosine (paper -1/12)"),
                ("tip_omega", "rad/s", "tip path on the object (113): angular frequency w_co (paper 1)"),
                ("tip_phase", "rad", "tip path on the object (113): phase phi_co (paper 2)"),
                ("lambda_d0", "N", "desired contact force, constant (paper 2)")))
        self.keyed_parameters("geom", (("d1", "length of link 1 of manipulator 1"),
                                       ("d2", "length of link 2 of manipulator 1"),
                                       ("a", "horizontal offset of manipulator 1's base, eq. (98)"),
                                       ("b", "height of the object frame origin, eq. (100)")),
                              unit="m", nonnegative=("d1", "d2"))
        self.parameter("elbow", lambda: self.elbow, self.attr_setter("elbow", convert=int), unit="1", type_name="Integer",
                       minimum=-1, maximum=1,
                       description="branch of eq. (105): +1 gives sin(theta2) > 0, -1 the mirrored branch")
        outs = (("theta_d", "rad", "desired angle of joint {j}"),
                ("dtheta_d", "rad/s", "desired angular velocity of joint {j}"),
                ("ddtheta_d", "rad/s2", "desired angular acceleration of joint {j}"))
        for k, (name, unit, desc) in enumerate(outs):
            self.vector_output(name, 2, lambda i, k=k: self._qget(2 * k + i), unit=unit,
                               description=desc + " of manipulator 1, eqs. (102)-(107)")
        for i, (name, unit, desc) in enumerate((
                ("x_d", "m", "desired object position, eq. (114)"),
                ("dx_d", "m/s", "desired object velocity"),
                ("ddx_d", "m/s2", "desired object acceleration"),
                ("xco_d", "m", "desired tip position on the object x_co = y_co, eq. (113)"),
                ("dxco_d", "m/s", "desired tip velocity on the object"),
                ("ddxco_d", "m/s2", "desired tip acceleration on the object"),
                ("tip_x_d", "m", "desired tip position in world coordinates, x"),
                ("tip_y_d", "m", "desired tip position in world coordinates, y"),
                ("lambda_d", "N", "desired contact force lambda_d"),
                ("reach_margin", "m", "d1 + d2 minus the distance of the desired tip from the arm base"),
                ("sin_theta2_d", "1", "sin(theta2_d): distance from the singular configuration"))):
            self.output(name, self._qget(6 + i), unit=unit, description=desc)

    # -- plumbing -----------------------------------------------------------------------------
    def _path(self):
        p = dict(self.p)
        return ct.CoopPath(elbow=float(self.elbow), lambda_d=p.pop("lambda_d0"), **p)

    def _geometry(self):
        g = self.geom
        return coop.CoopGeometry(d1=g["d1"], d2=g["d2"], a=g["a"], b=g["b"])

    def _values(self, t):
        path, geo = self._path(), self._geometry()
        d = ct.desired_joint_trajectory(t, path, geo, min_sin=1e-3)
        _, xcod, xcodd = ct.tip_path_on_object(t, path)
        X = d.tip[0] - geo.a
        return [float(v) for v in (
            d.q[0], d.q[1], d.qd[0], d.qd[1], d.qdd[0], d.qdd[1], d.x, d.xd, d.xdd,
            d.tip_obj, xcod, xcodd, d.tip[0], d.tip[1], d.lambda_d,
            geo.d1 + geo.d2 - math.hypot(X, d.tip[1]), math.sin(d.q[1]))]

    # -- FMI ------------------------------------------------------------------------------------
    def exit_initialization_mode(self):
        self._check_elbow()
        path, geo = self._path(), self._geometry()
        omegas = [abs(w) for w in (path.obj_omega, path.tip_omega) if w != 0.0]
        horizon = (self.stop - self.time if self.stop is not None and self.stop > self.time
                   else 2.0 * math.pi / min(omegas) if omegas else 0.0)
        n = max(2, min(200001, int(horizon / 1e-3) + 1))
        try:
            # checked from t = start: shift the phases so that the report's t = 0 is start
            shifted = path._replace(obj_phase=path.obj_phase + path.obj_omega * self.time,
                                    tip_phase=path.tip_phase + path.tip_omega * self.time)
            ct.path_reach_report(horizon, shifted, geo, n=n, min_sin=1e-3)
            self._evaluate(self.time)
        except ct.UnreachablePathError as exc:
            if exc.time is not None:
                exc = ct.UnreachablePathError(time=exc.time + self.time, point=exc.point,
                                              distance=exc.distance, reach=exc.reach,
                                              margin=exc.margin)
            msg = f"CoopTrajectory: {exc}"
            self.fail(msg)
            raise ValueError(msg) from exc
        except ValueError as exc:
            msg = f"CoopTrajectory: {exc}"
            self.fail(msg)
            raise
        self.initialized = True
