"""The fault guard under every FMI call the engine makes through FMPy (the Python loop's calls).

FMPy calls an FMU's functions through ctypes function objects, one per FMI function, kept in
its wrapper's ``_functions`` (``fmpy.fmi1._FMU._call``).  ``protect`` points each of them at a
guarded C wrapper of the same C signature (``cosim_guarded_<signature>``, in the engine's native
library, native.py), called with the real function's address first: the wrapper arms the fault
guard (fault_guard.c, the one the compiled loop uses), calls the function and disarms it.  So a
segfault in an FMU comes back as that call's result:

- a call with a status returns ``CRASHED + N`` for signal N, which FMPy raises as its
  ``FMICallException`` like any failed status, so every path that reports a failed call names
  it (``FMUInstance.call_error`` turns it into "... crashed with signal 11 (SIGSEGV)");
- a call without one (fmi2Instantiate, fmi2FreeInstance, fmi2GetVersion) returns NULL and
  leaves the signal for an ``errcheck`` that raises the same exception.

The wrappers are generated from FMPy's own declarations of the FMI 2.0 and 3.0 functions (the
one table: their argument types, reduced to what the C calling convention tells apart:
pointers, int, unsigned, size_t, double, float, bool), one per distinct signature.  A function
of a signature not in the library (a newer FMPy) is left as it is, unguarded, as is every call
where no library could be built (no C compiler)."""

from __future__ import annotations

import ctypes
import inspect
import signal
import threading
import types
import typing
from ctypes import CFUNCTYPE, c_bool, c_char_p, c_double, c_float, c_int, c_size_t, c_uint, c_void_p, cast
from functools import cache, partial

from fmpy.fmi1 import FMICallException

CRASHED = 1000  # a guarded call's status CRASHED + N: it crashed with signal N (FMI's statuses are 0..5)

# ctypes argument type -> (its letter in a signature, its C type); every pointer is `void *`
SCALARS = {c_int: ("i", "int"), c_uint: ("u", "unsigned int"), c_size_t: ("z", "size_t"), c_double: ("d", "double"),
           c_float: ("f", "float"), c_bool: ("b", "bool")}
POINTER = ("p", "void *")
RESULTS = {c_int: ("i", "int"), c_void_p: ("p", "void *"), c_char_p: ("p", "void *"), None: ("v", "void")}
# The calls the Python loop makes at every step or integrator evaluation: each library's own gets a
# trampoline of its own, with the function in a table (``SLOTS`` per signature, given out as
# libraries are guarded), so the call passes no extra argument and no functools.partial, about
# 0.1 us less per call; every other call, and these once the slots are taken, goes through the
# wrapper of its signature with the function's address first.
HOT = frozenset(f"fmi{v}{call}" for v, calls in (
    (2, ("DoStep", "GetReal", "SetReal", "GetRealOutputDerivatives",
         "SetRealInputDerivatives", "GetFMUstate", "SetFMUstate", "FreeFMUstate", "SetTime", "SetContinuousStates",
         "GetContinuousStates", "GetDerivatives", "GetEventIndicators", "CompletedIntegratorStep")),
    (3, ("DoStep", "GetFloat64", "SetFloat64", "GetOutputDerivatives", "GetFMUState",
         "SetFMUState", "FreeFMUState", "SetTime", "SetContinuousStates", "GetContinuousStates",
         "GetContinuousStateDerivatives", "GetEventIndicators", "CompletedIntegratorStep"))) for call in calls)
SLOTS = 32  # 352 trampolines; a slot per library and call, so 16 FMI 2.0 libraries' gets and sets


def _argument(t):
    if t in (c_void_p, c_char_p) or (isinstance(t, type) and issubclass(t, (ctypes._Pointer, ctypes._CFuncPtr))):
        return POINTER
    return SCALARS.get(t)


def signature(argtypes, restype) -> str | None:
    """``i_pupz``: the result's letter, then the arguments' (None if one has no C type here)."""
    result, args = RESULTS.get(restype), [_argument(t) for t in argtypes or ()]
    if result is None or None in args:
        return None
    return f"{result[0]}_{''.join(a[0] for a in args)}"


def _declared():
    """(name, argtypes, restype) of every FMI 2.0 and 3.0 function FMPy binds, read from its
    classes' annotations as FMPy reads them (``_FMU._loadFunctions``)."""
    from fmpy import fmi2, fmi3

    for module, prefix in ((fmi2, "fmi2"), (fmi3, "fmi3")):
        classes = {k for n in dir(module) if n.startswith(("FMU2", "FMU3")) and isinstance(getattr(module, n), type)
                   for k in getattr(module, n).__mro__}
        for cls in sorted(classes, key=lambda k: k.__qualname__):
            for name, fn in vars(cls).items():
                if not name.startswith(prefix) or not inspect.isfunction(fn):
                    continue
                # the annotations themselves (every parameter after self has one, as FMPy needs):
                # inspect.signature of each of them costs 10 ms in all
                annotations = dict(fn.__annotations__)
                result = annotations.pop("return", None)
                argtypes = [typing.get_args(a)[0] if isinstance(a, types.UnionType) else a for a in annotations.values()]
                yield name, argtypes, {int: c_int, bytes: c_char_p}.get(result, result)


def _body(result: str, call: str) -> str:
    if result == "void":
        return f"COSIM_GUARDED_VOID_CALL({call});"
    if result == "int":
        return f"COSIM_GUARDED_CALL(int, CRASHED + sig, {call});"
    return f"COSIM_GUARDED_CALL({result}, (cosim_guard_signal = sig, NULL), {call});"


