"""One FMU instance as the engine sees it: the FMI calls it makes, each checked, with the FMU's log.

The raw calls go through FMPy (``fmpy.fmi2.FMU2Slave`` / ``FMU2Model``); this layer adds what a
master needs on top, as FMPy's own split of raw calls from Pythonic methods suggests:

- the FMU's log messages are recorded (not printed), and a failing call raises ``FMUError``
  naming the component, the FMI function, its status and the FMU's last message, so a user
  reads "component 'tire': fmi2SetReal failed (error): c_t = -1 is outside its allowed range";
- ``doStep`` tells a step that ended the simulation (``fmi2Discard`` with ``fmi2Terminated``)
  apart from an error (``FMUTerminated``);
- freeing an instance terminates it only in the states where the standard allows it.

Method names are the FMI function names without their prefix, as in FMPy, so the algorithms
read like the standard.  ``open_instance`` picks the adapter from the model description's
FMI version; the compiled loop takes its function pointers from ``function_address``."""

from __future__ import annotations

import logging
from collections import deque
from ctypes import c_void_p, cast

from fmpy import calloc, extract, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from ..errors import FMUError, FMUTerminated

_log = logging.getLogger("cosim.fmu")
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
FMI2_TERMINATED = 3  # fmi2StatusKind fmi2Terminated
LOG_KEPT = 100  # messages kept per instance: enough to explain a failure, bounded for long runs


