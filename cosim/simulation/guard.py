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
where no library could be built (no C compiler) and every call of an FMPy without function
tables (before 0.3.26; pyproject.toml asks for 0.3.28), which is said once."""

from __future__ import annotations

import collections
import ctypes
import inspect
import logging
import signal
import sys
import threading
import types
import typing
import weakref
from ctypes import (
    CFUNCTYPE,
    c_bool,
    c_char_p,
    c_double,
    c_float,
    c_int,
    c_size_t,
    c_uint,
    c_void_p,
    cast,
)
from functools import cache, partial

from fmpy.fmi1 import FMICallException

_log = logging.getLogger("cosim.guard")
CRASHED = 1000  # a guarded call's status CRASHED + N: it crashed with signal N (FMI's statuses are 0..5)

# ctypes argument type -> (its letter in a signature, its C type); every pointer is `void *`
SCALARS = {c_int: ("i", "int"), c_uint: ("u", "unsigned int"), c_size_t: ("z", "size_t"), c_double: ("d", "double"),
           c_float: ("f", "float"), c_bool: ("b", "bool")}
POINTER = ("p", "void *")
RESULTS = {c_int: ("i", "int"), c_void_p: ("p", "void *"), c_char_p: ("p", "void *"), None: ("v", "void")}
# The calls the Python loop makes at every step or integrator evaluation: each library's own gets a
# trampoline of its own, with the function in a table (``SLOTS`` per signature, taken by each
# instance made and given back when it is freed), so the call passes no extra argument and no functools.partial, about
# 0.1 us less per call; every other call, and these once the slots are taken, goes through the
# wrapper of its signature with the function's address first.
HOT = frozenset(f"fmi{v}{call}" for v, calls in (
    (2, ("DoStep", "GetReal", "SetReal", "GetRealOutputDerivatives",
         "SetRealInputDerivatives", "GetFMUstate", "SetFMUstate", "FreeFMUstate", "SetTime", "SetContinuousStates",
         "GetContinuousStates", "GetDerivatives", "GetEventIndicators", "CompletedIntegratorStep")),
    (3, ("DoStep", "GetFloat64", "SetFloat64", "GetOutputDerivatives", "GetFMUState",
         "SetFMUState", "FreeFMUState", "SetTime", "SetContinuousStates", "GetContinuousStates",
         "GetContinuousStateDerivatives", "GetEventIndicators", "CompletedIntegratorStep"))) for call in calls)
# 352 trampolines; a slot per loaded library and function, so the gets and sets of 16 FMI 2.0
# libraries in use at once (a slot is given back when no guarded wrapper uses its function)
SLOTS = 32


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
    workspace pools keeps its guarded functions), but its per-step calls take trampoline slots
    for each instance made with it, given back when that instance is freed; the signal handlers
    are checked every time, so an instance made after someone replaced them (a faulthandler
    enabled later) has them again."""
    functions = getattr(fmu, "_functions", None)
    if lib is None or functions is None:
        if lib is not None and _said_unguarded.acquire(blocking=False):  # once: FMPy before 0.3.26
            _log.info("FMI calls outside the compiled loop are not guarded against crashes: FMPy %s has no "
                      "function tables (0.3.26 and later have)", getattr(sys.modules.get("fmpy"), "__version__", "?"))
        return 0
    lib.cosim_guard_install()
    if getattr(fmu, "_cosim_guarded", None) is None:
        _guard(fmu, lib)
    hot = fmu.__dict__.get("_cosim_hot")
    if hot is not None and not hot.bound and fmu._functions is hot.functions:  # not once it crashed
        hot.bind()
    return fmu._cosim_guarded


def _guard(fmu, lib) -> None:
    guarded, table, hot = 0, {}, _Hot(lib)
    for name, raw in fmu._functions.items():
        table[name] = raw
        if not isinstance(raw, ctypes._CFuncPtr):
            continue
        code = signature(raw.argtypes, raw.restype)
        try:
            fn = CFUNCTYPE(raw.restype, c_void_p, *(raw.argtypes or ()))((f"cosim_guarded_{code}", lib))
        except (AttributeError, TypeError):  # no such signature in the library: unguarded
            continue
        address = cast(raw, c_void_p).value
        table[name] = _described(partial(fn, c_void_p(address)), fn, name, raw, lib)
        if name in HOT:
            hot.calls.append((name, code, address, raw, table[name]))
        guarded += 1
    fmu._functions, fmu._cosim_guarded = table, guarded  # a new table: FMPy's is left as it was
    if hot.calls:
        hot.functions, fmu._cosim_hot = table, hot
        # the slots go back when the instance is freed, the library is, or the wrapper is gone
        weakref.finalize(fmu, hot.unbind)
        for method in ("fmi2FreeInstance", "fmi3FreeInstance", "freeLibrary"):
            if hasattr(fmu, method):
                setattr(fmu, method, partial(_then_unbind, getattr(fmu, method), hot))


