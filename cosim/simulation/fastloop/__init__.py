"""The compiled fixed-step loop: master_loop.c, built once with the system C compiler.

An algorithm that the loop can run describes itself as a ``LoopPlan`` (its
``loop_plan``); connections and probes are flattened into index arrays and the FMUs'
own function pointers are handed to C, so a whole simulation is one ctypes call.
The Python loop (the algorithms' ``step``) stays the specification: the compiled
loop gives the same numbers bit for bit."""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
from ctypes import (
    CDLL,
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char_p,
    c_double,
    c_int,
    c_long,
    c_uint,
    c_ulong,
    c_ulonglong,
    c_void_p,
    cast,
    create_string_buffer,
)
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import CosimError, ExportError, FMUError, FMUTerminated
from .batches import exchange_batches

STATUS_NAMES = {1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}

SOURCE = Path(__file__).with_name("master_loop.c")
CFLAGS = ["-std=c99", "-O3", "-fPIC", "-shared"]
_lib = None

PROGRESS = CFUNCTYPE(None, c_double)


@dataclass
class LoopPlan:
    """What the compiled loop runs each base step h, after the exchange at t (values in
    dependency order, then output derivatives as input rates when ``extrapolate``).

    Without ``order`` every slave steps from the values at t (Jacobi).  With ``order`` the
    slaves step one after the other (Gauss-Seidel): before its step a slave gets fresh
    values through the links ``refresh[name]`` (interpolated from its last value to a source
    already at t + h when ``extrapolate`` and it can interpolate), and after it, with
    ``extrapolate``, the links ``into[name]`` with a non-zero rate set its inputs to their
    values at t + h."""

    h: float
    extrapolate: bool
    simultaneous: bool = False  # the exchange reads every output before writing any input
    order: list[str] | None = None
    refresh: dict[str, list] = field(default_factory=dict)
    into: dict[str, list] = field(default_factory=dict)
    replaced_rates: list = field(default_factory=list)  # links whose exchanged rate the refresh sets again


class Plan(Structure):
    _fields_ = [
        ("n_slaves", c_int), ("comp", POINTER(c_void_p)),
        ("do_step", POINTER(c_void_p)), ("get_real", POINTER(c_void_p)), ("set_real", POINTER(c_void_p)),
        ("set_rid", POINTER(c_void_p)), ("get_rod", POINTER(c_void_p)),
        ("step_multiple", POINTER(c_int)), ("can_interpolate", POINTER(c_int)),
        ("has_output_derivatives", POINTER(c_int)), ("names", POINTER(c_char_p)),
        ("n_links", c_int), ("l_src", POINTER(c_int)), ("l_dst", POINTER(c_int)),
        ("l_src_vr", POINTER(c_uint)), ("l_dst_vr", POINTER(c_uint)),
        ("l_factor", POINTER(c_double)), ("l_offset", POINTER(c_double)), ("l_last", POINTER(c_double)),
        ("l_rate", POINTER(c_double)), ("advanced", POINTER(c_int)),
        ("gauss_seidel", c_int), ("extrapolate", c_int), ("simultaneous", c_int),
        ("gs_order", POINTER(c_int)), ("gs_start", POINTER(c_int)), ("gs_count", POINTER(c_int)),
        ("gs_links", POINTER(c_int)),
        ("gs_group", POINTER(c_int)),
        ("into_start", POINTER(c_int)), ("into_count", POINTER(c_int)), ("into_links", POINTER(c_int)),
        ("pre_start", POINTER(c_int)), ("pre_count", POINTER(c_int)), ("g_src", POINTER(c_int)),
        ("g_start", POINTER(c_int)), ("g_count", POINTER(c_int)), ("g_links", POINTER(c_int)),
        ("n_batches", c_int), ("b_kind", POINTER(c_int)), ("b_slave", POINTER(c_int)),
        ("b_start", POINTER(c_int)), ("b_count", POINTER(c_int)), ("b_links", POINTER(c_int)),
        ("b_vr", POINTER(c_uint)), ("buf", POINTER(c_double)), ("ones", POINTER(c_int)),
        ("version", POINTER(c_ulong)), ("rate_version", POINTER(c_ulong)),
        ("l_seen", POINTER(c_ulong)), ("l_rate_seen", POINTER(c_ulong)),
        ("l_raw", POINTER(c_double)), ("l_raw_rate", POINTER(c_double)),
        ("l_held", POINTER(c_double)), ("l_held_rate", POINTER(c_double)), ("l_holds", POINTER(c_int)),
        ("pick", POINTER(c_int)), ("pick_vr", POINTER(c_uint)),
        ("in_start", POINTER(c_int)), ("in_links", POINTER(c_int)), ("w_start", POINTER(c_int)),
        ("w_count", POINTER(c_int)), ("l_word", POINTER(c_int)), ("l_bit", POINTER(c_ulonglong)),
        ("waiting", POINTER(c_ulonglong) * 2), ("dirty", POINTER(c_int) * 2),
        ("l_wait", POINTER(c_double) * 2), ("l_min", POINTER(c_double)), ("l_max", POINTER(c_double)),
        ("n_probes", c_int), ("p_slave", POINTER(c_int)), ("p_type", POINTER(c_int)), ("p_start", POINTER(c_int)),
        ("p_count", POINTER(c_int)), ("p_vr", POINTER(c_uint)), ("p_col", POINTER(c_int)),
        ("get_integer", POINTER(c_void_p)), ("get_boolean", POINTER(c_void_p)),
        ("pbuf", POINTER(c_double)), ("ibuf", POINTER(c_int)),
        ("h", c_double), ("t0", c_double), ("n_steps", c_long), ("every", c_int),
        ("out", POINTER(c_double)), ("out_rows", c_long), ("progress", PROGRESS), ("message", c_char_p), ("message_len", c_int),
        ("rows", c_long), ("failed_slave", c_int), ("failed_status", c_int), ("failed_time", c_double),
    ]


