"""The package's exception types: one base, one subclass per kind of failure."""


class WmrError(Exception):
    """Base class of every error raised by wmr_dualloop."""


class ConfigError(WmrError, ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


class SolverError(WmrError, RuntimeError):
    """The QP backend failed, reported infeasibility or is not installed."""


class IdentificationError(WmrError, RuntimeError):
    """A model fit that cannot be trusted (too little excitation, too large a residual,
    estimates outside physical ranges); the message says which."""


class SimulationError(WmrError, RuntimeError):
    """A simulation's state stopped being finite (the run cannot go on)."""
