"""Test-local quarter-car rig: QuarterBody + QuarterCar + Tire on a road given as a function of time.

Two ways to drive the same three FMUs:
- ``me_rhs``: Model Exchange, the three FMUs evaluated as one ODE (no coupling error),
  integrated by scipy: tests the FMUs' equations.
- ``cs_jacobi``: Co-Simulation, fixed step, values exchanged in feedthrough order and
  first-order input derivatives passed on: tests doStep and the output derivatives.
(The real master algorithms live in cosim; this is the minimal loop the issue allows.)"""

from __future__ import annotations

from ctypes import POINTER, c_double

import numpy as np
from fmi_helpers import Instance
from scipy.integrate import solve_ivp


def analytic_body_acceleration(freq, amp, p):
    """Complex body-acceleration amplitude of the linear two-mass corner under road z = amp e^{jwt}."""
    from orchestrator.studies.quarter_car import two_mass_response

    return two_mass_response(freq, p)[0] * amp


class MERig:
    def __init__(self, paths, road, params=None):
        params = params or {}
        self.road = road  # t -> (z, dz)
        split = {"body": {}, "car": {}, "tire": {}}
        for key, value in params.items():
            comp, name = key.split(".", 1)
            split[comp][name] = value
        self.body = Instance(paths["QuarterBody"], "ME", "body", split["body"]).start()
        self.car = Instance(paths["QuarterCar"], "ME", "car", split["car"]).start()
        self.tire = Instance(paths["Tire"], "ME", "tire", split["tire"]).start()
        b, c, ti = self.body, self.car, self.tire
        self.vr_tire_in = [ti.vr[n] for n in ("hub.z", "hub.v", "road.z", "road.dz")]
        self.vr_car_in = [c.vr[n] for n in ("mount.z", "mount.v", "tire.F")]
        self.vr_tire_F = [ti.vr["tire.F"]]
        self.vr_mount_F = [c.vr["mount.F"]]
        self.vr_body_in = [b.vr["mount.F"]]
        self.vr_body_a = [b.vr["body.a"]]
        self._buf = {k: np.zeros(2) for k in ("xb", "xc", "db", "dc")}
        self._ptr = {k: v.ctypes.data_as(POINTER(c_double)) for k, v in self._buf.items()}

    def rhs(self, t, x, want_output=False):
        b, c, ti = self.body.fmu, self.car.fmu, self.tire.fmu
        for f in (b, c, ti):
            f.setTime(t)
        buf, ptr = self._buf, self._ptr
        buf["xb"][:] = x[0:2]
        buf["xc"][:] = x[2:4]
        b.setContinuousStates(ptr["xb"], 2)
        c.setContinuousStates(ptr["xc"], 2)
        zr, dzr = self.road(t)
        ti.setReal(self.vr_tire_in, [x[2], x[3], zr, dzr])
        F = ti.getReal(self.vr_tire_F)[0]
        c.setReal(self.vr_car_in, [x[0], x[1], F])
        mount_F = c.getReal(self.vr_mount_F)[0]
        b.setReal(self.vr_body_in, [mount_F])
        b.getDerivatives(ptr["db"], 2)
        c.getDerivatives(ptr["dc"], 2)
        dx = np.concatenate([buf["db"], buf["dc"]])
        if want_output:
            return dx, b.getReal(self.vr_body_a)[0]
        return dx

    def simulate(self, t_end, t_eval, rtol=1e-9, atol=1e-12):
        sol = solve_ivp(self.rhs, (0.0, t_end), np.zeros(4), method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
        assert sol.success, sol.message
        acc = np.array([self.rhs(t, x, True)[1] for t, x in zip(sol.t, sol.y.T)])
        return sol.t, sol.y, acc

    def free(self):
        for inst in (self.body, self.car, self.tire):
            inst.free()


def cs_jacobi(paths, road, t_end, h, params=None, solver=None, extrapolate=True):
    """Fixed-step Jacobi: exchange at every communication point in feedthrough order
    (states -> tire -> car -> body), pass first-order input derivatives, then step all.

    ``road(t)`` returns (z, dz, d2z).  Returns t, states [body z, v, hub z, v] and the
    body acceleration at every communication point."""
    params = dict(params or {})
    if solver is not None:
        for comp in ("body", "car"):
            params[f"{comp}.solver.method"] = solver
    split = {"body": {}, "car": {}, "tire": {}}
    for key, value in params.items():
        comp, name = key.split(".", 1)
        split[comp][name] = value
    body = Instance(paths["QuarterBody"], "CS", "body", split["body"], tolerance=1e-10).start()
    car = Instance(paths["QuarterCar"], "CS", "car", split["car"], tolerance=1e-10).start()
    tire = Instance(paths["Tire"], "CS", "tire", split["tire"]).start()

    def vr(inst, *names):
        return [inst.vr[k] for k in names]

    body_x, body_F, body_a = vr(body, "mount.z", "mount.v"), vr(body, "mount.F"), vr(body, "body.a")
    car_x, car_in, car_F = vr(car, "hub.z", "hub.v"), vr(car, "mount.z", "mount.v", "tire.F"), vr(car, "mount.F")
    tire_in, tire_F = vr(tire, "hub.z", "hub.v", "road.z", "road.dz"), vr(tire, "tire.F")

    def exchange(t):
        zb = body.fmu.getReal(body_x)
        zw = car.fmu.getReal(car_x)
        zr, dzr, ddzr = road(t)
        tire.fmu.setReal(tire_in, list(zw) + [zr, dzr])
        F = tire.fmu.getReal(tire_F)
        car.fmu.setReal(car_in, list(zb) + F)
        body.fmu.setReal(body_F, car.fmu.getReal(car_F))
        if extrapolate:
            dzb = body.fmu.getRealOutputDerivatives(body_x, [1, 1])
            dzw = car.fmu.getRealOutputDerivatives(car_x, [1, 1])
            tire.fmu.setRealInputDerivatives(tire_in, [1] * 4, list(dzw) + [dzr, ddzr])
            dF = tire.fmu.getRealOutputDerivatives(tire_F, [1])
            car.fmu.setRealInputDerivatives(car_in, [1] * 3, list(dzb) + list(dF))
            body.fmu.setRealInputDerivatives(body_F, [1], car.fmu.getRealOutputDerivatives(car_F, [1]))
        return list(zb) + list(zw), body.fmu.getReal(body_a)[0]

    n = int(round(t_end / h))
    ts = np.arange(n + 1) * h
    xs = np.zeros((n + 1, 4))
    acc = np.zeros(n + 1)
    xs[0], acc[0] = exchange(0.0)
    for k in range(n):
        for inst in (body, car, tire):
            inst.fmu.doStep(ts[k], h)
        xs[k + 1], acc[k + 1] = exchange(ts[k + 1])
    for inst in (body, car, tire):
        inst.free()
    return ts, xs, acc
