"""A Model Exchange FMU stepped over communication steps: the engine integrates it with CVODE.

Many tools export Model Exchange only; in a system such an FMU is a component like any other:
each communication step integrates its continuous states from t to t + h with CVODE (the
SUNDIALS build FMPy ships, ``fmpy.sundials``: BDF, dense Newton, relative tolerance from the
experiment, absolute tolerance the state nominals times it), and handles the FMU's events the
way the standard asks a master to:

- **state events**: the FMU's event indicators are CVODE's root functions; at a root the FMU is
  put at the root's time and states, enters event mode and iterates its discrete states;
- **time events**: the next event time the FMU announces stops the integrator there;
- **step events**: after every integrator step (CVODE one step at a time, never past the
  communication point) ``completedIntegratorStep`` is called when the FMU asks for it, and an
  event is handled where the FMU requests one;
- after an event, or when the inputs were set between steps (held over a step, as the engine
  holds every input of a component that does not interpolate), the integrator restarts from the
  FMU's states; an input that moved an event indicator across zero is an event at once.

A requested termination ends the step at the time it was asked for.  ``MEIntegrator`` speaks to
FMPy's Model Exchange classes (``FMU2Model``, ``FMU3Model``) directly; the instance adapters wrap
it behind the engine's instance interface."""

from __future__ import annotations

import math
from ctypes import POINTER, byref, c_double, c_int, c_void_p

import numpy as np

from ..errors import FMUError
from . import guard, native
from .instance_base import StepResult

# a time event within this of the communication point (relative to the time scale) is at it
TIME_EPS = 1e-12


def _sundials():
    """FMPy's SUNDIALS bindings, plus the CVODE calls FMPy does not bind (same libraries)."""
    from fmpy import sundials as sd
    from fmpy.sundials.libraries import sundials_core, sundials_cvode

    if not hasattr(sd, "CVodeSetStopTime"):
        sd.CVodeSetStopTime = sundials_cvode.CVodeSetStopTime
        sd.CVodeSetStopTime.argtypes, sd.CVodeSetStopTime.restype = [c_void_p, c_double], c_int
        sd.CVodeGetNumSteps = sundials_cvode.CVodeGetNumSteps
        sd.CVodeGetNumSteps.argtypes, sd.CVodeGetNumSteps.restype = [c_void_p, POINTER(c_int * 2)], c_int
    if not hasattr(sd, "SUNContext_ClearErrHandlers") and hasattr(sundials_core, "SUNContext_ClearErrHandlers"):
        sd.SUNContext_ClearErrHandlers = sundials_core.SUNContext_ClearErrHandlers
        sd.SUNContext_ClearErrHandlers.argtypes, sd.SUNContext_ClearErrHandlers.restype = [c_void_p], c_int
    return sd


CV_ONE_STEP, CV_TSTOP_RETURN = 2, 1


class _Calls:
    """The Model Exchange calls of one FMI version on an FMPy model, as the raw C functions (the
    integrator calls them in its inner loop) with the status checked here."""

    def __init__(self, fmu, version: str):
        # FMPy's function objects (guarded ones where the guard is, guard.py; an older FMPy has only its dll's)
        d, c = getattr(fmu, "_functions", None) or _Functions(fmu.dll), fmu.component
        self.fmu, self.version = fmu, version
        v2 = version.startswith("2")
        p = "fmi2" if v2 else "fmi3"
        self._set_time, self._set_x = d[f"{p}SetTime"], d[f"{p}SetContinuousStates"]
        self._get_x = d[f"{p}GetContinuousStates"]
        self._get_dx = d["fmi2GetDerivatives" if v2 else "fmi3GetContinuousStateDerivatives"]
        self._get_z, self._nominals = d[f"{p}GetEventIndicators"], d[f"{p}GetNominalsOfContinuousStates"]
        self.c, self.prefix = c, p

    def check(self, status, what):
        if status > 1:  # warning is fine
            raise _CallFailed(f"{self.prefix}{what}", status)

    def set_time(self, t):
        self.check(self._set_time(self.c, t), "SetTime")

    def set_x(self, ptr, n):
        self.check(self._set_x(self.c, ptr, n), "SetContinuousStates")

    def get_x(self, ptr, n):
        self.check(self._get_x(self.c, ptr, n), "GetContinuousStates")

    def get_dx(self, ptr, n):
        self.check(self._get_dx(self.c, ptr, n), "GetDerivatives" if self.prefix == "fmi2" else
                   "GetContinuousStateDerivatives")

    def get_z(self, ptr, n):
        self.check(self._get_z(self.c, ptr, n), "GetEventIndicators")

    def nominals(self, ptr, n):
        self.check(self._nominals(self.c, ptr, n), "GetNominalsOfContinuousStates")

    def enter_event_mode(self):
        self.fmu.enterEventMode()

    def update(self):
        """(again, terminate, nominals changed, values changed, next event time or None)."""
        if self.prefix == "fmi2":
            again, stop, nominals, values, defined, t_next = self.fmu.newDiscreteStates()
        else:
            again, stop, nominals, values, defined, t_next = self.fmu.updateDiscreteStates()
        return bool(again), bool(stop), bool(nominals), bool(values), (t_next if defined else None)

    def enter_continuous_time_mode(self):
        self.fmu.enterContinuousTimeMode()

    def completed_step(self):
        """(enter event mode, terminate)."""
        event, stop = self.fmu.completedIntegratorStep(noSetFMUStatePriorToCurrentPoint=True)[:2]
        return bool(event), bool(stop)