@cache
def calls_source() -> str:
    """The C of one guarded wrapper per signature of the FMI functions FMPy binds (the function
    its first argument), and for the signatures of the ``HOT`` calls ``SLOTS`` trampolines each
    (the function in a table)."""
    seen, hot = {}, set()
    for name, argtypes, restype in _declared():
        code = signature(argtypes, restype)
        if code is not None:
            seen.setdefault(code, ([_argument(t)[1] for t in argtypes], RESULTS[restype][1]))
            if name in HOT:
                hot.add(code)
    out = [("/* Generated by cosim/simulation/guard.py from FMPy's declarations: one guarded call per\n"
            " * signature of the FMI 2.0 and 3.0 functions (`fn` the FMU's function), and trampolines\n"
            " * for the calls of every step (the FMU's function in cosim_slots_<signature>). */\n"),
           "#include <stdbool.h>\n#include <stddef.h>\n\n#include \"fault_guard.h\"\n\n",
           f"#define CRASHED {CRASHED}\n\n"]
    for code in sorted(seen):
        args, result = seen[code]
        params = ", ".join(f"{t}{'' if t.endswith('*') else ' '}a{k}" for k, t in enumerate(args))
        names = ", ".join(f"a{k}" for k in range(len(args)))
        fn_type = f"{result} (*)({', '.join(args) or 'void'})"
        out.append(f"__attribute__((noinline)) {result} cosim_guarded_{code}(void *fn{', ' if params else ''}{params}) {{\n"
                   f"    {_body(result, f'(({fn_type})fn)({names})')}\n}}\n\n")
        if code in hot:  # each a jump to the wrapper with its slot's function: one guard, written once
            ret = "" if result == "void" else "return "
            out.append(f"void *cosim_slots_{code}[{SLOTS}];\n"
                       f"#define SLOT(k) {result} cosim_slot_{code}_##k({params or 'void'}) {{ "
                       f"{ret}cosim_guarded_{code}(cosim_slots_{code}[k]{', ' if names else ''}{names}); }}\n"
                       + "".join(f"SLOT({k})\n" for k in range(SLOTS)) + "#undef SLOT\n\n")
    return "".join(out)


def protect(fmu, lib) -> int:
    """Point FMPy wrapper ``fmu``'s functions at their guarded calls in native library ``lib``
    (None: left as they are); the number of functions guarded.  Once per wrapper (a wrapper the
    workspace pools keeps its guarded functions); the signal handlers are checked every time, so
    an instance made after someone replaced them (a faulthandler enabled later) has them again."""
    functions = getattr(fmu, "_functions", None)
    if lib is None or functions is None:
        return 0
    lib.cosim_guard_install()
    if getattr(fmu, "_cosim_guarded", None) is not None:
        return fmu._cosim_guarded
    guarded, table = 0, {}
    for name, raw in functions.items():
        table[name] = raw
        if not isinstance(raw, ctypes._CFuncPtr):
            continue
        code = signature(raw.argtypes, raw.restype)
        try:
            fn = CFUNCTYPE(raw.restype, c_void_p, *(raw.argtypes or ()))((f"cosim_guarded_{code}", lib))
        except (AttributeError, TypeError):  # no such signature in the library: unguarded
            continue
        address = cast(raw, c_void_p).value
        slot = _slot(lib, code, address) if name in HOT else None
        if slot is not None:  # the trampoline calls the function from its slot
            call = fn = CFUNCTYPE(raw.restype, *(raw.argtypes or ()))((f"cosim_slot_{code}_{slot}", lib))
        else:
            call = partial(fn, c_void_p(address))
        if code[0] != "i":
            fn.errcheck = partial(_check_signal, name, lib.cosim_guard_take_signal)
        call.argnames, call.argtypes, call.restype = getattr(raw, "argnames", None), raw.argtypes, raw.restype
        table[name] = call
        guarded += 1
    fmu._functions, fmu._cosim_guarded = table, guarded  # a new table: FMPy's is left as it was
    return guarded


_slots_lock = threading.Lock()
_slots: dict[int, dict[int, int]] = {}  # the address of a slot table -> function address -> its slot


def _slot(lib, code: str, address: int) -> int | None:
    """The slot of ``lib``'s trampolines of signature ``code`` that calls the function at
    ``address`` (given out the first time, kept: a library stays loaded); None when all are taken.
    By the table's own address: every CDLL of one loaded library (a workspace each) shares it."""
    try:
        table = (c_void_p * SLOTS).in_dll(lib, f"cosim_slots_{code}")
    except ValueError:  # a library without trampolines for it
        return None
    with _slots_lock:
        given = _slots.setdefault(ctypes.addressof(table), {})
        if address not in given:
            if len(given) == SLOTS:
                return None
            table[len(given)] = address
            given[address] = len(given)
        return given[address]


def _check_signal(name, take_signal, result, func, arguments):
    sig = take_signal()
    if sig:
        raise FMICallException(function=name, status=CRASHED + sig)
    return result


def crash_signal(status) -> int | None:
    """The signal a call crashed with, from its status (None: it did not crash)."""
    return status - CRASHED if isinstance(status, int) and status > CRASHED else None


def signal_name(number: int) -> str:
    """'signal 11 (SIGSEGV)'."""
    try:
        return f"signal {number} ({signal.Signals(number).name})"
    except ValueError:
        return f"signal {number}"
