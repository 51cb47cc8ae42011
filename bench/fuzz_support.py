"""What FMI call fuzzing needs whatever the FMI version (bench/fuzz_fmi.py for FMI 2.0, bench/fuzz_fmi3.py for 3.0).

Checked calls on a *fuzzed* and a *shadow* instance, the values a variable may and may not take, and
the campaign's command line.  FMI 2.0 and 3.0 number their statuses alike (OK, Warning, Discard,
Error, Fatal) and both roll an instance back after an error with a stored FMU state."""

from __future__ import annotations

import argparse
import faulthandler
import json
import math
import struct
import sys
import time
from ctypes import byref, c_double, c_uint, c_void_p

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule, run_state_machine_as_test

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
TINY = (5e-324, -5e-324, 2.2250738585072014e-308)  # denormals and the smallest normal double


class Broken(AssertionError):
    """An invariant of the FMI contract does not hold."""


def array(ctype, values):
    """A C array of ``values`` (at least one element, so a pointer to it is never NULL)."""
    return (ctype * max(1, len(values)))(*values)


class Stats:
    def __init__(self):
        self.calls = self.illegal = self.sequences = self.recoveries = 0
        self.statuses = {}

    def as_dict(self):
        return {"calls": self.calls, "illegal_calls": self.illegal, "sequences": self.sequences,
                "recoveries": self.recoveries, "statuses": self.statuses}


class Variables:
    """The model's variables by what a caller may do with them, and values to try on them.

    ``real`` and ``integer`` are the version's type names ("Real"/"Integer" or "Float64"/"Int32")."""

    def __init__(self, md, real, integer):
        type(md.modelVariables[0])._repr_pretty_ = lambda v, printer, cycle: printer.text(f"<{v.name}>")  # short
        self.reals = [v for v in md.modelVariables if v.type == real and v.causality != "independent"]
        self.ints = [v for v in md.modelVariables if v.type == integer]
        self.bools = [v for v in md.modelVariables if v.type == "Boolean"]
        self.strings = [v for v in md.modelVariables if v.type == "String"]
        self.inputs = [v for v in self.reals if v.causality == "input"]
        self.tunable = [v for v in self.reals if v.causality == "parameter"]
        self.states = [u.variable.derivative for u in md.derivatives]
        self.start_values = [v for v in self.reals if v.initial == "exact" and v.causality in ("output", "local")]
        self.never_settable = [v for v in self.reals if v.initial == "calculated"
                               or v.causality == "calculatedParameter"]
        self.computed = [v for v in self.reals if v.causality in ("output", "local")]
        self.n_states = len(md.derivatives)
        self.n_indicators = md.numberOfEventIndicators or 0

    def unknown_vr(self, first_unused):
        return st.sampled_from([first_unused, first_unused + 7, 2**31 - 1, 2**32 - 1])

    @staticmethod
    def bounds(v):
        lo = -sys.float_info.max if v.min is None else float(v.min)
        hi = sys.float_info.max if v.max is None else float(v.max)
        return lo, hi

    def legal_real(self, v):
        lo, hi = self.bounds(v)
        start = float(v.start) if v.start is not None else 0.0
        nominal = st.floats(min_value=max(lo, start - abs(start) - 1.0), max_value=min(hi, start + abs(start) + 1.0))
        return st.one_of(nominal, st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False),
                         st.sampled_from([x for x in (lo, hi, start, *TINY) if lo <= x <= hi]))

    def illegal_real(self, v):
        lo, hi = self.bounds(v)
        bad = [math.nan, math.inf, -math.inf]
        if hi < sys.float_info.max:
            bad.append(hi + max(1.0, abs(hi)))
        if lo > -sys.float_info.max:
            bad.append(lo - max(1.0, abs(lo)))
        return st.sampled_from(bad)


