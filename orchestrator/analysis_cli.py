"""The frequency-domain commands: `cosim linearize`, `cosim modes`, `cosim bode`, `cosim spectral`.

They linearize a system file (with `-p comp.var=value` overrides, as `cosim run`) about its static
equilibrium on a flat road (or its state at `--at T` of a time-domain run) with cosim.analysis.
The road spectrum of `cosim spectral` defaults to the system's road generator (its ISO 8608 class
or G_d(n0), waviness, band, speed, wheelbase, track width and track coherence); the ISO 2631-1
weighting of the accelerations is taken from fmus/evaluation_filters.py, so the framework stays
free of models.

`modes`, `bode` and `spectral` linearize the non-smooth elements an FMU declares (dampers, stops,
tire lift-off, Bouc-Wen friction) statistically on the road (cosim/analysis/statistical.py) unless
`--linearization tangent`; they print each element's equivalent coefficient and the argument RMS it
was found at.  `modes` and `bode` take the road like `spectral` (`--road-class`, `--speed`, ...);
a system without a road generator is linearized on ISO 8608 class C at 20 m/s, and says so."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cosim.errors import CosimError, SwitchNearWarning

if TYPE_CHECKING:
    import pandas as pd

    from cosim.analysis import Linearizer
    from cosim.analysis.road_spectrum import RoadSpectrum
# the analysis modules themselves are imported by the commands that use them: every `cosim`
# start builds this parser

EXAMPLES = {
    "linearize": "cosim linearize systems/quarter_car.toml -o results/lin.npz",
    "modes": "cosim modes systems/bus_vehicle.toml --road-class C --speed 15",
    "bode": "cosim bode systems/quarter_car.toml --input road.FL --output body.body.a --vary car.c_bw=15000,20000,25000 "
            "-o results/bode.png --csv results/bode.csv",
    "spectral": "cosim spectral systems/lev_quarter.toml --road-class D --speed 19.44 --json",
}
ROAD_PARAMETERS = ("iso.class", "iso.Gd_n0", "iso.waviness", "band.n_min", "band.n_max", "speed", "wheelbase",
                   "track_width", "random.tracks", "profile")


class AnalysisInputError(CosimError):
    """A frequency-domain command was given something it cannot use (one line, exit 2)."""


# --------------------------------------------------------------------------- shared


def prepared(system_file, parameters, inputs=None, outputs=None) -> Linearizer:
    from cosim.analysis import Linearizer
    from cosim.systems import build, resolve

    from . import overrides
    from .run import prepare

    system, _ = prepare(system_file, overrides.parse(parameters))
    return Linearizer(resolve(build(system)), inputs=inputs, outputs=outputs)


def road_parameters(resolved) -> dict | None:
    """The road generator's parameters (set or default) in a resolved system, or None without one."""
    for name, md in resolved.descriptions.items():
        variables = {v.name: v for v in md.modelVariables}
        if all(k in variables for k in ("iso.Gd_n0", "random.tracks", "wheelbase")):
            values = {k: _start(variables[k]) for k in ROAD_PARAMETERS if k in variables}
            values.update({k: v for k, v in resolved.system.components[name].parameters.items() if k in values})
            values["component"] = name
            return values
    return None


def _start(variable):
    if variable.start is None:
        return None
    if variable.type == "Real":
        return float(variable.start)
    if variable.type == "Integer":
        return int(variable.start)
    return variable.start


def road_spectrum(resolved, road_class=None, gd_n0=None, speed=None, waviness=None, coherence=None) -> RoadSpectrum:
    """The road of the command line over the system's road generator over ISO 8608 class C at 20 m/s."""
    from cosim.analysis.road_spectrum import RoadSpectrum, class_gd_n0

    p = road_parameters(resolved) or {}
    if gd_n0 is None and road_class is not None:
        gd_n0 = class_gd_n0(road_class)
    if gd_n0 is None:
        if p.get("profile") == "power_law":
            raise AnalysisInputError("the system's road is a power law: give --road-class or --gd-n0")
        cls = p.get("iso.class", 3)
        gd_n0 = p.get("iso.Gd_n0") if cls == 0 else class_gd_n0(int(cls))
    return RoadSpectrum(gd_n0, speed or p.get("speed", 20.0), waviness or p.get("iso.waviness", 2.0),
                        p.get("band.n_min", 0.011), p.get("band.n_max", 2.83),
                        coherence or p.get("random.tracks", "isotropic"), p.get("track_width", 1.5),
                        p.get("wheelbase", 2.7))


