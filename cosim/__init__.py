"""cosim: FMI co-simulation toolkit for vehicle ride and suspension studies.

Four layers, each importing only the ones before it (import-linter checks it):
``cosim.modeling`` declares models and exports them as FMUs, ``cosim.systems`` describes and
resolves systems of FMUs, ``cosim.simulation`` runs them, ``cosim.analysis`` linearizes them
(modes, frequency response, spectral RMS on random roads).  ``errors`` and ``units`` serve all."""

from .errors import CosimError, DeclarationError, ExportError, FMUError, UnitError  # noqa: E402
from .version import __version__  # noqa: E402


def __getattr__(name):
    # Model imports sympy (half a second): a run of exported FMUs never needs it
    if name == "Model":
        from .modeling.model import Model

        return Model
    raise AttributeError(f"module 'cosim' has no attribute '{name}'")


def export(model, out_dir=None, *, force=False, fmi_version=2, sanitize=None):
    """Export a declared model as an FMI 2.0 or 3.0 FMU (see cosim.modeling.exporter.export);
    ``sanitize=True`` builds it with AddressSanitizer and UndefinedBehaviorSanitizer."""
    from .modeling.exporter import export as _export

    return _export(model, out_dir, force=force, fmi_version=fmi_version, sanitize=sanitize)


def simulate(system, **options):
    """Run a system (file path, System or ResolvedSystem); see cosim.simulation.simulate.simulate."""
    from .simulation.simulate import simulate as _simulate

    return _simulate(system, **options)


def linearize(system, **options):
    """Linearize a system about an operating point; see cosim.analysis.linearize."""
    from .analysis import linearize as _linearize

    return _linearize(system, **options)


__all__ = ["CosimError", "DeclarationError", "ExportError", "FMUError", "UnitError", "Model", "export", "simulate",
           "linearize",
           "__version__"]
