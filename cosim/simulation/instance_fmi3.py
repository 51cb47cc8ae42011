"""The FMI 3.0 adapter of the engine's FMU-instance interface (instance.py), over FMPy's
``fmpy.fmi3.FMU3Slave`` / ``FMU3Model``.

The engine speaks FMI 2.0's names, so an FMI 3.0 FMU mixes with FMI 2.0 ones in one system:

- getReal/setReal are fmi3GetFloat64/fmi3SetFloat64, getInteger/setInteger fmi3GetInt32/fmi3SetInt32;
- getRealOutputDerivatives is fmi3GetOutputDerivatives;
- setRealInputDerivatives sets the input variable that declares itself the derivative of the
  input (``derivative`` attribute on an input, as the FMUs exported here do); an FMU that has
  such a variable for every continuous input can interpolate its inputs;
- fmi3DoStep's terminateSimulation raises FMUTerminated, as fmi2Discard with fmi2Terminated does;
- for the compiled loop, ``function_address`` answers FMI 2.0 names with functions of FMI 2.0
  signature (fmi3_calls.c) that forward to this instance's FMI 3.0 functions."""

from __future__ import annotations

import hashlib
import os
import subprocess
from collections import deque
from ctypes import CDLL, POINTER, Structure, addressof, c_int, c_uint, c_void_p, cast
from pathlib import Path

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave

from ..errors import ExportError, FMUError, FMUTerminated
from .instance_base import LOG_KEPT, FMUInstance

CALLS_SOURCE = Path(__file__).parent / "fmi3_calls.c"
# FMI 2.0 name the compiled loop asks for -> (function of fmi3_calls.c, FMI 3.0 function it forwards to)
LOOP_CALLS = {
    "fmi2DoStep": ("fmi3_as_fmi2_do_step", "fmi3DoStep"),
    "fmi2GetReal": ("fmi3_as_fmi2_get_real", "fmi3GetFloat64"),
    "fmi2SetReal": ("fmi3_as_fmi2_set_real", "fmi3SetFloat64"),
    "fmi2GetInteger": ("fmi3_as_fmi2_get_integer", "fmi3GetInt32"),
    "fmi2GetBoolean": ("fmi3_as_fmi2_get_boolean", "fmi3GetBoolean"),
    "fmi2GetRealOutputDerivatives": ("fmi3_as_fmi2_get_real_output_derivatives", "fmi3GetOutputDerivatives"),
    "fmi2SetRealInputDerivatives": ("fmi3_as_fmi2_set_real_input_derivatives", None),
}


class _Calls(Structure):
    """fmi3_calls of fmi3_calls.c."""

    _fields_ = [("instance", c_void_p), ("do_step", c_void_p), ("get_float64", c_void_p),
                ("set_float64", c_void_p), ("get_int32", c_void_p), ("get_boolean", c_void_p),
                ("get_output_derivatives", c_void_p), ("n_input_derivatives", c_int),
                ("input_vr", POINTER(c_uint)), ("derivative_vr", POINTER(c_uint))]


_calls_library = None


def _calls() -> CDLL:
    """fmi3_calls.c compiled once per source text, like the master loop."""
    global _calls_library
    if _calls_library is None:
        text = CALLS_SOURCE.read_bytes()
        headers = Path(fmpy.__file__).parent / "c-code"
        cache = Path(os.environ.get("COSIM_CACHE", Path.home() / ".cache" / "cosim"))
        cache.mkdir(parents=True, exist_ok=True)
        so = cache / f"fmi3_calls-{hashlib.sha256(text).hexdigest()[:16]}.so"
        if not so.exists():
            part = so.with_suffix(f".{os.getpid()}.part")
            cmd = [os.environ.get("CC", "cc"), "-std=c99", "-O2", "-fPIC", "-shared", f"-I{headers}",
                   str(CALLS_SOURCE), "-o", str(part)]
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                raise ExportError(f"compiling the FMI 3.0 calls of the compiled loop failed:\n{proc.stderr}")
            part.replace(so)
        _calls_library = CDLL(str(so))
    return _calls_library


