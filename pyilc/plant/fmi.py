"""The FMI calls of one FMU instance, chosen once for its FMI version: the
table ``FmiInstance`` (instantiate with the FMU's messages kept, set and
get reals, initialise, step, reset, save and restore the state, free), with
the thin FMI 2 and FMI 3 adapters ``Fmi2Instance`` and ``Fmi3Instance``
below it. The plant calls the table and never asks which version it has;
the trial loops take the C functions' addresses from it."""

from __future__ import annotations

import ctypes
import itertools
import threading
from typing import Callable

from fmpy import fmi1, fmi2
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.logging import addLoggerProxy

from ..errors import PlantError

_LIBRARY_LOAD = threading.Lock()
"""Held while fmpy loads an FMU's library: it changes the process's working
directory to the library's folder and back, so two threads loading at once
could leave the process in the other's folder (later deleted, after which
every ``os.getcwd()`` fails). While a library loads, a relative path
another thread resolves still meets the library's folder: fmpy's change of
directory is the process's."""

_LOG_SINKS: dict[int, list[str]] = {}
"""The message list of every open FMI 2 instance, by the key it got as its ``componentEnvironment``."""
_LOG_KEYS = itertools.count(1)


def _route_fmi2_message(env, instance_name, status, category, message) -> None:
    """The one FMI 2 logger of every instance: the message goes to the
    instance whose key is ``env``; a message of an instance that is not
    ours (fmpy's own callbacks) is printed as fmpy prints it.

    fmpy formats an FMU's variadic message in a native proxy that keeps a
    single Python logger for the whole process (the last one installed with
    ``addLoggerProxy``). A logger per instance would leave that proxy calling
    a freed callback once its instance is gone, and crash the next FMU that
    logs; this one lives as long as the process, and routes by instance."""
    sink = _LOG_SINKS.get(env or 0)
    if sink is None:
        fmi1.printLogMessage(env, instance_name, status, category, message)
    else:
        sink.append(message.decode(errors="replace") if message else "")


_FMI2_LOGGER = fmi2.fmi2CallbackLoggerTYPE(_route_fmi2_message)


class FmiInstance:
    """One instantiated Co-Simulation FMU and its calls, whatever its FMI
    version (``open_instance`` picks the adapter).

    Attributes
    ----------
    version : int
        2 or 3.
    messages : list of str
        Every message the FMU logged, oldest first.
    slave : fmpy.fmi2.FMU2Slave or fmpy.fmi3.FMU3Slave
    component : int or ctypes pointer
        The instance's handle, as the C functions take it.
    """

    version: int
    LOOP_FUNCTIONS: tuple[str, str, str]
    """The C names of (set reals, get reals, do step), as the trial loops call them."""
    STATE_FUNCTIONS: tuple[str, str, str]
    """The C names of (get, set, free) the FMU state."""

    def __init__(self, slave) -> None:
        self.slave = slave
        self.messages: list[str] = []
        self.component = None

    # ---- errors ---------------------------------------------------------

    def call(self, fn: Callable):
        """``fn()``; an FMI error becomes a PlantError with the FMU's last message."""
        try:
            return fn()
        except FMICallException as exc:
            detail = f": {self.messages[-1]}" if self.messages else ""
            raise PlantError(f"{exc}{detail}") from exc

    def failure(self, what: str, k: int, status: int, step_size: float) -> PlantError:
        """The error of a loop's call ``what`` that returned ``status`` at step ``k``."""
        detail = f": {self.messages[-1]}" if self.messages else ""
        return PlantError(f"{what} failed with status {status} at step {k} (t = {k * step_size:g} s){detail}")

    # ---- the calls, the same for both versions -----------------------------

    def initialize(self, set_start_values: Callable[[], None]) -> None:
        """From instantiated (or reset) to initialised at t = 0, ``set_start_values`` called where the version
        takes them."""
        raise NotImplementedError

    def reset(self) -> None:
        self.call(self.slave.reset)

    def configure(self, structural: list[tuple[object, list[int]]]) -> None:
        """Set FMI 3 structural parameters (fmpy variables with their values) in Configuration Mode."""
        raise PlantError("structural parameters are FMI 3's")

    def do_step(self, t: float, h: float, no_set_prior: bool = True) -> None:
        self.call(lambda: self.slave.doStep(t, h, no_set_prior))

    def function_address(self, name: str) -> int:
        """The address of the FMU library's C function ``name``, as fmpy loaded it."""
        return ctypes.cast(getattr(self.slave.dll, name), ctypes.c_void_p).value

    def close(self, state=None) -> None:
        """Free ``state`` (a saved FMU state, if any), terminate and free the instance."""
        try:
            if state is not None:
                self.free_state(state)
            self.slave.terminate()
        except (FMICallException, PlantError):
            pass
        self.slave.freeInstance()


