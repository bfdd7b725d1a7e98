"""The interface the Ge, Huang & Lee 2000 controllers share (bundled into their FMUs).

``CoopAdaptiveController`` (model-based, section 3.1) and ``CoopRBFController`` (RBF
network, section 3.2) are drop-in replacements for each other: the same inputs (measured
and desired motion of manipulator 1, measured and desired contact force), the same actuator
commands ``tau[1]``, ``tau[2]`` (N.m) and ``f2`` (N), the same monitoring outputs ``e``,
``r``, ``e_lambda``, ``force_integral``, ``lambda_cmd``, the gains K_e, K, k_lambda, the
link lengths d1, d2 and the integral z of the force error e_lambda = lambda_d - lambda.
:class:`CoopController` declares and runs that part once; a controller adds its own
parameters and outputs and its adaptive state (estimates or weights).

pythonfmu numbers the variables in declaration order, so a subclass calls the ``declare_*``
methods where its variables stand in its modelDescription.
"""
from armcosim_fmu_support import DeclaringSlave, indexed, indexed_names
from armcosim_models import coop

#: units and meaning of the parameters p1..p7 of the linear parameterisation, eq. (20)
P_UNITS = ("kg.m2", "kg.m2", "kg.m2", "N.m", "N.m", "kg.m", "kg.m")
P_DESC = ("I1 + m1 l1^2 + I2 + m2 (d1^2 + l2^2)", "m2 d1 l2", "I2 + m2 l2^2",
          "(m1 l1 + m2 d1) g", "m2 l2 g", "M2 d1", "M2 d2")


