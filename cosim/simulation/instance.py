"""The FMI 2.0 adapter of the engine's FMU-instance interface (instance_base.py), over FMPy's
``fmpy.fmi2.FMU2Slave`` / ``FMU2Model``; ``open_instance`` picks the adapter for an FMU's FMI
version (FMI 3.0: instance_fmi3.py).

What is FMI 2.0's own: Real is Float64 and Integer Int32; the experiment is set up before
initialization; input and output derivatives have calls of their own; a step that ends the
simulation returns fmi2Discard and answers fmi2Terminated, with fmi2LastSuccessfulTime."""

from __future__ import annotations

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

from ..errors import FMUError
from . import guard
from .instance_base import FMUInstance, StepResult
from .instance_fmi3 import FMI3Instance

# fmi2StatusKind
FMI2_LAST_SUCCESSFUL_TIME, FMI2_TERMINATED = 2, 3
DISCARD = 2


def recording_callbacks(record) -> fmi2CallbackFunctions:
    """FMI 2.0 callbacks whose logger hands (status, category, message) (bytes) to ``record``,
    memory from FMPy's calloc/free.  The struct keeps its ctypes logger alive: C holds the pointer."""
    def logger(env, instance, status, category, message):
        record(status, category, message)

    cb = fmi2CallbackFunctions()
    cb.keep_alive = cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return cb


class FMI2Instance(FMUInstance):
    fmi_version = "2.0"
    prefix = "fmi2"
    slave_class, model_class = FMU2Slave, FMU2Model
    VALUE_CALLS = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}
    STATE_CALLS = ("getFMUstate", "setFMUstate", "freeFMUstate")

    def _instantiate(self, logging_on):
        self._callbacks = recording_callbacks(self._record)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)

    def _enter_initialization(self, tolerance, start_time):
        self._call("setupExperiment", tolerance=tolerance, startTime=start_time)
        self._call("enterInitializationMode")

    @property
    def can_interpolate_inputs(self) -> bool:
        """The FMU takes input derivatives (fmi2SetRealInputDerivatives) to extrapolate its inputs."""
        return bool(self.md.coSimulation and self.md.coSimulation.canInterpolateInputs)

    def get_output_derivatives(self, vrs, orders):
        return self._call("getRealOutputDerivatives", vrs, orders)

    def set_input_derivatives(self, vrs, orders, values):
        return self._call("setRealInputDerivatives", vrs, orders, values)

    def _do_step(self, t, h):
        try:
            self.fmu.doStep(t, h)
        except FMICallException as exc:
            if exc.status != DISCARD:
                raise
            return StepResult(False, True, self._terminated(),
                              self._status("getRealStatus", FMI2_LAST_SUCCESSFUL_TIME, t))
        return StepResult(True, False, False, t + h)

    def _terminated(self) -> bool:
        """After a step that returned fmi2Discard: did the FMU end the simulation?"""
        return self._status("getBooleanStatus", FMI2_TERMINATED, False)

    def _status(self, method, kind, default):
        try:
            return getattr(self.fmu, method)(kind)
        except FMICallException as exc:  # an FMU need not answer fmi2GetXXXStatus, but a crash is one
            if guard.crash_signal(exc.status) is not None:
                raise
            return default


def open_instance(name, path, md, **options):
    """An instance of the FMU at ``path`` behind the adapter for its FMI version."""
    if md.fmiVersion.startswith("2."):
        return FMI2Instance(name, path, md, **options)
    if md.fmiVersion.startswith("3."):
        return FMI3Instance(name, path, md, **options)
    raise FMUError(f"component '{name}': FMI {md.fmiVersion} FMUs are not supported by this engine yet")
