"""fmubuild: the library behind ``build_fmus.py`` (armcosim's FMU build tooling).

- :mod:`.python_fmus`: the pythonfmu slaves of ``fmus/*_fmu.py``, with their helpers bundled;
- :mod:`.c_fmus` and :mod:`.c_models`: the hand-written C FMUs of ``fmus/c/``;
- :mod:`.model_description`: units, GUIDs and the completion of pythonfmu's modelDescription;
- :mod:`.archive`: the deterministic archive writer (sorted entries, fixed timestamps);
- :mod:`.cli`: the command line of ``build_fmus.py``.

It is build-time code, not part of the installed package: ``build_fmus.py`` puts ``tools/`` on
``sys.path``. An FMU it builds needs nothing from here at run time.
"""
from .archive import FIXED_ZIP_TIME, read_entries, write_archive
from .c_fmus import build_c_fmus
from .model_description import DEFAULT_EXPERIMENT, UNITS, BuildError
from .python_fmus import build_python_fmus, slave_sources

__all__ = ["BuildError", "DEFAULT_EXPERIMENT", "FIXED_ZIP_TIME", "UNITS", "build_c_fmus",
           "build_python_fmus", "read_entries", "slave_sources", "validate", "write_archive"]


def validate(path) -> list[str]:
    """fmpy's validation problems of the FMU at ``path`` (empty when clean)."""
    from fmpy.validation import validate_fmu
    return list(validate_fmu(str(path)))
