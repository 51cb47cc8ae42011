"""Frequency weightings of ISO 2631-1 (and the old VDI 2057 K value) as discrete filters.

Each weighting is a cascade of analog sections H(s) = (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)
(first order: b2 = 0, and the denominator s + a0).  Parameters of the ISO chains: ISO 2631-1:1997
Annex A / ISO 8041, as docs/physics.md lists them.

Discretization, at the step h the FMU is stepped with (coefficients are sympy expressions of
``model.step``, so they follow the communication step in use):

- poles are mapped exactly, z = exp(p h);
- the numerator is chosen so that |H(e^{jwh})| equals the analog |H(jw)| at w = 0, at the Nyquist
  frequency and at one match frequency per section (Vicanek, "Matched second order digital
  filters", 2016).  |B(e^{jw})|^2 = B0 phi0 + B1 phi1 + B2 phi2 with phi1 = sin^2(w h / 2),
  phi0 = 1 - phi1, phi2 = 4 phi0 phi1 is linear in (B0, B1, B2), so three matched magnitudes fix
  it, and B0 = (b0+b1+b2)^2, B1 = (b0-b1+b2)^2, B2 = -4 b0 b2 give the coefficients back.

Why not the bilinear transform: it compresses the frequency axis towards Nyquist; at a 1 ms
step the W_k magnitude at 80 Hz is then 0.12 dB off, at 5 ms 6 dB.  The matched sections stay
within 0.04 dB at 1 ms (see tests/test_evaluation_weighting.py for 2 and 5 ms).  Only the
magnitude is matched: the phase differs from the analog one, which RMS, running RMS and MTVV
do not see, while peak and VDV of broadband signals may differ by a little.

The filters run in transposed direct form II; the weighted value of step n is kept in a
discrete state, so outputs lag the input by one communication step (no effect on RMS values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

Q1 = 1 / math.sqrt(2)  # band-limiting Butterworth sections


@dataclass(frozen=True)
class Section:
    """One analog section; ``match`` is the frequency [Hz] where the digital magnitude is made exact."""

    num: tuple  # (b2, b1, b0)
    den: tuple  # (1, a1, a0) for second order, (0, 1, a0) for first order
    match: float

    def magnitude2(self, w):
        """|H(jw)|^2 (w in rad/s; numpy array or sympy expression)."""
        b2, b1, b0 = self.num
        a2, a1, a0 = self.den
        return ((b0 - b2 * w**2) ** 2 + (b1 * w) ** 2) / ((a0 - a2 * w**2) ** 2 + (a1 * w) ** 2)


def _w(f):
    return 2 * math.pi * f


def high_pass(f, q):
    w = _w(f)
    return Section((1.0, 0.0, 0.0), (1.0, w / q, w * w), f)


def low_pass(f, q, match=None):
    w = _w(f)
    return Section((0.0, 0.0, w * w), (1.0, w / q, w * w), match or f)


def acceleration_velocity(f3, f4, q4, match):
    """(1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2): gain 1 below f3, falling as 1/f above f4."""
    w3, w4 = _w(f3), _w(f4)
    return Section((0.0, w4 * w4 / w3, w4 * w4), (1.0, w4 / q4, w4 * w4), match)


def upward_step(f5, q5, f6, q6):
    """(s^2 + s w5/Q5 + w5^2) / (s^2 + s w6/Q6 + w6^2): gain (f5/f6)^2 at low, 1 at high frequency."""
    w5, w6 = _w(f5), _w(f6)
    return Section((1.0, w5 / q5, w5 * w5), (1.0, w6 / q6, w6 * w6), math.sqrt(f5 * f6))


def lead_lag(f_zero1, f_pole1, f_zero2, f_pole2, gain):
    """gain (1 + s/wz1)(1 + s/wz2) / ((1 + s/wp1)(1 + s/wp2)), real poles."""
    z1, p1, z2, p2 = map(_w, (f_zero1, f_pole1, f_zero2, f_pole2))
    k = gain * p1 * p2 / (z1 * z2)
    return Section((k, k * (z1 + z2), k * z1 * z2), (1.0, p1 + p2, p1 * p2), math.sqrt(f_pole1 * f_pole2))


def first_order_low_pass(f, gain):
    w = _w(f)
    return Section((0.0, 0.0, gain * w), (0.0, 1.0, w), f)


# The band-limiting sections are matched at 80 Hz (the top of the one-third-octave range the
# table covers) and the a-v transition at 60 Hz: there the residual error of each section is
# largest, and matching there halves the worst error of the cascade at 1 and 2 ms.
def iso_chain(f3, f4, q4, step=None):
    sections = [high_pass(0.4, Q1), low_pass(100.0, Q1, match=80.0), acceleration_velocity(f3, f4, q4, match=60.0)]
    if step:
        sections.append(upward_step(*step))
    return tuple(sections)


W_K = iso_chain(12.5, 12.5, 0.63, step=(2.37, 0.91, 3.35, 0.91))  # vertical, seat surface
W_D = iso_chain(2.0, 2.0, 0.63)  # horizontal
W_E = iso_chain(1.0, 1.0, 0.63)  # rotational (roll, pitch, yaw) on the seat surface

# VDI 2057 Blatt 1 (1987) K value for sinusoidal vibration of rms acceleration a at frequency f:
# vertical K = 5 a sqrt(f) (1-4 Hz), 10 a (4-8 Hz), 80 a / f (8-80 Hz); horizontal K = 28 a
# (1-2 Hz), 56 a / f (2-80 Hz).  The piecewise laws are not rational, so the filters below are
# least-squares (minimax) fits over the one-third-octave bands 1-80 Hz; they deviate from the
# laws by up to 1.2 dB at the corners of the laws (tests/test_evaluation_weighting.py).
K_VERTICAL = (lead_lag(0.587, 0.765, 0.864, 4.41, gain=3.02), first_order_low_pass(4.56, 1.0))
K_HORIZONTAL = (first_order_low_pass(1.73, 37.2),)


def vdi2057_k_law(f, vertical=True):
    """The K value per unit rms acceleration of a sine at f [Hz] (the piecewise laws above)."""
    f = np.asarray(f, dtype=float)
    if vertical:
        return np.where(f < 4, 5 * np.sqrt(f), np.where(f <= 8, 10.0, 80 / f))
    return np.where(f < 2, 28.0, 56 / f)


def analog_magnitude(sections, f):
    """|H(j 2 pi f)| of the analog cascade."""
    w = 2 * np.pi * np.asarray(f, dtype=float)
    return np.prod([np.sqrt(s.magnitude2(w)) for s in sections], axis=0)


# ------------------------------------------------------------------ discretization


def digital_coefficients(section: Section, h):
    """(b0, b1, b2, a1, a2) of the matched digital section for step h (sympy symbol or float)."""
    mod = sp if isinstance(h, sp.Expr) else np
    a2s, a1s, a0s = section.den
    if a2s == 0:  # first order: one real pole at -a0
        a1, a2 = -mod.exp(-a0s * h), 0.0
    else:
        disc = a1s * a1s - 4 * a0s
        if disc < 0:  # complex pair sigma +- j wd
            sigma, wd = -a1s / 2, math.sqrt(-disc) / 2
            a1, a2 = -2 * mod.exp(sigma * h) * mod.cos(wd * h), mod.exp(2 * sigma * h)
        else:
            p1, p2 = (-a1s + math.sqrt(disc)) / 2, (-a1s - math.sqrt(disc)) / 2
            a1, a2 = -(mod.exp(p1 * h) + mod.exp(p2 * h)), mod.exp((p1 + p2) * h)
    A0, A1, A2 = (1 + a1 + a2) ** 2, (1 - a1 + a2) ** 2, -4 * a2
    B0 = A0 * section.magnitude2(0.0)
    B1 = A1 * section.magnitude2(math.pi / h)
    if a2s == 0 and section.num[0] == 0:  # first order numerator: B2 = -4 b0 b2 = 0
        B2 = 0.0
    else:
        # the match frequency stays below 0.35 of the sampling rate, where phi2 is well away from 0
        fm = sp.Min(section.match, 0.35 / h, evaluate=False) if mod is sp else min(section.match, 0.35 / h)
        wm = 2 * math.pi * fm
        p1 = mod.sin(wm * h / 2) ** 2
        p0 = 1 - p1
        p2 = 4 * p0 * p1
        B2 = (section.magnitude2(wm) * (A0 * p0 + A1 * p1 + A2 * p2) - B0 * p0 - B1 * p1) / p2
    r0, r1 = mod.sqrt(B0), mod.sqrt(B1)
    W = (r0 + r1) / 2
    if section.num[1:] == (0.0, 0.0):
        # a pure high-pass (numerator s^2): W^2 + B2 is zero in exact arithmetic, and its
        # rounding (+-1e-16, in whatever order the generated C adds it up) would move one of
        # the two zeros at z = 1 by the square root of that, 1e-8, and low-frequency content
        # through the filter by 1e-4
        root = 0.0
    else:
        # Min and Max unevaluated: sympy cannot order these symbolic terms but tries for seconds
        root = mod.sqrt(sp.Max(0, W * W + B2, evaluate=False) if mod is sp else max(0.0, W * W + B2))
    b0 = (W + root) / 2
    return b0, (r0 - r1) / 2, W - b0, a1, a2


def digital_magnitude(sections, f, h):
    """|H(e^{j 2 pi f h})| of the discretized cascade (numpy, for tests and benchmarks)."""
    z1 = np.exp(-2j * np.pi * np.asarray(f, dtype=float) * h)
    out = np.ones_like(z1)
    for s in sections:
        b0, b1, b2, a1, a2 = digital_coefficients(s, float(h))
        out = out * (b0 + b1 * z1 + b2 * z1 * z1) / (1 + a1 * z1 + a2 * z1 * z1)
    return np.abs(out)


def weighting(model, name, sections, x, description):
    """Declare the filter states of ``sections`` applied to ``x``; return the weighted value y[n].

    y[n] depends on x[n] and the states at the start of the step, so it may only be used in
    update equations; ``name`` is the state that holds it for outputs (one step later)."""
    h = model.step
    y = x
    for k, section in enumerate(sections):
        b0, b1, b2, a1, a2 = digital_coefficients(section, h)
        s1 = model.discrete(f"{name}.filter{k}.s1", description=f"state 1 of section {k} of the {description}")
        s2 = model.discrete(f"{name}.filter{k}.s2", description=f"state 2 of section {k} of the {description}")
        u, y = y, b0 * y + s1
        model.update(s1, b1 * u - a1 * y + s2)
        model.update(s2, b2 * u - a2 * y)
    return y