class _Functions:
    def __init__(self, dll):
        self.dll = dll

    def __getitem__(self, name):
        return getattr(self.dll, name)


class _CallFailed(Exception):
    def __init__(self, call, status):
        super().__init__(call)
        self.call, self.status = call, status


class MEIntegrator:
    """CVODE over one Model Exchange instance (FMPy's ``FMU2Model``/``FMU3Model``, in event mode
    after initialization): ``start`` does the initial event iteration, ``advance(t, h)`` one
    communication step; it returns the time reached and whether the FMU asked to terminate."""

    def __init__(self, name, fmu, md, tolerance: float | None = None, has_inputs: bool | None = None):
        self.name, self.md = name, md
        self.calls = _Calls(fmu, md.fmiVersion)
        self.nx = md.numberOfContinuousStates
        self.nz = md.numberOfEventIndicators or 0
        default = md.defaultExperiment.tolerance if md.defaultExperiment and md.defaultExperiment.tolerance else None
        self.rtol = float(tolerance or default or 1e-6)
        self.has_inputs = (any(v.causality == "input" for v in md.modelVariables) if has_inputs is None
                           else has_inputs)
        self.needs_completed_step = bool(getattr(md.modelExchange, "needsCompletedIntegratorStep", False))
        self.time = 0.0
        self.next_event = None
        self.terminated = False
        self.events = {"state": 0, "time": 0, "step": 0, "input": 0}
        self.failure: Exception | None = None
        self.cv_message = ""  # CVODE's last error message
        self._mem = None
        self._z = np.zeros(max(1, self.nz))

    # ------------------------------------------------------------ set-up

    def start(self, t0: float):
        """The initial event iteration (the FMU left initialization mode into event mode), then
        continuous-time mode and the integrator at ``t0``."""
        self.time = t0
        if self._iterate_events():
            return
        self._create()
        self._zero_crossings_now()

    def _create(self):
        sd = _sundials()
        n = max(1, self.nx)  # an FMU without states still has its events: CVODE integrates a dummy
        self.sd = sd
        self.ctx = sd.SUNContext()
        self._check_cv(sd.SUNContext_Create(sd.SUN_COMM_NULL, byref(self.ctx)), "SUNContext_Create")
        if hasattr(sd, "SUNContext_ClearErrHandlers"):
            # CVODE's messages are kept for the error this raises (``_fail``), not printed: a
            # failure is the one line the engine reports, with CVODE's last message in it
            self._on_cv_error = sd.SUNErrHandlerFn(self._cv_error)
            sd.SUNContext_ClearErrHandlers(self.ctx)
            sd.SUNContext_PushErrHandler(self.ctx, self._on_cv_error, None)
        self.y, self.abstol = sd.N_VNew_Serial(n, self.ctx), sd.N_VNew_Serial(n, self.ctx)
        self.py, self.pabstol = sd.NV_DATA_S(self.y), sd.NV_DATA_S(self.abstol)
        self.y_np = np.ctypeslib.as_array(self.py, (n,))
        self._load_states()
        self._mem = sd.CVodeCreate(sd.CV_BDF, self.ctx)
        self._f, self._g = sd.CVRhsFn(self._rhs), sd.CVRootFn(self._roots)  # kept: CVODE holds the pointers
        self._check_cv(sd.CVodeInit(self._mem, self._f, self.time, self.y), "CVodeInit")
        self._check_cv(sd.CVodeSVtolerances(self._mem, self.rtol, self.abstol), "CVodeSVtolerances")
        if self.nz:
            self._check_cv(sd.CVodeRootInit(self._mem, self.nz, self._g), "CVodeRootInit")
            sd.CVodeSetNoInactiveRootWarn(self._mem)
        self.A = sd.SUNDenseMatrix(n, n, self.ctx)
        self.LS = sd.SUNLinSol_Dense(self.y, self.A, self.ctx)
        self._check_cv(sd.CVodeSetLinearSolver(self._mem, self.LS, self.A), "CVodeSetLinearSolver")
        self._check_cv(sd.CVodeSetMaxNumSteps(self._mem, 100000), "CVodeSetMaxNumSteps")

    def _load_states(self):
        """The FMU's states (and their nominals, for the absolute tolerance) into CVODE's vectors."""
        tol = np.ctypeslib.as_array(self.pabstol, (max(1, self.nx),))
        if self.nx:
            self.calls.get_x(self.py, self.nx)
            self.calls.nominals(self.pabstol, self.nx)
            tol *= self.rtol
        else:
            self.y_np[:] = 0.0
            tol[:] = self.rtol

    def _restart(self):
        self._load_states()
        self._check_cv(self.sd.CVodeReInit(self._mem, self.time, self.y), "CVodeReInit")

    # ------------------------------------------------------------ CVODE's callbacks

    def _cv_error(self, line, func, file, msg, code, user_data, ctx):
        self.cv_message = (msg or b"").decode("utf-8", "replace")

    def _rhs(self, t, y, ydot, user_data):
        if self.failure is not None:  # a call failed (or crashed) already: not called again in this integration
            return -1
        try:
            self.calls.set_time(t)
            if self.nx:
                self.calls.set_x(self.sd.NV_DATA_S(y), self.nx)
                self.calls.get_dx(self.sd.NV_DATA_S(ydot), self.nx)
            else:
                np.ctypeslib.as_array(self.sd.NV_DATA_S(ydot), (1,))[:] = 0.0
            return 0
        except Exception as exc:  # CVODE cannot take an exception: it gets a failure, the step raises
            self.failure = exc
            return -1

    def _roots(self, t, y, gout, user_data):
        if self.failure is not None:
            return -1
        try:
            self.calls.set_time(t)
            if self.nx:
                self.calls.set_x(self.sd.NV_DATA_S(y), self.nx)
            self.calls.get_z(gout, self.nz)
            return 0
        except Exception as exc:
            self.failure = exc
            return -1

    # ------------------------------------------------------------ events

    def _iterate_events(self) -> bool:
        """Event mode until the discrete states settle, then continuous-time mode; True if the FMU
        asked to terminate."""
        while True:
            again, stop, _, _, t_next = self.calls.update()
            if stop:
                self.terminated = True
                return True
            if not again:
                break
        self.next_event = t_next
        self.calls.enter_continuous_time_mode()
        return False

    def _event(self, kind) -> bool:
        """Handle an event at self.time (the FMU holds the time and states): True if terminated."""
        self.events[kind] += 1
        self.calls.enter_event_mode()
        if self._iterate_events():
            return True
        self._restart()
        return False

    def _indicators(self):
        if self.nz:
            self.calls.get_z(self._z.ctypes.data_as(POINTER(c_double)), self.nz)
        return self._z[:self.nz].copy()

    def _zero_crossings_now(self):
        self._z_last = self._indicators()

    def inputs_changed(self) -> bool:
        """After new inputs: restart the integrator there; an indicator they moved across zero is an
        event now.  True if the FMU asked to terminate."""
        if self._mem is None or self.terminated:
            return self.terminated
        self.calls.set_time(self.time)
        z = self._indicators()
        if self.nz and np.any((z > 0) != (self._z_last > 0)):
            if self._event("input"):
                return True
        else:
            self._restart()
        self._z_last = self._indicators()
        return False

    # ------------------------------------------------------------ one communication step

    def advance(self, t: float, h: float) -> tuple[float, bool]:
        """From ``t`` (this integrator's time) to ``t + h``: (time reached, terminated)."""
        if self.terminated:
            return self.time, True
        if abs(t - self.time) > TIME_EPS * max(1.0, abs(t)):
            raise FMUError(f"component '{self.name}': a step from t = {t:.9g} s, but the integrator is at "
                           f"t = {self.time:.9g} s")
        if self.has_inputs and self.inputs_changed():
            return self.time, True
        sd = self.sd
        t_end = t + h
        eps = TIME_EPS * max(1.0, abs(t_end))
        tret = c_double(self.time)
        while True:
            if self.next_event is not None and self.next_event <= self.time + eps:
                if self._event("time"):  # due now (announced for this very point)
                    return self.time, True
                continue
            time_event = self.next_event is not None and self.next_event < t_end - eps
            stop_at = self.next_event if time_event else t_end
            sd.CVodeSetStopTime(self._mem, stop_at)
            self.failure = None
            flag = sd.CVode(self._mem, stop_at, self.y, byref(tret), CV_ONE_STEP)
            if flag < 0:
                self._fail(flag, tret.value)
            reached = flag == CV_TSTOP_RETURN
            self.time = stop_at if reached else tret.value  # a stop time exactly: t0 + n h, never summed
            # the FMU at the integrator's point (CVODE's last callback may have been elsewhere)
            self.calls.set_time(self.time)
            if self.nx:
                self.calls.set_x(self.py, self.nx)
            if self.needs_completed_step:
                event, stop = self.calls.completed_step()
                if stop:
                    self.terminated = True
                    return self.time, True
                if event and self._event("step"):
                    return self.time, True
            if flag == sd.CV_ROOT_RETURN and self._event("state"):
                return self.time, True
            if reached and not time_event:
                self._z_last = self._indicators()
                return self.time, False

    def _fail(self, flag, t):
        cause = self.failure
        if isinstance(cause, _CallFailed) and guard.crash_signal(cause.status) is not None:
            raise cause  # the call it crashed in: the instance reports it (SteppedModelExchange._guard)
        if isinstance(cause, _CallFailed):
            raise FMUError(f"component '{self.name}': {cause.call} failed during integration at "
                           f"t = {t:.9g} s") from None
        if cause is not None:
            raise FMUError(f"component '{self.name}': integration failed at t = {t:.9g} s: {cause}") from None
        raise FMUError(f"component '{self.name}': CVODE failed (flag {flag}) at t = {t:.9g} s "
                       f"(relative tolerance {self.rtol:g}){f': {self.cv_message}' if self.cv_message else ''}")

    def _check_cv(self, flag, call):
        if flag < 0:
            raise FMUError(f"component '{self.name}': {call} failed (flag {flag})")

    def moved_to(self, t: float):
        """The FMU was put back to time ``t`` (its FMU state set): the integrator restarts there."""
        self.time, self.terminated = t, False
        if self._mem is not None:
            self._restart()
            self._z_last = self._indicators()

    def free(self):
        if self._mem is not None:
            self.sd.CVodeFree(byref(c_void_p(self._mem)))
            self._mem = None


