"""What every FMU-instance adapter of instance.py shares: the recorded log, errors that name the
FMU's last message, values by name, freeing in the states where the standard allows it."""

from __future__ import annotations

import logging

from fmpy.fmi1 import FMICallException

from ..errors import FMUError
from . import unpacked

_log = logging.getLogger("cosim.fmu")
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
LOG_KEPT = 100  # messages kept per instance: enough to explain a failure, bounded for long runs


class FMUInstance:
    """What every adapter shares: the recorded log, errors naming the FMU's last message, values
    by name, freeing.  The engine calls the FMI 2.0 names (getReal, setRealInputDerivatives, ...);
    an adapter of another FMI version maps them onto its own standard."""

    fmi_version = ""
    prefix = ""  # of the FMI function names in messages: fmi2, fmi3

    _own_dir = None  # an unpacked folder only this instance uses, removed when it is freed

    def _unpack(self, path, unzip_dir=None) -> str:
        """The folder to load the FMU from: the caller's, the process's shared one, or a private one."""
        if unzip_dir:
            return str(unzip_dir)
        folder, owned = unpacked.for_instance(path, self.md)
        if owned:
            self._own_dir = folder
        return folder

    # ------------------------------------------------------------ log and errors

    @property
    def log(self) -> str:
        return "\n".join(m for _, _, m in self.messages)

    def _last_message(self) -> str:
        for status, _, message in reversed(self.messages):
            if status in ("error", "fatal", "discard", "warning"):
                return f": {message}"
        return f": {self.messages[-1][2]}" if self.messages else ""

    def error(self, what: str, exc=None) -> FMUError:
        status = f" ({STATUS[exc.status]})" if isinstance(exc, FMICallException) and 0 <= exc.status < 6 else ""
        return FMUError(f"component '{self.name}': {what} failed{status}{self._last_message()}")

    def _call(self, method, *args, **kwargs):
        try:
            return getattr(self.fmu, method)(*args, **kwargs)
        except FMICallException as exc:
            raise self.error(f"{self.prefix}{method[0].upper()}{method[1:]}", exc) from None

    def _record(self, status, category, message):
        self.messages.append((STATUS[status] if 0 <= status < len(STATUS) else str(status),
                              (category or b"").decode("utf-8", "replace"),
                              (message or b"").decode("utf-8", "replace")))
        if status == 1:  # a warning: the run goes on, the user hears of it
            _log.warning("component '%s': %s", self.name, self.messages[-1][2])

    def last_message(self) -> str:
        """': <the FMU's last warning or error message>' ('' if it logged none), to end an error text."""
        return self._last_message()

    def ended_simulation(self) -> bool:
        """After a step that returned fmi2Discard: did the FMU end the simulation?"""
        return self._terminated()

    # ------------------------------------------------------------ values by name

    def set(self, name, value):
        """Set a variable by name, whatever its type."""
        var = self._variable(name)
        try:
            getattr(self.fmu, f"set{var.type}")([var.valueReference], [value])
        except FMICallException as exc:
            raise self.error(f"setting '{name}' = {value!r}", exc) from None

    def get(self, name):
        """A variable's value by name, whatever its type."""
        var = self._variable(name)
        return self._call(f"get{var.type}", [var.valueReference])[0]

    def _variable(self, name):
        try:
            return self.vars[name]
        except KeyError:
            raise FMUError(f"component '{self.name}': no variable '{name}'") from None

    # ------------------------------------------------------------ life cycle

    def exitInitializationMode(self):
        self._call("exitInitializationMode")
        self.state = "step" if self.kind == "CS" else "event"

    def _free_fmu(self):
        self.fmu.freeInstance()

    def free(self):
        """Terminate where the standard allows it (not in initialization mode, not after an error), then free."""
        if self.state in ("step", "event", "continuous"):
            try:
                self.fmu.terminate()
            except FMICallException:
                pass
        self._free_fmu()
        self.state = "freed"
        if self._own_dir:
            unpacked.remove(self._own_dir)
            self._own_dir = None
