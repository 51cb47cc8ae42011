"""`cosim report`: the PNGs of a run or a sweep and one HTML page with them and the metadata."""

from __future__ import annotations

import html
import json
from pathlib import Path

import pandas as pd

from cosim.errors import CosimError

from . import figures, metadata, sweep_store


class ReportError(CosimError):
    """The results to report on are missing or not ours."""


def read_frame(path: Path) -> pd.DataFrame:
    return pd.read_parquet(path) if Path(path).suffix == ".parquet" else pd.read_csv(path)


def page(out: Path, title: str, images: list, meta: dict, tables=()) -> Path:
    """images: [(file name in out, caption)]; tables: [(heading, DataFrame)]."""
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:100%}"
             "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:2px 6px}"
             "pre{background:#f6f6f6;padding:8px;font-size:12px;overflow:auto}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    for heading, frame in tables:
        parts += [f"<h2>{html.escape(heading)}</h2>", frame.to_html(index=False, float_format=lambda v: f"{v:.4g}")]
    for name, caption in images:
        parts += [f"<figure><img src='{html.escape(Path(name).name)}' alt='{html.escape(caption)}'>"
                  f"<figcaption>{html.escape(caption)}</figcaption></figure>"]
    parts += ["<h2>Metadata (to reproduce)</h2>", f"<pre>{html.escape(json.dumps(meta, indent=2, default=str))}</pre>",
              "</body></html>"]
    path = Path(out) / "index.html"
    path.write_text("\n".join(parts))
    return path


def report(results: str | Path, out: str | Path | None = None) -> Path:
    results = Path(results)
    if results.is_dir() and (results / "criteria.parquet").is_file():
        return sweep_report(results, Path(out) if out else results / "report")
    if results.is_file() and results.suffix in (".parquet", ".csv"):
        return run_report(results, Path(out) if out else results.with_name(results.stem + "_report"))
    raise ReportError(f"{results}: not a run's results (.parquet/.csv) or a sweep folder (with criteria.parquet)")


def run_report(path: Path, out: Path) -> Path:
    try:
        frame = read_frame(path)
    except Exception as exc:
        raise ReportError(f"{path}: cannot be read as results: {exc}") from None
    if "time" not in frame:
        raise ReportError(f"{path}: has no 'time' column; not a cosim result")
    out.mkdir(parents=True, exist_ok=True)
    signals = [c for c in frame.columns[1:] if not c.startswith("eval.")]
    acc = figures.accelerations(frame.columns)
    images = [(figures.time_series({path.stem: frame}, acc or signals, out / "time_series.png",
                                   title=path.stem).name, "time series")]
    if acc:
        images.append((figures.psd({path.stem: frame}, acc, out / "psd.png", title="PSD of accelerations").name,
                       "PSD of accelerations (Welch, 4 s segments)"))
    crit = {k[5:]: frame[k].iloc[-1] for k in frame.columns if k.startswith("eval.")}
    tables = [("Criteria at the end of the run", pd.DataFrame({"criterion": list(crit), "value": list(crit.values())}))] if crit else []
    return page(out, f"Run: {path.name}", images, metadata.read(path), tables)


def sweep_report(folder: Path, out: Path) -> Path:
    table = pd.read_parquet(folder / "criteria.parquet")
    info = json.loads((folder / "sweep.json").read_text()) if (folder / "sweep.json").is_file() else {}
    swept = info.get("swept", [])
    out.mkdir(parents=True, exist_ok=True)
    ok = table[table["status"] == "ok"]
    numeric = [c for c in ok.columns if c not in swept + ["point", "status", "error", "elapsed_s", "simulate_s", "worker"]
               and pd.api.types.is_numeric_dtype(ok[c])]
    headline = [c for c in ("K_ges", "body.rms", "body.weighted_rms", "tire.dynamic.rms", "driver.weighted_rms",
                            "middle.weighted_rms", "rear.weighted_rms", "tire.dynamic_rms") if c in numeric] or numeric[:4]
    images = []
    params = [s for s in swept if s in ok and pd.api.types.is_numeric_dtype(ok[s]) and ok[s].nunique() > 1]
    groups = [s for s in swept if s in ok and s not in params]
    for x in params:
        name = f"criteria_vs_{x.replace('.', '_')}.png"
        figures.criteria_against(ok, x, headline, out / name, group=groups[0] if groups else None,
                                 title=f"criteria against {x}")
        images.append((name, f"criteria against {x}"))
    for g in groups:
        means = ok.groupby(g, sort=False)[headline].mean()
        if len(means) > 1:
            name = f"bars_{g.replace('.', '_')}.png"
            figures.bars({c: means[c].to_dict() for c in headline}, out / name, title=f"criteria by {g}")
            images.append((name, f"criteria by {g} (mean over the other dimensions)"))
    frames = {}
    shown_points = ok.head(figures.MAX_SIGNALS)
    signals = sweep_store.read_signals(folder, list(shown_points["point"]))
    for _, row in shown_points.iterrows():
        frame = signals[signals["point"] == row["point"]].drop(columns="point")
        if len(frame):
            frames[", ".join(f"{k}={row[k]}" for k in swept) or row["point"]] = frame.reset_index(drop=True)
    if frames:
        cols = next(iter(frames.values())).columns
        acc = figures.accelerations(cols)
        if acc:
            images.append((figures.time_series(frames, acc, out / "time_series.png", title="points").name, "time series"))
            images.append((figures.psd(frames, acc, out / "psd.png", title="PSD of accelerations").name,
                           "PSD of accelerations (Welch)"))
    shown = table[["point", *[s for s in swept if s in table], "status", "error", *headline]]
    failed = int((table["status"] != "ok").sum())
    meta = {k: info.get(k) for k in ("system", "system_file", "system_sha256", "sweep_file", "options", "versions",
                                     "command")}
    return page(out, f"Sweep: {info.get('system', folder.name)} ({len(table)} points, {failed} failed)", images,
                meta, [("Criteria per point", shown)])
