"""What the seed studies share: run one vehicle system into a folder, the % difference table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cosim.errors import CosimError

from ..run import criteria, run
from ..systems import STEP

SAMPLE = 0.005  # [s] recorded signals at 200 Hz: PSD up to 100 Hz, far above ride frequencies


def check_steps(study: str, runs: dict[str, float], step_size: float | None) -> None:
    """Refuse a step (``--step``, default the systems' 1 ms) that is not a whole fraction of every run
    of the study (``runs``: what -> seconds) and of its 5 ms sampling, before anything runs: the lev
    study found it in its first run, after 5 s of linearizing and road-level root finding."""
    h = step_size or STEP
    lengths = {**runs, "sampling interval": SAMPLE}
    for what, seconds in lengths.items():
        n = round(seconds / h)
        if n < 1 or abs(n * h - seconds) > 1e-9 * max(1.0, seconds):
            raise CosimError(f"study {study}: the {what} of {seconds:g} s is not a whole number of "
                             f"{h:g} s steps (--step)")


def run_into(system, out: Path, name: str, record, step_size=None, label=None):
    """Run with the evaluation criteria and ``record`` kept; results + metadata in out/name.parquet."""
    crit = _criteria(system)
    result = run(system, record=list(record) + crit, output_interval=SAMPLE, step_size=step_size,
                 output=Path(out) / f"{name}.parquet", label=label or name)
    return result.frame, criteria(result.frame), result.meta


CRITERIA_NEEDED = ("tire.dynamic.rms", "tire.dynamic_rms", "body.rms", "body.weighted_rms", "K_ges", "middle.rms",
                   "driver.weighted_rms", "middle.weighted_rms", "rear.weighted_rms", "driver.rms", "rear.rms",
                   "pitch.rms", "roll.rms", "FL.tire.dynamic.rms", "RL.tire.dynamic.rms")


def _criteria(system) -> list[str]:
    """The CRITERIA_NEEDED the system's evaluation FMU gives, as 'eval.<criterion>', read from its
    model description (declaring the Evaluation models to look them up took 6.2 s of a 22 s
    `cosim study lev --duration 2`)."""
    from cosim.systems.build import component_fmu
    from cosim.systems.descriptions import read

    spec = system.components.get("eval")
    if spec is None:
        return []
    names = {v.name for v in read(component_fmu(system, spec)).modelVariables}
    return [f"eval.{c}" for c in CRITERIA_NEEDED if c in names]


def difference_table(rows, reference, variant) -> pd.DataFrame:
    """rows: (criterion, unit, {variant: value}); % difference of ``variant`` against ``reference``."""
    return pd.DataFrame([{"criterion": name, "unit": unit, reference: v[reference], variant: v[variant],
                          "difference_%": 100 * (v[variant] / v[reference] - 1)} for name, unit, v in rows])


def format_table(frame: pd.DataFrame, title: str) -> str:
    return f"{title}\n{frame.to_string(index=False, float_format=lambda x: f'{x:.4g}')}"


def sweep(system, out: Path, workers, *, variants: dict, parameters: dict | None = None, stop_time=None,
          record=(), step_size=None, client=None):
    """The study's runs as a Dask sweep: ``variants`` (name -> overrides) crossed with a grid of
    ``parameters``; returns the criteria table.

    A rerun of the study reuses a folder whose results are of the same system and sweep (the
    same fingerprint: resumed where it stopped, nothing run again when it is complete) and
    computes anew one of another (a model, a parameter, the duration changed since), saying so
    in a line: a study's folder holds what the study computes now, never an earlier model's."""
    from ..fingerprint import ResumeError
    from ..sweep import run_sweep
    from ..sweep_file import expand

    data = {"sweep": {"mode": "grid", "output_interval": SAMPLE, "record": list(record)},
            "parameters": dict(parameters or {}), "variants": {"variant": variants}}
    if stop_time:
        data["sweep"]["stop_time"] = stop_time
    if step_size:
        data["sweep"]["step_size"] = step_size
    plan = expand(data)
    try:
        return run_sweep(system, plan, out, workers=workers or 2, client=client)
    except ResumeError as exc:
        print(f"{out}: {exc.reason}: computing it anew", flush=True)
        return run_sweep(system, plan, out, workers=workers or 2, client=client, restart=True)


def shared_client(workers):
    """One local Dask cluster for several of a study's sweeps (a context manager: closed at the end)."""
    from contextlib import contextmanager

    from ..sweep import start_client

    @contextmanager
    def running():
        client, cluster = start_client(None, workers or 2)
        try:
            yield client
        finally:
            client.close()
            if cluster is not None:
                cluster.close()

    return running()


# --------------------------------------------------------------------------- how close a study comes

@dataclass
class Headline:
    """One headline number of a paper beside ours.

    ``tolerance`` is in the quantity's unit and says what "reproduced" means for it (its basis in
    ``basis``); a paper's own measured difference is never a tolerance.  ``cause`` is the measured
    reason when ours is outside it (said only then)."""

    quantity: str
    unit: str
    paper: float
    ours: float
    tolerance: float
    basis: str
    cause: str = ""

    @property
    def reproduced(self) -> bool:
        return abs(self.ours - self.paper) <= self.tolerance

    def row(self) -> dict:
        diff = self.ours - self.paper
        verdict = (f"reproduced (within ±{self.tolerance:g} {self.unit})" if self.reproduced
                   else f"not reproduced: {self.cause or 'cause not measured'}")
        return {"quantity": self.quantity, "unit": self.unit, "paper": self.paper, "ours": self.ours,
                "difference": diff, "difference_%": 100 * diff / self.paper if self.paper else float("nan"),
                "tolerance": self.tolerance, "tolerance basis": self.basis, "verdict": verdict}


def fidelity_table(headlines, out: Path | None = None) -> pd.DataFrame:
    """The paper-vs-ours table of a study page (written to out/fidelity.csv when ``out`` is given)."""
    frame = pd.DataFrame([h.row() for h in headlines])
    if out is not None:
        frame.to_csv(Path(out) / "fidelity.csv", index=False)
    return frame


FIDELITY_HEADING = "How close this comes: every headline number of the paper beside ours"
FIDELITY_NOTE = ("A row is 'reproduced' when ours lies within the stated tolerance of the paper's value; otherwise "
                 "the verdict gives the measured cause.  Nothing on this page claims more than these rows.")


def fidelity_images(fidelity: pd.DataFrame, out: Path, units=("%", "Hz")) -> list:
    """A paper-vs-ours bar chart per unit of the fidelity table (figures.paper_vs_ours): image entries
    for report.page."""
    from .. import figures

    images = []
    for unit in units:
        if (fidelity["unit"] == unit).any():
            name = f"paper_vs_ours_{'percent' if unit == '%' else unit}.png"
            figures.paper_vs_ours(fidelity, Path(out) / name, title=f"the paper's values beside ours [{unit}]", unit=unit)
            images.append((name, f"every headline number in {unit} of the paper (grey) beside ours (green: reproduced "
                                 "within the stated tolerance, red: not; the table above gives each verdict)"))
    return images
