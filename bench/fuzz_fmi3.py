"""FMI 3.0 call fuzzing of one FMU: hypothesis state machines over the raw C functions.

    python bench/fuzz_fmi3.py build/fmus/fmi3/Tire.fmu --kind ME --examples 200 --steps 60

As bench/fuzz_fmi.py does for FMI 2.0: a *shadow* instance sees only legal calls, a *fuzzed* one
also illegal ones (unknown value references and ones of another type, NaN, +-inf, values out of
range, nValues that do not match, NULL, calls in the wrong state or of the other interface,
corrupted serialized states, instantiation with a wrong token or options the FMU does not have).
Invariants checked on every call of the fuzzed instance:

* a status other than fmi3OK / fmi3Warning / fmi3Discard / fmi3Error never comes back;
* no NaN or inf is returned with fmi3OK, and no NULL string;
* an illegal call returns fmi3Error and logs a reason with status fmi3Error;
* after that error the fuzzed instance goes on as the standard says: restored with
  fmi3SetFMUState to a state stored before (or reset), it gives bit for bit what the shadow gives;
* what the FMU reports of itself agrees with its modelDescription.xml (numbers of states and event
  indicators, variable dependencies) and fmi3DoStep's out-arguments say what the FMU can do (no
  event handling, no early return, no termination; the last successful time is the step's end).

Crashes and hangs are caught by whoever runs this in a subprocess (tests/test_fuzz_fmi3.py):
``faulthandler`` dumps the Python stack of a segfault or of a call that hangs.  The last line printed
is a JSON summary; the exit code is 0 only if no invariant broke."""

from __future__ import annotations

import math
import re
import struct
import sys
import zipfile
from ctypes import POINTER, byref, c_bool, c_char_p, c_double, c_int, c_int32, c_size_t, c_uint, c_uint8, c_void_p, cast

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model, FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from fuzz_support import ERROR, OK, Broken, CheckedCalls, Stats, Variables, array, main
from hypothesis import strategies as st
from hypothesis.stateful import initialize, precondition, rule

STEPS = (1e-3, 2.5e-3, 1e-2, 0.05)  # legal communication steps [s]
RUNNING = ("step", "continuous", "event")
# functions of types and features the FMUs do not have: an error whatever the arguments
NO_SUCH_TYPE = ("fmi3GetFloat32", "fmi3GetInt8", "fmi3GetUInt8", "fmi3GetInt16", "fmi3GetUInt16", "fmi3GetUInt32",
                "fmi3GetInt64", "fmi3GetUInt64", "fmi3SetFloat32", "fmi3SetInt8", "fmi3SetUInt64")
NOT_PROVIDED = ("fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode", "fmi3EvaluateDiscreteStates")


class Raw:
    """One instance and its raw FMI 3.0 functions (no exceptions: statuses come back as numbers)."""

    def __init__(self, md, unzipdir, kind, name):
        cls = FMU3Slave if kind == "CS" else FMU3Model
        ident = (md.coSimulation if kind == "CS" else md.modelExchange).modelIdentifier
        self.fmu = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=ident, instanceName=name)
        self.log = []
        self.logger = lambda env, status, category, msg: self.log.append((status, msg.decode("utf-8", "replace")))
        self.fmu.instantiate(loggingOn=False, logMessage=self.logger)
        self.c = self.fmu.component
        self.f = self.fmu._functions  # both interfaces' ctypes functions with FMPy's prototypes, no status checks

    def __call__(self, name, *args):
        return self.f[name](self.c, *args)

    def free(self):
        self.f["fmi3FreeInstance"](self.c)


