"""A sweep or optimization file checked against its system before anything runs.

Every value a point would set is checked as the system check checks a parameter (the
component exists, the FMU has the variable and lets it be set, the value's type, its declared
range), once per model a swap (``comp.model``) puts there; the run options (stop time, step,
algorithm, output interval) as the system's experiment; each recorded signal against the
FMUs' connectors; an optimization's objective and constraints against the criteria its
evaluation gives. All problems are gathered, one line each, so a user fixes the file in one go
and no worker starts, nor is anything written, for a file that would fail every point."""

from __future__ import annotations

import difflib
import math

from cosim.errors import CosimError
from cosim.systems import ComponentSpec, System, build, resolve
from cosim.systems.resolve import _check_parameters

from . import overrides as _overrides
from .optimize_file import REFERENCE, Problem
from .sweep_file import Sweep, SweepFileError
from .sweep_worker import criterion_names, recorded

RUN_OPTIONS = ("stop_time", "step_size", "algorithm", "output_interval")
SHOWN = 12  # values of one key reported at most; the rest are counted


class StudyCheckError(SweepFileError):
    """A study file does not fit its system: ``problems``, one line each."""

    def __init__(self, problems: list[str]):
        super().__init__("\n".join(problems))
        self.problems = problems


def check_sweep(system: System, sweep: Sweep) -> None:
    """Raise StudyCheckError naming every problem of ``sweep``'s points and options on ``system``."""
    where = str(sweep.source) if sweep.source else "sweep"
    problems = _options(where, "[sweep]", sweep.options)
    groups: dict[tuple, list[dict]] = {}
    for point in sweep.points:
        swaps = tuple(sorted((k, v) for k, v in point.overrides.items() if k.endswith(".model")))
        groups.setdefault(swaps, []).append(point.overrides)
    found = {swaps: _group(system, where, dict(swaps), points, sweep.options)[0] for swaps, points in groups.items()}
    for swaps, lines in found.items():  # a problem of every variant is said once, without naming them
        label = "".join(f" with {k} = {v!r}" for k, v in swaps)
        problems += [line if all(line in other for other in found.values()) else line.replace(": ", f"{label}: ", 1)
                     for line in lines]
    _raise(problems)


def check_optimization(system: System, problem: Problem) -> None:
    """Raise StudyCheckError naming every problem of ``problem`` on ``system``: its fixed values,
    the bounds of its parameters, the reference point, and that the objective and constraints are
    criteria the evaluation gives."""
    where = str(problem.source) if problem.source else "optimization"
    problems = _options(where, "[optimize]", problem.options)
    fixed = dict(problem.fixed)
    swaps = {k: v for k, v in fixed.items() if k.endswith(".model")}
    ends = [{**fixed, **{k: lo for k, (lo, _) in problem.bounds.items()}},
            {**fixed, **{k: hi for k, (_, hi) in problem.bounds.items()}}]
    found, criteria = _group(system, where, swaps, ends, problem.options)
    problems += found
    if problem.reference is not None:
        reference = dict(problem.reference)
        problems += [p.replace(f"{where}: ", f"{where}: [reference] ", 1) for p in
                     _group(system, where, {k: v for k, v in reference.items() if k.endswith(".model")},
                            [reference], problem.options)[0]]
    if criteria is not None:
        names = [("[optimize] objective", problem.objective)] + [
            (f"[constraints] '{name}'", name) for name in problem.constraints]
        for what, name in names:
            if name not in criteria:
                problems.append(f"{where}: {what}: '{name}' is not a criterion of this system{_close(name, criteria)}"
                                f" (criteria: {', '.join(criteria)})")
        for name, pair in problem.constraints.items():
            if REFERENCE in pair and problem.reference is None:
                problems.append(f"{where}: [constraints] '{name}' is bounded by the reference point, "
                                "which [reference] must give")
    _raise(problems)


def _raise(problems: list[str]) -> None:
    if problems:
        raise StudyCheckError(list(dict.fromkeys(problems)))


def _options(where, table, options) -> list[str]:
    record = options.get("record", [])
    if not isinstance(record, list) or not all(isinstance(k, str) for k in record):
        return [f"{where}: {table} record must be a list of 'component.variable' names, got {record!r}"]
    return []


def _group(system: System, where: str, swaps: dict, points: list[dict], options: dict):
    """(problems, criteria) of the points that put the same models in place (``swaps``);
    criteria None when the system with those swaps does not resolve."""
    problems = []
    for key, value in swaps.items():
        if not isinstance(value, str):
            problems.append(f"{where}: '{key}' = {value!r}: a model is given by its name (a string)")
    if problems:
        return problems, None
    try:
        swapped = _overrides.apply(system, swaps)
    except CosimError as exc:
        return [f"{where}: {_reason(system, exc)}"], None
    exp = swapped.experiment
    for key in RUN_OPTIONS:
        if options.get(key) is not None:
            setattr(exp, key, options[key])
    try:
        resolved = resolve(build(swapped))
    except CosimError as exc:
        return [f"{where}: {_reason(swapped, exc)}"], None  # check_sweep names the variant
    for key in options.get("record", []):
        try:
            resolved.port(key)
        except CosimError as exc:
            problems.append(f"{where}: [sweep] record '{key}': {_reason(swapped, exc)}")
    bad: dict[str, list[str]] = {}
    seen = set()
    for overrides in points:
        for key, value in overrides.items():
            if key.endswith(".model") or (key, repr(value)) in seen:
                continue
            seen.add((key, repr(value)))
            reason = _value_problem(swapped, resolved, key, value)
            if reason is not None:
                bad.setdefault(key, [])
                if reason not in bad[key]:
                    bad[key].append(reason)
    for key, reasons in bad.items():
        problems += [f"{where}: '{key}': {r}" for r in reasons[:SHOWN]]
        if len(reasons) > SHOWN:
            problems.append(f"{where}: '{key}': {len(reasons) - SHOWN} more values like these")
    outputs = {name: [v for v in md.modelVariables if v.causality == "output"]
               for name, md in resolved.descriptions.items()}
    keys = recorded(list(resolved.descriptions), outputs.__getitem__, options)
    return problems, criterion_names(keys)


def _value_problem(system: System, resolved, key: str, value) -> str | None:
    """Why the system check would refuse ``key`` = ``value``, or None."""
    comp, _, var = key.partition(".")
    spec = system.components.get(comp)
    if spec is None:
        return (f"no component named '{comp}'{_close(comp, system.components)} "
                f"(components: {', '.join(system.components)})")
    md = resolved.descriptions[comp]
    if isinstance(value, float) and not math.isfinite(value):
        return f"{value} is not a finite number"
    try:
        _check_parameters(system, ComponentSpec(comp, spec.fmu, spec.model, {var: value}, spec.step_multiple), md)
    except CosimError as exc:
        names = [v.name for v in md.modelVariables if v.causality in ("parameter", "input")]
        hint = _close(var, names) if f"no variable '{var}'" in str(exc) else ""
        return _reason(system, exc) + hint
    return None


def _reason(system: System, exc: Exception) -> str:
    """The error's first line without the system file it starts with (the line names the study file)."""
    text = str(exc).splitlines()[0]
    prefix = f"{system.where()}: "
    return text[len(prefix):] if text.startswith(prefix) else text


def _close(name: str, names) -> str:
    match = difflib.get_close_matches(name, list(names), n=1)
    return f" (did you mean '{match[0]}'?)" if match else ""