def watched_outputs(resolved, linear) -> list[str]:
    """What the system's evaluation component watches (the outputs feeding components that feed nothing),
    else every output of the linear system."""
    feeding = {rc.start.component for rc in resolved.connections}
    watched = [f"{rc.start.component}.{rc.start.name}" for rc in resolved.connections
               if rc.end.component not in feeding and rc.start.type == "Real"]
    watched = [w for w in dict.fromkeys(watched) if w in linear.outputs]
    if watched:
        return watched
    # every output that responds, less the channels' own heights and rates
    responds = [o for k, o in enumerate(linear.outputs)
                if np.any(linear.C[k]) or np.any(linear.D[k]) or np.any(linear.D_rate[k])]
    return [o for o in responds if not any(o == c or o.startswith(c + ".") for c in linear.inputs)]


def iso2631_weighting(name="k"):
    """|W(f)| of ISO 2631-1 W_k (vertical), W_d (horizontal) or W_e (rotational)."""
    from fmus import evaluation_filters as ef

    sections = {"k": ef.W_K, "d": ef.W_D, "e": ef.W_E}[name]
    return lambda f: ef.analog_magnitude(sections, f)


def frequency_grid(f_min, f_max, points):
    if not (0 < f_min < f_max) or points < 2:
        raise AnalysisInputError(f"frequency range {f_min}..{f_max} Hz with {points} points: need 0 < min < max")
    return np.geomspace(f_min, f_max, points)


def bode_curves(linearizer, input_name, output_name, f, vary=None, excitation="displacement", linearize=None):
    """(label -> complex H(f), units by name); one curve, or one per value of ``vary`` = (key, [values]).
    ``linearize(parameters)`` gives the linear system of a point (default: the tangent one)."""
    curves, units = {}, {}
    points = [(None, {})] if vary is None else [(v, {vary[0]: v}) for v in vary[1]]
    for value, params in points:
        lin = linearize(params) if linearize else linearizer.linearize(parameters=params)
        label = "" if value is None else f"{vary[0]} = {value:g}"
        curves[label] = lin.response(f, [input_name], [output_name], excitation)[:, 0, 0]
        units = lin.units
    return curves, units


