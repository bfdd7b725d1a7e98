"""CoopRBFController: RBF neural-network adaptive motion/force controller of Ge, Huang & Lee
2000, section 3.2 (numbers of section 4.2), for the two-arm example of section 4.

Thin adapter over ``armcosim_models.coop_rbf``: 15 Gaussian RBF networks (70) estimate every
element of M^1 (3x2), C^1 (3x2) and G^1 (3) (72)-(80); control law (81) with L^{-T} read as
L (L^T L)^-1 and sgn(r) softened to sat(r / boundary) (remark 5); weight updates (86)-(88);
the integral z of the force error e_lambda = lambda_d - lambda as in the model-based
controller. Over a communication step the weights and z advance by explicit Euler with the
inputs held.

Same inputs and the same actuator outputs (``tau[1]``, ``tau[2]`` in N.m, ``f2`` in N) as
CoopAdaptiveController, and the same monitoring names ``e``, ``r``, ``e_lambda``,
``force_integral``, ``lambda_cmd``, ``V``, so a scenario swaps the two controllers by its
``fmu = "..."`` line (and the controller's parameters). ``V`` here is only the tracking term
1/2 r^T M_L r of the Lyapunov function (89) (the weight-error terms need the unknown optimal
weights). ``p_true`` feeds the monitoring outputs only (V and the true norms ||M^1||, ||C^1||,
||G^1|| of figures 10-12), never the control.

Defaults: section 4.2 (K_e = 20 I, K = 15 I, k_lambda = 15, boundary 0.01, Gamma = 0.1,
Q = 0.2, U = 5, 120 nodes per network over q in [-1.2, 1.7] rad, q' in [-1, 1] rad/s) and our
choices (docs/paper-notes.md (Ge 2000, RBF controller)): grids 10 x 12 (M, G) and 5 x 6 x 2 x 2 (C),
sigma^2 = 40, K_s = 0.5 N.m, initial weights 0.
"""
import json
import math

import numpy as np

from armcosim_fmu_support import indexed
from armcosim_models import coop, coop_rbf as cr
from coop_controller import P_DESC, P_UNITS, CoopController


