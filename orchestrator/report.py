"""`cosim report`: the figures of a run or a sweep and one HTML page with them.

A page starts with a short header (road, duration, step and algorithm, seeds, commit, date) and
links to the files a result is made of; tables give every value with its unit (from the FMUs'
modelDescription, recorded in the run's metadata) and flag values beyond a limit.  The studies
build their pages from the same pieces (`page`, `summary`, `criteria_table`,
`parameter_table`, `seed_comparison`)."""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

import pandas as pd

from fmus import comfort
from fmus.constants import CORNERS

from . import figures, marks, metadata, sweep_store
from .report_input import ReportError, kind

ISO_CLASSES = "ABCDEFGH"
SWEPT_SINE = "sine_sweep"
# what the gap column of a seed comparison says until a road-level explanation is given for it
GAP_PLACEHOLDER = "not estimated"
STYLE = ("body{font-family:sans-serif;max-width:1150px;margin:auto;padding:0 12px}img{max-width:100%}"
         "table{border-collapse:collapse;font-size:13px;margin-bottom:10px}td,th{border:1px solid #ccc;"
         "padding:2px 6px;text-align:right}th{background:#f3f3f3}td:first-child{text-align:left}"
         ".flag{background:#fde2e1;color:#8a1f11;font-weight:bold}.head td{text-align:left}"
         "figcaption{font-size:13px;color:#444;margin-bottom:18px}.note{font-size:13px;color:#444}")


def read_frame(path: Path) -> pd.DataFrame:
    return pd.read_parquet(path) if Path(path).suffix == ".parquet" else pd.read_csv(path)


# ------------------------------------------------------------------ units, limits, header

def units_for(meta: dict, columns=()) -> dict:
    """column -> unit: the metadata's (from the FMUs' model descriptions: a name they lack is no
    variable), else, for metadata without units, the built-in model's declaration (declaring the
    models took 6.4 s of a 14 s sweep report)."""
    units = dict(meta.get("units") or {})
    missing = [] if units else [c for c in columns if "." in c]
    if missing:
        import fmus

        for c in missing:
            comp, name = c.split(".", 1)
            try:
                units[c] = metadata.unit_of(fmus.get(meta.get("models", {}).get(comp))[name])
            except Exception:
                pass
    return units


def limit(name: str, value: float) -> tuple[str, bool]:
    """The limit a criterion is judged against (what a passing value satisfies), and whether
    ``value`` is beyond it."""
    if name.endswith("liftoff.fraction"):
        return "0: the tire keeps contact", value > 0
    if name.endswith("outside.fraction"):
        return "0: travel inside the working space (stops)", value > 0
    if name.endswith("dynamic_ratio"):
        return "< 1/3: lift-off unlikely (3 sigma)", value >= 1 / 3
    if name.endswith(".vdv") and not name.startswith(("pitch", "roll")):
        return "< 8.5 m/s^1.75: below the ISO 2631-1 Annex B caution zone", value >= 8.5
    if name.endswith("crest_factor"):
        return "<= 9: ISO 2631-1 basic method applies", value > 9
    if name.endswith("comfort.class"):
        return COMFORT_LIMIT, int(value) >= UNCOMFORTABLE
    if name.endswith("weighted_rms") and not name.startswith(("pitch", "roll")) or name == "comfort.total":
        return COMFORT_LIMIT, comfort.comfort_class(value) >= UNCOMFORTABLE
    return "", False


FAILURE = {"liftoff.fraction": "the tire lifts off", "outside.fraction": "travel hits the stops",
           "dynamic_ratio": "lift-off likely (3 sigma)", "vdv": "in the ISO 2631-1 Annex B caution zone",
           "crest_factor": "ISO 2631-1 basic method does not suffice"}


def verdict(name: str, value: float, comfort_class: float | None = None) -> str:
    """What a value beyond its limit (or within it) means, in the words a flagged row reads."""
    text, beyond = limit(name, value)
    if not text:
        return ""
    if text == COMFORT_LIMIT:
        number = int(comfort_class) if comfort_class is not None else (
            int(value) if name.endswith("comfort.class") else comfort.comfort_class(value))
        return ("EXCEEDED: " if number >= UNCOMFORTABLE else "within: ") + comfort_judgement(number)
    if not beyond:
        return "within"
    return "EXCEEDED: " + next((why for key, why in FAILURE.items() if name.endswith(key)), "beyond the limit")