# ---------------------------------------------------------------- behind the instance interface

class SteppedModelExchange:
    """Mixed into an instance adapter (FMI 2.0 or 3.0) opened on the FMU's Model Exchange
    interface: the engine sees a component that steps over communication steps like any
    Co-Simulation one (``do_step`` -> StepResult), and holds its inputs over a step."""

    integrator: MEIntegrator | None = None
    integrator_tolerance: float | None = None

    def exit_initialization_mode(self):
        super().exit_initialization_mode()  # into event mode: the initial event iteration follows
        self.integrator = MEIntegrator(self.name, self.fmu, self.md, self.integrator_tolerance)
        self._guard(lambda: self.integrator.start(self.time), self.time)
        self.state = "terminated-by-fmu" if self.integrator.terminated else "continuous"

    def _do_step(self, t, h):
        reached, terminated = self._guard(lambda: self.integrator.advance(t, h), t)
        completed = not terminated
        return StepResult(completed, False, terminated, t + h if completed else reached)

    def _guard(self, fn, t):
        """FMI calls the integrator makes fail as the call they are (fmi2NewDiscreteStates ...)."""
        from fmpy.fmi1 import FMICallException

        try:
            return fn()
        except _CallFailed as exc:
            self.state = "error"
            raise self.call_error(exc.call, exc.status, t) from None
        except FMICallException as exc:
            self.state = "error"
            call = getattr(exc, "function", None) or "a Model Exchange call"
            raise self.call_error(str(call), exc.status, t) from None

    @property
    def can_interpolate_inputs(self) -> bool:
        return False  # inputs are held over a communication step

    def get_output_derivatives(self, vrs, orders):
        raise FMUError(f"component '{self.name}': a Model Exchange FMU stepped by the engine has no output "
                       "derivatives")

    def set_input_derivatives(self, vrs, orders, values):
        raise FMUError(f"component '{self.name}': a Model Exchange FMU stepped by the engine holds its inputs")

    # rollback: the FMU's state, with the time the integrator restarts from
    def get_state(self):
        return (super().get_state(), self.integrator.time, self.integrator.next_event)

    def set_state(self, state):
        raw, t, next_event = state
        super().set_state(raw)
        self.time = t
        self.integrator.moved_to(t)
        self.integrator.next_event = next_event

    def free_state(self, state):
        return super().free_state(state[0])

    def reset(self, tolerance=None):
        self._free_integrator()
        super().reset(tolerance)

    def free(self):
        self._free_integrator()
        super().free()

    def _free_integrator(self):
        if self.integrator is not None:
            self.integrator.free()
            self.integrator = None

    def function_address(self, name: str) -> int:
        """For the compiled loop: values go straight to the FMU's own functions; a step, and FMI
        2.0's status calls after a step, are C-callable functions that run this integrator."""
        if name in ("fmi2DoStep", "fmi3DoStep", "fmi2GetBooleanStatus", "fmi2GetRealStatus"):
            return self._loop_function(name)
        return super().function_address(name)

    def _loop_function(self, name):
        from ctypes import CFUNCTYPE, POINTER, c_bool, cast

        callbacks = self.__dict__.setdefault("_loop_callbacks", {})  # kept alive as long as the instance
        if name not in callbacks:
            if name == "fmi3DoStep":
                def fn(component, t, h, no_prior, event, terminate, early, last):
                    result = self._loop_step(t, h)
                    if result is None:
                        return 3
                    event[0], terminate[0], early[0], last[0] = False, result.terminated, False, result.last_time
                    return 0 if result.completed else 2  # discard: ended before t + h, at last[0]
                proto = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_bool, POINTER(c_bool), POINTER(c_bool),
                                  POINTER(c_bool), POINTER(c_double))
            elif name == "fmi2DoStep":
                def fn(component, t, h, no_prior):
                    result = self._loop_step(t, h)
                    return 3 if result is None else 0 if result.completed else 2  # discard: ended the simulation
                proto = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)
            elif name == "fmi2GetBooleanStatus":  # fmi2Terminated, after a discarded step
                def fn(component, kind, value):
                    value[0] = int(bool(self.last_step and self.last_step.terminated))
                    return 0
                proto = CFUNCTYPE(c_int, c_void_p, c_int, POINTER(c_int))
            else:  # fmi2GetRealStatus: fmi2LastSuccessfulTime
                def fn(component, kind, value):
                    value[0] = self.last_step.last_time if self.last_step else self.time
                    return 0
                proto = CFUNCTYPE(c_int, c_void_p, c_int, POINTER(c_double))
            callbacks[name] = proto(fn)
        return cast(callbacks[name], c_void_p).value

    def _loop_step(self, t, h):
        """A step the compiled loop asks for; None after a failure, whose message is logged for
        the error the loop's caller raises.  The loop's fault guard is lifted meanwhile: this is
        Python and CVODE, not the FMU (whose calls are guarded each on their own)."""
        lib = native.guarded_calls(self.workspace)  # the loop's own library: the one it runs from
        outer = lib.cosim_guard_swap(None) if lib is not None else None
        try:
            return self.do_step(t, h)
        except FMUError as exc:
            self._record(3, b"error", str(exc).encode())
            return None
        finally:
            if lib is not None:
                lib.cosim_guard_swap(outer)


_classes: dict = {}


def open_model_exchange(name, path, md, *, integrator_tolerance=None, **options):
    """An instance of the FMU's Model Exchange interface, stepped by the engine (CVODE)."""
    from .instance import FMI2Instance
    from .instance_fmi3 import FMI3Instance

    base = FMI3Instance if md.fmiVersion.startswith("3") else FMI2Instance
    cls = _classes.get(base)
    if cls is None:
        cls = _classes[base] = type(f"SteppedModelExchange{base.__name__}", (SteppedModelExchange, base), {})
    options["kind"] = "ME"
    instance = cls.__new__(cls)
    instance.integrator_tolerance = integrator_tolerance
    instance.__init__(name, path, md, **options)
    return instance
