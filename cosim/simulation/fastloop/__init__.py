"""The compiled fixed-step loop: master_loop.c, built once with the system C compiler.

The algorithm's own ``exchange`` and ``step`` are recorded against stand-ins for the FMUs
(record.py) and compiled into the ops of one base step (program.py), which go to C as arrays
with, per slave, the FMU's own functions of its own FMI version (``SlaveCalls``), so a whole
simulation is one ctypes call.  Nothing here knows an algorithm: the Python loop and the
compiled loop run the same code and give the same numbers bit for bit, and stop with the same
structured error (FMUCallError, FMUTerminated, made by the instance's adapter) where a call
fails or an FMU ends the simulation.

The library (the engine's native library, native.py: this loop with the fault guard it shares
with the Python loop's calls) and the programs are kept in the execution's Workspace, and the
programs on disk for the next process (stored.py)."""

from __future__ import annotations

import math
import platform
import sys
from ctypes import CFUNCTYPE, POINTER, Structure, c_bool, c_double, c_int, c_long, c_uint, c_void_p, sizeof
from dataclasses import replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ...errors import CosimError, FMUError
from .. import native
from ..guard import signal_name
from ..instance_base import StepResult
from ..workspace import PROGRAMS
from . import stored
from .program import CALLS, COPY, GET, GET_RATES, SAMPLE, SET, SET_RATES, STEP, Compiled, Op
from .record import compile_algorithm

LIBRARY = native.LIBRARY  # the loop is built into the engine's native library

PROGRESS = CFUNCTYPE(None, c_double)


class LoopOp(Structure):
    """master_loop.c's op."""

    _fields_ = [("kind", c_int), ("slave", c_int), ("count", c_int), ("first_vr", c_int),
                ("out", c_int), ("left", c_int), ("right", c_int), ("constant", c_double), ("offset", c_double),
                ("check_slave", c_int), ("check_vr", c_uint), ("check_rates", c_int), ("lo", c_double),
                ("hi", c_double)]


# each version's functions, in master_loop.c's order (the other version's are left null)
FMI2_CALLS = ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2GetBoolean",
              "fmi2GetRealOutputDerivatives", "fmi2SetRealInputDerivatives", "fmi2GetBooleanStatus",
              "fmi2GetRealStatus")
FMI3_CALLS = ("fmi3DoStep", "fmi3GetFloat64", "fmi3SetFloat64", "fmi3GetInt32", "fmi3GetBoolean",
              "fmi3GetOutputDerivatives")
# optional functions, taken only where the slave is used so
NEEDED_IF = {"fmi2GetRealOutputDerivatives": "output_derivatives", "fmi2SetRealInputDerivatives": "can_interpolate",
             "fmi3GetOutputDerivatives": "output_derivatives"}
# what each failing call of master_loop.c is, by FMI version: FMPy's method (its FMI function's name)
CALL_METHODS = {
    2: {GET: "getReal", GET_RATES: "getRealOutputDerivatives", SET: "setReal", SET_RATES: "setRealInputDerivatives",
        STEP: "doStep", SAMPLE: "getReal", SAMPLE + 1: "getInteger", SAMPLE + 2: "getBoolean"},
    3: {GET: "getFloat64", GET_RATES: "getOutputDerivatives", SET: "setFloat64", SET_RATES: "setFloat64",
        STEP: "doStep", SAMPLE: "getFloat64", SAMPLE + 1: "getInt32", SAMPLE + 2: "getBoolean"},
}


class SlaveCalls(Structure):
    """master_loop.c's slave: its FMI version, instance, time and functions."""

    _fields_ = [("fmi3", c_int), ("instance", c_void_p), ("time", c_double),
                *((name, c_void_p) for name in (*FMI2_CALLS, *FMI3_CALLS))]


class Plan(Structure):
    _fields_ = [
        ("slaves", POINTER(SlaveCalls)),
        ("ops", POINTER(LoopOp)), ("vrs", POINTER(c_uint)), ("v", POINTER(c_double)), ("ones", POINTER(c_int)),
        ("n_prologue", c_int), ("n_period", c_int), ("start", POINTER(c_int)), ("sample", POINTER(c_int)),
        ("end", POINTER(c_int)), ("final", POINTER(c_int)), ("final_end", POINTER(c_int)),
        ("n_probes", c_int), ("p_slave", POINTER(c_int)), ("p_type", POINTER(c_int)), ("p_start", POINTER(c_int)),
        ("p_count", POINTER(c_int)), ("p_vr", POINTER(c_uint)), ("p_col", POINTER(c_int)),
        ("pbuf", POINTER(c_double)), ("ibuf", POINTER(c_int)), ("bbuf", POINTER(c_bool)),
        ("h", c_double), ("t0", c_double), ("n_steps", c_long), ("every", c_int),
        ("out", POINTER(c_double)), ("out_rows", c_long), ("progress", PROGRESS),
        ("rows", c_long), ("failed_slave", c_int), ("failed_call", c_int), ("failed_status", c_int),
        ("failed_time", c_double), ("failed_terminated", c_int), ("failed_early", c_int),
        ("failed_last_time", c_double), ("at", c_void_p), ("at_slave", c_int), ("at_call", c_int),
        ("at_time", c_double),
    ]


