#!/usr/bin/env python3
"""MoorDyn v2 (PyPI `moordyn`) on a tros spec: the tether as one line between
a fixed point (the anchor) and a free point mass (the payload).

Usage (one run, prints one JSON line):
    python moordyn_peer.py SPEC --dt DT [--scheme RK4] [--t-end T]
        [--checkpoints 1,2,...] [--sample 0.01] [--energy-every 1]

How the tros spec is mapped (and why the models are the same):

* plane: tros (x, y) with gravity (0, -g) -> MoorDyn (x, 0, z = y), gravity -z,
  option ``g`` = the spec's g (MoorDyn's default is 9.80665);
* hydrodynamics off: ``WtrDnsty 0`` (no buoyancy, no added mass, no drag,
  no Froude-Krylov: every fluid term is multiplied by rho_w), and Cd, Ca,
  CdAx, CaAx, the point's CdA and Ca all 0; the seabed far away
  (``WtrDpth 1e6``), so no node ever touches it;
* line: ``NumSegs`` = the tether's elements, ``UnstrLen`` = its rest length,
  ``EA`` = E * area (MoorDyn's EA is the axial stiffness in N, its tension is
  EA (L - l) / l per segment, zero when L <= l: tros's tension-only law),
  ``Mass/m`` = density * area, ``Diam`` = sqrt(4 area / pi) (only used for
  volumes, which are inert at rho_w = 0), ``BA`` = 0 (no internal damping:
  MoorDyn accepts 0 exactly), ``EI`` = 0;
* masses: MoorDyn gives each line node half the mass of its neighbouring
  segments (Line::getStateDeriv: m_i = A rho (l_left + l_right) / 2), and a
  free point adds its own ``Mass`` to the mass of the line end node attached
  to it (Point::doRHS), so the point is given the payload's own mass (5 kg)
  and ends up with 5 + m_e / 2 = 5.1125 kg, exactly tros's lumping;
* initial state: MoorDyn's Line::initialize replaces the straight start
  with a catenary.  We skip the IC generator (``Init_NoIC``, ``TmaxIC 0``),
  save the state (SaveState), overwrite the line's interior nodes with the
  straight line and zero velocities, and LoadState it back;
* integrator: fixed step ``dtM`` with ``tScheme`` (RK4 by default: 4
  evaluations per step).  The input reader needs the OPTIONS section to be
  followed by a line of dashes (``--- OUTPUTS ---``, ``--- END ---``).
"""
import argparse
import json
import math
import os
import struct
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from tether_model import TetherModel  # noqa: E402

INPUT = """--------------------- MoorDyn Input File ------------------------------------
{name}: a tros spec as one MoorDyn line, hydrodynamics off
----------------------- LINE TYPES ------------------------------------------
TypeName   Diam    Mass/m     EA         BA/-zeta    EI         Cd     Ca     CdAx    CaAx
(name)     (m)     (kg/m)     (N)        (N-s/-)     (N-m^2)    (-)    (-)    (-)     (-)
tether     {diam!r} {mpl!r} {ea!r} 0.0 0.0 0.0 0.0 0.0 0.0
---------------------- POINT PROPERTIES --------------------------------
ID    Type      X       Y       Z       Mass   Volume  CdA    Ca
(#)   (-)       (m)     (m)     (m)     (kg)   (m^3)   (m^2)  (-)
1     Fixed     {ax!r} 0.0 {az!r} 0.0 0.0 0.0 0.0
2     Free      {bx!r} 0.0 {bz!r} {bm!r} 0.0 0.0 0.0
---------------------- LINES ----------------------------------------
ID   LineType   AttachA  AttachB  UnstrLen  NumSegs  LineOutputs
(#)   (name)     (#)      (#)       (m)       (-)     (-)
1     tether     1        2         {L0!r} {n}      -
---------------------- OPTIONS -----------------------------------------
0             writeLog
{dt!r}        dtM
{scheme}      tScheme
{g!r}         g
0.0           WtrDnsty
1000000.0     WtrDpth
0             TmaxIC
1             disableOutput
--------------------------- OUTPUTS -----------------------------------------
---------------------------- END ---------------------------------------------
"""

