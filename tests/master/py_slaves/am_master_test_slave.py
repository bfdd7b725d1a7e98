"""A tiny pythonfmu slave for the master's tests (unique module name on purpose)."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String


class AmMasterTestSlave(Fmi2Slave):
    """y = u + count + flag; raises ZeroDivisionError in do_step once t >= fail_at."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.fail_at = 1e300
        self.count = 0
        self.flag = False
        self.label = "none"
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Integer("count", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Boolean("flag", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(String("label", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.tunable))

    def exit_initialization_mode(self):
        self.log(f"label={self.label} count={self.count} flag={self.flag}")
        self.y = self.u + self.count + float(self.flag)

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at:
            self.log(f"about to fail at t={current_time}")
            return 1 / 0
        self.y = self.u + self.count + float(self.flag)
        return True