def _described(call, fn, name, raw, lib):
    """``call`` (of C function object ``fn``) as FMPy's function object ``raw`` describes itself."""
    if signature(raw.argtypes, raw.restype)[0] != "i":  # no status: the signal is taken after the call
        fn.errcheck = partial(_check_signal, name, lib.cosim_guard_take_signal)
    call.argnames, call.argtypes, call.restype = getattr(raw, "argnames", None), raw.argtypes, raw.restype
    return call


def _then_unbind(method, hot, *args, **kwargs):
    try:
        return method(*args, **kwargs)
    finally:
        hot.unbind()


class _Hot:
    """A guarded wrapper's per-step calls, (name, signature, address, FMPy's function, the
    guarded call through the wrapper of its signature) each, in its table ``functions``; while
    ``bound``, those with a slot are trampolines and ``taken`` the slots they hold."""

    def __init__(self, lib):
        self.lib, self.calls, self.functions, self.taken, self.bound = lib, [], None, [], False

    def bind(self) -> None:
        for name, code, address, raw, through_wrapper in self.calls:
            got = _slot(self.lib, code, address)
            if got is None:  # all taken: the wrapper of its signature, as every other call
                self.functions[name] = through_wrapper
                continue
            self.taken.append((got[0], address))
            fn = CFUNCTYPE(raw.restype, *(raw.argtypes or ()))((f"cosim_slot_{code}_{got[1]}", self.lib))
            self.functions[name] = _described(fn, fn, name, raw, self.lib)
        self.bound = True

    def unbind(self) -> None:
        """Back to the wrapper of each signature (a stray call stays guarded and correct), and the
        slots given back (a finalizer may call this: with nothing of the wrapper's but this)."""
        taken, self.taken, self.bound = self.taken, [], False
        for name, _, _, _, through_wrapper in self.calls:
            self.functions[name] = through_wrapper
        _release(taken)


class _Slots:
    """One signature's slot table in the native library (``cosim_slots_<signature>``): which
    function each slot holds and how many guarded tables use it.  A function keeps its slot while
    some table uses it (a second wrapper of one library shares it); a slot no table uses is
    cleared (NULL: a stray call is a caught crash, never another FMU's function) and given out again."""

    def __init__(self, table):
        self.table = table
        self.slot: dict[int, int] = {}  # function address -> its slot
        self.users: dict[int, int] = {}  # function address -> tables using it
        self.free = list(range(SLOTS - 1, -1, -1))  # popped from the end: slot 0 first

    def take(self, address: int) -> int | None:
        if address not in self.slot:
            if not self.free:
                return None
            self.slot[address] = self.free.pop()
            self.table[self.slot[address]] = address
        self.users[address] = self.users.get(address, 0) + 1
        return self.slot[address]

    def give_back(self, address: int) -> None:
        self.users[address] -= 1
        if not self.users[address]:
            del self.users[address]
            k = self.slot.pop(address)
            self.table[k] = None
            self.free.append(k)


_said_unguarded = threading.Lock()  # taken for good the first time it is said
_slots_lock = threading.Lock()
_slots: dict[int, _Slots] = {}  # the address of a slot table -> its slots
# slots of wrappers gone, to give back: a finalizer may run (garbage collection) while this
# thread holds the lock, so it only appends here, and whoever takes the lock next gives them back
_returned: collections.deque = collections.deque()


def _slot(lib, code: str, address: int) -> tuple[_Slots, int] | None:
    """(the slots, the slot) of ``lib``'s trampolines of signature ``code`` that calls the
    function at ``address`` (the slot it has if some table uses it already); None when all are
    taken.  By the table's own address: every CDLL of one loaded library (a workspace each) shares it."""
    try:
        table = (c_void_p * SLOTS).in_dll(lib, f"cosim_slots_{code}")
    except ValueError:  # a library without trampolines for it
        return None
    with _slots_lock:
        _give_back_returned()
        slots = _slots.setdefault(ctypes.addressof(table), _Slots(table))
        k = slots.take(address)
        return None if k is None else (slots, k)


def _give_back_returned() -> None:
    while _returned:
        slots, address = _returned.popleft()
        slots.give_back(address)


def _release(taken) -> None:
    """Give back the slots a wrapper took (its library freed, or the wrapper collected)."""
    _returned.extend(taken)
    if _slots_lock.acquire(blocking=False):
        try:
            _give_back_returned()
        finally:
            _slots_lock.release()


def slots_free(lib, code: str) -> int:
    """How many of ``lib``'s trampolines of signature ``code`` are free (taken by no table)."""
    table = (c_void_p * SLOTS).in_dll(lib, f"cosim_slots_{code}")
    with _slots_lock:
        _give_back_returned()
        slots = _slots.get(ctypes.addressof(table))
        return SLOTS if slots is None else len(slots.free)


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
