"""Small helpers over FMPy for FMI 3.0 tests: instantiate an FMU and address variables by name."""

from __future__ import annotations

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model, FMU3Slave


class Instance3:
    """An FMI 3.0 instance with get/set by variable name; ``messages`` collects the log."""

    def __init__(self, path, kind="CS", name="inst", start_values=None, tolerance=None, unzipdir=None):
        self.md = read_model_description(str(path))
        self.dir = unzipdir or extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.type = {v.name: v.type for v in self.md.modelVariables}
        self.messages = []
        cls = FMU3Slave if kind == "CS" else FMU3Model
        self.fmu = cls(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=self.md.coSimulation.modelIdentifier,
                       instanceName=name)
        self.fmu.instantiate(loggingOn=False, logMessage=self._logger)
        self.fmu.enterInitializationMode(tolerance=tolerance, startTime=0.0)
        for key, value in (start_values or {}).items():
            self.set(key, value)

    def _logger(self, env, status, category, message):
        self.messages.append((status, message.decode("utf-8", "replace")))

    @property
    def log(self) -> str:
        return "\n".join(m for _, m in self.messages)

    def start(self):
        self.fmu.exitInitializationMode()
        if isinstance(self.fmu, FMU3Model):
            self.fmu.updateDiscreteStates()
            self.fmu.enterContinuousTimeMode()
        return self

    def set(self, name, value):
        kind = self.type[name]
        vr = [self.vr[name]]
        if kind == "Float64":
            self.fmu.setFloat64(vr, [float(value)])
        elif kind == "Int32":
            self.fmu.setInt32(vr, [int(value)])
        elif kind == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        else:
            self.fmu.setString(vr, [str(value)])

    def get(self, name):
        kind = self.type[name]
        vr = [self.vr[name]]
        if kind == "Float64":
            return self.fmu.getFloat64(vr)[0]
        if kind == "Int32":
            return self.fmu.getInt32(vr)[0]
        if kind == "Boolean":
            return self.fmu.getBoolean(vr)[0]
        return self.fmu.getString(vr)[0]

    def free(self):
        try:
            self.fmu.terminate()
        except Exception:
            pass
        self.fmu.freeInstance()