class CoopController(DeclaringSlave):
    """Base of the Ge 2000 controller slaves.

    A subclass sets :attr:`law` (the equation of its control law, for the descriptions),
    :attr:`estimates` (the attribute holding its adaptive state), calls
    :meth:`init_interface` in ``__init__`` and implements ``_evaluate()`` (a tuple whose
    first nine entries are tau1, tau2, f2, e1, e2, r1, r2, lambda_cmd, V and whose last is
    the model's control result), ``_check()`` (raise ValueError for bad parameters),
    ``_start()`` (the adaptive state when initialisation ends), ``_next_estimates(out, h)``
    and ``_not_finite(estimates, z, t)`` (None, or why the step fails).
    """

    caches = ("_out",)
    #: the control law's equation number, as the descriptions cite it
    law = ""
    #: the attribute that holds the adaptive state (advanced by explicit Euler in do_step)
    estimates = ""

    def init_interface(self, gains):
        """The shared state: gains K_e, K, k_lambda from ``gains``, the paper's d1, d2."""
        g0 = coop.CoopGeometry()
        self.Ke = list(gains.Ke)
        self.K = list(gains.K)
        self.k_lambda = gains.k_lambda
        self.geom = [g0.d1, g0.d2]
        # theta1 theta2 dtheta1 dtheta2 theta_d1 theta_d2 dtheta_d1 dtheta_d2 ddtheta_d1 ddtheta_d2 lambda lambda_d
        self.inp = [0.0] * 12
        self.z = 0.0
        self.time = 0.0
        self._out = None

    # -- declarations (in the order a subclass chooses) -----------------------------------------
    def declare_tracking_gains(self):
        """Ke[1..2], K[1..2]."""
        self.vector_parameter("Ke", 2, unit="1/s", minimum=0.0,
                              description="diagonal entry {j} of K_e, eqs. (31)-(32)")
        self.vector_parameter("K", 2, unit="N.m.s/rad", minimum=0.0,
                              description="diagonal entry {j} of K, eq. " + self.law)

    def declare_force_gain(self):
        """k_lambda."""
        self.parameter("k_lambda", lambda: self.k_lambda, self.attr_setter("k_lambda"), unit="1/s",
                       minimum=0.0, description=f"force-error integral gain k_lambda, eq. {self.law}")

    def declare_geometry(self):
        """d1, d2."""
        for i, name in enumerate(("d1", "d2")):
            self.parameter(name, self.item_getter("geom", i), self.item_setter("geom", i), unit="m", minimum=0.0,
                           description=f"link length {name} of manipulator 1 (known to the controller)")

    def declare_inputs(self):
        """The twelve inputs; returns (positions, velocities): the names the errors depend on."""
        labels = (("theta", "rad", "measured angle"), ("dtheta", "rad/s", "measured angular velocity"),
                  ("theta_d", "rad", "desired angle"), ("dtheta_d", "rad/s", "desired angular velocity"),
                  ("ddtheta_d", "rad/s2", "desired angular acceleration"))
        for b, (name, unit, desc) in enumerate(labels):
            self.vector_input(name, 2, "inp", self._set_input, first=2 * b, unit=unit,
                              description=desc + " of joint {j} of manipulator 1")
        self.input("lambda", self.item_getter("inp", 10), self._set_input(10), unit="N",
                   description="measured contact force lambda")
        self.input("lambda_d", self.item_getter("inp", 11), self._set_input(11), unit="N",
                   description="desired contact force lambda_d")
        pos = [indexed(n, j) for n in ("theta", "theta_d") for j in (1, 2)]
        vel = [indexed(n, j) for n in ("dtheta", "dtheta_d") for j in (1, 2)]
        return pos, vel

    def declare_commands(self, pos, vel):
        """tau[1], tau[2], f2 (outputs 0..2 of ``_evaluate``)."""
        tau_deps = pos + vel + [indexed("ddtheta_d", 1), indexed("ddtheta_d", 2), "lambda_d"]
        self.vector_output("tau", 2, self._out_get, unit="N.m", depends=tau_deps,
                           description="torque command of joint {j} of manipulator 1, eq. " + self.law)
        self.output("f2", self._out_get(2), unit="N", depends=tau_deps,
                    description=f"force command of manipulator 2, eq. {self.law}")

    def declare_errors(self):
        """e[1..2], r[1..2], e_lambda, force_integral, lambda_cmd (outputs 3..7 of ``_evaluate``)."""
        self.vector_output("e", 2, lambda i: self._out_get(3 + i), unit="rad",
                           depends=lambda j: indexed_names(j, "theta", "theta_d"),
                           description="tracking error e = theta_d - theta of joint {j}, eq. (29)")
        self.vector_output("r", 2, lambda i: self._out_get(5 + i), unit="rad/s", depends=self.joint_motion,
                           description="filtered error r = de + K_e e of joint {j}, eq. (31)")
        self.output("e_lambda", lambda: self.inp[11] - self.inp[10], unit="N",
                    depends=("lambda", "lambda_d"), description="force error lambda_d - lambda, eq. (30)")
        self.output("force_integral", lambda: self.k_lambda * self.z, unit="N",
                    description=f"k_lambda times the integral of the force error e_lambda, eq. {self.law}")
        self.output("lambda_cmd", self._out_get(7), unit="N", depends=("lambda_d",),
                    description="force the law asks for, lambda_d + k_lambda z")

    @staticmethod
    def joint_motion(j):
        """The inputs of joint j's position and velocity, measured and desired."""
        return indexed_names(j, "theta", "theta_d", "dtheta", "dtheta_d")

    # -- plumbing -----------------------------------------------------------------------------
    def _set_input(self, i):
        # the cached outputs (_evaluate) do not depend on the measured lambda (index 10): the
        # commands use lambda_d and the integral z only, so setting lambda (which the master
        # does after reading the commands) keeps the cache
        keeps_cache = i == 10

        def set_value(value):
            if keeps_cache:
                self.inp[i] = value
            elif self.inp[i] != value:
                self.inp[i] = value
                self._out = None
        return set_value

    def _out_get(self, i):
        return self.cached_getter("_out", self._evaluate, i)

    def _geometry(self):
        return coop.CoopGeometry(d1=self.geom[0], d2=self.geom[1])

    def _check_geometry(self):
        if not (self.geom[0] > 0 and self.geom[1] > 0):
            raise ValueError(f"d1, d2 must be > 0, got {self.geom}")

    # -- FMI ------------------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        self.time = start_time

    def exit_initialization_mode(self):
        try:
            self._check()
        except ValueError as exc:
            msg = f"{type(self).__name__}: {exc}"
            self.fail(msg)
            raise ValueError(msg) from exc
        self._start()
        self.z = 0.0
        self._out = None

    def do_step(self, current_time, step_size):
        out = self._out if self._out is not None else self._evaluate()
        estimates = self._next_estimates(out, step_size)
        z = self.z + step_size * (self.inp[11] - self.inp[10])
        problem = self._not_finite(estimates, z, current_time)
        if problem:
            return self.fail(f"{type(self).__name__}: {problem}")
        setattr(self, self.estimates, estimates)
        self.z = z
        self.time = current_time + step_size
        self._out = None
        return True