UNCOMFORTABLE = 3  # the comfort class from which a value is flagged (ISO 2631-1 Annex C: "uncomfortable")


def comfort_judgement(number: int) -> str:
    """The text of an ISO 2631-1 Annex C class (the evaluation FMU's comfort.class) on a page."""
    return f"ISO 2631-1 Annex C class {number} of 0-5: {comfort.reaction(number)}"


COMFORT_LIMIT = (f"class < {UNCOMFORTABLE} of 0-5 (below {comfort.CLASSES[UNCOMFORTABLE][2]:g} m/s²; "
                 f"from there ISO 2631-1 Annex C: {comfort.CLASSES[UNCOMFORTABLE][1]})")
COMFORT_NOTE = f"Comfort classes (ISO 2631-1 Annex C): {comfort.scale()}; {comfort.RULE}."


def _git(versions: dict) -> str:
    commit = (versions or {}).get("git")
    if not commit:
        return "unknown (not a git checkout)"
    dirty = (versions or {}).get("git_dirty")
    flag = {True: " + uncommitted changes (dirty)", False: " (clean)"}.get(dirty, " (dirty flag not recorded)")
    return commit[:12] + flag


def road_text(parameters: dict, prefix="road.") -> str:
    p = {k[len(prefix):]: v for k, v in parameters.items() if k.startswith(prefix)}
    profile = p.get("profile", "iso8608")
    speed = p.get("speed")
    at = f" at {speed:.3g} m/s ({3.6 * speed:.0f} km/h)" if isinstance(speed, (int, float)) else ""
    if profile == "iso8608":
        cls = int(p.get("iso.class", 3))
        return f"ISO 8608 class {ISO_CLASSES[cls - 1] if 1 <= cls <= 8 else cls}{at}"
    if profile == SWEPT_SINE:
        return (f"swept sine {1e3 * p.get('sweep.amplitude', 0.005):g} mm, {p.get('sweep.f_start', 0.5):g}-"
                f"{p.get('sweep.f_end', 20.0):g} Hz over {p.get('sweep.duration', 30.0):g} s{at}")
    return f"{profile}{at}"


def summary(meta: dict) -> dict:
    """The header of a run: label -> text."""
    exp = meta.get("experiment", {})
    params = meta.get("parameters", {})
    out = {"system": meta.get("system", "")}
    if "road" in meta.get("models", {}):
        out["road"] = road_text(params)
    if exp:
        out["duration"] = f"{exp.get('stop_time', 0) - exp.get('start_time', 0):g} s"
        out["step, algorithm"] = f"{exp.get('step_size', 0) * 1e3:g} ms, {exp.get('algorithm', '')}"
    out["seeds"] = ", ".join(f"{k} = {v}" for k, v in meta.get("seeds", {}).items()) or "none (deterministic)"
    out["commit"] = _git(meta.get("versions", {}))
    out["date"] = meta.get("created", "")
    if "elapsed_s" in meta:
        out["run time"] = f"{meta['elapsed_s']:.1f} s"
    return out


def _cell(value) -> str:
    if value is None or isinstance(value, float) and value != value:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return html.escape(str(value))


def table_html(frame: pd.DataFrame, flags: pd.DataFrame | None = None) -> str:
    """A DataFrame as an HTML table; cells where ``flags`` is True are marked."""
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in frame.columns)
    rows = []
    for i in range(len(frame)):
        cells = []
        for j, c in enumerate(frame.columns):
            flagged = flags is not None and c in flags.columns and bool(flags.iloc[i][c])
            value = frame.iloc[i, j]
            left = isinstance(value, str) and len(value) > 12  # sentences read from the left
            wide = left and c == "verdict" and len(value) < 90  # a short verdict on one line: rows stay low
            attrs = (" class=flag" if flagged else "") + (
                f" style='text-align:left{';white-space:nowrap' if wide else ''}'" if left else "")
            cells.append(f"<td{attrs}>{_cell(value)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>"


def page(out: Path, title: str, images: list, meta: dict | None = None, tables=(), header: dict | None = None,
         links=(), notes=()) -> Path:
    """images: [(file name in out, caption)]; tables: [(heading, DataFrame)] or (heading, DataFrame,
    flags DataFrame or None, note); header: label -> text (default: summary(meta)); links: [(text, path)]."""
    out = Path(out)
    header = header if header is not None else summary(meta or {})
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             f"<style>{STYLE}</style></head><body>", f"<h1>{html.escape(title)}</h1>",
             "<table class=head>" + "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(str(v))}</td></tr>"
                                             for k, v in header.items()) + "</table>"]
    if links:
        parts.append("<p>Files: " + " · ".join(
            f"<a href='{html.escape(os.path.relpath(Path(p), out) if Path(p).is_absolute() or Path(p).exists() else str(p))}'>"
            f"{html.escape(text)}</a>" for text, p in links) + "</p>")
    parts += [f"<p class=note>{html.escape(n)}</p>" for n in notes]
    for entry in tables:
        heading, frame, flags, note = (tuple(entry) + (None, None))[:4]
        parts += [f"<h2>{html.escape(heading)}</h2>", f"<div style='overflow-x:auto'>{table_html(frame, flags)}</div>"]
        if note:
            parts.append(f"<p class=note>{html.escape(note)}</p>")
    for name, caption in images:
        parts += [f"<figure><img src='{html.escape(Path(name).name)}' alt='{html.escape(caption)}'>"
                  f"<figcaption>{html.escape(caption)}</figcaption></figure>"]
    parts.append("</body></html>")
    path = out / "index.html"
    path.write_text("\n".join(parts))
    return path


