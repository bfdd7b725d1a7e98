"""Errors raised by the model equations (bundled into FMUs, so no armcosim imports)."""


class ModelDomainError(ValueError):
    """Inputs are outside the domain of an equation: an unreachable point, a singular matrix."""
