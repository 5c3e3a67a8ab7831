"""Exceptions of pyilc, each naming the value at fault."""


class PyilcError(Exception):
    """Base of pyilc's errors."""


class ConfigError(PyilcError, ValueError):
    """A run configuration value is missing, of the wrong type or out of range."""


class PlantError(PyilcError, RuntimeError):
    """The FMU refused a call or could not be opened."""


class DivergenceError(PyilcError, RuntimeError):
    """A learning run diverged; the finished trials are kept."""
