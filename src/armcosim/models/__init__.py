"""Equations only: pure functions of floats and numpy arrays, no FMI, no I/O.

This package is bundled into every FMU at build time under the name ``armcosim_models``,
so its modules must import each other relatively (``from .tlrm import ...``) and depend on
nothing but the standard library and numpy.
"""
