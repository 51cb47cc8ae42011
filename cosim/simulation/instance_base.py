"""The engine's FMU-instance interface, the same for every FMI version.

The raw calls go through FMPy (``fmpy.fmi2`` / ``fmpy.fmi3``); this layer adds what a master
needs on top, as FMPy's own split of raw calls from Pythonic methods suggests:

- values by type, named as FMI 3.0 names them (``get_values("Float64", vrs)``; ``get_float64``
  for the engine's common case); an adapter maps each type onto its standard's call
  (``VALUE_CALLS``: FMI 2.0's Real is Float64, its Integer Int32), and refuses a type its
  standard does not have;
- ``do_step`` returns a ``StepResult`` (completed, discarded, terminated, last successful time);
  a step that returns an error status raises ``FMUCallError``;
- a failing call raises ``FMUCallError`` naming the component, the real FMI function
  (``fmi3GetFloat64``, never an FMI 2.0 name for an FMI 3.0 FMU), its status, the instance's
  time and the FMU's last log message, so a user reads
  "component 'tire': fmi2SetReal failed (error): c_t = -1 is outside its allowed range";
- a call that crashes the FMU (a segfault ...) is a failure of that call: every raw call goes
  through the fault guard (guard.py), and ``call_error`` makes it "component 'tire': fmi2DoStep
  from t = 0.05 s crashed with signal 11 (SIGSEGV)", the line the compiled loop gives; the
  instance is ``crash``ed, never called again (``abandon``);
- the FMU's log is recorded (not printed), a warning logged;
- freeing terminates only in the states where the standard allows it; the library stays
  loaded, its FMPy wrapper given back to the workspace's pool.

An adapter (instance.py for FMI 2.0, instance_fmi3.py for FMI 3.0) is a thin class: the FMPy
classes, its value calls, and the few calls whose form differs between the standards.  The
compiled loop takes each instance's own functions (``function_address``) and calls them with
their own standard's signatures (fastloop/master_loop.c)."""

from __future__ import annotations

import logging
from collections import deque
from ctypes import c_void_p, cast
from dataclasses import dataclass
from functools import partial

from fmpy.fmi1 import FMICallException

from ..errors import FMUCallError, FMUError, FMUTerminated
from . import guard, native

_log = logging.getLogger("cosim.fmu")
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
LOG_KEPT = 100  # messages kept per instance: enough to explain a failure, bounded for long runs

# the names the system layer gives value types (cosim.systems.resolve.value_type) -> FMI 3.0's
SYSTEM_TYPES = {"Real": "Float64", "Integer": "Int32"}


def status_name(status: int) -> str:
    return STATUS[status] if 0 <= status < len(STATUS) else str(status)


@dataclass(frozen=True)
class StepResult:
    """What one communication step did: ``completed`` it reached t + h; ``discarded`` it
    returned the discard status; ``terminated`` the FMU asks to end the simulation;
    ``last_time`` the last time the FMU computed successfully (t + h when completed)."""

    completed: bool
    discarded: bool
    terminated: bool
    last_time: float