# ------------------------------------------------------------------ tables

NOT_CRITERIA = (".weighted", ".x.weighted", ".y.weighted", "running_rms", ".running", "evaluation.duration")


def is_criterion(name: str) -> bool:
    """A value over the whole evaluated record (RMS, VDV, MTVV, peaks, fractions, classes), not an
    instantaneous signal of the evaluation FMU (the weighted acceleration, a running RMS)."""
    return not name.endswith(NOT_CRITERIA)


def criteria_table(values: dict, units: dict, prefix="eval.") -> tuple[pd.DataFrame, pd.DataFrame]:
    """criterion -> value as a table of criterion, unit, value, limit and verdict (EXCEEDED or
    within; the comfort class with its name); and the flags of the value and verdict cells.
    Instantaneous values are left out; K_ges is shown only where it differs from K."""
    rows, flags = [], []
    fmu_class = values.get("comfort.class")  # the FMU's judgement of comfort.total, shown as it gave it
    for name, value in values.items():
        if not is_criterion(name):
            continue
        if name.endswith("K_ges") and values.get(name[:-len("_ges")]) == value:
            continue  # the same number as K (no published definition of K_ges beyond K): one row
        judged = "comfort.class" if name == "comfort.total" and fmu_class is not None else name
        text, beyond = limit(judged, float(fmu_class if judged != name else value))
        rows.append({"criterion": name, "unit": figures.pretty(units.get(prefix + name)), "value": float(value),
                     "limit": text, "verdict": verdict(name, float(value), fmu_class if name == "comfort.total"
                                                        else None)})
        flags.append({"value": beyond, "verdict": beyond})
    return (pd.DataFrame(rows, columns=["criterion", "unit", "value", "limit", "verdict"]),
            pd.DataFrame(flags, columns=["value", "verdict"]))


def parameter_table(metas: dict) -> pd.DataFrame:
    """The parameters (and models) that differ between compared runs: label -> run metadata.
    Corners (FL, FR, RL, RR) with the same values are one row ("FL/FR/RL/RR.m_w")."""
    labels = list(metas)
    values = {lab: dict(m.get("parameters", {}), **{f"{c}.model": v for c, v in m.get("models", {}).items()})
              for lab, m in metas.items()}
    keys = sorted(set().union(*values.values())) if values else []
    units = {}
    for m in metas.values():
        units.update({k: u for k, u in units_for(m, keys).items() if u})
    merged = {}  # (name without corner, values) -> corners, so equal corners share a row
    for k in keys:
        got = tuple(json.dumps(values[lab].get(k), default=str) for lab in labels)
        if len(set(got)) < 2:
            continue
        comp, name = k.split(".", 1)
        corner = next((c for c in CORNERS if comp == c or comp.startswith(c + "_")), None)
        rest = comp[len(corner):] if corner else comp
        merged.setdefault((rest + "." + name if corner else k, got), []).append((corner, k))
    rows = []
    for (name, _), members in merged.items():
        corners = [c for c, _ in members if c]
        k = members[0][1]
        label = ("/".join(corners) + name if corners else name)
        rows.append({"parameter": label, "unit": "" if k.endswith(".model") else figures.pretty(units.get(k)),
                     **{lab: ("default" if values[lab].get(k) is None else values[lab].get(k)) for lab in labels}})
    return pd.DataFrame(rows, columns=["parameter", "unit", *labels])