class CheckedCalls(RuleBasedStateMachine):
    """Calls on the instances ``self.fz`` (fuzzed) and ``self.sh`` (shadow) with the invariants checked.

    A subclass sets ``stats``, ``reals`` (the variables compared after every rule), the FMU-state
    functions' names and ``read_reals(inst, vrs, out)`` (the version's GetReal call)."""

    stats: Stats
    reals: list = []
    PREFIX = "fmi2"
    GET_STATE, SET_STATE, FREE_STATE = "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate"

    def start_instances(self, fuzzed, shadow):
        self.stats.sequences += 1
        self.fz, self.sh = fuzzed, shadow
        self.phase = "instantiated"
        self.time = 0.0
        self.snapshot = {}
        self.stop = None

    def teardown(self):
        for inst in (getattr(self, "fz", None), getattr(self, "sh", None)):
            if inst is not None:
                self.free_snapshots(inst)
                inst.free()

    def free_snapshots(self, inst):
        for state in self.snapshot.pop(id(inst), []):
            inst(self.FREE_STATE, byref(state))

    def call(self, name, *args, illegal=False, both=False, outputs=(), on=None):
        """Call on the fuzzed instance (and the shadow with ``both``); check the invariants.

        ``args`` and ``outputs`` may be functions of the instance (each instance its own buffers)."""
        results = []
        for inst in on or ((self.fz, self.sh) if both else (self.fz,)):
            before = len(inst.log)
            self.stats.calls += 1
            status = inst(name, *(args[0](inst) if args and callable(args[0]) else args))
            self.stats.statuses[str(status)] = self.stats.statuses.get(str(status), 0) + 1
            if status not in (OK, WARNING, DISCARD, ERROR):
                raise Broken(f"{name} returned status {status}")
            new = inst.log[before:]
            if status == ERROR and not any(s == ERROR and m.strip() for s, m in new):
                raise Broken(f"{name} returned {self.PREFIX}Error without logging a reason")
            if status == OK:
                for buf, count in outputs(inst) if callable(outputs) else outputs:
                    bad = [buf[k] for k in range(count) if not math.isfinite(buf[k])]
                    if bad:
                        raise Broken(f"{name} returned {bad[0]} with {self.PREFIX}OK")
            results.append(status)
        if illegal:
            self.stats.illegal += 1
            if results[0] != ERROR:
                raise Broken(f"illegal {name} returned {results[0]} instead of {self.PREFIX}Error "
                             f"(log: {self.fz.log[-1:]})")
        if both and results[0] != results[1]:
            raise Broken(f"{name}: fuzzed instance returned {results[0]}, the shadow {results[1]} "
                         f"(log: {self.fz.log[-1:]} / {self.sh.log[-1:]})")
        return results[0]

    def store(self):
        """Store both instances' states (the point an error rolls back to)."""
        for inst in (self.fz, self.sh):
            held = self.snapshot.setdefault(id(inst), [c_void_p()])
            if inst(self.GET_STATE, byref(held[0])) != OK:
                raise Broken(f"{self.GET_STATE} failed in phase {self.phase}: {inst.log[-1:]}")

    def restore(self, which):
        for inst in which:
            if inst(self.SET_STATE, self.snapshot[id(inst)][0]) != OK:
                raise Broken(f"{self.SET_STATE} after an error failed: {inst.log[-1:]}")
        self.stats.recoveries += 1

    def illegal(self, name, *args, outputs=()):
        """An illegal call: an error with a reason, then back to the stored state."""
        self.store()
        self.call(name, *args, illegal=True, outputs=outputs)
        self.restore([self.fz])

    def legal(self, name, *args, outputs=()):
        """A legal call on both; an error on both (say an input so large the outputs overflow) rolls both back."""
        self.store()
        status = self.call(name, *args, both=True, outputs=outputs)
        if status == ERROR:
            self.restore([self.fz, self.sh])
        return status

    @invariant()
    def same_values(self):
        """Every real the instances report is bit for bit the same."""
        if not hasattr(self, "fz") or self.phase == "instantiated" or not self.reals:
            return
        vrs = array(c_uint, [v.valueReference for v in self.reals])
        self.store()  # an output that overflows is an error: both go back to before the reading
        got = []
        for inst in (self.fz, self.sh):
            out = array(c_double, [0.0] * len(self.reals))
            status = self.call(*self.read_reals(vrs, out), outputs=[(out, len(self.reals))], on=[inst])
            got.append((status, [struct.pack("<d", x) for x in out[:len(self.reals)]]))
        if got[0] != got[1]:
            diff = next((v.name for v, a, b in zip(self.reals, got[0][1], got[1][1]) if a != b), "status")
            raise Broken(f"the fuzzed instance differs from the shadow in '{diff}' (phase {self.phase})")
        if got[0][0] == ERROR:
            self.restore([self.fz, self.sh])

    @precondition(lambda self: self.phase in ("step", "continuous", "event"))
    @rule()
    def terminate(self):
        if self.legal(f"{self.PREFIX}Terminate") == OK:
            self.phase = "terminated"

    @precondition(lambda self: self.phase != "instantiated")
    @rule()
    def reset(self):
        for inst in (self.fz, self.sh):
            self.free_snapshots(inst)
        if self.call(f"{self.PREFIX}Reset", both=True) != OK:
            raise Broken(f"{self.PREFIX}Reset failed")
        self.phase, self.time, self.stop = "instantiated", 0.0, None

    def read_reals(self, vrs, out):
        """(function name, *arguments) that read the reals ``vrs`` into ``out``."""
        return (f"{self.PREFIX}GetReal", vrs, len(self.reals), out)


