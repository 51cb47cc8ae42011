"""The one exception hierarchy of the toolkit: every error a user can meet is a CosimError."""


class CosimError(Exception):
    """Base class of every error raised by cosim."""


class DeclarationError(CosimError):
    """A model declaration is inconsistent (names the model and the variable)."""


class UnitError(DeclarationError):
    """A unit string cannot be understood."""


class ExportError(CosimError):
    """Code generation, compilation or packaging of an FMU failed."""


class FMUError(CosimError):
    """An FMU returned an error status or could not be loaded."""


class SystemDescriptionError(CosimError):
    """A system file is wrong: names the file, component and connector."""


class AlgebraicLoopError(CosimError):
    """Connections form a cycle through outputs with direct feedthrough."""


class NotAtRestError(CosimError):
    """The system does not start at rest on a flat road."""


class FMUTerminated(FMUError):
    """An FMU ended the simulation (fmi2Terminated after fmi2Discard): results up to then are valid."""

    def __init__(self, message: str, component: str = "", time: float = float("nan")):
        super().__init__(message)
        self.component, self.time = component, time


class LinearizationError(CosimError):
    """A system cannot be linearized as asked: an unknown input or output, an operating point that is not one."""


class SwitchNearWarning(CosimError, UserWarning):
    """A switch (event indicator) sits near the operating point: the linear model holds only on one side of it."""


class SimulationStopped(FMUError):
    """An FMU failed during a run; ``results`` holds every row computed before it (up to the last good step)."""

    def __init__(self, message: str, results=None, time: float = float("nan")):
        super().__init__(message)
        self.results, self.time = results, time


class ResultFileError(CosimError):
    """A results file (a part of a sweep's dataset) cannot be read: names the file."""
