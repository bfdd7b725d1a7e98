"""A pythonfmu slave for the signal tests: sends its own process a signal from inside do_step.

At the first step with ``t >= signal_at`` it calls ``os.kill(os.getpid(), signum)`` (``repeat``
times) and keeps computing for ``busy_s`` seconds after each, so Python runs the signal handler while the slave's
``do_step`` is on the stack (exactly where a Ctrl-C from the terminal usually lands).
"""
import os
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real


class AmSignalTestSlave(Fmi2Slave):
    """y = t; at t >= signal_at, os.kill(getpid(), signum) once from inside do_step; at t >= abort_at, abort()."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.signal_at = 1e300
        self.signum = 2
        self.busy_s = 0.05
        self.abort_at = 1e300
        self.repeat = 1
        self.sent = False
        self.register_variable(Real("y", causality=Fmi2Causality.output))
        self.register_variable(Real("signal_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Integer("signum", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Real("busy_s", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("abort_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Integer("repeat", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))

    def do_step(self, current_time, step_size):
        if current_time >= self.abort_at:
            os.abort()                        # an FMU that crashes the process (SIGABRT)
        if current_time >= self.signal_at and not self.sent:
            self.sent = True
            for _ in range(max(1, int(self.repeat))):     # repeat = 2: Ctrl-C twice inside one step
                os.kill(os.getpid(), int(self.signum))
                t_end = time.monotonic() + self.busy_s
                while time.monotonic() < t_end:   # Python code: the handler runs in here
                    pass
        self.y = current_time + step_size
        return True