def _library():
    global _lib
    if _lib is None:
        # named by source and flags, not by compiler: a sweep's workers find the client's build
        # under the same name and need no compiler of their own (orchestrator/shipping.py)
        key = hashlib.sha256(SOURCE.read_bytes() + " ".join(CFLAGS).encode()).hexdigest()[:16]
        cache = Path(os.environ.get("COSIM_CACHE", Path.home() / ".cache" / "cosim"))
        cache.mkdir(parents=True, exist_ok=True)
        so = cache / f"master_loop-{key}.so"
        if not so.exists():
            cc = os.environ.get("CC", "cc")
            part = so.with_suffix(f".{os.getpid()}.part")
            proc = subprocess.run([cc, *CFLAGS, str(SOURCE), "-o", str(part)], capture_output=True, text=True)
            if proc.returncode != 0:
                raise ExportError(f"compiling the master loop failed:\n{proc.stderr}")
            part.replace(so)
        _lib = CDLL(str(so))
        _lib.cosim_run_fixed_step.argtypes = [POINTER(Plan)]
        _lib.cosim_run_fixed_step.restype = c_int
    return _lib


def _array(ctype, values):
    values = list(values)
    return (ctype * max(1, len(values)))(*values)


def _fn(slave, name):
    return slave.fmu.function_address(name)


def _input_ranges(slave) -> dict[str, tuple[float, float]]:
    """Name -> (min, max) of each Real input as its model description declares them."""
    def bound(text, default):
        try:
            return float(text) if text not in (None, "") else default
        except ValueError:
            return default

    return {v.name: (bound(v.min, -math.inf), bound(v.max, math.inf)) for v in slave.md.modelVariables
            if v.causality == "input" and v.type in ("Real", "Float64")}


def _slices(slaves, index, lists, link_index):
    """Per slave (by index) its start and count in one flat array of link indices."""
    starts, counts, flat = [0] * len(slaves), [0] * len(slaves), []
    for s in slaves:
        ks = [link_index[id(l)] for l in lists.get(s.name, [])]
        starts[index[s.name]], counts[index[s.name]] = len(flat), len(ks)
        flat += ks
    return starts, counts, flat


def _acting(plan: LoopPlan, slaves) -> dict[str, list]:
    """The refresh links that do something.  With every slave stepping every base step, which
    slaves are already at t + h when a slave is refreshed is the same at every step, so the
    links the loop would pass over (a source not yet stepped under extrapolation, a destination
    already stepped) are left out once here instead of tested every step."""
    if any(s.step_multiple != 1 for s in slaves.values()):
        return plan.refresh
    acting, advanced = {}, set()
    for name in plan.order:
        slave = slaves[name]
        interpolates = plan.extrapolate and slave.can_interpolate
        acting[name] = [l for l in plan.refresh.get(name, [])
                        if (l.src.name in advanced if l.dst is slave and interpolates
                            else l.dst is slave or l.dst.name not in advanced)]
        advanced.add(name)
    return acting


