"""Shared helpers of the Evaluation FMU tests: drive an Evaluation FMU with signals of time."""

import numpy as np
from fmi_helpers import Instance


def drive(path, signals, t_end, h=1e-3, start_values=None, read=(), kind="CS"):
    """Step the FMU from 0 to t_end with inputs {name: f(t)} set at every t_n = n h; return {name: value}."""
    inst = Instance(path, kind, start_values=start_values).start()
    n = int(round(t_end / h))
    t = np.arange(n) * h  # t_n = n h, never accumulated
    values = {name: np.asarray(f(t), dtype=float) * np.ones(n) for name, f in signals.items()}
    vrs = [inst.vr[name] for name in values]
    columns = np.column_stack(list(values.values())) if values else np.zeros((n, 0))
    for k in range(n):
        inst.fmu.setReal(vrs, list(columns[k]))
        inst.fmu.doStep(t[k], h)
    out = {name: inst.get(name) for name in read}
    inst.free()
    return out