def with_overrides(meta: dict, overrides: dict) -> dict:
    """A run's metadata with a sweep point's overrides applied ("comp.var" values, "comp.model")."""
    out = dict(meta, parameters=dict(meta.get("parameters", {})), models=dict(meta.get("models", {})))
    for key, value in overrides.items():
        comp, name = key.split(".", 1)
        if name == "model":
            out["models"][comp] = value
        else:
            out["parameters"][key] = value
    return out


def seed_comparison(rows, variants, explanation: dict | None = None) -> pd.DataFrame:
    """Seed values beside ours: rows (criterion, unit, seed {variant: value}, ours {variant: value}).

    The last column explains the gap; ``explanation`` maps a criterion to that text (the place for
    a road-level estimate such as the spectral RMS of the linearised system on the seed's road);
    without one it says GAP_PLACEHOLDER."""
    ref, var = variants
    out = []
    for name, unit, seed, ours in rows:
        row = {"criterion": name, "unit": figures.pretty(unit)}
        for v in variants:
            row[f"seed {v}"], row[f"ours {v}"] = seed.get(v), ours.get(v)
        for who, vals in (("seed", seed), ("ours", ours)):
            a, b = vals.get(ref), vals.get(var)
            row[f"{who} {var} vs {ref} [%]"] = 100 * (b / a - 1) if a and b is not None else None
        row["gap explained"] = (explanation or {}).get(name, GAP_PLACEHOLDER)
        out.append(row)
    return pd.DataFrame(out)


# ------------------------------------------------------------------ run and sweep reports

def report(results: str | Path, out: str | Path | None = None) -> Path:
    results = Path(results)
    if kind(results) == "sweep":
        return sweep_report(results, Path(out) if out else results / "report")
    return run_report(results, Path(out) if out else results.with_name(results.stem + "_report"))


def settling_time(meta: dict, frame: pd.DataFrame) -> float:
    """Time cut before a PSD: the evaluation's t_settle if set, else the start transient
    (min(2 s, 20 % of the record): a 1 Hz body mode with 25 % damping decays by e^-3 in 2 s)."""
    t_settle = meta.get("parameters", {}).get("eval.t_settle", 0.0) or 0.0
    t0, t1 = float(frame["time"].iloc[0]), float(frame["time"].iloc[-1])
    return t0 + (t_settle if t_settle > 0 else min(2.0, 0.2 * (t1 - t0)))


def spectrum_signals(columns, units) -> list[str]:
    """What a spectrum is drawn of: accelerations and tire forces."""
    return [c for c in columns if not c.startswith("eval.") and
            (figures.pretty(units.get(c)) in ("m/s²", "rad/s²") or c.endswith("tire.F"))]


def road_input(columns) -> str | None:
    for c in ("road.FL.z", "road.z"):
        if c in columns:
            return c
    return next((c for c in columns if c.startswith("road.") and c.endswith(".z")), None)