def run_fixed_step(ex, plan: LoopPlan, n_steps, every, t0, probes, data, progress=None):
    """Run ``plan`` on the execution in C, filling ``data`` (rows x probes, column major) in place."""
    lib = _library()
    slaves = list(ex.slaves.values())
    index = {s.name: i for i, s in enumerate(slaves)}
    links = ex.order
    link_index = {id(l): k for k, l in enumerate(links)}
    keep = []  # ctypes arrays must outlive the call
    p = Plan()

    def arr(ctype, values):
        a = _array(ctype, values)
        keep.append(a)
        return a

    p.n_slaves = len(slaves)
    p.comp = arr(c_void_p, [s.fmu.component for s in slaves])
    p.do_step = arr(c_void_p, [_fn(s, "fmi2DoStep") for s in slaves])
    p.get_real = arr(c_void_p, [_fn(s, "fmi2GetReal") for s in slaves])
    p.set_real = arr(c_void_p, [_fn(s, "fmi2SetReal") for s in slaves])
    p.set_rid = arr(c_void_p, [_fn(s, "fmi2SetRealInputDerivatives") if s.can_interpolate else 0 for s in slaves])
    p.get_rod = arr(c_void_p, [_fn(s, "fmi2GetRealOutputDerivatives") if s.output_derivatives else 0 for s in slaves])
    p.step_multiple = arr(c_int, [s.step_multiple for s in slaves])
    p.can_interpolate = arr(c_int, [int(s.can_interpolate) for s in slaves])
    p.has_output_derivatives = arr(c_int, [int(s.output_derivatives) for s in slaves])
    p.names = arr(c_char_p, [s.name.encode() for s in slaves])
    p.n_links = len(links)
    p.l_src = arr(c_int, [index[l.src.name] for l in links])
    p.l_dst = arr(c_int, [index[l.dst.name] for l in links])
    p.l_src_vr = arr(c_uint, [l.src_vr for l in links])
    p.l_dst_vr = arr(c_uint, [l.dst_vr for l in links])
    p.l_factor = arr(c_double, [l.factor for l in links])
    p.l_offset = arr(c_double, [l.offset for l in links])
    ranges = {name: _input_ranges(s) for name, s in ex.slaves.items()}
    bounds = [ranges[l.dst.name].get(l.dst_name, (-math.inf, math.inf)) for l in links]
    p.l_min, p.l_max = arr(c_double, [lo for lo, _ in bounds]), arr(c_double, [hi for _, hi in bounds])
    p.l_last = arr(c_double, [l.last for l in links])
    p.l_rate = arr(c_double, [l.rate for l in links])
    p.advanced = arr(c_int, [0] * len(slaves))
    p.gauss_seidel = int(plan.order is not None)
    p.extrapolate = int(plan.extrapolate)
    p.simultaneous = int(plan.simultaneous)
    if plan.order is not None:
        p.gs_order = arr(c_int, [index[name] for name in plan.order])
        refresh = _acting(plan, ex.slaves)
        starts, counts, flat = _slices(slaves, index, refresh, link_index)
        p.gs_start, p.gs_count, p.gs_links = arr(c_int, starts), arr(c_int, counts), arr(c_int, flat)
        starts, counts, flat = _slices(slaves, index, plan.into, link_index)
        p.into_start, p.into_count, p.into_links = arr(c_int, starts), arr(c_int, counts), arr(c_int, flat)
        pre_start, pre_count, g_src, g_start, g_count, g_links = [0] * len(slaves), [0] * len(slaves), [], [], [], []
        group_of = {}  # (slave, link index): the group of that link in the slave's refresh
        for s in slaves:  # each slave's refresh links by source
            groups = {}
            for link in refresh.get(s.name, []):
                groups.setdefault(index[link.src.name], []).append(link_index[id(link)])
            pre_start[index[s.name]], pre_count[index[s.name]] = len(g_src), len(groups)
            for src, ks in groups.items():
                group_of.update({(s.name, k): len(g_src) for k in ks})
                g_src.append(src)
                g_start.append(len(g_links))
                g_count.append(len(ks))
                g_links += ks
        p.gs_group = arr(c_int, [group_of[s.name, link_index[id(link)]] for s in slaves
                                 for link in refresh.get(s.name, [])])
        p.pre_start, p.pre_count = arr(c_int, pre_start), arr(c_int, pre_count)
        p.g_src, p.g_start, p.g_count, p.g_links = (arr(c_int, g_src), arr(c_int, g_start), arr(c_int, g_count),
                                                    arr(c_int, g_links))
    replaced = {link_index[id(link)] for link in plan.replaced_rates}
    batches = exchange_batches(links, plan.extrapolate, plan.simultaneous, replaced)
    p.n_batches = len(batches)
    p.b_kind = arr(c_int, [b.kind for b in batches])
    p.b_slave = arr(c_int, [index[b.slave] for b in batches])
    starts = [0]
    for b in batches:
        starts.append(starts[-1] + len(b.links))
    p.b_start, p.b_count = arr(c_int, starts[:-1]), arr(c_int, [len(b.links) for b in batches])
    p.b_links = arr(c_int, [k for b in batches for k in b.links])
    p.b_vr = arr(c_uint, [vr for b in batches for vr in b.vrs])
    # nothing is known of the slaves when the loop starts: every first get and set is made
    p.version, p.rate_version = arr(c_ulong, [1] * len(slaves)), arr(c_ulong, [1] * len(slaves))
    n_links = len(links)
    p.l_seen, p.l_rate_seen = arr(c_ulong, [0] * n_links), arr(c_ulong, [0] * n_links)
    p.l_raw, p.l_raw_rate = arr(c_double, [0.0] * n_links), arr(c_double, [0.0] * n_links)
    p.l_held, p.l_held_rate = arr(c_double, [0.0] * n_links), arr(c_double, [0.0] * n_links)
    p.l_holds = arr(c_int, [0] * n_links)
    into_each = {}
    for link in links:
        into_each.setdefault(link.dst.name, []).append(link)
    starts, counts, flat = _slices(slaves, index, into_each, link_index)
    p.in_start, p.in_links = arr(c_int, starts), arr(c_int, flat)
    words = [(n + 63) // 64 for n in counts]
    p.w_start, p.w_count = arr(c_int, [sum(words[:i]) for i in range(len(slaves))]), arr(c_int, words)
    slot = {k: j for i in range(len(slaves)) for j, k in enumerate(flat[starts[i]:starts[i] + counts[i]])}
    dst = [index[l.dst.name] for l in links]
    p.l_word = arr(c_int, [p.w_start[dst[k]] + slot[k] // 64 for k in range(n_links)])
    p.l_bit = arr(c_ulonglong, [1 << (slot[k] % 64) for k in range(n_links)])
    for kind in (0, 1):  # values, rates
        p.waiting[kind], p.dirty[kind] = arr(c_ulonglong, [0] * sum(words)), arr(c_int, [0] * len(slaves))
        p.l_wait[kind] = arr(c_double, [0.0] * n_links)
    longest = max([len(b.links) for b in batches] + [len(v) for v in (*plan.into.values(), *plan.refresh.values())]
                  + counts + [1])
    p.pick, p.pick_vr, p.buf = arr(c_int, [0] * longest), arr(c_uint, [0] * longest), arr(c_double, [0.0] * longest)
    p.ones = arr(c_int, [1] * longest)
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
    p.pbuf, p.ibuf = arr(c_double, [0.0] * widest), arr(c_int, [0] * widest)
    p.get_integer = arr(c_void_p, [_fn(s, "fmi2GetInteger") for s in slaves])
    p.get_boolean = arr(c_void_p, [_fn(s, "fmi2GetBoolean") for s in slaves])
    p.h, p.t0, p.n_steps, p.every = plan.h, t0, n_steps, every
    if not (data.flags.f_contiguous and data.dtype == np.float64):
        raise CosimError("the compiled loop records into a column-major float64 array")
    p.out, p.out_rows = data.ctypes.data_as(POINTER(c_double)), data.shape[0]
    callback = PROGRESS(progress) if progress else PROGRESS()
    p.progress = callback
    message = create_string_buffer(1024)
    p.message, p.message_len = cast(message, c_char_p), 1024
    rc = lib.cosim_run_fixed_step(p)
    rows = p.rows if rc != 0 else data.shape[0]
    if rc != 0:
        slave = slaves[p.failed_slave] if p.failed_slave >= 0 else None
        raise _stop(slave, p.failed_status, p.failed_time, slave.step_multiple * plan.h if slave else 0.0,
                    message.value.decode(errors="replace"), rows)
    return rows


def _stop(slave, status, t, h, message, rows):
    """The error the Python loop would raise for the same failure, carrying the rows computed."""
    if slave is not None and status == 2 and slave.fmu.ended_simulation():
        exc = FMUTerminated(f"component '{slave.name}' ended the simulation at t = {t + h:.9g} s"
                            f"{slave.fmu.last_message()}", component=slave.name, time=t)
    elif slave is not None:
        # worded as the Python loop's error: the time is in the stop's own message
        exc = FMUError(f"{message.split(' at t = ')[0]} failed ({STATUS_NAMES.get(status, status)})"
                       f"{slave.fmu.last_message()}")
    else:
        exc = FMUError(f"simulation stopped: {message}")
    exc.rows, exc.time = rows, t
    return exc
