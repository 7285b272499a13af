#!/usr/bin/env python3
"""SciPy `solve_ivp` on a tros spec, as a researcher would run it: the
vectorised NumPy right-hand side of tether_model.py, `solve_ivp(rhs, (0, T),
y0, method=M, rtol=R, atol=A, t_eval=output times)`.

Usage (one run, prints one JSON line):
    python scipy_peer.py SPEC --method RK45|DOP853 --rtol R --atol A
        [--t-end T] [--checkpoints 1,2,...] [--sample DT]

Timed: the solve_ivp call alone (not the imports, the model set-up or the
energy evaluation afterwards).  Counted: RHS evaluations (`sol.nfev`, which
includes the 3 extra evaluations DOP853 spends on each dense-output step) and
accepted steps (a subclass of the method that counts `_step_impl` calls;
`solve_ivp` does not report steps).  Note SciPy's error norm is the RMS over
components of err / (atol + rtol |y|), tros's is the max-norm: at equal
tolerances SciPy is looser, hence the work-precision diagram.
"""
import argparse
import json
import os
import sys
import time

import numpy as np
from scipy.integrate import DOP853, RK45, solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tether_model import TetherModel  # noqa: E402


def counting(base):
    class Counting(base):
        accepted = 0

        def _step_impl(self):
            ok, msg = super()._step_impl()
            if ok:
                type(self).accepted += 1
            return ok, msg

    Counting.__name__ = base.__name__
    return Counting


def run(spec, method, rtol, atol, t_end=None, checkpoints=(), sample=None, all_nodes=False):
    model = TetherModel(spec)
    t_end = model.t_end if t_end is None else t_end
    sample = model.interval if sample is None else sample
    nsamp = int(round(t_end / sample))
    t_eval = np.arange(nsamp + 1) * sample
    t_eval[-1] = t_end
    rhs, counter = model.make_rhs()
    cls = counting({"RK45": RK45, "DOP853": DOP853}[method])
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, t_end), model.y0, method=cls, rtol=rtol, atol=atol, t_eval=t_eval)
    wall = time.perf_counter() - t0
    e = np.array([model.energy(sol.y[:, i])[4] for i in range(sol.y.shape[1])])
    if not len(e):
        e = np.zeros(1)
    drift = float(np.max(np.abs(e - e[0])))
    pay = {}
    for c in checkpoints:
        i = int(round(c / sample))
        if i < sol.y.shape[1]:
            X = model.positions(sol.y[:model.ndof, i])
            names = model.names if all_nodes else model.named_nodes
            pay[repr(c)] = {nm: X[model.index[nm]].tolist() for nm in names}
    return dict(tool="scipy", method=method, rtol=rtol, atol=atol, wall_s=wall,
                status="completed" if sol.success else f"failed: {sol.message}",
                rhs_evals=int(sol.nfev), steps=int(cls.accepted), energy_drift_J=drift, energy0_J=float(e[0]),
                payload=pay, t_reached=float(sol.t[-1]) if len(sol.t) else 0.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("spec")
    ap.add_argument("--method", default="RK45", choices=["RK45", "DOP853"])
    ap.add_argument("--rtol", type=float, default=1e-11)
    ap.add_argument("--atol", type=float, default=1e-12)
    ap.add_argument("--t-end", type=float)
    ap.add_argument("--sample", type=float)
    ap.add_argument("--checkpoints", default="")
    ap.add_argument("--all-nodes", action="store_true", help="positions of every point, not only the named nodes")
    a = ap.parse_args()
    cps = [float(c) for c in a.checkpoints.split(",") if c]
    print(json.dumps(run(a.spec, a.method, a.rtol, a.atol, a.t_end, cps, a.sample, a.all_nodes)))


if __name__ == "__main__":
    main()
