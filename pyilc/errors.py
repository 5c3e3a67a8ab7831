"""Exceptions of pyilc, each naming the value at fault."""


class PyilcError(Exception):
    """Base of pyilc's errors.

    Examples
    --------
    >>> import pyilc
    >>> try:
    ...     pyilc.from_dict({"trials": 0})
    ... except pyilc.PyilcError as exc:  # every refusal of pyilc
    ...     print(type(exc).__name__, exc)
    ConfigError trials = 0 must be >= 1
    """


class ConfigError(PyilcError, ValueError):
    """A run configuration value is missing, of the wrong type or out of range.

    Examples
    --------
    >>> import pyilc
    >>> pyilc.from_dict({"plant": {"step_size": -1.0}})
    Traceback (most recent call last):
    ...
    pyilc.errors.ConfigError: plant.step_size = -1.0 must be > 0 s
    """


def require(condition: bool, message: str) -> None:
    """A ConfigError with ``message`` unless ``condition``: the one form of a
    configuration's checks."""
    if not condition:
        raise ConfigError(message)


class RunFolderError(PyilcError):
    """A run folder cannot be used as asked: another process writes it, it
    holds another run or files that are not a run's, or a file that
    defines its run has changed since the run began (not a configuration's
    value: the folder's state; the learner's store, ``StoreError``, is one).

    Examples
    --------
    >>> import pyilc, tempfile
    >>> out = tempfile.mkdtemp() + "/run"
    >>> config = pyilc.from_dict({"trials": 1, "plant": {"stop_time": 0.5}, "law": {"lead_samples": 50}})
    >>> _ = pyilc.IlcRun(config, out).run(progress=False, plots=False)
    >>> other = pyilc.from_dict({"trials": 1, "plant": {"stop_time": 0.5}, "law": {"lead_samples": 60}})
    >>> try:
    ...     pyilc.IlcRun(other, out).run(progress=False, plots=False)
    ... except pyilc.RunFolderError as exc:
    ...     print(str(exc).split("(")[1].split(")")[0])
    law.lead_samples: 50 in the folder, 60 now
    """


class IdentificationError(PyilcError):
    """The lifted model identified about the operating point cannot serve a
    model-based law: an input moves no tracked output, or the plant breaks
    superposition there (a property of the plant where it was identified,
    not of a configuration's value).

    Examples
    --------
    The arm with its torque limited to 1 micro-N.m: pulses of 1 and 2 N.m saturate alike.

    >>> import pyilc
    >>> config = pyilc.from_dict({"trials": 2, "plant": {"stop_time": 1.0, "parameters": {"tau_max": 1e-6}},
    ...                           "law": {"name": "norm-optimal"}})
    >>> try:
    ...     pyilc.learn(config)
    ... except pyilc.IdentificationError as exc:
    ...     print(type(exc).__name__, isinstance(exc, pyilc.ConfigError))
    IdentificationError False
    """


class PlantError(PyilcError, RuntimeError):
    """The FMU refused a call or could not be opened.

    Examples
    --------
    >>> import pyilc
    >>> pyilc.FmuPlant("nothere.fmu")
    Traceback (most recent call last):
    ...
    pyilc.errors.PlantError: FMU nothere.fmu does not exist; give --fmu or plant.fmu the path of a co-simulation FMU
    """


class RunStoppedError(PyilcError, RuntimeError):
    """A learning run stopped before its last trial; the finished trials are kept.

    ``result`` is the run's ``RunResult`` (its finished trials) when the
    run got as far as writing them."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


class DivergenceError(RunStoppedError):
    """A learning run diverged (a trial's error passed ``divergence_bound``).

    Parameters
    ----------
    message : str
        Which trial, how large its error was and the bound, in the outputs' unit.
    result : RunResult, optional
        The run's finished trials, on disk in its folder.

    Examples
    --------
    >>> import pyilc, tempfile
    >>> config = pyilc.from_dict({"trials": 10, "plant": {"stop_time": 1.0},
    ...                           "law": {"name": "p", "psi2": 50.0, "lead_samples": 0}})
    >>> try:
    ...     pyilc.IlcRun(config, tempfile.mkdtemp()).run(progress=False, plots=False)
    ... except pyilc.DivergenceError as exc:
    ...     print(len(exc.result.history), "trials kept")
    3 trials kept
    """


class UpdateError(RunStoppedError):
    """A learning law could not compute the next trial's input (its solver
    failed); the run stops after the trials it finished."""