def library_path(workspace) -> Path:
    """The compiled loop's library (native.py): the workspace's prebuilt one, else built once."""
    return native.library_path(workspace)


def _library(workspace):
    """The compiled loop, loaded once per workspace."""
    lib = native.load(workspace)
    lib.cosim_run_fixed_step.argtypes = [POINTER(Plan)]
    lib.cosim_run_fixed_step.restype = c_int
    return lib


def _array(ctype, values):
    values = list(values)
    return (ctype * max(1, len(values)))(*values)


def _slave_calls(slave) -> SlaveCalls:
    """The slave's FMI version, instance, time and its version's functions."""
    fmu = slave.fmu
    fmi3 = fmu.fmi_version.startswith("3")
    calls = SlaveCalls(fmi3=int(fmi3), instance=fmu.component, time=fmu.time)
    for name in FMI3_CALLS if fmi3 else FMI2_CALLS:
        if name not in NEEDED_IF or getattr(slave, NEEDED_IF[name]):
            setattr(calls, name, fmu.function_address(name))
    return calls


def _input_ranges(slave) -> dict[str, tuple[float, float]]:
    """Name -> (min, max) of each Real input as its model description declares them."""
    def bound(text, default):
        try:
            return float(text) if text not in (None, "") else default
        except ValueError:
            return default

    return {v.name: (bound(v.min, -math.inf), bound(v.max, math.inf)) for v in slave.md.modelVariables
            if v.causality == "input" and v.type in ("Real", "Float64")}


def _slot_layout(compiled: Compiled) -> list[int]:
    """New numbers for the slots (slot 0, the constant 0.0, keeps its own): the calls of the
    period first (they run at every step), the longest first, each given consecutive numbers for
    its values when none of them has one yet (two gets of one output share its slot).  A
    renumbering only, so the programs compute the same."""
    new = {0: 0}
    calls = [(rank, o) for rank, programs in enumerate((compiled.period, compiled.prologue))
             for program in programs for o in (*program.ops, *program.final) if o.kind in CALLS]
    for _, o in sorted(calls, key=lambda call: (call[0], -len(call[1].slots))):
        if len(o.slots) > 1 and len(set(o.slots)) == len(o.slots) and not any(slot in new for slot in o.slots):
            for slot in o.slots:
                new[slot] = len(new)
    for slot in range(compiled.n_slots):
        new.setdefault(slot, len(new))
    return [new[slot] for slot in range(compiled.n_slots)]


def _in_place(ops, number, scratch):
    """``ops`` with slots renumbered, each call on values side by side from its ``out`` on (the
    FMU reads or writes them in the values array): a call whose values the layout could not put
    so goes through the slots from ``scratch`` on, copied there before a set, from there after a get."""
    placed = []
    for o in ops:
        o = replace(o, out=number[o.out], args=tuple(number[i] for i in o.args), slots=[number[i] for i in o.slots])
        if o.kind not in CALLS:
            placed.append(o)
            continue
        if o.slots == list(range(o.slots[0], o.slots[0] + len(o.slots))):
            placed.append(replace(o, out=o.slots[0]))
            continue
        copies = [Op(COPY, out=scratch + j, args=(slot,)) if o.kind in (SET, SET_RATES) else
                  Op(COPY, out=slot, args=(scratch + j,)) for j, slot in enumerate(o.slots)]
        call = replace(o, out=scratch)
        placed += [*copies, call] if o.kind in (SET, SET_RATES) else [call, *copies]
    return placed