class CoopRBFController(CoopController):
    author = "armcosim"
    description = ("RBF neural-network adaptive motion/force controller, Ge, Huang & Lee 2000 "
                   "eqs. (70)-(81), (86)-(88)")
    law = "(81)"
    estimates = "w"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        k0 = cr.PAPER_RBF_GAINS
        self.init_interface(k0)
        self.Ks = list(k0.Ks)
        self.rates = {"boundary": k0.boundary, "Gamma": k0.Gamma, "Q": k0.Q, "U": k0.U}
        self.net_par = {"sigma2": cr.DEFAULT_SIGMA2, "sigma2_z": cr.DEFAULT_SIGMA2,
                        "q_min": cr.PAPER_Q_RANGE[0], "q_max": cr.PAPER_Q_RANGE[1],
                        "dq_min": cr.PAPER_QD_RANGE[0], "dq_max": cr.PAPER_QD_RANGE[1], "w0": 0.0}
        self.grid_q = list(cr.PAPER_GRID_Q)
        self.grid_z = list(cr.PAPER_GRID_Z)
        self.p_true = list(coop.PAPER_P)
        self._net = None
        self.w = cr.initial_weights(self._network())
        self.state_fields = ("Ke", "K", "k_lambda", "Ks", "rates", "net_par", "grid_q", "grid_z",
                             "p_true", "geom", "inp", "w", "z", "time")

        self.declare_tracking_gains()
        self.vector_parameter("Ks", 2, unit="N.m", minimum=0.0,
                              description="diagonal entry {j} of the robust gain K_s, eq. (81) (paper: not given)")
        self.declare_force_gain()
        for name, unit, desc in (
                ("boundary", "rad/s", "boundary layer Delta: sgn(r) of (81) replaced by sat(r / Delta), remark 5"),
                ("Gamma", "1", "learning rate Gamma_kij of the M^1 networks, eq. (86)"),
                ("Q", "1", "learning rate Q_kij of the C^1 networks, eq. (87)"),
                ("U", "1", "learning rate U_kij of the G^1 networks, eq. (88)")):
            self.parameter(name, self.item_getter("rates", name), self.item_setter("rates", name), unit=unit,
                           minimum=0.0, description=desc)
        for name, unit, desc in (
                ("sigma2", "1", "variance sigma^2 of the Gaussians (70) of the M^1 and G^1 networks (rad^2)"),
                ("sigma2_z", "1", "variance sigma^2 of the Gaussians (70) of the C^1 networks "
                                  "(input (q, q'), rad^2 and (rad/s)^2; paper: the same as sigma2)"),
                ("q_min", "rad", "lower end of the angle range covered by the centres (paper -1.2)"),
                ("q_max", "rad", "upper end of the angle range covered by the centres (paper 1.7)"),
                ("dq_min", "rad/s", "lower end of the rate range covered by the centres (paper -1)"),
                ("dq_max", "rad/s", "upper end of the rate range covered by the centres (paper 1)"),
                ("w0", "1", "initial value of every network weight")):
            self.parameter(name, self.item_getter("net_par", name), self._set_net("net_par", name), unit=unit,
                           minimum=0.0 if name.startswith("sigma") else None, description=desc)
        for i, axis in enumerate(("theta1", "theta2")):
            self.parameter(indexed("grid_q", i + 1), self.item_getter("grid_q", i), self._set_net("grid_q", i),
                           unit="1", type_name="Integer", minimum=1,
                           description=f"grid nodes along {axis} for the M^1 and G^1 networks (input q)")
        for i, axis in enumerate(("theta1", "theta2", "dtheta1", "dtheta2")):
            self.parameter(indexed("grid_z", i + 1), self.item_getter("grid_z", i), self._set_net("grid_z", i),
                           unit="1", type_name="Integer", minimum=1,
                           description=f"grid nodes along {axis} for the C^1 networks (input (q, q'))")
        for k in range(1, 8):
            i = k - 1
            self.parameter(indexed("p_true", k), self.item_getter("p_true", i), self.item_setter("p_true", i),
                           unit=P_UNITS[i], tunable=True,
                           description=f"true p{k} = {P_DESC[i]}, for the monitoring outputs only")
        self.declare_geometry()
        pos, vel = self.declare_inputs()
        th, dth = pos[:2], vel[:2]
        self.declare_commands(pos, vel)
        self.declare_errors()
        self.output("V", self._out_get(8), unit="J", depends=pos + vel,
                    description="tracking term 1/2 r^T M_L r of the Lyapunov function (89), with p_true "
                                "(the weight-error terms need the unknown optimal weights)")
        self.vector_output("robust", 2, lambda i: self._out_get(9 + i), unit="N.m", depends=self.joint_motion,
                           description="robust term K_s sat(r / boundary) of joint {j}, eq. (81)")
        for i, (name, unit, deps, desc) in enumerate((
                ("M_hat_norm", "kg.m2", th, "Frobenius norm of the network estimate M_hat^1(q), eq. (78)"),
                ("C_hat_norm", "kg.m2", th + dth, "Frobenius norm of the network estimate C_hat^1(q, dq), eq. (79)"),
                ("G_hat_norm", "N.m", th, "Frobenius norm of the network estimate G_hat^1(q), eq. (80)"),
                ("M_norm", "kg.m2", th, "Frobenius norm of the true M^1(q) from p_true (monitoring), eq. (20)"),
                ("C_norm", "kg.m2", th + dth, "Frobenius norm of the true C^1(q, dq) from p_true (monitoring), eq. (20)"),
                ("G_norm", "N.m", th, "Frobenius norm of the true G^1(q) from p_true (monitoring), eq. (20)"),
                ("M_err_norm", "kg.m2", th, "Frobenius norm of M_hat^1 - M^1 (monitoring)"),
                ("C_err_norm", "kg.m2", th + dth, "Frobenius norm of C_hat^1 - C^1 (monitoring)"),
                ("G_err_norm", "N.m", th, "Frobenius norm of G_hat^1 - G^1 (monitoring)"))):
            self.output(name, self._out_get(11 + i), unit=unit, depends=deps, description=desc)
        for i, (name, desc) in enumerate((("Theta_norm", "M^1 networks, theta_kj of (86)"),
                                          ("B_norm", "G^1 networks, beta_k of (88)"),
                                          ("A_norm", "C^1 networks, alpha_kj of (87)"))):
            self.output(name, self._wnorm(i), unit="1",
                        description=f"Euclidean norm of all weights of the {desc}")

    # -- plumbing -----------------------------------------------------------------------------
    def _set_net(self, attr, i):
        return self.item_setter(attr, i, clears=("_net", "_out"))

    def _wnorm(self, part):
        def get():
            lq = self._network().q.size
            cut = (0, 6 * lq, 9 * lq, len(self.w))
            seg = self.w[cut[part]:cut[part + 1]]
            return float(math.sqrt(float(seg @ seg)))
        return get

    def _network(self):
        if self._net is None:
            p = self.net_par
            self._net = cr.paper_networks(
                sigma2=p["sigma2"], sigma2_z=p["sigma2_z"], grid_q=[int(n) for n in self.grid_q],
                grid_z=[int(n) for n in self.grid_z], q_range=(p["q_min"], p["q_max"]),
                qd_range=(p["dq_min"], p["dq_max"]))
        return self._net

    def _gains(self):
        r = self.rates
        return cr.RBFGains(Ke=tuple(self.Ke), K=tuple(self.K), k_lambda=self.k_lambda,
                           Ks=tuple(self.Ks), boundary=r["boundary"], Gamma=r["Gamma"], Q=r["Q"],
                           U=r["U"])

    def _evaluate(self):
        """(tau1, tau2, f2, e1, e2, r1, r2, lambda_cmd, V, rob1, rob2, |M^|, |C^|, |G^|,
        |M|, |C|, |G|, |M^-M|, |C^-C|, |G^-G|, control) at the current inputs."""
        u, geo = self.inp, self._geometry()
        q, w = (u[0], u[1]), (u[2], u[3])
        c = cr.rbf_control(q, w, (u[4], u[5]), (u[6], u[7]), (u[8], u[9]), self.w, self.z,
                           lambda_d=u[11], net=self._network(), gains=self._gains(), geometry=geo)
        V = cr.tracking_energy(q, c.r, self.p_true, geo)
        tau, e, r, rob = c.tau.tolist(), c.e.tolist(), c.r.tolist(), c.robust.tolist()
        return (*tau, *e, *r, float(c.lambda_cmd), V, *rob,
                *cr.estimate_norms(c, q, w, self.p_true, geo), c)

    # -- FMU state: the weights are an ndarray; JSON gets them as a list ------------------------
    @staticmethod
    def _fmu_state_to_bytes(state):
        def plain(o):
            if isinstance(o, np.ndarray):
                return o.tolist()
            raise TypeError(f"cannot serialise {type(o).__name__}")
        return json.dumps(state, sort_keys=True, allow_nan=True, default=plain).encode("utf-8")

    def on_state_restored(self):
        self.w = np.array(self.w, dtype=float)
        self._net = None
        super().on_state_restored()

    # -- initialisation and step (CoopController) ------------------------------------------------
    def _check(self):
        cr.check_rbf_gains(self._gains())
        self._check_geometry()
        if not math.isfinite(self.net_par["w0"]):
            raise ValueError(f"w0 must be finite, got {self.net_par['w0']}")
        self._net = None
        self._network()

    def _start(self):
        self.w = cr.initial_weights(self._network(), value=self.net_par["w0"])

    def _next_estimates(self, out, step_size):
        return self.w + step_size * cr.weight_rates(out[-1], self._gains())

    def _not_finite(self, w, z, t):
        if bool(np.all(np.isfinite(w))) and math.isfinite(z):
            return None
        return f"non-finite weights or force integral after the step from t = {t:.9g} s (z = {z})"