def bode_plot(curves, f, path, title, ylabel, styles=None, phase=True):
    """Log-log magnitude (and phase) of each curve; ``styles`` label -> matplotlib kwargs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(2 if phase else 1, 1, figsize=(7.5, 6.5 if phase else 4.5), sharex=True, squeeze=False)
    for label, H in curves.items():
        kw = (styles or {}).get(label, {})
        axes[0, 0].loglog(f, np.abs(H), label=label or None, **kw)
        if phase:
            axes[1, 0].semilogx(f, np.degrees(np.unwrap(np.angle(H))), **kw)
    axes[0, 0].set_ylabel(ylabel)
    axes[0, 0].set_title(title)
    axes[0, 0].grid(True, which="both", alpha=0.3)
    if any(curves):
        axes[0, 0].legend(fontsize=8)
    if phase:
        axes[1, 0].set_ylabel("phase [deg]")
        axes[1, 0].grid(True, which="both", alpha=0.3)
    axes[-1, 0].set_xlabel("frequency [Hz]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def bode_frame(curves, f) -> pd.DataFrame:
    import pandas as pd

    data = {"frequency_Hz": f}
    for label, H in curves.items():
        tag = f" [{label}]" if label else ""
        data[f"magnitude{tag}"] = np.abs(H)
        data[f"phase_deg{tag}"] = np.degrees(np.unwrap(np.angle(H)))
    return pd.DataFrame(data)


def _vary(text):
    if text is None:
        return None
    key, sep, values = text.partition("=")
    try:
        numbers = [float(v) for v in values.split(",") if v.strip()]
    except ValueError:
        numbers = []
    if not sep or "." not in key or not numbers:
        raise AnalysisInputError(f"--vary '{text}' must be 'component.variable=v1,v2,...' with numbers")
    return key.strip(), numbers


def _json_number(x):
    return None if not math.isfinite(x) else x


class Equivalent:
    """The linear system a command works on: statistical linearization of the declared non-smooth
    elements on the road of the command line (or the system's), or the tangent one."""

    def __init__(self, lz, args, own_channels=False):
        """``own_channels``: ``lz`` has the channels the command asked for (bode), not the road's, so
        the elements are linearized on a linearizer with every road channel and their Jacobians are
        connected with ``lz``'s channels."""
        from cosim.analysis import Linearizer
        from cosim.analysis.statistical import StatisticalLinearizer

        self.lz, self.method = lz, getattr(args, "linearization", "statistical")
        self.road_lz = None
        if getattr(args, "road_class", None) is not None and getattr(args, "gd_n0", None) is not None:
            raise AnalysisInputError("give --road-class or --gd-n0, not both")
        if getattr(args, "at", None) is not None and self.method == "statistical":
            self.method = "tangent"  # about a state of a run: the slopes there, as asked
        self.has_road = road_parameters(lz.resolved) is not None
        self.road = road_spectrum(lz.resolved, args.road_class, args.gd_n0, args.speed, args.waviness,
                                  args.coherence)
        self.statistical = None
        if self.method == "statistical":
            if own_channels:
                self.road_lz = Linearizer(lz.resolved)
                lz.check_switches = False  # the road's linearizer tells the switches its elements do not cover
            self.statistical = StatisticalLinearizer(self.road_lz or lz, self.road)
        self.results = []

    def linearize(self, parameters=None, at=None):
        from cosim.analysis.spectral import WHEELS

        if self.statistical is None:
            return self.lz.linearize(at=at, parameters=parameters)
        channels = [c.name for c in self.statistical.linearizer.channels]
        if not any(c.rsplit(".", 1)[-1] in WHEELS for c in channels):
            raise AnalysisInputError(f"statistical linearization needs a road channel (...FL, FR, RL, RR) among the "
                                     f"inputs {', '.join(channels)}; or give --linearization tangent")
        result = self.statistical.linearize(parameters)
        self.results.append(result)
        if self.road_lz is None:
            return result.linear_system
        self.lz.linearize(parameters=parameters)  # the command's channels about the same point
        return self.lz.assemble(result.blocks, result.linear_system.operating_point)

    def close(self):
        if self.road_lz is not None:
            self.road_lz.free()

    def describe_road(self) -> str:
        r = self.road
        lo, hi = r.band_hz
        profile = (road_parameters(self.lz.resolved) or {}).get("profile")
        note = " (the system has no road generator)" if not self.has_road else \
            f" (the system's road is a {profile} profile: its generator's ISO 8608 settings)" \
            if profile not in (None, "iso8608") else ""
        return (f"ISO 8608 G_d(n0) = {r.gd_n0:.4g} m^3, w = {r.waviness:g}, {r.speed:g} m/s, "
                f"{lo:.3g}-{hi:.3g} Hz, tracks {r.coherence} (B = {r.track_width:g} m), rear delay {r.delay:.4g} s"
                + note)

    def report(self, label="") -> str:
        """The elements table of the last statistical linearization, or what the tangent one did."""
        if self.statistical is None:
            return "tangent linearization: every element at its slope at the operating point"
        result = self.results[-1]
        head = f"statistical linearization{label} on {self.describe_road()} ({result.iterations} iterations):"
        return head + "\n" + "\n".join("  " + line for line in result.table().splitlines())

    def elements_json(self) -> list:
        if self.statistical is None or not self.results:
            return []
        return [{k: (_json_number(v) if isinstance(v, float) else v) for k, v in e.as_dict().items()}
                for e in self.results[-1].elements if not e.linear]

    def as_json(self) -> dict:
        out = {"method": self.method}
        if self.statistical is not None:
            r = self.road
            out.update({"road": {"gd_n0_m3": r.gd_n0, "speed_m_s": r.speed, "waviness": r.waviness,
                                 "coherence": r.coherence, "from_system": self.has_road},
                        "iterations": self.results[-1].iterations if self.results else 0,
                        "elements": self.elements_json()})
        return out


# --------------------------------------------------------------------------- commands


def _linearize(args):
    with prepared(args.system, args.parameter, args.input, args.output_var) as lz:
        lin = lz.linearize(at=args.at)
    print(f"{args.system}: {len(lin.states)} states, {len(lin.inputs)} inputs, {len(lin.outputs)} outputs; "
          f"operating point: {lin.operating_point.source}")
    print("inputs: " + ", ".join(lin.inputs))
    for comp, method in lin.methods.items():
        print(f"  {comp}: {method}")
    for s in lin.switches_near:
        print(f"  switch near the operating point: {s}")
    if args.output:
        print(f"matrices A, B, C, D (and B_rate, D_rate) with names in {lin.save(args.output)}")
    return 0


def _modes(args):
    from cosim.analysis.modes import modes, table

    with prepared(args.system, args.parameter) as lz:
        eq = Equivalent(lz, args)
        lin = eq.linearize(at=args.at)
    found = modes(lin)
    if args.json:
        print(json.dumps({"modes": [{k: (_json_number(v) if isinstance(v, float) else v)
                                     for k, v in m.as_dict().items()} for m in found],
                          "linearization": eq.as_json()}, indent=2))
    else:
        print(f"{args.system}: {len(found)} modes ({lin.operating_point.source})")
        print(table(found))
        print(eq.report())
    return 0


def _bode(args):
    from cosim.analysis.linear_system import EXCITATIONS

    if args.excitation not in EXCITATIONS:
        raise AnalysisInputError(f"--excitation must be one of {', '.join(EXCITATIONS)}")
    vary = _vary(args.vary)
    f = frequency_grid(args.f_min, args.f_max, args.points)
    with prepared(args.system, args.parameter, [args.input], [args.output_var]) as lz:
        eq = Equivalent(lz, args, own_channels=True)
        reports = []

        def one(params):
            lin = eq.linearize(params)
            label = "" if not params else " at " + ", ".join(f"{k} = {v:g}" for k, v in params.items())
            reports.append(eq.report(label))
            return lin

        try:
            curves, units = bode_curves(lz, args.input, args.output_var, f, vary, args.excitation, one)
        finally:
            eq.close()
    unit_in = {"displacement": "", "velocity": "/s", "acceleration": "/s2"}[args.excitation]
    frame = bode_frame(curves, f)
    if args.csv:
        Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
        frame.to_csv(args.csv, index=False)
        print(f"data: {args.csv}")
    if args.plot:
        out_unit = units.get(args.output_var, "")
        in_unit = (units.get(args.input, "m") or "m") + unit_in
        bode_plot(curves, f, args.plot, f"{args.input} ({args.excitation}) to {args.output_var}",
                  f"|H| [{out_unit} per {in_unit}]")
        print(f"figure: {args.plot}")
    for label, H in curves.items():
        k = int(np.argmax(np.abs(H)))
        print(f"{label or args.output_var}: peak |H| = {abs(H[k]):.4g} at {f[k]:.3g} Hz")
    for text in dict.fromkeys(reports) if eq.statistical else reports[:1]:
        print(text)
    return 0


def _spectral(args):
    from cosim.analysis.spectral import spectral

    with prepared(args.system, args.parameter) as lz:
        eq = Equivalent(lz, args)
        lin = eq.linearize()
        road = eq.road
        outputs = args.output_var or watched_outputs(lz.resolved, lin)
    weights = {}
    if args.weighting != "none":
        w = iso2631_weighting(args.weighting)
        weights = {o: w for o in outputs if lin.units.get(o) == "m/s2"}
    res = spectral(lin, road, outputs, weights)
    values = dict(res.rms)
    values.update({f"{o} (W_{args.weighting})": v for o, v in res.weighted_rms.items()})
    if args.json:
        print(json.dumps({"rms": values, "linearization": eq.as_json()}, indent=2))
        return 0
    print(f"{args.system}: {eq.describe_road()}")
    width = max(len(k) for k in values)
    for key, value in values.items():
        unit = lin.units.get(key.split(" (")[0], "")
        print(f"  {key:<{width}}  RMS {value:.5g} {unit}")
    print(eq.report())
    return 0


def _one_line_warnings(fn):
    """A switch near the operating point is told on one line, without Python's warning decoration."""
    import functools
    import sys
    import warnings

    @functools.wraps(fn)
    def wrapped(args):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SwitchNearWarning)
            code = fn(args)
        for w in {str(w.message): w for w in caught if issubclass(w.category, SwitchNearWarning)}:
            print(f"cosim: warning: {w}", file=sys.stderr)
        return code

    return wrapped