def _flatten(compiled: Compiled, rate_references=None):
    """The programs as one array of ops (and the value references of their calls), with where
    each program's parts start, the number of slots and the most values one call moves.

    ``rate_references`` (per slave: None, or a function of input value references) gives the
    value references a slave's input rates are set through (FMI 3.0: the inputs that are their
    derivatives), for its rate sets and the checks of rates bound for it."""
    programs = (*compiled.prologue, *compiled.period)
    number = _slot_layout(compiled)
    scratch = compiled.n_slots
    longest = max([len(o.vrs) for pr in programs for o in (*pr.ops, *pr.final)] + [1])
    ops, vrs, parts = [], [], []
    for program in programs:
        start = len(ops)
        at = next(i for i, o in enumerate(program.ops) if o.kind == SAMPLE)
        exchange, steps = (_in_place(part, number, scratch) for part in (program.ops[:at], program.ops[at:]))
        ops += exchange + steps
        end = len(ops)
        ops += _in_place(program.final, number, scratch)
        parts.append((start, start + len(exchange), end, end, len(ops)))
    table = (LoopOp * max(1, len(ops)))()
    for i, o in enumerate(ops):
        t = table[i]
        t.kind, t.slave, t.count, t.first_vr = o.kind, o.slave, len(o.vrs), len(vrs)
        args = (*o.args, 0, 0)
        t.out, t.left, t.right, t.constant, t.offset = o.out, args[0], args[1], o.constant, o.offset
        if o.check is None:
            t.check_slave, t.lo, t.hi = -1, -math.inf, math.inf
        else:
            t.check_slave, t.check_vr, t.lo, t.hi, t.check_rates = o.check
            translate = rate_references[t.check_slave] if rate_references and t.check_rates else None
            if translate is not None:
                t.check_vr = translate([t.check_vr])[0]
        translate = rate_references[o.slave] if rate_references and o.kind == SET_RATES else None
        vrs += translate(o.vrs) if translate is not None else o.vrs
    return table, vrs, parts, scratch + longest, longest


def _structure(ex, algorithm, probed) -> tuple:
    """What a program depends on besides the inputs' ranges: the slaves' FMUs, how they step and
    what their outputs depend on, the links in exchange order, the algorithm, which slaves are recorded."""
    slaves = tuple((s.name, s.path, s.md.guid, s.step_multiple, s.can_interpolate, s.output_derivatives,
                    tuple(sorted((out, tuple(sorted(ins))) for out, ins in s.may_depend.items())))
                   for s in ex.slaves.values())
    links = tuple((l.src.name, l.src_vr, l.dst.name, l.dst_vr, l.factor, l.offset, l.src_name, l.dst_name, l.type)
                  for l in ex.order)
    return slaves, links, algorithm.settings(), tuple(probed)


class Flat(NamedTuple):
    """The programs as master_loop.c takes them (``_flatten``), with the number of each kind."""

    n_prologue: int
    n_period: int
    table: object  # LoopOp array
    vrs: list
    parts: list
    n_slots: int
    longest: int

    def plain(self) -> tuple:
        """For the file: the ops' bytes in place of the ctypes array."""
        return (*self[:2], (len(self.table), bytes(self.table)), *self[3:])

    @classmethod
    def from_plain(cls, fields) -> Flat:
        n_prologue, n_period, (n_ops, data), *rest = fields
        return cls(n_prologue, n_period, (LoopOp * n_ops).from_buffer_copy(data), *rest)


def _flat(compiled: Compiled, slaves) -> Flat:
    rates = [s.fmu.loop_rate_references if s.fmu.loop_rate_references([]) is not None else None for s in slaves]
    return Flat(len(compiled.prologue), len(compiled.period), *_flatten(compiled, rates))


def _stored_or_recorded(ex, algorithm, probed, structure, ranges) -> Flat | None:
    """The programs filed on disk for this structure (stored.py), else recorded now and filed."""
    slaves = list(ex.slaves.values())
    try:
        archives = tuple(ex.workspace.unpacked.digest(s.path) for s in slaves)
    except OSError:  # an archive that cannot be read again: nothing to file the programs by
        compiled = compile_algorithm(ex, algorithm, probed, dict(ranges))
        return None if compiled is None else _flat(compiled, slaves)
    # the path is where this process found the archive; its content is what counts.  The ops go
    # to the file as bytes: their layout (the machine, the struct) is part of the key
    structure = (tuple(s[:1] + s[2:] for s in structure[0]), *structure[1:],
                 (platform.machine(), sys.byteorder, sizeof(LoopOp)))
    filed = stored.key(structure, ranges, archives, [algorithm, algorithm.extrapolation, *(s.fmu for s in slaves)])
    folder = ex.workspace.settings.cache_dir / PROGRAMS
    found = stored.load(folder, filed)
    if found is None:
        return None
    if found is not stored.MISSING:
        try:
            return Flat.from_plain(found)
        except (TypeError, ValueError):  # not the layout this code files: recorded again
            pass
    compiled = compile_algorithm(ex, algorithm, probed, dict(ranges))
    flat = None if compiled is None else _flat(compiled, slaves)
    stored.store(folder, filed, None if flat is None else flat.plain())
    return flat