EVALS_PER_STEP = {"euler": 1, "heun": 2, "rk2": 2, "rk4": 4, "ab2": 1, "ab3": 1, "ab4": 1}


def mapped_spec(model):
    """Check the spec is the case MoorDyn can represent and read its numbers."""
    spec = model.spec
    t = spec["tether"][0]
    if model.dim != 2 or len(spec.get("anchor", [])) != 1 or len(spec.get("node", [])) != 1:
        raise SystemExit("moordyn_peer: needs a 2-D spec with one anchor and one free node")
    if spec.get("force") or spec.get("initial", {}).get("state", "as-given") != "as-given":
        raise SystemExit("moordyn_peer: no [[force]], initial state as given")
    g = model.g
    if g[0] != 0.0 or g[1] >= 0.0:
        raise SystemExit("moordyn_peer: gravity must be (0, -g)")
    area = float(t["area"])
    return dict(
        name=model.name, diam=math.sqrt(4.0 * area / math.pi),
        mpl=float(t["density"]) * area if "density" in t else float(t["mass_per_length"]),
        ea=model.ea, L0=model.l * model.n_el, n=model.n_el, g=float(-g[1]),
        ax=float(model.positions(model.q0)[0][0]), az=float(model.positions(model.q0)[0][1]),
        bx=float(model.positions(model.q0)[-1][0]), bz=float(model.positions(model.q0)[-1][1]),
        bm=float(spec["node"][0].get("mass", 0.0)),
    )


def read_line_state(path, n):
    """The (n-1, 6) interior-node block [x y z vx vy vz] of a SaveState file."""
    raw = open(path, "rb").read()
    u = np.frombuffer(raw[9:], dtype="<u8")
    d = np.frombuffer(raw[9:], dtype="<f8")
    pos = 2
    for _ in range(int(u[1])):
        rows, cols = int(u[pos]), int(u[pos + 1])
        pos += 2
        if rows == n - 1 and cols == 6:
            return d[pos:pos + rows * cols].reshape(rows, cols)
        pos += rows * cols
    raise SystemExit("moordyn_peer: no line block in the state file")


def straighten_state(path, model):
    """Rewrite the line's interior nodes of a SaveState file to tros's
    straight start (at rest).  File: b'MoorDyn' + 2 version bytes, u64 count,
    u64 number of instances, then per instance u64 rows, u64 cols, rows*cols
    doubles (bodies, rods, points, lines)."""
    raw = open(path, "rb").read()
    head, body = raw[:9], bytearray(raw[9:])
    u = np.frombuffer(bytes(body), dtype="<u8")
    ninst = int(u[1])
    pos = 2
    X = model.positions(model.q0)
    n = model.n_el
    done = False
    for _ in range(ninst):
        rows, cols = int(u[pos]), int(u[pos + 1])
        pos += 2
        if rows == n - 1 and cols == 6 and not done:
            for i in range(rows):
                x, y = X[i + 1]
                struct.pack_into("<6d", body, 8 * (pos + 6 * i), x, 0.0, y, 0.0, 0.0, 0.0)
            done = True
        pos += rows * cols
    if not done or pos != len(u):
        raise SystemExit("moordyn_peer: unexpected state file layout")
    open(path, "wb").write(head + bytes(body))


