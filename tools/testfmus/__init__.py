"""testfmus: the tiny C test FMUs that the master's tests and the benchmarks build with gcc.

- :mod:`.cosim`: ``CGain``, ``CIntegrator``, ``CSource`` (FMI 2.0 co-simulation, ``c/cosim_models.c``),
  built by :func:`build_c_fmu`;
- :mod:`.kinds`: FMUs of other kinds (FMI 3.0 CS, model exchange in 2.0 and 3.0, early stop, String
  ports; ``c/alltypes3.c``, ``c/ball.c``, ``c/stopper.c``), built by :func:`build_kind`.

Test and benchmark code, not part of the installed package: the test session has ``tools/`` on
``sys.path`` (``pythonpath`` in pyproject's pytest options), a benchmark puts it there itself, the
way ``build_fmus.py`` does for :mod:`fmubuild`.
"""
from .compile import fmi_headers, gcc_available
from .cosim import build_c_fmu
from .kinds import KINDS, build_kind

__all__ = ["KINDS", "build_c_fmu", "build_kind", "fmi_headers", "gcc_available"]
