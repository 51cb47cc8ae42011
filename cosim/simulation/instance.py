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
FMI version (FMI 3.0: instance_fmi3.py); the compiled loop takes its function pointers from
``function_address``, by their FMI 2.0 names, and calls them on ``component``."""

from __future__ import annotations

import threading
from collections import deque
from ctypes import c_void_p, cast

from fmpy import calloc, free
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
from .instance_base import LOG_KEPT, FMUInstance
from .instance_fmi3 import FMI3Instance

FMI2_TERMINATED = 3  # fmi2StatusKind fmi2Terminated

# FMPy's wrappers of loaded libraries whose instance was freed, by (class, folder, model
# identifier): making one looks up and describes every FMI function (about 4 ms), and a process
# that runs a system again (a study, a benchmark, a notebook) instantiates the same FMUs again.
# A changed archive is unpacked into a new folder, so a wrapper found here is of the same binary.
_idle: dict[tuple, list] = {}
_idle_lock = threading.Lock()


def _wrapper(cls, md, folder, identifier, name):
    """A wrapper given back by ``_give_back`` for this library, or a new one."""
    with _idle_lock:
        kept = _idle.get((cls, folder, identifier))
        fmu = kept.pop() if kept else None
    if fmu is None:
        return cls(guid=md.guid, unzipDirectory=folder, modelIdentifier=identifier, instanceName=name)
    fmu.instanceName = name
    return fmu


def _give_back(fmu):
    """Keep the wrapper of a freed instance, under the key ``_wrapper`` looks it up by."""
    with _idle_lock:
        _idle.setdefault((type(fmu), fmu.unzipDirectory, fmu.modelIdentifier), []).append(fmu)


class FMI2Instance(FMUInstance):
    """An FMI 2.0 instance (Co-Simulation, or Model Exchange with ``kind="ME"``) in initialization mode.

    ``messages`` holds the last (status, category, message) triples the FMU logged."""

    fmi_version = "2.0"
    prefix = "fmi2"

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
        self.fmu = _wrapper(cls, md, self._unpack(path, unzip_dir), interface.modelIdentifier, name)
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

    def _recording_callbacks(self):
        def logger(env, instance, status, category, message):
            self._record(status, category, message)

        cb = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(logger)  # C holds the pointer: keep the Python object alive
        cb.logger = self._logger
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        return cb

    @property
    def can_interpolate_inputs(self) -> bool:
        """The FMU takes input derivatives (fmi2SetRealInputDerivatives) to extrapolate its inputs."""
        return bool(self.md.coSimulation and self.md.coSimulation.canInterpolateInputs)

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

    # ------------------------------------------------------------ life cycle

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

    def _free_fmu(self):
        """fmi2FreeInstance; the library stays loaded, its wrapper kept for the next instance,
        unless the folder is this instance's own (removed now)."""
        if self._own_dir:
            self.fmu.freeInstance()
            return
        self.fmu.fmi2FreeInstance(self.fmu.component)
        _give_back(self.fmu)

    def function_address(self, name: str) -> int:
        """The address of an FMI function of this instance's library (for the compiled loop)."""
        return cast(getattr(self.fmu.dll, name), c_void_p).value

    @property
    def component(self):
        return self.fmu.component


def open_instance(name, path, md, **options):
    """An instance of the FMU at ``path`` behind the adapter for its FMI version."""
    if md.fmiVersion.startswith("2."):
        return FMI2Instance(name, path, md, **options)
    if md.fmiVersion.startswith("3."):
        return FMI3Instance(name, path, md, **options)
    raise FMUError(f"component '{name}': FMI {md.fmiVersion} FMUs are not supported by this engine yet")