def spectra(frames: dict, meta: dict, units: dict, out: Path, name="", title="", metas: dict | None = None) -> list:
    """The run's spectrum figure: |H(f)| against the road for a swept sine, else the PSD; [(png, caption)].
    metas: run label -> its metadata, for one mark set per variant (default: ``meta``'s for all)."""
    columns = next(iter(frames.values())).columns
    signals = spectrum_signals(columns, units)
    if not signals:
        return []
    if metas:
        per_run = {label: marks.frequencies(m) for label, m in metas.items()}
        mark = per_run if len({tuple(sorted(v.items())) for v in per_run.values()}) > 1 else next(iter(per_run.values()))
    else:
        mark = marks.frequencies(meta)
    if mark and all(isinstance(v, dict) for v in mark.values()):
        mark_text = "; ".join(f"{run}: " + ", ".join(f"{k} {v:.3g} Hz" for k, v in m.items())
                              for run, m in mark.items()) + " (each variant's marks in its line's colour)"
    else:
        mark_text = ", ".join(f"{k} {v:.3g} Hz" for k, v in mark.items()) or "none (no built-in corner)"
    mark_text += "; each mark on the panels of its quantity (heave, pitch, roll)"
    params = meta.get("parameters", {})
    source = road_input(columns)
    if params.get("road.profile") == SWEPT_SINE and source:
        band = (params.get("road.sweep.f_start", 0.5), params.get("road.sweep.f_end", 20.0))
        png = figures.response(frames, signals, source, out / f"{name}response.png", title=title or "response to the road",
                               units=units, marks=mark, band=(max(band[0], figures.F_BAND[0]), band[1]))
        how = figures.response_frame(frames, signals, source, band)[1]
        rate = (band[1] - band[0]) / params.get("road.sweep.duration", 30.0)
        return [(png.name, f"|H(f)| of each signal against the road input {source} over the sweep band "
                           f"{band[0]:g}-{band[1]:g} Hz ({how}); marked: {mark_text}. The sweep runs at {rate:.3g} Hz/s: "
                           "where it crosses a mode's half-power band faster than the mode settles, and in its first "
                           "and last period, |H| is not the steady-state response. "
                           f"Data: {png.with_suffix('.csv').name}")]
    t_start = settling_time(meta, next(iter(frames.values())))
    road = road_figure(frames, meta, out, name, t_start)
    png = figures.psd(frames, signals, out / f"{name}psd.png", title=title or "power spectral density",
                      t_start=t_start, units=units, marks=mark)
    how = figures.psd_caption(frames, signals, t_start)
    band = "; shaded: 95 % confidence band of the estimate (from its averages)" if len(frames) <= 2 else ""
    vertical = [c for c in signals if figures.pretty(units.get(c)) == "m/s²" and marks.quantity(c) == "heave"]
    if vertical:
        bars = figures.band_rms(frames, vertical, out / f"{name}band_rms.png", t_start=t_start)
        road = road + [(bars.name, "ISO 2631-1 W_k-weighted RMS of the vertical accelerations in each 1/3-octave band "
                                   "(Welch PSD times |W_k|² over the band); the bands' root sum of squares is the "
                                   f"weighted RMS within the plotted band. Data: {bars.with_suffix('.csv').name}")]
    return [(png.name, f"PSD from t = {t_start:g} s (settling cut; {how}){band}; dashed: ISO 2631-1 W_k weighting; "
                       f"marked: {mark_text}. Data: {png.with_suffix('.csv').name}")] + road


def road_figure(frames: dict, meta: dict, out: Path, name="", t_start=0.0) -> list:
    """The road's displacement PSD under the front left wheel against its ISO 8608 class band, for
    a random (iso8608) road; [(png, caption)] or []."""
    params = meta.get("parameters", {})
    columns = next(iter(frames.values())).columns
    source = road_input(columns)
    speed = marks._value(meta, "road", "speed") if "road" in meta.get("models", {}) else None
    if source is None or not speed or params.get("road.profile", "iso8608") != "iso8608":
        return []
    cls = int(params.get("road.iso.class", marks._value(meta, "road", "iso.class") or 3))
    if not 1 <= cls <= 8:
        return []
    shown = dict(list(frames.items())[:2])  # the road is the same at every point of a sweep on one seed
    png = figures.road_psd(shown, source, float(speed), cls, out / f"{name}road_psd.png", t_start=t_start)
    return [(png.name, f"displacement PSD of {source} as G_d(n) = V G(f) at n = f / V (V = {speed:.3g} m/s), "
                       f"shaded: its 95 % band; grey: ISO 8608 class {ISO_CLASSES[cls - 1]} (half to twice the class's "
                       f"geometric mean, waviness 2). Data: {png.with_suffix('.csv').name}")]


def exceedance_figure(frame: pd.DataFrame, meta: dict, units: dict, out: Path) -> list:
    """Exceedance curves of the suspension travels and the dynamic tire loads after the settling cut."""
    travel = [c for c in frame.columns if c.endswith(".travel") and not c.startswith("eval.")]
    tire = [c for c in frame.columns if c.endswith("tire.F") and not c.startswith("eval.")]
    if not travel and not tire:
        return []
    t0 = settling_time(meta, frame)
    png = figures.exceedance(frame, (travel + tire)[:2 * figures.MAX_SIGNALS], out / "exceedance.png", units=units,
                             t_start=t0, about_mean=tire, title="exceedance")
    return [(png.name, f"fraction of the time from t = {t0:g} s that |travel| and the dynamic tire load |F - mean F| "
                       f"exceed a level; where a tire curve reaches its static load (mean F) the tire lifts off. "
                       f"Data: {png.with_suffix('.csv').name}")]


def distinct_signals(frame: pd.DataFrame, columns) -> tuple[list, dict]:
    """The columns without those equal to an earlier one (a quarter car's four road tracks are one
    track): (columns to draw, {left out: the column it equals})."""
    keep, same = [], {}
    for c in columns:
        twin = next((k for k in keep if frame[k].equals(frame[c])), None)
        if twin is None:
            keep.append(c)
        else:
            same[c] = twin
    return keep, same


