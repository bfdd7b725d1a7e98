"""PDComputedTorque: a computed-torque controller with fixed model parameters (no adaptation).

The template of ``docs/swap-a-block.md`` for a controller of one's own: it drops into any
scenario of the Fotouhi loop in place of ``AdaptiveComputedTorque`` (same input and output
names for what it uses, ``scenarios/fotouhi_case1_pd.toml``). Control law

    τ = M(φ) (φ̈_d + kv ė + kp e) + Q(φ, φ̇),    e = φ_d − φ,

with M and Q of the arm model it is given (``m_a``, ``m_b`` ... as parameters; Fotouhi eq. (5)
with P̂ = P fixed), so that with the true values the error obeys ë + kv ė + kp e = 0.

How it is written (the pitfalls the guide explains):

- it subclasses ``DeclaringSlave`` (``fmus/armcosim_fmu_support.py``) rather than plain
  ``pythonfmu.Fmi2Slave``: a plain slave cannot declare units, output dependencies or
  min/max, so its modelDescription says every output may depend on every input and that
  nothing has a unit; ``build_fmus.py`` writes them from these declarations;
- ``tau`` and ``e`` are computed in their getters from the inputs as set now (and cached until
  an input or parameter changes), not in ``do_step``: they depend directly on the inputs
  (declared in ``depends``), so a master that sets the inputs and reads the outputs at one
  communication point (Gauss-Seidel, a host resolving feedthrough) gets this point's torque,
  not the last step's;
- the controller has no state, so ``do_step`` only advances time; every field it has is
  listed in ``state_fields`` (FMU get/set state).
"""
from armcosim_fmu_support import DeclaringSlave
from armcosim_models import tlrm


class PDComputedTorque(DeclaringSlave):
    author = "armcosim"
    description = "Computed-torque PD controller with fixed model parameters (template, docs/swap-a-block.md)"
    caches = ("_out",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.kp = [225.0, 225.0]
        self.kv = [30.0, 30.0]
        self.model = {"l1": 1.0, "l2": 1.0, "lc1": 0.5, "lc2": 0.5, "m1": 0.0, "m2": 0.0, "I1": 0.0, "I2": 0.0,
                      "m_a": 4.0, "m_b": 2.0, "g": 9.81}
        self.inp = [0.0] * 10          # phi1 phi2 dphi1 dphi2 phid1 phid2 dphid1 dphid2 ddphid1 ddphid2
        self.time = 0.0
        self._out = None
        self.state_fields = ("kp", "kv", "model", "inp", "time")

        self.vector_parameter("kp", 2, unit="1/s2", minimum=0.0, description="position gain of joint {j}")
        self.vector_parameter("kv", 2, unit="1/s", minimum=0.0, description="velocity gain of joint {j}")
        self.keyed_parameters("model", (("l1", "m", "length of the shoulder link"),
                                        ("l2", "m", "length of the elbow link"),
                                        ("lc1", "m", "centre of mass of the shoulder link"),
                                        ("lc2", "m", "centre of mass of the elbow link"),
                                        ("m1", "kg", "mass of the shoulder link"),
                                        ("m2", "kg", "mass of the elbow link"),
                                        ("I1", "kg.m2", "inertia of the shoulder link about its centre of mass"),
                                        ("I2", "kg.m2", "inertia of the elbow link about its centre of mass"),
                                        ("m_a", "kg", "mass at the elbow joint"),
                                        ("m_b", "kg", "payload mass at the tip"),
                                        ("g", "m/s2", "gravitational acceleration")),
                              nonnegative=True, suffix=" (the model the controller uses)")
        for b, (name, unit, desc) in enumerate((("phi", "rad", "measured angle"),
                                                ("dphi", "rad/s", "measured angular velocity"),
                                                ("phi_d", "rad", "desired angle"),
                                                ("dphi_d", "rad/s", "desired angular velocity"),
                                                ("ddphi_d", "rad/s2", "desired angular acceleration"))):
            self.vector_input(name, 2, "inp", self._set_input, first=2 * b, unit=unit,
                              description=desc + " of joint {j}, read when tau is next read")
        every_input = [f"{n}[{j}]" for n in ("phi", "dphi", "phi_d", "dphi_d", "ddphi_d") for j in (1, 2)]
        self.vector_output("tau", 2, self._getter, unit="N.m", depends=every_input,
                           description="control torque of joint {j}: M (ddphi_d + kv de + kp e) + Q")
        self.vector_output("e", 2, lambda i: self._getter(2 + i), unit="rad",
                           depends=lambda j: (f"phi[{j}]", f"phi_d[{j}]"),
                           description="tracking error phi_d - phi of joint {j}")

    def _set_input(self, i):
        return self.item_setter("inp", i)

    def _getter(self, i):
        return self.cached_getter("_out", self._evaluate, i)

    def _evaluate(self):
        """(tau1, tau2, e1, e2) at the inputs as set now."""
        u, p = self.inp, self.model
        arm = tlrm.ArmParameters(l1=p["l1"], l2=p["l2"], lc1=p["lc1"], lc2=p["lc2"], m1=p["m1"], m2=p["m2"],
                                 I1=p["I1"], I2=p["I2"], m_a=p["m_a"], m_b=p["m_b"], g=p["g"])
        M, Q = tlrm.inertia_and_bias(u[0:2], u[2:4], arm)
        e = (u[4] - u[0], u[5] - u[1])
        de = (u[6] - u[2], u[7] - u[3])
        a = [u[8 + j] + self.kv[j] * de[j] + self.kp[j] * e[j] for j in (0, 1)]
        tau = M @ a + Q
        return (float(tau[0]), float(tau[1]), e[0], e[1])

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def exit_initialization_mode(self):
        bad = [j + 1 for j in (0, 1) if not (self.kp[j] > 0.0 and self.kv[j] > 0.0)]
        if bad:
            msg = f"PDComputedTorque: kp and kv of joint(s) {bad} must be > 0, got kp = {self.kp}, kv = {self.kv}"
            self.fail(msg)
            raise ValueError(msg)
        self._out = None
        self.initialized = True

    def do_step(self, current_time, step_size):
        self.time = current_time + step_size      # no state: the outputs follow the inputs
        return True