class FMUInstance:
    """One FMU instance (Co-Simulation, or Model Exchange with ``kind="ME"``), in initialization
    mode once made.  ``messages`` holds the last (status, category, message) triples it logged;
    ``time`` is its communication point: the start time, then the end of each completed step."""

    fmi_version = ""
    prefix = ""  # of the FMI function names: fmi2, fmi3
    slave_class = model_class = None  # FMPy's classes for the Co-Simulation and Model Exchange interfaces
    VALUE_CALLS: dict[str, str] = {}  # value type (FMI 3.0 name) -> FMPy's method stem ("Real" for get/setReal)
    STATE_CALLS = ("getFMUState", "setFMUState", "freeFMUState")  # FMPy's spelling differs by version

    _own_dir = None  # an unpacked folder only this instance uses, removed when it is freed
    _get_float64 = _set_float64 = ""  # FMPy's methods for the common case, from VALUE_CALLS

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "Float64" in cls.VALUE_CALLS:
            cls._get_float64, cls._set_float64 = (kind + cls.VALUE_CALLS["Float64"] for kind in ("get", "set"))
    last_step: StepResult | None = None  # what the last step did
    crash: FMUCallError | None = None  # the call it crashed in: it is never called again

    def __init__(self, name, path, md, *, kind="CS", tolerance=None, start_time=0.0, logging_on=False,
                 unzip_dir=None, workspace=None):
        from .workspace import default

        self.name, self.md, self.kind, self.path = name, md, kind, str(path)
        self.workspace = workspace or default()
        self.messages: deque = deque(maxlen=LOG_KEPT)
        self.vars = {v.name: v for v in md.modelVariables}
        self.time = start_time
        interface = md.coSimulation if kind == "CS" else md.modelExchange
        if interface is None:
            what = "Co-Simulation" if kind == "CS" else "Model Exchange"
            raise FMUError(f"component '{name}': the FMU has no {what} interface")
        cls = self.slave_class if kind == "CS" else self.model_class
        self.fmu = self.workspace.wrappers.take(cls, md, self._unpack(path, unzip_dir), interface.modelIdentifier,
                                                name)
        guard.protect(self.fmu, native.guarded_calls(self.workspace))
        self.state = "instantiated"
        try:
            self._instantiate(logging_on)
        except Exception as exc:
            sig = guard.crash_signal(getattr(exc, "status", None))
            if sig is not None:
                self.abandon(sig)
                raise FMUError(f"component '{name}': {exc.function} crashed with {guard.signal_name(sig)}") from None
            self.fmu.freeLibrary()
            self._remove_own_dir()
            raise FMUError(f"component '{name}': instantiation failed: {exc}{self._last_message()}") from None
        self._enter_initialization(tolerance, start_time)
        self.state = "initialization"

    # ------------------------------------------------------------ what an adapter provides

    def _instantiate(self, logging_on: bool) -> None:
        raise NotImplementedError

    def _enter_initialization(self, tolerance, start_time) -> None:
        """From the instantiated state into initialization mode, for a run from ``start_time``."""
        raise NotImplementedError

    def _do_step(self, t: float, h: float) -> StepResult:
        """The raw step; raises FMICallException for an error status."""
        raise NotImplementedError

    @property
    def can_interpolate_inputs(self) -> bool:
        """The FMU takes input derivatives to extrapolate its inputs over a step."""
        raise NotImplementedError

    def get_output_derivatives(self, vrs, orders):
        raise NotImplementedError

    def set_input_derivatives(self, vrs, orders, values):
        raise NotImplementedError

    # ------------------------------------------------------------ unpacking

    def _unpack(self, path, unzip_dir=None) -> str:
        """The folder to load the FMU from: the caller's, the workspace's shared one, or a private one."""
        if unzip_dir:
            return str(unzip_dir)
        folder, owned = self.workspace.unpacked.for_instance(path, self.md)
        if owned:
            self._own_dir = folder
        return folder

    def _remove_own_dir(self):
        if self._own_dir:
            from . import unpacked

            unpacked.remove(self._own_dir)
            self._own_dir = None

    # ------------------------------------------------------------ log and errors

    @property
    def log(self) -> str:
        return "\n".join(m for _, _, m in self.messages)

    def _last_message(self) -> str:
        """': <the FMU's last warning or error message>' ('' if it logged none), to end an error text."""
        return f": {self.last_message()}" if self.last_message() else ""

    def last_message(self) -> str:
        """The FMU's last warning or error message (else its last message, else '')."""
        for status, _, message in reversed(self.messages):
            if status in ("error", "fatal", "discard", "warning"):
                return message
        return self.messages[-1][2] if self.messages else ""

    def function_name(self, method: str) -> str:
        """The FMI function FMPy's ``method`` calls: getReal -> fmi2GetReal, getFloat64 -> fmi3GetFloat64."""
        return f"{self.prefix}{method[0].upper()}{method[1:]}"

    def error(self, what: str, exc=None) -> FMUError:
        """An error of ``what`` (not a call of a run: instantiation, leaving initialization ...)."""
        if isinstance(exc, FMICallException) and (self.crash or guard.crash_signal(exc.status)):
            return self.call_error(exc.function, exc.status)
        status = f" ({STATUS[exc.status]})" if isinstance(exc, FMICallException) and 0 <= exc.status < 6 else ""
        return FMUError(f"component '{self.name}': {what} failed{status}{self._last_message()}")

    def call_error(self, call: str, status: int, time: float | None = None) -> FMUCallError:
        """The failure of FMI function ``call`` with ``status`` at ``time`` (default: the instance's time);
        once the instance crashed, every failure it reports is that crash."""
        time = self.time if time is None else time
        sig = guard.crash_signal(status)
        if sig is not None and self.crash is None:
            self.crashed(call, sig, time)
        if self.crash is not None:
            return self.crash
        return FMUCallError(self.name, call, status_name(status), self.time if time is None else time,
                            self.last_message())

    def crashed(self, call: str, sig: int, time: float, rows: int | None = None) -> FMUCallError:
        """FMI function ``call`` at ``time`` crashed with signal ``sig`` (the guard caught it, here
        or in the compiled loop): the instance is abandoned, and the error names the call and the time."""
        where = "from" if call.endswith("DoStep") else "at"
        self.crash = FMUCallError(self.name, call, guard.signal_name(sig), time, rows=rows,
                                  message=f"component '{self.name}': {call} {where} t = {time:.9g} s "
                                          f"crashed with {guard.signal_name(sig)}")
        self.abandon(sig)
        return self.crash

    def _call(self, method, *args, **kwargs):
        try:
            return getattr(self.fmu, method)(*args, **kwargs)
        except FMICallException as exc:
            raise self.call_error(self.function_name(method), exc.status) from None

    def _record(self, status, category, message):
        # the FMU's log callback: Python inside a guarded FMU call, so the guard is lifted here (a
        # fault in this code or a logging handler is not the FMU's: it goes to faulthandler, as
        # any fault outside an FMU call, instead of jumping out across the interpreter's frames)
        lib = native.guarded_calls(self.workspace)
        outer = lib.cosim_guard_swap(None) if lib is not None else None
        try:
            self.messages.append((status_name(status), (category or b"").decode("utf-8", "replace"),
                                  (message or b"").decode("utf-8", "replace")))
            if status == 1:  # a warning: the run goes on, the user hears of it
                _log.warning("component '%s': %s", self.name, self.messages[-1][2])
        finally:
            if lib is not None:
                lib.cosim_guard_swap(outer)

    # ------------------------------------------------------------ values

    def _value_method(self, kind: str, vtype: str) -> str:
        stem = self.VALUE_CALLS.get(SYSTEM_TYPES.get(vtype, vtype))
        if stem is None:
            raise FMUError(f"component '{self.name}': FMI {self.fmi_version} has no {vtype} values "
                           f"(it has {', '.join(self.VALUE_CALLS)})")
        return kind + stem

    def get_values(self, vtype: str, vrs, n_values: int | None = None) -> list:
        """The values of the variables ``vrs``, all of type ``vtype`` (FMI 3.0's names: Float64, Int32, ...);
        ``n_values``: how many values they hold together, where some are arrays (FMI 3.0)."""
        method = self._value_method("get", vtype)
        if n_values is None or n_values == len(vrs):
            return self._call(method, vrs)
        if self.fmi_version.startswith("2"):
            raise FMUError(f"component '{self.name}': FMI 2.0 has no array variables ({len(vrs)} variables, "
                           f"{n_values} values asked for)")
        return self._call(method, vrs, nValues=n_values)

    def set_values(self, vtype: str, vrs, values) -> None:
        """Set the variables ``vrs`` of type ``vtype`` to ``values`` (every element of each, in order)."""
        self._call(self._value_method("set", vtype), vrs, values)

    def get_float64(self, vrs) -> list:
        return self._call(self._get_float64, vrs)

    def set_float64(self, vrs, values) -> None:
        self._call(self._set_float64, vrs, values)

    def value_type(self, name) -> str:
        """The type of variable ``name`` as FMI 3.0 names it (an FMI 2.0 Real is Float64)."""
        vtype = self._variable(name).type
        return {"Real": "Float64", "Integer": "Int32", "Enumeration": "Int32"}.get(vtype, vtype) \
            if self.fmi_version.startswith("2") else vtype

    def set(self, name, value):
        """Set a variable by name, whatever its type."""
        var = self._variable(name)
        method = self._value_method("set", self.value_type(name))
        try:
            getattr(self.fmu, method)([var.valueReference], [value])
        except FMICallException as exc:
            if self.crash or guard.crash_signal(exc.status):
                raise self.call_error(self.function_name(method), exc.status) from None
            raise FMUError(f"component '{self.name}': setting '{name}' = {value!r} failed "
                           f"({status_name(exc.status)}){self._last_message()}") from None

    def get(self, name):
        """A variable's value by name, whatever its type."""
        var = self._variable(name)
        return self.get_values(self.value_type(name), [var.valueReference])[0]

    def _variable(self, name):
        try:
            return self.vars[name]
        except KeyError:
            raise FMUError(f"component '{self.name}': no variable '{name}'") from None

    # ------------------------------------------------------------ stepping

    def do_step(self, t: float, h: float) -> StepResult:
        """One communication step from ``t`` of ``h``; an error status raises FMUCallError.  A
        step that did not complete, or asks to end the simulation, is the caller's to handle
        (``stopped``)."""
        try:
            result = self._do_step(t, h)
        except FMICallException as exc:
            self.state = "error"
            raise self.call_error(self.function_name("doStep"), exc.status, t) from None
        if result.completed:
            self.time = t + h
        self.record_step(result)
        return result

    def record_step(self, result: StepResult) -> None:
        """What a step did, for the states freeing goes by (the compiled loop reports its steps here)."""
        self.last_step = result
        if result.terminated:
            self.state = "terminated-by-fmu"
        elif not result.completed:
            self.state = "error"

    def stopped(self, t: float, result: StepResult, rows: int | None = None) -> FMUCallError:
        """The exception for a step from ``t`` that did not complete or ended the simulation."""
        call = self.function_name("doStep")
        status = "discard" if result.discarded else "ok"
        if result.terminated:
            return FMUTerminated(self.name, call, status, t, result.last_time, self.last_message(), rows)
        if result.discarded:
            return FMUCallError(self.name, call, status, t, self.last_message(), rows)
        # an early return nobody allowed (FMI 3.0's earlyReturnAllowed is false here)
        return FMUCallError(self.name, call, "ok", t, rows=rows,
                            message=f"component '{self.name}': {call} from t = {t:.9g} s returned early at "
                                    f"t = {result.last_time:.9g} s without being allowed to")

    def step(self, t: float, h: float) -> None:
        """``do_step``, raising ``stopped`` when the step did not complete or ended the simulation."""
        result = self.do_step(t, h)
        if result.terminated or not result.completed:
            raise self.stopped(t, result)

    def get_state(self):
        return self._call(self.STATE_CALLS[0])

    def set_state(self, state):
        return self._call(self.STATE_CALLS[1], state)

    def free_state(self, state):
        return self._call(self.STATE_CALLS[2], state)

    # ------------------------------------------------------------ life cycle

    def exit_initialization_mode(self):
        self._call("exitInitializationMode")
        self.state = "step" if self.kind == "CS" else "event"

    def reset(self, tolerance=None):
        """Back to the instantiated state, then into initialization mode again (for a new run from 0)."""
        self._call("reset")
        self.time = 0.0
        self._enter_initialization(tolerance, 0.0)
        self.state = "initialization"

    def abandon(self, sig: int = 0):
        """The FMU crashed inside a call (the guard caught signal ``sig``): it is never called
        again, not even to be freed (its memory is lost): every FMI function of its wrapper
        fails as that crash from now on, and the next instance of its archive in this workspace
        loads a fresh copy of the library, not this one's state."""
        self.state = "crashed"
        functions = getattr(self.fmu, "_functions", None)
        if functions is not None:  # a new table: copies of the wrapper may share the old one
            self.fmu._functions = {name: partial(_refused, name, guard.CRASHED + sig) for name in functions}
        self.workspace.unpacked.forget(self.path)

    def free(self):
        """Terminate where the standard allows it (not in initialization mode, not after an error),
        then free: the library stays loaded and its wrapper goes back to the workspace, unless the
        unpacked folder is this instance's own (removed now). A crashed instance is only forgotten."""
        if self.crash is None and self.state in ("step", "event", "continuous", "terminated-by-fmu"):
            try:
                self.fmu.terminate()
            except FMICallException as exc:
                if guard.crash_signal(exc.status):
                    self.crashed(self.function_name("terminate"), guard.crash_signal(exc.status), self.time)
        if self.crash is not None or self.state == "crashed":
            self.state = "freed"
            return
        if self._own_dir:
            self.fmu.freeInstance()
            self._remove_own_dir()
        else:
            getattr(self.fmu, f"{self.prefix}FreeInstance")(self.fmu.component)
            self.workspace.wrappers.give_back(self.fmu)
        self.state = "freed"

    # ------------------------------------------------------------ the compiled loop

    def function_address(self, name: str) -> int:
        """The address of FMI function ``name`` (``fmi3DoStep``) of this instance's library."""
        return cast(getattr(self.fmu.dll, name), c_void_p).value

    @property
    def component(self) -> int:
        """The instance handle the FMI functions take (fmi2Component, fmi3Instance)."""
        return self.fmu.component

    def loop_rate_references(self, vrs) -> list[int] | None:
        """For the compiled loop: the value references it sets the rates of inputs ``vrs`` through
        with this standard's plain set call (FMI 3.0: the inputs that are their derivatives), or
        None where the standard has a call for input derivatives of its own (FMI 2.0)."""
        return None


def _refused(name, status, *args):
    """An FMI function of a crashed instance: not called, it fails as the crash did."""
    raise FMICallException(function=name, status=status)