def _parser(doc):
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("fmu", nargs="?")
    p.add_argument("--kind", choices=["CS", "ME"], default="CS")
    p.add_argument("--examples", type=int, default=50, help="call sequences to try")
    p.add_argument("--steps", type=int, default=40, help="calls per sequence (at most)")
    p.add_argument("--random", action="store_true", help="explore anew (default: the same sequences every run)")
    p.add_argument("--hang-seconds", type=float, default=60.0, help="a sequence running longer than this is a hang")
    p.add_argument("--serve", action="store_true",
                   help="run campaigns one after another, each given as a JSON list of these arguments on a line "
                        "of standard input; after each, a line 'summary: {...}' (the test suite: one interpreter "
                        "start for many campaigns, a crash or a hang still ends the process)")
    return p


def campaign(args, machine_for):
    """One campaign as ``args`` say; its JSON summary (``failure``: None when every invariant held)."""
    stats = Stats()
    machine = machine_for(args.fmu, args.kind, stats)
    machine.TestCase.settings = settings(max_examples=args.examples, stateful_step_count=args.steps, deadline=None,
                                         derandomize=not args.random, database=None, print_blob=True,
                                         suppress_health_check=list(HealthCheck))
    t0 = time.perf_counter()
    faulthandler.dump_traceback_later(args.hang_seconds * args.examples, exit=True)
    failure = None
    try:
        run_state_machine_as_test(machine, settings=machine.TestCase.settings)
    except Exception as exc:
        found = list(getattr(exc, "exceptions", [exc]))
        for e in found:  # each with its shrunk call sequence, as hypothesis notes it
            print(f"--- {type(e).__name__}: {e}", *getattr(e, "__notes__", []), sep="\n", file=sys.stderr)
        failure = "; ".join(f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}" for e in found)
    faulthandler.cancel_dump_traceback_later()
    return {"fmu": str(args.fmu), "kind": args.kind, **stats.as_dict(), "seconds": round(time.perf_counter() - t0, 2),
            "failure": failure}


def main(doc, machine_for, argv=None):
    """The campaign over one FMU (or, with --serve, campaigns read from standard input):
    ``machine_for(path, kind, stats)`` gives the state machine."""
    p = _parser(doc)
    args = p.parse_args(argv)
    faulthandler.enable()
    if not args.serve:
        if args.fmu is None:
            p.error("the FMU to fuzz is missing")
        summary = campaign(args, machine_for)
        print(json.dumps(summary))
        return 1 if summary["failure"] else 0
    for line in sys.stdin:
        summary = campaign(p.parse_args(json.loads(line)), machine_for)
        sys.stderr.flush()
        print("summary: " + json.dumps(summary), flush=True)
    return 0