class FMI2Instance:
    """An FMI 2.0 instance (Co-Simulation, or Model Exchange with ``kind="ME"``) in initialization mode.

    ``messages`` holds the last (status, category, message) triples the FMU logged."""

    fmi_version = "2.0"

    def __init__(self, name, path, md, *, kind="CS", tolerance=None, start_time=0.0, logging_on=False,
                 unzip_dir=None):
        self.name, self.md, self.kind = name, md, kind
        self.messages: deque = deque(maxlen=LOG_KEPT)
        self.vars = {v.name: v for v in md.modelVariables}
        interface = md.coSimulation if kind == "CS" else md.modelExchange
        if interface is None:
            raise FMUError(f"component '{name}': the FMU has no {'Co-Simulation' if kind == 'CS' else 'Model Exchange'} "
                           "interface")
        cls = FMU2Slave if kind == "CS" else FMU2Model
        self.fmu = cls(guid=md.guid, unzipDirectory=unzip_dir or extract(str(path)),
                       modelIdentifier=interface.modelIdentifier, instanceName=name)
        self._callbacks = self._recording_callbacks()
        self.state = "instantiated"
        try:
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        except Exception as exc:
            self.fmu.freeLibrary()
            raise FMUError(f"component '{name}': instantiation failed: {exc}{self._last_message()}") from None
        self._call("setupExperiment", tolerance=tolerance, startTime=start_time)
        self._call("enterInitializationMode")
        self.state = "initialization"

    # ------------------------------------------------------------ log and errors

    def _recording_callbacks(self):
        def logger(env, instance, status, category, message):
            self.messages.append((STATUS[status] if 0 <= status < len(STATUS) else str(status),
                                  (category or b"").decode("utf-8", "replace"),
                                  (message or b"").decode("utf-8", "replace")))
            if status == 1:  # fmi2Warning: the run goes on, the user hears of it
                _log.warning("component '%s': %s", self.name, self.messages[-1][2])

        cb = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(logger)  # C holds the pointer: keep the Python object alive
        cb.logger = self._logger
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        return cb

    @property
    def log(self) -> str:
        return "\n".join(m for _, _, m in self.messages)

    def last_message(self) -> str:
        """': <the FMU's last warning or error message>' ('' if it logged none), to end an error text."""
        return self._last_message()

    def ended_simulation(self) -> bool:
        """After a fmi2Discard: did the FMU end the simulation (fmi2Terminated)?"""
        return self._terminated()

    def _last_message(self) -> str:
        for status, _, message in reversed(self.messages):
            if status in ("error", "fatal", "discard", "warning"):
                return f": {message}"
        return f": {self.messages[-1][2]}" if self.messages else ""

    def error(self, what: str, exc=None) -> FMUError:
        status = f" ({STATUS[exc.status]})" if isinstance(exc, FMICallException) and 0 <= exc.status < 6 else ""
        return FMUError(f"component '{self.name}': {what} failed{status}{self._last_message()}")

    def _call(self, method, *args, **kwargs):
        try:
            return getattr(self.fmu, method)(*args, **kwargs)
        except FMICallException as exc:
            raise self.error(f"fmi2{method[0].upper()}{method[1:]}", exc) from None

    # ------------------------------------------------------------ values

    def getReal(self, vrs):
        return self._call("getReal", vrs)

    def setReal(self, vrs, values):
        return self._call("setReal", vrs, values)

    def getInteger(self, vrs):
        return self._call("getInteger", vrs)

    def setInteger(self, vrs, values):
        return self._call("setInteger", vrs, values)

    def getBoolean(self, vrs):
        return self._call("getBoolean", vrs)

    def setBoolean(self, vrs, values):
        return self._call("setBoolean", vrs, values)

    def getString(self, vrs):
        return self._call("getString", vrs)

    def setString(self, vrs, values):
        return self._call("setString", vrs, values)

    def getRealOutputDerivatives(self, vrs, orders):
        return self._call("getRealOutputDerivatives", vrs, orders)

    def setRealInputDerivatives(self, vrs, orders, values):
        return self._call("setRealInputDerivatives", vrs, orders, values)

    def set(self, name, value):
        """Set a variable by name, whatever its type."""
        var = self._variable(name)
        try:
            getattr(self.fmu, f"set{var.type}")([var.valueReference], [value])
        except FMICallException as exc:
            raise self.error(f"setting '{name}' = {value!r}", exc) from None

    def get(self, name):
        """A variable's value by name, whatever its type."""
        var = self._variable(name)
        return self._call(f"get{var.type}", [var.valueReference])[0]

    def _variable(self, name):
        try:
            return self.vars[name]
        except KeyError:
            raise FMUError(f"component '{self.name}': no variable '{name}'") from None

    # ------------------------------------------------------------ life cycle

    def exitInitializationMode(self):
        self._call("exitInitializationMode")
        self.state = "step" if self.kind == "CS" else "event"

    def doStep(self, t, h):
        """One communication step; raises FMUTerminated if the FMU ended the simulation there."""
        try:
            self.fmu.doStep(t, h)
        except FMICallException as exc:
            if exc.status == 2 and self._terminated():
                self.state = "terminated-by-fmu"
                raise FMUTerminated(f"component '{self.name}' ended the simulation at t = {t + h:.9g} s"
                                    f"{self._last_message()}", component=self.name, time=t) from None
            self.state = "error"
            raise self.error(f"fmi2DoStep from t = {t:.9g} s", exc) from None

    def _terminated(self) -> bool:
        try:
            return self.fmu.getBooleanStatus(FMI2_TERMINATED)
        except FMICallException:
            return False

    def getFMUState(self):
        return self._call("getFMUstate")

    def setFMUState(self, state):
        return self._call("setFMUstate", state)

    def freeFMUState(self, state):
        return self._call("freeFMUstate", state)

    def reset(self, tolerance=None):
        """Back to the instantiated state, then into initialization mode again (for a new run)."""
        self._call("reset")
        self._call("setupExperiment", tolerance=tolerance, startTime=0.0)
        self._call("enterInitializationMode")
        self.state = "initialization"

    def function_address(self, name: str) -> int:
        """The address of an FMI function of this instance's library (for the compiled loop)."""
        return cast(getattr(self.fmu.dll, name), c_void_p).value

    @property
    def component(self):
        return self.fmu.component

    def free(self):
        """Terminate where the standard allows it (not in initialization mode, not after an error), then free."""
        if self.state in ("step", "event", "continuous"):
            try:
                self.fmu.terminate()
            except FMICallException:
                pass
        self.fmu.freeInstance()
        self.state = "freed"


def open_instance(name, path, md, **options):
    """An instance of the FMU at ``path`` behind the adapter for its FMI version."""
    if md.fmiVersion.startswith("2."):
        return FMI2Instance(name, path, md, **options)
    raise FMUError(f"component '{name}': FMI {md.fmiVersion} FMUs are not supported by this engine yet")