def run_report(path: Path, out: Path) -> Path:
    try:
        frame = read_frame(path)
    except Exception as exc:
        raise ReportError(f"{path}: cannot be read as results: {exc}") from None
    if "time" not in frame:
        raise ReportError(f"{path}: has no 'time' column; not a cosim result")
    out.mkdir(parents=True, exist_ok=True)
    meta = metadata.read(path)
    units = units_for(meta, frame.columns)
    recorded = [c for c in frame.columns[1:] if not c.startswith("eval.")]
    signals, same = distinct_signals(frame, recorded)
    also = "; ".join(f"{c} = {first} (not drawn again)" for c, first in same.items())
    images = [(figures.signals_by_unit(frame, signals, units, out / "signals.png", title=path.stem).name,
               f"every recorded signal ({len(recorded)}), one axis per unit" + (f"; {also}" if also else ""))]
    images += spectra({path.stem: frame}, meta, units, out)
    images += exceedance_figure(frame, meta, units, out)
    crit = {k[5:]: frame[k].iloc[-1] for k in frame.columns if k.startswith("eval.")}
    tables = []
    if crit:
        table, flags = criteria_table(crit, units)
        note = ("Flagged (EXCEEDED): the value is beyond the limit in its row; the limit is what a passing value "
                "satisfies." + (f" {COMFORT_NOTE}" if "comfort.total" in crit else ""))
        tables.append(("Criteria over the evaluated record", table, flags, note))
    links = [("results", path), ("system", path.with_name(path.stem + ".system.toml")),
             ("metadata", path.with_name(path.stem + ".meta.json"))]
    return page(out, f"Run: {path.name}", images, meta, tables, links=[(t, p) for t, p in links if Path(p).exists()])


CRITERIA_ORDER = ("weighted_rms", "rms", "vdv", "crest_factor", "comfort.total", "K_ges", "tire.dynamic.rms",
                  "tire.dynamic_rms", "tire.dynamic_ratio", "liftoff.fraction", "travel.peak", "outside.fraction")