class Fmi2Instance(FmiInstance):
    """FMI 2.0's names for the calls."""

    version = 2
    LOOP_FUNCTIONS = ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")
    STATE_FUNCTIONS = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate")

    def __init__(self, slave) -> None:
        super().__init__(slave)
        self._log_key = next(_LOG_KEYS)
        _LOG_SINKS[self._log_key] = self.messages
        self._callbacks = fmi2.fmi2CallbackFunctions()  # kept alive while the FMU may call them
        self._callbacks.logger = _FMI2_LOGGER
        self._callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        self._callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        self._callbacks.componentEnvironment = self._log_key
        addLoggerProxy(ctypes.byref(self._callbacks))
        slave.instantiate(callbacks=self._callbacks)
        self.component = slave.component

    def initialize(self, set_start_values: Callable[[], None]) -> None:
        self.call(lambda: self.slave.setupExperiment(startTime=0.0))
        set_start_values()
        self.call(self.slave.enterInitializationMode)
        self.call(self.slave.exitInitializationMode)

    def set_reals(self, references: list[int], values: list[float]) -> None:
        self.call(lambda: self.slave.setReal(references, values))

    def get_reals(self, references: list[int]) -> list[float]:
        return self.call(lambda: self.slave.getReal(references))

    def set_integers(self, references: list[int], values: list[int]) -> None:
        self.call(lambda: self.slave.setInteger(references, values))

    def get_state(self):
        return self.call(self.slave.getFMUstate)

    def set_state(self, state) -> None:
        self.call(lambda: self.slave.setFMUstate(state))

    def free_state(self, state) -> None:
        self.call(lambda: self.slave.freeFMUstate(state))

    def close(self, state=None) -> None:
        super().close(state)
        _LOG_SINKS.pop(self._log_key, None)


class Fmi3Instance(FmiInstance):
    """FMI 3.0's names for the calls."""

    version = 3
    LOOP_FUNCTIONS = ("fmi3SetFloat64", "fmi3GetFloat64", "fmi3DoStep")
    STATE_FUNCTIONS = ("fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState")

    def __init__(self, slave) -> None:
        super().__init__(slave)
        slave.instantiate(logMessage=self._log)
        self.component = slave.component

    def _log(self, env, status, category, message) -> None:
        self.messages.append(message.decode(errors="replace"))

    def initialize(self, set_start_values: Callable[[], None]) -> None:
        set_start_values()
        self.call(lambda: self.slave.enterInitializationMode(startTime=0.0))
        self.call(self.slave.exitInitializationMode)

    def configure(self, structural: list[tuple[object, list[int]]]) -> None:
        self.call(self.slave.enterConfigurationMode)
        for variable, values in structural:
            self.call(lambda: getattr(self.slave, f"set{variable.type}")([variable.valueReference], values))
        self.call(self.slave.exitConfigurationMode)

    def set_reals(self, references: list[int], values: list[float]) -> None:
        self.call(lambda: self.slave.setFloat64(references, values))

    def get_reals(self, references: list[int]) -> list[float]:
        return self.call(lambda: self.slave.getFloat64(references))

    def set_integers(self, references: list[int], values: list[int]) -> None:
        self.call(lambda: self.slave.setInt32(references, values))

    def get_state(self):
        return self.call(self.slave.getFMUState)

    def set_state(self, state) -> None:
        self.call(lambda: self.slave.setFMUState(state))

    def free_state(self, state) -> None:
        self.call(lambda: self.slave.freeFMUState(state))


def open_instance(md, unzipdir: str) -> FmiInstance:
    """The FMU extracted in ``unzipdir`` (its model description ``md``), loaded and instantiated as
    ``"pyilc"``, with the adapter of its FMI version."""
    version = 2 if md.fmiVersion == "2.0" else 3
    cls = FMU2Slave if version == 2 else FMU3Slave
    with _LIBRARY_LOAD:
        slave = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="pyilc")
    return Fmi2Instance(slave) if version == 2 else Fmi3Instance(slave)