class FMI3Instance(FMUInstance):
    """An FMI 3.0 instance (Co-Simulation, or Model Exchange with ``kind="ME"``) in initialization mode.

    ``messages`` holds the last (status, category, message) triples the FMU logged."""

    fmi_version = "3.0"
    prefix = "fmi3"

    def __init__(self, name, path, md, *, kind="CS", tolerance=None, start_time=0.0, logging_on=False,
                 unzip_dir=None):
        self.name, self.md, self.kind = name, md, kind
        self.messages: deque = deque(maxlen=LOG_KEPT)
        self.vars = {v.name: v for v in md.modelVariables}
        interface = md.coSimulation if kind == "CS" else md.modelExchange
        if interface is None:
            what = "Co-Simulation" if kind == "CS" else "Model Exchange"
            raise FMUError(f"component '{name}': the FMU has no {what} interface")
        cls = FMU3Slave if kind == "CS" else FMU3Model
        self.fmu = cls(guid=md.guid, unzipDirectory=self._unpack(path, unzip_dir),
                       modelIdentifier=interface.modelIdentifier, instanceName=name)
        # input value reference -> value reference of the input that is its derivative
        self.input_derivatives = {v.derivative.valueReference: v.valueReference for v in md.modelVariables
                                  if v.causality == "input" and v.derivative is not None}
        self._loop_calls = None
        self.state = "instantiated"
        try:
            self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log_message)
        except Exception as exc:
            self.fmu.freeLibrary()
            raise FMUError(f"component '{name}': instantiation failed: {exc}{self._last_message()}") from None
        self._call("enterInitializationMode", tolerance=tolerance, startTime=start_time)
        self.state = "initialization"

    def _log_message(self, env, status, category, message):
        self._record(status, category, message)

    @property
    def can_interpolate_inputs(self) -> bool:
        """Every continuous input has an input that is its derivative (see setRealInputDerivatives)."""
        inputs = [v for v in self.md.modelVariables if v.causality == "input" and v.type == "Float64"
                  and v.variability == "continuous" and v.derivative is None]
        return bool(inputs) and all(v.valueReference in self.input_derivatives for v in inputs)

    # ------------------------------------------------------------ values (the engine's FMI 2.0 names)

    def getReal(self, vrs):
        return self._call("getFloat64", vrs)

    def setReal(self, vrs, values):
        return self._call("setFloat64", vrs, values)

    def getInteger(self, vrs):
        return self._call("getInt32", vrs)

    def setInteger(self, vrs, values):
        return self._call("setInt32", vrs, values)

    def getBoolean(self, vrs):
        return self._call("getBoolean", vrs)

    def setBoolean(self, vrs, values):
        return self._call("setBoolean", vrs, values)

    def getString(self, vrs):
        return self._call("getString", vrs)

    def setString(self, vrs, values):
        return self._call("setString", vrs, values)

    def getRealOutputDerivatives(self, vrs, orders):
        return self._call("getOutputDerivatives", vrs, orders)

    def setRealInputDerivatives(self, vrs, orders, values):
        """Set the derivative inputs of the inputs ``vrs`` (FMI 3.0 has no call of its own for it)."""
        targets = []
        for vr, order in zip(vrs, orders):
            if order != 1 or vr not in self.input_derivatives:
                names = [v.name for v in self.md.modelVariables if v.valueReference == vr]
                raise FMUError(f"component '{self.name}': input {names[0] if names else vr} has no "
                               f"{'first ' if order == 1 else f'order-{order} '}derivative input to take its rate")
            targets.append(self.input_derivatives[vr])
        return self._call("setFloat64", targets, list(values))

    # ------------------------------------------------------------ life cycle

    def doStep(self, t, h):
        """One communication step; raises FMUTerminated if the FMU ended the simulation there."""
        try:
            _, terminate, early, last = self.fmu.doStep(t, h)
        except FMICallException as exc:
            self.state = "error"
            raise self.error(f"fmi3DoStep from t = {t:.9g} s", exc) from None
        if terminate:
            self.state = "terminated-by-fmu"
            raise FMUTerminated(f"component '{self.name}' ended the simulation at t = {last:.9g} s"
                                f"{self._last_message()}", component=self.name, time=t)
        if early:  # never asked for (earlyReturnAllowed is false), so a broken FMU
            self.state = "error"
            raise FMUError(f"component '{self.name}': fmi3DoStep from t = {t:.9g} s returned early at "
                           f"t = {last:.9g} s without being allowed to")

    def _terminated(self) -> bool:
        # in the compiled loop the fmi3_calls.c shim turns terminateSimulation (or an early
        # return) into fmi2Discard; fmi3DoStep itself never discards here otherwise
        return True

    def getFMUState(self):
        return self._call("getFMUState")

    def setFMUState(self, state):
        return self._call("setFMUState", state)

    def freeFMUState(self, state):
        return self._call("freeFMUState", state)

    def reset(self, tolerance=None):
        """Back to the instantiated state, then into initialization mode again (for a new run)."""
        self._call("reset")
        self._call("enterInitializationMode", tolerance=tolerance, startTime=0.0)
        self.state = "initialization"

    # ------------------------------------------------------------ the compiled loop

    def _table(self):
        if self._loop_calls is None:
            lib, dll = _calls(), self.fmu.dll
            inputs = list(self.input_derivatives)
            self._vr_arrays = ((c_uint * max(1, len(inputs)))(*inputs),
                               (c_uint * max(1, len(inputs)))(*self.input_derivatives.values()))
            table = _Calls(self.fmu.component, *(cast(getattr(dll, f), c_void_p).value for f in (
                "fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3GetBoolean",
                "fmi3GetOutputDerivatives")), len(inputs), *self._vr_arrays)
            self._loop_calls = (lib, table)
        return self._loop_calls

    def function_address(self, name: str) -> int:
        """The FMI 2.0-signature function the compiled loop calls for ``name`` (an FMI 2.0 name) on
        ``component``; it forwards to this instance's FMI 3.0 function."""
        if name not in LOOP_CALLS:
            raise FMUError(f"component '{self.name}': the compiled loop asked for {name}, which the FMI 3.0 "
                           f"adapter does not provide (it provides {', '.join(LOOP_CALLS)})")
        lib, _ = self._table()
        return cast(getattr(lib, LOOP_CALLS[name][0]), c_void_p).value

    @property
    def component(self):
        """For the compiled loop: the table its FMI 2.0-signature functions take as the component."""
        return addressof(self._table()[1])
