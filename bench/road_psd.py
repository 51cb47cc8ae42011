"""PSD of generated ISO 8608 roads per octave against the target, and the variance.

    python bench/road_psd.py [--classes C D] [--seeds 1 2 3]

Same measurement as tests/test_road.py: 8 km (one period of the road) at 20 m/s,
sampled every 125 mm, Welch with 2 km Hann segments (50 % overlap); band power in
each octave of [0.011, 2.83] cycle/m against the integral of G_d(n) = G_d(n0) (n/n0)^-2."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "tests"))
    import test_road as T

    from cosim import export
    from road_fmu.road import model

    ap = argparse.ArgumentParser()
    ap.add_argument("--classes", nargs="+", default=["C", "D"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[1, 2])
    args = ap.parse_args()
    path = export(model, ROOT / "build" / "fmus").path
    for cls in args.classes:
        gd = T.ISO_GD[cls] if cls in T.ISO_GD else {"E": 4096e-6, "F": 16384e-6, "G": 65536e-6, "H": 262144e-6}[cls]
        for seed in args.seeds:
            z = T.random_road(path, {"iso.class": "ABCDEFGH".index(cls) + 1, "random.seed": seed})
            print(f"\nclass {cls}, seed {seed}, G_d(n0) = {gd * 1e6:g}e-6 m^3")
            print("| octave [cycle/m] | left [dB] | right [dB] |")
            print("|---|---|---|")
            rows = [T.octave_table(z[:, k], T.DX, gd) for k in range(2)]
            for (a, b, el), (_, _, er) in zip(*rows):
                print(f"| {a:.4f} - {b:.4f} | {el:+.2f} | {er:+.2f} |")
            target = gd * T.N0**2 * (1 / T.N_MIN - 1 / T.N_MAX)
            for k, side in enumerate(("left", "right")):
                print(f"variance {side}: {z[:, k].var():.6e} m^2, target {target:.6e} m^2, "
                      f"error {100 * (z[:, k].var() / target - 1):+.4f} %")


if __name__ == "__main__":
    main()