def run_fixed_step(ex, algorithm, n_steps, every, t0, probes, data, progress=None):
    """Run ``algorithm`` (prepared) on the execution in C, filling ``data`` (rows x probes, column
    major) in place; None if the compiled loop does not take it (the Python loop runs it then).
    Programs are compiled once per structure and kept in the execution's workspace (a process
    that runs one system again, a sweep point after point, a study, a benchmark, compiles it once)
    and on disk in its cache folder (a new process of the same system and code records nothing)."""
    slaves = list(ex.slaves.values())
    index = {s.name: i for i, s in enumerate(slaves)}
    probed = sorted({index[pr.component] for pr in probes})
    ranges = {}
    for i, s in enumerate(slaves):
        bounds = _input_ranges(s)
        for v in s.md.modelVariables:
            if v.name in bounds:
                ranges.setdefault((i, v.valueReference), bounds[v.name])
    structure, ranges = _structure(ex, algorithm, probed), tuple(sorted(ranges.items()))
    key = (structure, ranges)
    programs = ex.workspace.programs
    if key not in programs:
        programs[key] = _stored_or_recorded(ex, algorithm, probed, structure, ranges)
    if programs[key] is None:
        return None
    flat = programs[key]
    table, vrs, parts, n_slots, longest = flat[2:]
    lib = _library(ex.workspace)
    keep = []  # ctypes arrays must outlive the call
    p = Plan()

    def arr(ctype, values):
        a = _array(ctype, values)
        keep.append(a)
        return a

    calls = (SlaveCalls * len(slaves))(*(_slave_calls(s) for s in slaves))
    keep.append(calls)
    p.slaves = calls
    keep.append(table)
    p.ops, p.vrs = table, arr(c_uint, vrs)
    p.v = arr(c_double, [0.0] * n_slots)
    p.ones = arr(c_int, [1] * longest)
    p.n_prologue, p.n_period = flat.n_prologue, flat.n_period
    p.start, p.sample, p.end, p.final, p.final_end = (arr(c_int, [b[j] for b in parts]) for j in range(5))
    # the recorded outputs: one get call per slave and type, straight into the columns of data
    types = {"Real": 0, "Integer": 1, "Boolean": 2}
    groups: dict[tuple, list] = {}
    for col, pr in enumerate(probes):
        groups.setdefault((index[pr.component], types[pr.type]), []).append((pr.vr, col))
    members = list(groups.values())
    p.n_probes = len(groups)
    p.p_slave, p.p_type = arr(c_int, [s for s, _ in groups]), arr(c_int, [ty for _, ty in groups])
    p.p_count = arr(c_int, [len(m) for m in members])
    p.p_start = arr(c_int, [sum(len(m) for m in members[:g]) for g in range(len(members))])
    p.p_vr, p.p_col = arr(c_uint, [vr for m in members for vr, _ in m]), arr(c_int, [c for m in members for _, c in m])
    widest = max([len(m) for m in members] + [1])
    p.pbuf, p.ibuf, p.bbuf = arr(c_double, [0.0] * widest), arr(c_int, [0] * widest), arr(c_bool, [False] * widest)
    p.h, p.t0, p.n_steps, p.every = algorithm.h, t0, n_steps, every
    if not (data.flags.f_contiguous and data.dtype == np.float64):
        raise CosimError("the compiled loop records into a column-major float64 array")
    p.out, p.out_rows = data.ctypes.data_as(POINTER(c_double)), data.shape[0]
    callback = PROGRESS(progress) if progress else PROGRESS()
    p.progress = callback
    if progress:
        progress(0.0)  # stepping starts now (the caller's progress begins here, not at build or init)
    rc = lib.cosim_run_fixed_step(p)
    for slave, c in zip(slaves, calls):
        slave.fmu.time = c.time
    if rc != 0:
        if p.failed_slave < 0:  # a crash outside any FMU call: the loop's own (a bug), still one line
            exc = FMUError(f"the compiled loop crashed with {signal_name(-p.failed_status)} at t = "
                           f"{p.failed_time:.9g} s")
            exc.rows = int(p.rows)
            raise exc
        raise _stop(slaves[p.failed_slave], p, int(p.rows))
    return data.shape[0]


def _stop(slave, p: Plan, rows: int):
    """The error the Python loop raises for the same failure (the adapter makes both), with the
    rows recorded before it."""
    fmu = slave.fmu
    call = fmu.function_name(CALL_METHODS[3 if fmu.fmi_version.startswith("3") else 2][p.failed_call])
    if p.failed_status < 0:  # it crashed (the guard caught the signal): never called again
        return fmu.crashed(call, -p.failed_status, p.failed_time, rows)
    if p.failed_call == STEP:
        if p.failed_status <= 2:  # ok or discard: a step that ended the simulation or did not complete
            result = StepResult(completed=p.failed_status <= 1 and not p.failed_early, discarded=p.failed_status == 2,
                                terminated=bool(p.failed_terminated), last_time=p.failed_last_time)
            fmu.record_step(result)
            return fmu.stopped(p.failed_time, result, rows)
        fmu.state = "error"
    exc = fmu.call_error(call, p.failed_status, p.failed_time)
    exc.rows = rows
    return exc