def machine_for(path, kind, stats: Stats):
    md = read_model_description(str(path))
    unzipdir = extract(str(path))
    var = Variables(md, "Float64", "Int32")
    reals, ints, bools, strings, inputs, states = var.reals, var.ints, var.bools, var.strings, var.inputs, var.states
    n_states, n_indicators = var.n_states, var.n_indicators
    indicator_vrs = {u.variable.valueReference for u in md.eventIndicators}
    time_vr = next(v.valueReference for v in md.modelVariables if v.causality == "independent")
    # the model's own reals (not the event indicators and input derivatives FMI 3.0 adds as variables)
    computed = [v for v in var.computed if v.valueReference not in indicator_vrs]
    plain_inputs = [v for v in inputs if v.derivative is None]
    first_unused = 1 + max(v.valueReference for v in md.modelVariables)
    unknown_vr = var.unknown_vr(first_unused)
    interface = md.coSimulation if kind == "CS" else md.modelExchange
    # FMPy reads FMI 3.0's providesDirectionalDerivatives into a field of the FMI 2.0 name, which it leaves False
    with zipfile.ZipFile(path) as archive:
        xml = archive.read("modelDescription.xml").decode()
    tag = re.search(r"<%s\b[^>]*>" % ("CoSimulation" if kind == "CS" else "ModelExchange"), xml).group(0)
    derivatives = 'providesDirectionalDerivatives="true"' in tag
    dependencies = {  # ModelStructure: unknown -> the value references it depends on, in and after initialization
        "init": {u.variable.valueReference: sorted(d.valueReference for d in u.dependencies or [])
                 for u in md.initialUnknowns},
        "run": {u.variable.valueReference: sorted(d.valueReference for d in u.dependencies or [])
                for u in [*md.outputs, *md.derivatives, *md.eventIndicators]},
    }

    class FMI3Machine(CheckedCalls):
        """Phases: 'instantiated' -> 'init' -> 'step' (CS) or 'event' / 'continuous' (ME) -> 'terminated'."""

        PREFIX = "fmi3"
        GET_STATE, SET_STATE, FREE_STATE = "fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState"

        @initialize()
        def start(self):
            self.start_instances(Raw(md, unzipdir, kind, "fuzzed"), Raw(md, unzipdir, kind, "shadow"))
            self.stop = None

        def read_reals(self, vrs, out):
            return ("fmi3GetFloat64", vrs, len(self.reals), out, len(self.reals))

        # ---------------------------------------------------------- life cycle

        @precondition(lambda self: self.phase == "instantiated")
        @rule(tolerance=st.sampled_from([None, 1e-6, 1e-3]), start=st.sampled_from([0.0, 2.5, -1.0]),
              duration=st.sampled_from([None, 5.0]))
        def enter_initialization(self, tolerance, start, duration):
            stop = None if duration is None else start + duration
            if self.legal("fmi3EnterInitializationMode", tolerance is not None, tolerance or 0.0, start,
                          stop is not None, stop or 0.0) == OK:
                self.phase, self.time, self.stop = "init", start, stop

        @rule(how=st.sampled_from(["tolerance", "nan_tolerance", "nan_start", "inf_start", "stop_before_start"]))
        def enter_initialization_illegal(self, how):
            tolerance, start, stop = {"tolerance": (-1e-6, 0.0, None), "nan_tolerance": (math.nan, 0.0, None),
                                      "nan_start": (None, math.nan, None), "inf_start": (None, -math.inf, None),
                                      "stop_before_start": (None, 1.0, 0.5)}[how]
            self.illegal("fmi3EnterInitializationMode", tolerance is not None, tolerance or 0.0, start,
                         stop is not None, stop or 0.0)

        @precondition(lambda self: self.phase == "init")
        @rule()
        def exit_initialization(self):
            if self.legal("fmi3ExitInitializationMode") != OK:
                return
            self.phase = "step" if kind == "CS" else "event"
            if kind == "ME":
                self.update_discrete_states()
                if self.legal("fmi3EnterContinuousTimeMode") == OK:
                    self.phase = "continuous"


        @rule(name=st.sampled_from(["fmi3EnterInitializationMode", "fmi3ExitInitializationMode", "fmi3Terminate",
                                    "fmi3DoStep", "fmi3EnterStepMode", "fmi3EnterEventMode",
                                    "fmi3EnterContinuousTimeMode", "fmi3UpdateDiscreteStates",
                                    "fmi3CompletedIntegratorStep", "fmi3SetTime", "fmi3SetContinuousStates",
                                    "fmi3GetFloat64", "fmi3SetString", *NOT_PROVIDED]))
        def call_in_the_wrong_state(self, name):
            me_only = ("fmi3EnterEventMode", "fmi3EnterContinuousTimeMode", "fmi3UpdateDiscreteStates",
                       "fmi3CompletedIntegratorStep", "fmi3SetTime", "fmi3SetContinuousStates")
            allowed = {"fmi3EnterInitializationMode": ("instantiated",), "fmi3ExitInitializationMode": ("init",),
                       "fmi3Terminate": RUNNING, "fmi3DoStep": ("step",), "fmi3EnterStepMode": (),
                       "fmi3EnterEventMode": ("continuous", "event"), "fmi3EnterContinuousTimeMode": ("event",),
                       "fmi3UpdateDiscreteStates": ("event",), "fmi3CompletedIntegratorStep": ("continuous",),
                       "fmi3SetTime": ("continuous", "event"), "fmi3SetContinuousStates": ("continuous",),
                       "fmi3GetFloat64": ("init", *RUNNING, "terminated"), "fmi3SetString": ("instantiated", "init")}
            other_interface = (name in me_only and kind == "CS") or (name == "fmi3DoStep" and kind == "ME")
            if self.phase in allowed.get(name, ()) and not other_interface:
                return
            flag = [c_bool() for _ in range(6)]
            t = c_double()
            args = {"fmi3EnterInitializationMode": (False, 0.0, self.time, False, 0.0),
                    "fmi3DoStep": (self.time, 1e-3, False, byref(flag[0]), byref(flag[1]), byref(flag[2]), byref(t)),
                    "fmi3UpdateDiscreteStates": (*(byref(f) for f in flag[:5]), byref(t)),
                    "fmi3CompletedIntegratorStep": (True, byref(flag[0]), byref(flag[1])),
                    "fmi3SetTime": (self.time,),
                    "fmi3SetContinuousStates": (array(c_double, [0.0] * n_states), n_states),
                    "fmi3GetFloat64": (array(c_uint, [time_vr]), 1, array(c_double, [0.0]), 1),
                    "fmi3SetString": (array(c_uint, [0]), 0, array(c_char_p, [b""]), 0)}.get(name, ())
            self.illegal(name, *args)

        @rule(name=st.sampled_from(NO_SUCH_TYPE), data=st.data())
        def types_the_fmu_does_not_have(self, name, data):
            vr = data.draw(st.sampled_from([v.valueReference for v in md.modelVariables]))
            self.illegal(name, array(c_uint, [vr]), 1, cast((c_uint8 * 16)(), self.fz.f[name].argtypes[3]), 1)

        @precondition(lambda self: self.phase != "terminated")
        @rule(on=st.booleans())
        def debug_logging(self, on):
            categories = array(c_char_p, [b"logStatusError", b"logEvents"])
            if self.call("fmi3SetDebugLogging", on, 2 if on else 0, categories if on else None, both=True) != OK:
                raise Broken("fmi3SetDebugLogging failed")

        @rule(how=st.sampled_from(["token", "empty_name", "event_mode", "intermediate", "scheduled", "null_log",
                                    "no_resources"]))
        def instantiate_variants(self, how):
            """A third instance: refused (NULL, with a reason logged) or created and freed again; never a crash."""
            log, token = [], md.guid.encode()
            logger = fmi3LogMessageCallback(lambda env, status, cat, msg: log.append((status, msg)))
            resources = f"{unzipdir}/resources/".encode()
            f, name = self.fz.f, b"" if how == "empty_name" else b"x"
            if how == "scheduled":
                fn = f["fmi3InstantiateScheduledExecution"]
                inst = fn(name, token, resources, False, False, None, logger,
                          *(callback() for callback in fn.argtypes[7:]))  # NULL callbacks
            elif kind == "ME":
                inst = f["fmi3InstantiateModelExchange"](name, b"{not-the-token}" if how == "token" else token,
                                                         None if how == "no_resources" else resources, False, False,
                                                         None, fmi3LogMessageCallback() if how == "null_log" else logger)
            else:
                required = array(c_uint, [0])
                inst = f["fmi3InstantiateCoSimulation"](
                    name, b"{not-the-token}" if how == "token" else token,
                    None if how == "no_resources" else resources, False, False, how == "event_mode", True,
                    required, 1 if how == "intermediate" else 0, None, fmi3LogMessageCallback() if how == "null_log" else logger,
                    fmi3IntermediateUpdateCallback())
            stats.calls += 1
            refused = how in ("token", "empty_name", "scheduled") or (kind == "CS" and how in ("event_mode", "intermediate"))
            if refused:
                stats.illegal += 1
                if inst:
                    raise Broken(f"instantiation with '{how}' was accepted")
                if not any(status == ERROR and msg.strip() for status, msg in log):
                    raise Broken(f"instantiation with '{how}' was refused without a reason")
            elif not inst:
                raise Broken(f"instantiation with '{how}' failed: {log[-1:]}")
            else:
                f["fmi3FreeInstance"](inst)
            f["fmi3FreeInstance"](None)  # allowed, does nothing

        # ---------------------------------------------------------- set and get

        def settable(self):
            if self.phase in ("instantiated", "init"):
                return inputs + var.tunable + var.start_values
            return inputs if self.phase in RUNNING else []

        @precondition(lambda self: self.phase != "terminated")
        @rule(data=st.data())
        def set_float64(self, data):
            choices = self.settable()
            if not choices:
                return
            vs = data.draw(st.lists(st.sampled_from(choices), min_size=1, max_size=3, unique=True))
            values = [data.draw(var.legal_real(v)) for v in vs]
            self.legal("fmi3SetFloat64", array(c_uint, [v.valueReference for v in vs]), len(vs),
                       array(c_double, values), len(vs))

        @rule(data=st.data())
        def set_float64_illegal(self, data):
            how = data.draw(st.sampled_from(["value", "vr", "fixed", "computed", "time", "size", "type"]))
            choices, n_values = self.settable(), 1
            if how == "value" and choices:
                v = data.draw(st.sampled_from(choices))
                vr, value = v.valueReference, data.draw(var.illegal_real(v))
            elif how == "fixed" and var.tunable and self.phase in RUNNING:
                vr, value = data.draw(st.sampled_from(var.tunable)).valueReference, 1.0
            elif how == "computed" and var.never_settable:
                vr, value = data.draw(st.sampled_from(var.never_settable)).valueReference, 0.0
            elif how == "time":
                vr, value = time_vr, self.time
            elif how == "size" and choices:
                vr, value, n_values = data.draw(st.sampled_from(choices)).valueReference, 0.0, data.draw(
                    st.sampled_from([0, 2, 1000]))
            elif how == "type" and ints + bools + strings:
                vr, value = data.draw(st.sampled_from(ints + bools + strings)).valueReference, 1.0
            else:
                vr, value = data.draw(unknown_vr), 0.0
            self.illegal("fmi3SetFloat64", array(c_uint, [vr]), 1, array(c_double, [value] * max(1, n_values)),
                         n_values)

        @precondition(lambda self: self.phase != "instantiated")
        @rule(data=st.data())
        def get_values(self, data):
            """Any variables of one type, each type's function; what comes back with fmi3OK is finite and not NULL."""
            which = data.draw(st.sampled_from([k for k, vs in (("Float64", reals), ("Int32", ints),
                                                                 ("Boolean", bools), ("String", strings)) if vs]))
            vs = data.draw(st.lists(st.sampled_from({"Float64": reals, "Int32": ints, "Boolean": bools,
                                                     "String": strings}[which]), min_size=1, max_size=6))
            ctype = {"Float64": c_double, "Int32": c_int32, "Boolean": c_bool, "String": c_char_p}[which]
            vr, n = array(c_uint, [v.valueReference for v in vs]), len(vs)
            outs = {id(inst): array(ctype, [ctype()] * n) for inst in (self.fz, self.sh)}
            if which == "String":  # NULL is no string; an empty one is
                check = lambda inst: [([math.nan if outs[id(inst)][k] is None else 0.0 for k in range(n)], n)]
            else:
                check = lambda inst: [([float(outs[id(inst)][k]) for k in range(n)], n)]
            status = self.legal(f"fmi3Get{which}", lambda inst: (vr, n, outs[id(inst)], n), outputs=check)
            if status == OK:
                got = [[outs[id(inst)][k] for k in range(n)] for inst in (self.fz, self.sh)]
                if which == "Float64":
                    got = [[struct.pack("<d", x) for x in values] for values in got]
                if got[0] != got[1]:
                    raise Broken(f"fmi3Get{which}: the fuzzed instance differs from the shadow")

        @rule(data=st.data())
        def get_illegal(self, data):
            fn = data.draw(st.sampled_from(["fmi3GetFloat64", "fmi3GetInt32", "fmi3GetBoolean", "fmi3GetString"]))
            ctype = {"fmi3GetFloat64": c_double, "fmi3GetInt32": c_int32, "fmi3GetBoolean": c_bool,
                     "fmi3GetString": c_char_p}[fn]
            how = data.draw(st.sampled_from(["vr", "size", "type"]))
            own = {"fmi3GetFloat64": reals, "fmi3GetInt32": ints, "fmi3GetBoolean": bools, "fmi3GetString": strings}[fn]
            others = [v for v in md.modelVariables if v not in own and v.causality != "independent"
                      or fn != "fmi3GetFloat64" and v.causality == "independent"]
            n_values = 1
            if how == "size" and own:
                vr, n_values = data.draw(st.sampled_from(own)).valueReference, data.draw(st.sampled_from([0, 2, 64]))
            elif how == "type" and others:
                vr = data.draw(st.sampled_from(others)).valueReference
            else:
                vr = data.draw(unknown_vr)
            self.illegal(fn, array(c_uint, [vr]), 1, array(ctype, [ctype()] * 64), n_values)

        @precondition(lambda self: self.phase != "instantiated")
        @rule()
        def get_nothing_with_null(self):
            """nValueReferences = 0 with NULL arrays is allowed and changes nothing."""
            for fn in ("fmi3GetFloat64", "fmi3GetInt32", "fmi3GetBoolean", "fmi3GetString", "fmi3GetUInt64"):
                if self.call(fn, None, 0, None, 0) != OK:
                    raise Broken(f"{fn} with nValueReferences = 0 and NULL arrays failed")

        @precondition(lambda self: self.phase in ("instantiated", "init") and (ints or strings or bools))
        @rule(data=st.data())
        def set_other_types(self, data):
            which = data.draw(st.sampled_from([k for k, vs in (("int", ints), ("string", strings), ("bool", bools))
                                               if vs]))
            if which == "int":
                v = data.draw(st.sampled_from(ints))
                lo = int(v.min) if v.min is not None else -2**31
                hi = int(v.max) if v.max is not None else 2**31 - 1
                vr = array(c_uint, [v.valueReference])
                if v.causality not in ("parameter", "input"):
                    self.illegal("fmi3SetInt32", vr, 1, array(c_int32, [lo]), 1)
                elif data.draw(st.booleans()):
                    self.legal("fmi3SetInt32", vr, 1, array(c_int32, [data.draw(st.integers(lo, hi))]), 1)
                elif lo > -2**31 or hi < 2**31 - 1:
                    bad = lo - 1 if lo > -2**31 else hi + 1
                    self.illegal("fmi3SetInt32", vr, 1, array(c_int32, [bad]), 1)
                else:
                    self.illegal("fmi3SetInt32", vr, 1, array(c_int32, [0, 0]), 2)
            elif which == "string":
                v = data.draw(st.sampled_from(strings))
                vr = array(c_uint, [v.valueReference])
                if data.draw(st.booleans()):
                    self.illegal("fmi3SetString", vr, 1, array(c_char_p, [None]), 1)
                elif v.causality == "parameter":
                    text = data.draw(st.one_of(st.sampled_from([v.start or "", ""]), st.text(max_size=300)))
                    self.legal("fmi3SetString", vr, 1,
                               array(c_char_p, [text.encode("utf-8", "replace").replace(b"\0", b"")]), 1)
            else:
                v = data.draw(st.sampled_from(bools))
                if v.causality in ("parameter", "input"):
                    raw = array(c_uint8, [data.draw(st.sampled_from([0, 1, 2, 255]))])  # any non-zero byte is true
                    self.legal("fmi3SetBoolean", array(c_uint, [v.valueReference]), 1, cast(raw, POINTER(c_bool)), 1)

        # ---------------------------------------------------------- Co-Simulation

        def do_step(self, h, legal=True, t=None):
            t = self.time if t is None else t
            flags = {id(inst): [c_bool(True), c_bool(True), c_bool(True), c_double(math.nan)]
                     for inst in (self.fz, self.sh)}

            def args(inst):
                a, b, c, last = flags[id(inst)]
                return (t, h, False, byref(a), byref(b), byref(c), byref(last))

            if not legal:
                return self.illegal("fmi3DoStep", *args(self.fz))
            status = self.legal("fmi3DoStep", args, outputs=lambda inst: [([flags[id(inst)][3].value], 1)])
            if status == OK:
                self.time = t + h
                a, b, c, last = flags[id(self.fz)]
                if a.value or b.value or c.value:
                    raise Broken(f"fmi3DoStep: eventHandlingNeeded {a.value}, terminateSimulation {b.value}, "
                                 f"earlyReturn {c.value} from an FMU without events, early return or an end")
                if last.value != self.time:
                    raise Broken(f"fmi3DoStep: lastSuccessfulTime {last.value}, the step ended at {self.time}")

        @precondition(lambda self: kind == "CS" and self.phase == "step")
        @rule(h=st.sampled_from(STEPS))
        def do_step_legal(self, h):
            if self.stop is not None and self.time + h > self.stop:
                return self.do_step(h, legal=False)
            self.do_step(h)

        @precondition(lambda self: kind == "CS" and self.phase == "step" and self.stop is None)
        @rule(h=st.sampled_from([1e300, 1e6, 5e-324, 1e-300]))
        def do_step_extreme(self, h):
            """Legal but extreme: the FMU takes it or refuses it with a reason, the same way every time."""
            self.do_step(h)

        @precondition(lambda self: kind == "CS" and self.phase == "step")
        @rule(how=st.sampled_from(["zero", "negative", "nan", "inf", "wrong_time", "nan_time"]))
        def do_step_illegal(self, how):
            h = {"zero": 0.0, "negative": -1e-3, "nan": math.nan, "inf": math.inf}.get(how, 1e-3)
            t = {"wrong_time": self.time + 0.5 + abs(self.time) * 1e-6, "nan_time": math.nan}.get(how, self.time)
            self.do_step(h, legal=False, t=t)

        @precondition(lambda self: kind == "CS" and self.phase in ("step", "terminated") and computed)
        @rule(data=st.data())
        def output_derivatives(self, data):
            vs = data.draw(st.lists(st.sampled_from(computed), min_size=1, max_size=5))
            vr, out, n = array(c_uint, [v.valueReference for v in vs]), array(c_double, [0.0] * (len(vs) + 1)), len(vs)
            how = data.draw(st.sampled_from(["legal", "order", "size", "input"]))
            if how == "legal":
                self.call("fmi3GetOutputDerivatives", vr, n, array(c_int, [1] * n), out, n, outputs=[(out, n)])
            elif how == "input":
                if not plain_inputs:
                    return
                self.illegal("fmi3GetOutputDerivatives", array(c_uint, [plain_inputs[0].valueReference]), 1,
                             array(c_int, [1]), out, 1)
            else:
                self.illegal("fmi3GetOutputDerivatives", vr, n, array(c_int, [3 if how == "order" else 1] * n), out,
                             n + 1 if how == "size" else n)

        # ---------------------------------------------------------- Model Exchange

        def update_discrete_states(self):
            flags = {id(inst): [c_bool(True) for _ in range(5)] + [c_double(math.nan)] for inst in (self.fz, self.sh)}
            status = self.legal("fmi3UpdateDiscreteStates", lambda inst: tuple(byref(x) for x in flags[id(inst)]))
            need, term, nominals, values, defined, _ = (x.value for x in flags[id(self.fz)])
            if status == OK and (need or term or nominals or values or defined):
                raise Broken("fmi3UpdateDiscreteStates: an FMU without discrete states or time events asks for "
                             f"another iteration, the end, or has changed states ({need, term, nominals, values, defined})")

        @precondition(lambda self: kind == "ME" and self.phase == "continuous")
        @rule(h=st.sampled_from(STEPS))
        def me_step(self, h):
            """One explicit Euler step as an importer makes it: time, states, derivatives, step completed."""
            t = self.time + h
            if self.legal("fmi3SetTime", t) != OK:
                return
            self.time = t
            if n_states:
                x, dx = array(c_double, [0.0] * n_states), array(c_double, [0.0] * n_states)
                self.call("fmi3GetContinuousStates", x, n_states, outputs=[(x, n_states)])
                if self.legal("fmi3GetContinuousStateDerivatives", dx, n_states, outputs=[(dx, n_states)]) != OK:
                    return
                if self.legal("fmi3SetContinuousStates", array(c_double, [x[k] + h * dx[k] for k in range(n_states)]),
                              n_states) != OK:
                    return
            if n_indicators:
                z = array(c_double, [0.0] * n_indicators)
                self.legal("fmi3GetEventIndicators", z, n_indicators, outputs=[(z, n_indicators)])
            flags = {id(inst): (c_bool(True), c_bool(True)) for inst in (self.fz, self.sh)}
            if self.legal("fmi3CompletedIntegratorStep", lambda inst: (True, *map(byref, flags[id(inst)]))) == OK \
                    and flags[id(self.fz)][1].value:
                raise Broken("fmi3CompletedIntegratorStep: terminateSimulation from an FMU that never ends one")

        @precondition(lambda self: kind == "ME" and self.phase != "instantiated")
        @rule(what=st.sampled_from(["states", "indicators", "nominals"]))
        def me_sizes(self, what):
            """The counts the FMU reports are those of its modelDescription.xml; the nominals are positive."""
            n = c_size_t(12345)
            fn = {"states": "fmi3GetNumberOfContinuousStates", "indicators": "fmi3GetNumberOfEventIndicators"}
            if what == "nominals":
                out = array(c_double, [0.0] * n_states)
                if self.call("fmi3GetNominalsOfContinuousStates", out, n_states, outputs=[(out, n_states)]) != OK \
                        or not all(out[k] > 0 for k in range(n_states)):
                    raise Broken(f"fmi3GetNominalsOfContinuousStates: {list(out[:n_states])}")
                return
            if self.call(fn[what], byref(n)) != OK or n.value != (n_states if what == "states" else n_indicators):
                raise Broken(f"{fn[what]} says {n.value}, modelDescription.xml {n_states}/{n_indicators}")

        @precondition(lambda self: kind == "ME" and self.phase in ("continuous", "event"))
        @rule(how=st.sampled_from(["size", "nan_state", "inf_state", "nan_time", "inf_time", "indicators",
                                   "get_states", "nominals"]))
        def me_illegal(self, how):
            big = array(c_double, [0.0] * (max(n_states, n_indicators) + 2))
            if how in ("nan_state", "inf_state") and n_states and self.phase == "continuous":
                bad = math.nan if how == "nan_state" else -math.inf
                self.illegal("fmi3SetContinuousStates", array(c_double, [0.0] * (n_states - 1) + [bad]), n_states)
            elif how in ("nan_time", "inf_time"):
                self.illegal("fmi3SetTime", math.nan if how == "nan_time" else math.inf)
            elif how == "indicators":
                self.illegal("fmi3GetEventIndicators", big, n_indicators + 1)
            elif how == "get_states":
                self.illegal("fmi3GetContinuousStates", big, n_states + 1)
            elif how == "nominals":
                self.illegal("fmi3GetNominalsOfContinuousStates", big, n_states + 2)
            else:
                self.illegal("fmi3GetContinuousStateDerivatives", big, n_states + 1)

        @precondition(lambda self: kind == "ME" and self.phase in ("continuous", "event"))
        @rule()
        def event_iteration(self):
            if self.legal("fmi3EnterEventMode") != OK:
                return
            self.phase = "event"
            self.update_discrete_states()
            if self.legal("fmi3EnterContinuousTimeMode") == OK:
                self.phase = "continuous"

        # ---------------------------------------------------------- states and derivatives

        @precondition(lambda self: self.phase != "instantiated")
        @rule(how=st.sampled_from(["roundtrip", "nan", "state", "size", "token", "null", "small_buffer"]))
        def serialized_state(self, how):
            state, size = c_void_p(), c_size_t()
            if self.call("fmi3GetFMUState", byref(state)) != OK or \
                    self.call("fmi3SerializedFMUStateSize", state, byref(size)) != OK:
                raise Broken("fmi3GetFMUState / fmi3SerializedFMUStateSize failed")
            data = (c_uint8 * size.value)()
            if how == "small_buffer":
                self.store()
                self.call("fmi3SerializeFMUState", state, data, size.value - 1, illegal=True)
                self.restore([self.fz])
            if self.call("fmi3SerializeFMUState", state, data, size.value) != OK:
                raise Broken("fmi3SerializeFMUState failed")
            self.call("fmi3FreeFMUState", byref(state))
            if state.value:
                raise Broken("fmi3FreeFMUState left the pointer set")
            raw = bytearray(bytes(data))
            again = c_void_p()
            if how in ("roundtrip", "small_buffer"):
                buf = (c_uint8 * len(raw)).from_buffer(raw)
                if self.call("fmi3DeserializeFMUState", buf, len(raw), byref(again)) != OK:
                    raise Broken(f"fmi3DeserializeFMUState of its own state failed: {self.fz.log[-1:]}")
                if self.call("fmi3SetFMUState", again) != OK:
                    raise Broken("fmi3SetFMUState of a deserialized state failed")
                self.call("fmi3FreeFMUState", byref(again))
                return
            if how == "null":
                self.illegal("fmi3SetFMUState", None)
                return
            if how == "nan":
                raw[7 * 4:7 * 4 + 8] = struct.pack("<d", math.nan)  # the time
            elif how == "state":
                raw[6 * 4:7 * 4] = struct.pack("<i", 12345)
            elif how == "token":
                raw[4:8] = bytes(b ^ 0xFF for b in raw[4:8])
            n = len(raw) - (3 if how == "size" else 0)
            buf = (c_uint8 * max(1, n)).from_buffer(raw)
            self.store()
            self.call("fmi3DeserializeFMUState", buf, n, byref(again), illegal=True)
            if again.value:
                raise Broken("fmi3DeserializeFMUState failed but returned a state")
            self.restore([self.fz])

        def knowns_and_unknowns(self, data):
            known = data.draw(st.lists(st.sampled_from(plain_inputs + states), min_size=1, max_size=4))
            unknown = data.draw(st.lists(st.sampled_from(computed), min_size=1, max_size=4))
            return ([v.valueReference for v in known], [v.valueReference for v in unknown])

        @precondition(lambda self: self.phase in ("init", *RUNNING) and computed and (plain_inputs or states)
                      and derivatives)
        @rule(data=st.data(), adjoint=st.booleans(),
              how=st.sampled_from(["legal", "legal", "nan", "inf", "seed_size", "sensitivity_size", "vr"]))
        def partial_derivatives(self, data, adjoint, how):
            """Directional (J seed) and adjoint (seed^T J) derivatives; a seed that is not finite is refused."""
            known, unknown = self.knowns_and_unknowns(data)
            fn = "fmi3GetAdjointDerivative" if adjoint else "fmi3GetDirectionalDerivative"
            n_seed, n_out = (len(unknown), len(known)) if adjoint else (len(known), len(unknown))
            seed = [data.draw(st.floats(-1e3, 1e3)) for _ in range(n_seed)]
            out = array(c_double, [0.0] * (n_out + 1))
            if how == "legal":
                self.call(fn, array(c_uint, unknown), len(unknown), array(c_uint, known), len(known),
                          array(c_double, seed), n_seed, out, n_out, outputs=[(out, n_out)])
                return
            if how in ("nan", "inf"):
                seed[data.draw(st.integers(0, n_seed - 1))] = math.nan if how == "nan" else math.inf
            elif how == "vr":
                (known if data.draw(st.booleans()) else unknown)[0] = data.draw(unknown_vr)
            self.illegal(fn, array(c_uint, unknown), len(unknown), array(c_uint, known), len(known),
                         array(c_double, seed + [0.0]), n_seed + (how == "seed_size"), out,
                         n_out + (how == "sensitivity_size"))

        @rule(data=st.data(), how=st.sampled_from(["legal", "legal", "count", "not_unknown"]))
        def variable_dependencies(self, data, how):
            """The dependencies the FMU reports are those of ModelStructure in modelDescription.xml."""
            table = dependencies["init" if self.phase in ("instantiated", "init") else "run"]
            if how == "not_unknown" or not table:
                vr = data.draw(st.sampled_from([*(v.valueReference for v in plain_inputs[:3]), first_unused]))
                return self.illegal("fmi3GetNumberOfVariableDependencies", vr, byref(c_size_t()))
            vr = data.draw(st.sampled_from(sorted(table)))
            n = c_size_t()
            if self.call("fmi3GetNumberOfVariableDependencies", vr, byref(n)) != OK or n.value != len(table[vr]):
                raise Broken(f"fmi3GetNumberOfVariableDependencies({vr}) is {n.value}, ModelStructure has "
                             f"{len(table[vr])} in phase {self.phase}")
            m = n.value + 1
            element, independents = (c_size_t * m)(), (c_uint * m)()
            element_known, kinds = (c_size_t * m)(), (c_int * m)()
            if how == "count":
                return self.illegal("fmi3GetVariableDependencies", vr, element, independents, element_known, kinds,
                                    n.value + 1)
            if self.call("fmi3GetVariableDependencies", vr, element, independents, element_known, kinds,
                         n.value) != OK or sorted(independents[:n.value]) != table[vr]:
                raise Broken(f"fmi3GetVariableDependencies({vr}) gives {sorted(independents[:n.value])}, "
                             f"ModelStructure {table[vr]}")

    FMI3Machine.stats, FMI3Machine.reals = stats, reals
    return FMI3Machine


if __name__ == "__main__":
    sys.exit(main(__doc__, machine_for))
