"""A linearized system: x' = A x + B u + B_rate u', y = C x + D u + D_rate u', with names and its operating point.

The ``*_rate`` terms carry inputs whose time derivative enters too: a road channel feeds both
the height ``z`` and its rate ``dz = s z`` of a tire, so the transfer function from the road
height is exact, H(s) = C (sI - A)^-1 (B + s B_rate) + D + s D_rate."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import LinearizationError

EXCITATIONS = {"displacement": 0, "velocity": 1, "acceleration": 2}  # the input is z, s z or s^2 z


@dataclass
class OperatingPoint:
    time: float  # [s]
    states: dict  # "comp.state" -> value
    inputs: dict  # "comp.input" -> value
    outputs: dict  # "comp.output" -> value
    source: str  # "static equilibrium (flat road)", "time-domain run at t = ...", "given state"


@dataclass
class LinearSystem:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    B_rate: np.ndarray
    D_rate: np.ndarray
    states: list
    inputs: list  # channel names ("road.FL" for a height/rate pair, or "comp.input")
    outputs: list
    operating_point: OperatingPoint
    methods: dict  # component -> "directional derivatives" | "finite differences"
    units: dict = field(default_factory=dict)  # name -> unit of a state, input or output
    state_nominals: np.ndarray | None = None
    switches_near: list = field(default_factory=list)  # "comp: expression = value"

    # ------------------------------------------------------------------ names

    def input_index(self, name) -> int:
        if name not in self.inputs:
            raise LinearizationError(f"no input channel '{name}' (inputs: {', '.join(self.inputs)})")
        return self.inputs.index(name)

    def output_index(self, name) -> int:
        if name not in self.outputs:
            shown = ", ".join(self.outputs[:40]) + (" ..." if len(self.outputs) > 40 else "")
            raise LinearizationError(f"no output '{name}' (outputs: {shown})")
        return self.outputs.index(name)

    # --------------------------------------------------------------- response

    def response(self, frequencies, inputs=None, outputs=None, excitation="displacement") -> np.ndarray:
        """Complex H[f, output, input] [output unit per input unit, or per m/s, m/s2 of the input for
        ``excitation`` velocity / acceleration] at ``frequencies`` [Hz]."""
        if excitation not in EXCITATIONS:
            raise LinearizationError(f"excitation '{excitation}' is not one of {', '.join(EXCITATIONS)}")
        iu = [self.input_index(n) for n in (inputs or self.inputs)]
        iy = [self.output_index(n) for n in (outputs or self.outputs)]
        s = 2j * np.pi * np.atleast_1d(np.asarray(frequencies, dtype=float))
        B, B1 = self.B[:, iu], self.B_rate[:, iu]
        C, D, D1 = self.C[iy], self.D[np.ix_(iy, iu)], self.D_rate[np.ix_(iy, iu)]
        H = _resolvent_product(self.A, C, B, B1, s) + D[None] + s[:, None, None] * D1[None]
        return H / s[:, None, None] ** EXCITATIONS[excitation]

    # ------------------------------------------------------------------- file

    def save(self, path) -> Path:
        """The matrices with their names and the operating point, as numpy .npz."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        op = self.operating_point
        np.savez(path, A=self.A, B=self.B, C=self.C, D=self.D, B_rate=self.B_rate, D_rate=self.D_rate,
                 states=np.array(self.states, dtype=str), inputs=np.array(self.inputs, dtype=str),
                 outputs=np.array(self.outputs, dtype=str), time=op.time,
                 x0=np.array([op.states[n] for n in self.states]),
                 y0=np.array([op.outputs.get(n, op.inputs.get(n, op.states.get(n, np.nan))) for n in self.outputs]),
                 operating_point=op.source,
                 methods=np.array([f"{k}: {v}" for k, v in self.methods.items()], dtype=str))
        return path


def _resolvent_product(A, C, B, B1, s):
    """C (sI - A)^-1 (B + s B1) for every s: through the eigenvectors when they are well conditioned
    (a few multiplications per frequency), else one linear solve per frequency."""
    n = A.shape[0]
    if n == 0:
        return np.zeros((len(s), C.shape[0], B.shape[1]), dtype=complex)
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8:
        Vi = np.linalg.inv(V)
        CV, VB, VB1 = C @ V, Vi @ B, Vi @ B1
        R = 1.0 / (s[:, None] - lam[None, :])  # [f, mode]
        ny, nu = C.shape[0], B.shape[1]
        # H[f, i, j] = sum_k R[f, k] CV[i, k] VB[k, j]: one matrix product over the modes
        W = (CV.T[:, :, None] * VB[:, None, :]).reshape(n, ny * nu)
        W1 = (CV.T[:, :, None] * VB1[:, None, :]).reshape(n, ny * nu)
        # as (W^T R^T)^T: the long frequency axis last, which BLAS handles several times faster here
        H = (W.T @ R.T).T
        if np.any(W1):
            H = H + s[:, None] * (W1.T @ R.T).T
        return H.reshape(len(s), ny, nu)
    M = s[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, B[None] + s[:, None, None] * B1[None])
    return np.einsum("ik,fkj->fij", C, X)
