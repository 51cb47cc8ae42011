"""ISO 8608 road spectra and the left/right track coherence, as a vehicle at speed V sees them.

Displacement PSD over spatial frequency n [cycle/m], one-sided:
    G_d(n) = G_d(n0) (n / n0)^-w,  n0 = 0.1 cycle/m, on the band n_min..n_max,
classes A..H with the geometric-mean G_d(n0) = 16e-6 * 4^(k-1) m^3 (k = 1 for A).  At speed V a
wheel sees the temporal frequency f = V n with PSD G_d(f / V) / V [m^2/Hz].

Coherence of the two tracks a track width B apart: ``independent`` (0), ``identical`` (1) or
``isotropic``, the isotropic-surface coherence rho(n) = x K_1(x), x = 2 pi n B (real co-spectrum,
no quadrature part), the Road FMU's three models."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CosimError

N0 = 0.1  # [cycle/m]
CLASSES = "ABCDEFGH"
COHERENCES = ("independent", "identical", "isotropic")


def class_gd_n0(road_class) -> float:
    """G_d(n0) [m^3] of an ISO 8608 class given as a letter A..H or a number 1..8."""
    if isinstance(road_class, str) and road_class.strip().upper() in CLASSES and road_class.strip():
        k = CLASSES.index(road_class.strip().upper()) + 1
    elif isinstance(road_class, (int, np.integer)) and 1 <= road_class <= 8:
        k = int(road_class)
    else:
        raise CosimError(f"ISO 8608 road class '{road_class}' is not one of A..H (or 1..8)")
    return 16e-6 * 4.0 ** (k - 1)


@dataclass
class RoadSpectrum:
    gd_n0: float  # [m^3] displacement PSD at n0 = 0.1 cycle/m
    speed: float  # [m/s]
    waviness: float = 2.0
    n_min: float = 0.011  # [cycle/m]
    n_max: float = 2.83  # [cycle/m]
    coherence: str = "isotropic"
    track_width: float = 1.5  # [m]
    wheelbase: float = 2.7  # [m] the rear axle sees the front profile wheelbase / speed later

    def __post_init__(self):
        if not self.gd_n0 >= 0:
            raise CosimError(f"road G_d(n0) = {self.gd_n0} m^3 must be >= 0")
        if not self.speed > 0:
            raise CosimError(f"road speed = {self.speed} m/s must be positive")
        if not 0 < self.n_min < self.n_max:
            raise CosimError(f"road band n_min = {self.n_min}, n_max = {self.n_max} cycle/m: need 0 < n_min < n_max")
        if self.coherence not in COHERENCES:
            raise CosimError(f"track coherence '{self.coherence}' is not one of {', '.join(COHERENCES)}")

    @classmethod
    def iso_class(cls, road_class, speed, **options) -> "RoadSpectrum":
        return cls(class_gd_n0(road_class), speed, **options)

    @property
    def band_hz(self):
        return self.speed * self.n_min, self.speed * self.n_max

    @property
    def delay(self) -> float:
        """[s] front to rear axle."""
        return self.wheelbase / self.speed

    def spatial_psd(self, n):
        """G_d(n) [m^3], zero outside the band."""
        n = np.asarray(n, dtype=float)
        inside = (n >= self.n_min) & (n <= self.n_max)
        return np.where(inside, self.gd_n0 * (np.maximum(n, 1e-300) / N0) ** -self.waviness, 0.0)

    def psd(self, f):
        """Height PSD under one wheel [m^2/Hz] at temporal frequency f [Hz]."""
        return self.spatial_psd(np.asarray(f, dtype=float) / self.speed) / self.speed

    def track_coherence(self, f):
        """Real coherence of the left and right tracks at temporal frequency f [Hz]."""
        n = np.asarray(f, dtype=float) / self.speed
        if self.coherence == "identical":
            return np.ones_like(n)
        if self.coherence == "independent":
            return np.zeros_like(n)
        # imported here: the `cosim` command imports this module's names on every start
        from scipy.special import k1

        x = 2 * np.pi * n * self.track_width

        return np.minimum(1.0, x * k1(np.maximum(x, 1e-300)))

    def variance(self) -> float:
        """Height variance under one wheel [m^2]: the integral of G_d over the band."""
        w, a, b = self.waviness, self.n_min, self.n_max
        if abs(w - 1.0) < 1e-12:
            return self.gd_n0 * N0 * np.log(b / a)
        return self.gd_n0 * N0**w * (b ** (1 - w) - a ** (1 - w)) / (1 - w)