def _road_options(sp):
    from cosim.analysis.road_spectrum import COHERENCES

    road = sp.add_mutually_exclusive_group()
    road.add_argument("--road-class", help="ISO 8608 class A..H (default: the system's road)")
    road.add_argument("--gd-n0", type=float, help="G_d(n0) [m^3] at n0 = 0.1 cycle/m")
    sp.add_argument("--speed", type=float, help="speed [m/s] (default: the system's road)")
    sp.add_argument("--waviness", type=float, help="waviness w (default: the system's road, else 2)")
    sp.add_argument("--coherence", choices=list(COHERENCES), help="left/right tracks (default: the system's road)")
    sp.add_argument("--linearization", default="statistical", choices=["statistical", "tangent"],
                    help="non-smooth elements (dampers, stops, lift-off, friction) at their equivalent slope "
                         "on the road (statistical, default) or at their slope at the operating point (tangent)")


def _linearize_options(lz):
    lz.add_argument("--at", type=float, help="linearize about the state at this time [s] of a run of the system")
    lz.add_argument("--input", action="extend", nargs="+", metavar="COMP.VAR",
                    help="input channels, several after one flag or the flag repeated (default: the road pairs "
                    "and the unconnected inputs)")
    lz.add_argument("--output-var", "--var", action="extend", nargs="+", dest="output_var", metavar="COMP.VAR",
                    help="outputs to keep, several after one flag or repeated (default: every Real output)")
    lz.add_argument("-o", "--output", help="matrices file (.npz)")