def run(spec, dt, scheme="RK4", t_end=None, checkpoints=(), sample=None, workdir=None,
        blowup=None):
    import moordyn
    model = TetherModel(spec)
    m = mapped_spec(model)
    t_end = model.t_end if t_end is None else t_end
    sample = model.interval if sample is None else sample
    tmp = tempfile.TemporaryDirectory(dir=workdir)
    inp = os.path.join(tmp.name, "line.txt")
    with open(inp, "w") as f:
        f.write(INPUT.format(dt=dt, scheme=scheme, **m))
    # MoorDyn prints its banner on stdout: keep our stdout for the JSON
    saved = os.dup(1)
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    try:
        sys_ = moordyn.Create(inp)
        moordyn.SetVerbosity(sys_, moordyn.LEVEL_ERR)
        if moordyn.Init_NoIC(sys_, [], []) != 0:
            raise SystemExit("moordyn_peer: Init failed")
        st = os.path.join(tmp.name, "state.bin")
        moordyn.SaveState(sys_, st)
        straighten_state(st, model)
        moordyn.LoadState(sys_, st)
        # the line objects take the loaded state at the next step; check the
        # integrator's state itself
        moordyn.SaveState(sys_, st + "2")
        blk = read_line_state(st + "2", model.n_el)
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    line = moordyn.GetLine(sys_, 1)
    point = moordyn.GetPoint(sys_, 2)
    n = model.n_el

    def state():
        P = np.array([moordyn.GetLineNodePos(line, i) for i in range(n + 1)])
        V = np.array([moordyn.GetLineNodeVel(line, i) for i in range(n + 1)])
        q = P[1:, [0, 2]].ravel()
        v = V[1:, [0, 2]].ravel()
        return np.concatenate([q, v])

    y0 = model.y0
    start_err = float(np.max(np.abs(np.concatenate([blk[:, [0, 2]].ravel(), blk[:, [3, 5]].ravel()])
                                    - np.concatenate([model.y0[:model.ndof - 2], model.y0[model.ndof:-2]]))))
    e0 = model.energy(y0)[4]
    # energy scale of the problem: the whole mass falling the tether's length
    scale = float(np.sum(model.mass) * np.linalg.norm(model.g) * model.l * model.n_el)
    peak_ke = 0.0
    # Advance one output interval per Step call when dt divides it (MoorDyn
    # then takes exactly sample/dt internal steps), else one dt per call.
    per = sample / dt
    chunked = abs(per - round(per)) < 1e-9 * per
    H = sample if chunked else dt
    ncalls = int(round(t_end / H))
    check_every = 1 if chunked else max(1, int(round(sample / dt)))
    cp = {int(round(c / H)): c for c in checkpoints} if chunked else {}
    pay = {}
    drift = 0.0
    wall = 0.0
    t = 0.0
    status = "completed"
    for k in range(1, ncalls + 1):
        t_target = k * H
        t0 = time.perf_counter()
        try:
            moordyn.Step(sys_, [], [], t, t_target - t)
        except Exception as e:  # NaN detected inside MoorDyn
            wall += time.perf_counter() - t0
            status = f"diverged at t = {t:.4f} s: {e}"
            break
        wall += time.perf_counter() - t0
        t = t_target
        if k % check_every and k not in cp and k != ncalls:
            continue
        y = state()
        if not np.all(np.isfinite(y)):
            status = f"diverged at t = {t:.4f} s: NaN"
            break
        en = model.energy(y)
        drift = max(drift, abs(en[4] - e0))
        peak_ke = max(peak_ke, en[0])
        if blowup is not None and drift > blowup * scale:
            status = f"diverged at t = {t:.4f} s: energy drift {drift:.3g} J"
            break
        if k in cp:
            p = moordyn.GetPointPos(point)
            pay[repr(cp[k])] = {model.named_nodes[0]: [p[0], p[2]]}
    moordyn.Close(sys_)
    steps = int(round(t_end / dt))
    return dict(tool="moordyn", method=scheme, step=dt, wall_s=wall, status=status,
                steps=steps, rhs_evals=steps * EVALS_PER_STEP.get(scheme.lower(), 0) or None,
                energy_drift_J=drift, peak_kinetic_J=peak_ke, start_state_error=start_err,
                payload=pay, t_reached=t)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("spec")
    ap.add_argument("--dt", type=float, required=True)
    ap.add_argument("--scheme", default="RK4")
    ap.add_argument("--t-end", type=float)
    ap.add_argument("--sample", type=float)
    ap.add_argument("--checkpoints", default="")
    ap.add_argument("--blowup", type=float, default=None,
                    help="stop (diverged) when the energy drift exceeds this fraction of m_total g L")
    a = ap.parse_args()
    cps = [float(c) for c in a.checkpoints.split(",") if c]
    print(json.dumps(run(a.spec, a.dt, a.scheme, a.t_end, cps, a.sample, blowup=a.blowup)))


if __name__ == "__main__":
    main()