def sweep_criteria(table: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """The criteria to show per point: the ride values at each point, and the worst of the four
    corners for tire and travel criteria (the per-corner values are in criteria.csv)."""
    shown = pd.DataFrame(index=table.index)
    names = []
    for key in CRITERIA_ORDER:
        cols = [c for c in table.columns if c == key or c.endswith("." + key) or c.endswith(key)]
        cols = [c for c in cols if pd.api.types.is_numeric_dtype(table[c]) and "running" not in c
                and not c.endswith((".x.rms", ".y.rms", ".a.rms", ".a.peak", ".F.rms", ".F.peak", ".travel.rms"))]
        corner = [c for c in cols if c.split(".", 1)[0] in CORNERS]
        for c in [c for c in cols if c not in corner and c not in names]:
            if key == "rms" and (c.endswith("weighted_rms") or "tire" in c):
                continue
            shown[c] = table[c]
            names.append(c)
        if corner:
            name = f"max of corners: {corner[0].split('.', 1)[1]}"
            shown[name] = table[corner].max(axis=1)
            names.append(name)
    return shown, names


def batch_header(info: dict, meta: dict) -> dict:
    """The header of a sweep or an optimization (info: its sweep.json / optimization.json), the run
    page's rows for its base system (road, duration, step, seeds, commit, date): the batch's own run
    length and step override the system's, its versions and date are the batch's."""
    header = summary(dict(meta, versions=info.get("versions") or meta.get("versions", {})))
    header.pop("run time", None)
    header.pop("system", None)
    opts = info.get("options", {}) or {}
    if isinstance(opts, dict) and opts.get("stop_time"):
        header["duration"] = f"{opts['stop_time']:g} s"
    if isinstance(opts, dict) and opts.get("step_size") and "step, algorithm" in header:
        header["step, algorithm"] = f"{opts['step_size'] * 1e3:g} ms, " + header["step, algorithm"].split(", ", 1)[-1]
    if info.get("created"):
        header["date"] = info["created"]
    return header


def copied_files(info: dict, out: Path) -> list:
    """The system and sweep/optimization files a batch ran from, copied into the report folder so
    its links stay inside the results folder when it is moved: [(text, path)]."""
    import shutil

    links = []
    for key, text in (("system_file", "system file"), ("sweep_file", "sweep file"),
                      ("optimization_file", "optimization file")):
        src = Path(info.get(key) or "")
        if info.get(key) and src.is_file():
            dest = Path(out) / src.name
            if src.resolve() != dest.resolve():
                shutil.copyfile(src, dest)
            links.append((f"{text} (copy of {src.name})", dest))
    return links


def sweep_report(folder: Path, out: Path) -> Path:
    table = pd.read_parquet(folder / "criteria.parquet")
    info = json.loads((folder / "sweep.json").read_text()) if (folder / "sweep.json").is_file() else {}
    swept = info.get("swept", [])
    out.mkdir(parents=True, exist_ok=True)
    base = info.get("meta", {})  # the system's metadata; each point is it with the point's overrides
    overrides = {p["id"]: p.get("overrides", {}) for p in info.get("points", [])}
    ok_ids = set(table.loc[table["status"] == "ok", "point"])
    metas = {pid: with_overrides(base, over) for pid, over in overrides.items() if pid in ok_ids}
    first = next(iter(metas.values()), {})
    units = units_for(first, [f"eval.{c}" for c in table.columns] + list(swept))
    units.update({c: units.get(f"eval.{c}") or units.get(c, "") for c in table.columns})
    for c in table.columns:  # recorded signals' .rms / .peak carry the signal's unit
        if c.endswith((".rms", ".peak")) and not units.get(c):
            units[c] = units.get(c.rsplit(".", 1)[0], "")
    ok = table[table["status"] == "ok"]
    label = {row["point"]: ", ".join(f"{row[k]:.4g}" if isinstance(row[k], float) else str(row[k]) for k in swept)
             or row["point"] for _, row in table.iterrows()}

    shown, names = sweep_criteria(table)
    for name in names:
        if name.startswith("max of corners: "):
            units[name] = units.get(f"FL.{name.split(': ', 1)[1]}", "")
    flags = pd.DataFrame({f"{n} [{figures.pretty(units.get(n))}]": [limit(n.split(": ")[-1], v)[1] if pd.notna(v)
                                                                    else False for v in shown[n]] for n in names})
    swept_units = {s: f"{s} [{figures.pretty(units.get(s))}]" for s in swept if units.get(s)}
    display = pd.concat([table[[s for s in swept if s in table]].rename(columns=swept_units).reset_index(drop=True),
                         shown.rename(columns={n: f"{n} [{figures.pretty(units.get(n))}]" for n in names})
                         .reset_index(drop=True), table[["status", "error", "point"]].reset_index(drop=True)], axis=1)
    exceeded = [", ".join(dict.fromkeys(_kind(c.split(" [")[0]) for c in flags.columns if bool(flags.iloc[i][c])))
                for i in range(len(flags))]
    display.insert(len([x for x in swept if x in table]), "verdict",  # beside the swept values: read first
                   ["EXCEEDED: " + e if e else ("within every limit" if st == "ok" else "")
                    for e, st in zip(exceeded, table["status"])])
    flags["verdict"] = [bool(e) for e in exceeded]
    limits = sorted({f"{_kind(n)}: {limit(n.split(': ')[-1], 0.0)[0]}" for n in names
                     if limit(n.split(": ")[-1], 0.0)[0] not in ("", COMFORT_LIMIT)})
    start = comfort.CLASSES[UNCOMFORTABLE]
    limits.append(f"weighted RMS: flagged from {start[2]:g} m/s² (ISO 2631-1 Annex C: {start[1]})")

    headline = [n for n in names if n.endswith(("weighted_rms", "K_ges", "dynamic.rms", "dynamic_rms"))][:MAX_BARS] \
        or names[:4]
    images = []
    params = [s for s in swept if s in ok and pd.api.types.is_numeric_dtype(ok[s]) and ok[s].nunique() > 1]
    groups = [s for s in swept if s in ok and s not in params]
    okshown = shown.loc[ok.index].join(ok[swept]) if len(ok) else shown
    for x in params:
        name = f"criteria_vs_{x.replace('.', '_')}.png"
        figures.criteria_against(okshown, x, headline, out / name, group=groups[0] if groups else None,
                                 title=f"criteria against {x}", units=units)
        images.append((name, f"criteria against {x}"))
    comfort_col = next((n for n in names if n.endswith("weighted_rms")), None)
    holding_col = next((n for n in names if n.endswith(("tire.dynamic.rms", "tire.dynamic_rms"))), None)
    if comfort_col and holding_col and len(ok) > 1:
        name = "comfort_vs_road_holding.png"
        figures.trade_off(okshown, comfort_col, holding_col, out / name, group=groups[0] if groups else None,
                          label_columns=params, units=units, title="comfort against road holding, every point")
        images.append((name, f"{comfort_col} against {holding_col} at every point that ran (labels: "
                             f"{', '.join(params) or 'the points'}); towards the lower left is better on both"))
    for g in groups:
        means = okshown.groupby(g, sort=False)[headline].mean()
        if len(means) > 1:
            name = f"bars_{g.replace('.', '_')}.png"
            figures.bars({c: means[c].to_dict() for c in headline}, out / name, title=f"criteria by {g}", units=units)
            images.append((name, f"criteria by {g}: difference from {means.index[0]} in % (mean over the other "
                                 "dimensions), values printed on the bars"))
    frames = {}
    shown_points = ok.head(figures.MAX_SIGNALS)
    signals = sweep_store.read_signals(folder, list(shown_points["point"]))
    for _, row in shown_points.iterrows():
        frame = signals[signals["point"] == row["point"]].drop(columns="point")
        if len(frame):
            frames[label[row["point"]]] = frame.reset_index(drop=True)
    if frames:
        cols = next(iter(frames.values())).columns
        acc = figures.accelerations(cols)
        if acc:
            sig_units = units_for(first, cols)
            few, window = readable_series(frames, shown_points, label, groups)
            images.append((figures.time_series(few, acc, out / "time_series.png", title="first points",
                                               units=sig_units, t_range=window).name,
                           f"recorded accelerations of {', '.join(few)}" + (
                               f" from {window[0]:g} to {window[1]:g} s" if window else "")))
        by_label = {label[pid]: m for pid, m in metas.items() if label[pid] in frames}
        images += spectra(frames, first, units_for(first, next(iter(frames.values())).columns), out,
                          title="spectra of the first points", metas=by_label)
    compare = parameter_table({label[pid]: m for pid, m in metas.items()}) if len(metas) > 1 else pd.DataFrame()
    failed = int((table["status"] != "ok").sum())
    header = {"system": info.get("system", ""), "swept": ", ".join(swept) or "-",
              "points": f"{len(table)} ({failed} failed)", **batch_header(info, first)}
    links = [("criteria of every point (CSV)", folder / "criteria.csv"),
             ("criteria (Parquet)", folder / "criteria.parquet"), ("sweep definition", folder / "sweep.json"),
             ("points (results and metadata)", folder / "points"), ("signals (Parquet dataset)", folder / "signals")]
    links += [(f"data of {n}", out / n) for n in sorted(p.name for p in out.glob("*.csv"))]
    links += copied_files(info, out)
    tables = [("Criteria per point", display, flags, "Flagged cells are beyond their limit: " + "; ".join(limits))]
    if len(compare):
        tables.append(("Parameters that differ between the points", compare))
    return page(out, f"Sweep: {info.get('system', folder.name)}", images, header=header, tables=tables,
                links=[(t, p) for t, p in links if Path(p).exists()])


MAX_BARS = 6
MAX_LINES = 3  # lines of a time series that can still be told apart
WINDOW = 5.0  # [s] of a time series shown: a few body periods, not a texture


def readable_series(frames: dict, points: pd.DataFrame, label: dict, groups: list) -> tuple[dict, tuple | None]:
    """At most MAX_LINES runs for a time series (the first point of each variant where there are
    variants), and the last WINDOW seconds of a longer record."""
    if groups:
        firsts = points.drop_duplicates(subset=[groups[0]])["point"]
        chosen = [label[p] for p in firsts if label[p] in frames][:MAX_LINES]
    else:
        chosen = list(frames)[:MAX_LINES]
    few = {k: frames[k] for k in chosen}
    t = next(iter(few.values()))["time"]
    t0, t1 = float(t.iloc[0]), float(t.iloc[-1])
    return few, ((t1 - WINDOW, t1) if t1 - t0 > WINDOW else None)


def _kind(name: str) -> str:
    """The kind of a criterion for the limits note: 'tire.liftoff.fraction' -> 'liftoff.fraction'."""
    base = name.split(": ")[-1]
    for key in ("liftoff.fraction", "outside.fraction", "dynamic_ratio", "crest_factor", "vdv"):
        if base.endswith(key):
            return key
    return base