def _modes_options(md):
    md.add_argument("--at", type=float, help="linearize about the state at this time [s] of a run (tangent)")
    _road_options(md)
    md.add_argument("--json", action="store_true",
                    help="print {modes: [{frequency_hz, damping_ratio, undamped_hz, dominant}], linearization: "
                         "{method, road, iterations, elements}}")


def _bode_options(bd):
    from cosim.analysis.linear_system import EXCITATIONS

    bd.add_argument("--input", required=True, metavar="VAR", help="input channel, e.g. road.FL (a road height)")
    bd.add_argument("--output", required=True, dest="output_var", metavar="VAR", help="output, e.g. body.body.a")
    bd.add_argument("--excitation", default="displacement", choices=list(EXCITATIONS),
                    help="the input as road displacement, velocity or acceleration (default displacement)")
    bd.add_argument("--vary", metavar="COMP.VAR=V1,V2,...", help="one curve per value of this parameter")
    bd.add_argument("--f-min", type=float, default=0.5, help="lowest frequency [Hz] (default 0.5)")
    bd.add_argument("--f-max", type=float, default=30.0, help="highest frequency [Hz] (default 30)")
    bd.add_argument("--points", type=int, default=400, help="log-spaced frequencies (default 400)")
    bd.add_argument("-o", "--plot", metavar="FIG.png", help="log-log figure")
    bd.add_argument("--csv", help="magnitude and phase per frequency")
    _road_options(bd)


def _spectral_options(sc):
    _road_options(sc)
    sc.add_argument("--output", action="extend", nargs="+", dest="output_var", metavar="VAR",
                    help="outputs, several after one flag or the flag repeated (default: what the evaluation "
                    "component watches, else all)")
    sc.add_argument("--weighting", default="k", choices=["k", "d", "e", "none"],
                    help="ISO 2631-1 weighting of the m/s2 outputs (default k, vertical)")
    sc.add_argument("--json", action="store_true",
                    help="print {rms: {output: RMS}, linearization: {method, road, iterations, elements}}")


def register(sub):
    """Add the four commands to the `cosim` sub-command parser (orchestrator.cli.Parser's): their
    options, whose choices come from cosim.analysis, are added when the command is used."""

    def command(name, fn, help_text, options):
        def complete(sp):
            sp.add_argument("system", help="system file (.toml, .ssp or SSD folder)")
            sp.add_argument("-p", "--parameter", action="append", metavar="COMP.VAR=VALUE",
                            help="set a parameter (repeatable); COMP.model=NAME swaps a built-in model")
            options(sp)

        sp = sub.add_parser(name, help=help_text, description=help_text, epilog=f"example: {EXAMPLES[name]}",
                            allow_abbrev=False, options=complete)
        sp.set_defaults(fn=_one_line_warnings(fn))

    command("linearize", _linearize, "linearize a system about its static equilibrium (or --at T); print "
            "the sizes and the method per component, write A, B, C, D with names", _linearize_options)
    command("modes", _modes, "eigenfrequencies (damped, undamped), damping ratios and dominant states; "
            "non-smooth elements linearized statistically on the road", _modes_options)
    command("bode", _bode, "frequency response magnitude and phase from an input to an output, "
            "optionally a family over a parameter", _bode_options)
    command("spectral", _spectral, "RMS of outputs on an ISO 8608 random road from the frequency response "
            "(rear-axle delay and track coherence included); W_k-weighted RMS of accelerations", _spectral_options)
