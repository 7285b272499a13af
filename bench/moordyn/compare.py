#!/usr/bin/env python3
"""The same deployment in MoorDyn v2 (rescaled segments, driven from Python
with SetLineUnstretchedLength) and in tros (material nodes born at the exit).

Usage (see README.md in this folder for the venv):
    python bench/moordyn/compare.py [--tros PATH] [--cases crane,spin]
        [--segments 10,20,40] [--out bench/moordyn/results]

Cases (each a tros spec run by the tros binary, then the same model in MoorDyn):
* crane       model-spec/models/crane.toml: 500 kg lowered 18 m and hauled up
              14 m on a 1 kg/m rope from a sheave, uniform gravity, static start;
* spin        tests/specs/free-space-payout.toml: 10 kg end mass spinning about
              a hub in free space, a 1e-4 kg/m tether paid out at 1 m/s;

MoorDyn is given the same line: one line from a Fixed point (the sheave / hub)
to a Free point (the load / end mass) with its own mass, hydrodynamics off
(WtrDnsty 0, Cd = Ca = 0, no seabed), BA = 0 (tros has no internal damping),
RK4 at a fixed dtM. The deployed length s(t) is tros's own (deployment.csv,
cubic Hermite through its (s, u) samples): before every outer Step of H the
line gets SetLineUnstretchedLength(s(t)) and SetLineUnstretchedLengthVel of
the chord, so its length is piecewise linear in time and matches tros at
every H. MoorDyn then rescales all N segments to s/N (Line::setUnstretchedLength)
and recomputes every node's mass from them at every evaluation
(Line::getStateDeriv: m_i = A rho (l_left + l_right)/2): the line's nodes are
mesh points, its mass grows where the nodes are.

The start: MoorDyn's Init replaces a straight line by a catenary, so we call
Init_NoIC, rewrite the saved state (the line's interior nodes and the free
point) to tros's start, and load it back (as bench/peers/moordyn_peer.py).
The crane starts hanging statically: MoorDyn's interior nodes are put on the
exact discrete static shape of its own lumping. The spin cases start as tros's
"as-given": nodes straight, velocities linearly interpolated hub -> end mass.

Measured, both codes, at every output time: the deployed tether's lumped
linear momentum and kinetic energy (interior nodes plus the half segment
lumped on the far end: MoorDyn sum_i m_i v_i with m_i = mu s/N, the end node
mu s/(2N); tros sum_k mu l v_k + mu l/2 v_far), the tension at the exit/top,
the far end's motion; for the spin cases the angular momentum about the hub
(tether + end mass), which the exact problem conserves (material leaves the
hub with no angular momentum; the hub force passes through it).
"""
import argparse
import csv
import json
import os
import struct
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

CASES = {
    "crane": ROOT / "model-spec/models/crane.toml",
    "spin": ROOT / "tests/specs/free-space-payout.toml",
}

INPUT = """--------------------- MoorDyn Input File ------------------------------------
{name}: a deploying tros tether as one MoorDyn line, hydrodynamics off
----------------------- LINE TYPES ------------------------------------------
TypeName   Diam    Mass/m     EA         BA/-zeta    EI         Cd     Ca     CdAx    CaAx
(name)     (m)     (kg/m)     (N)        (N-s/-)     (N-m^2)    (-)    (-)    (-)     (-)
tether     0.01 {mpl!r} {ea!r} 0.0 0.0 0.0 0.0 0.0 0.0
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
RK4           tScheme
{g!r}         g
0.0           WtrDnsty
1000000.0     WtrDpth
0             TmaxIC
1             disableOutput
--------------------------- OUTPUTS -----------------------------------------
---------------------------- END ---------------------------------------------
"""


# ---------------------------------------------------------------- tros side
def run_tros(tros, spec, out):
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    subprocess.run([str(tros), "run", str(spec), "--out", str(out), "--no-plots", "--quiet"],
                   check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def read_csv(path):
    with open(path) as f:
        r = csv.DictReader(f)
        return r.fieldnames, list(r)


def tros_series(out, spec):
    """Per output time: s, u, exit tension, far end (x, y, vx, vy), tether
    momentum (x, y), kinetic energy, angular momentum about the exit anchor."""
    t = spec["tether"][0]
    dep = t["deployer"]
    mu, l = float(t["mass_per_length"]), float(dep["element_length"])
    far = t["to"]
    name = t["name"]
    _, drows = read_csv(out / "deployment.csv")
    cols = list(drows[0].keys())
    ts = np.array([float(r["t"]) for r in drows])
    key = lambda *c: next(k for k in cols if all(x in k for x in c))  # noqa: E731
    s = np.array([float(r[key("length")]) for r in drows])
    u = np.array([float(r[key("rate")]) for r in drows])
    ten = np.array([float(r[key("tension")]) for r in drows])
    _, nrows = read_csv(out / "nodes.csv")
    idx = {tt: i for i, tt in enumerate(ts)}
    K = len(ts)
    P = np.zeros((K, 2)); KE = np.zeros(K); H = np.zeros(K); Htot = np.zeros(K)
    end = np.zeros((K, 4))
    m_far = float(next(nd for nd in spec["node"] if nd["name"] == far)["mass"])
    for r in nrows:
        i = idx.get(float(r["t"]))
        if i is None:
            continue
        x, y, vx, vy = (float(r[c]) for c in ("x", "y", "vx", "vy"))
        if r["node"].startswith(name + "["):
            m = mu * l
        elif r["node"] == far:
            end[i] = (x, y, vx, vy)
            m = 0.5 * mu * l
            Htot[i] += m_far * (x * vy - y * vx)
        else:
            continue
        P[i] += m * np.array([vx, vy])
        KE[i] += 0.5 * m * (vx * vx + vy * vy)
        H[i] += m * (x * vy - y * vx)
    return dict(t=ts, s=s, u=u, tension=ten, P=P, KE=KE, H=H, Htot=Htot + H, end=end,
                nodes_max=max(int(float(r[key("node")])) for r in drows) if any("node" in c for c in cols) else None)


# ---------------------------------------------------------------- MoorDyn side
def state_blocks(raw):
    u = np.frombuffer(raw[9:], dtype="<u8")
    blocks, pos = [], 2
    for _ in range(int(u[1])):
        rows, cols = int(u[pos]), int(u[pos + 1])
        pos += 2
        blocks.append((rows, cols, pos))
        pos += rows * cols
    if pos != len(u):
        raise SystemExit("compare: unexpected MoorDyn state file layout")
    return blocks


def write_state(path, N, line_rows, point_row):
    """Overwrite the line's interior nodes (N-1 rows [x y z vx vy vz]) and
    the free point's row in a SaveState file (b'MoorDyn' + 2 bytes, u64 count,
    u64 instances, per instance u64 rows, u64 cols, doubles)."""
    raw = open(path, "rb").read()
    head, body = raw[:9], bytearray(raw[9:])
    done_line = done_point = False
    for rows, cols, pos in state_blocks(raw):
        if rows == N - 1 and cols == 6 and not done_line:
            for i in range(rows):
                struct.pack_into("<6d", body, 8 * (pos + 6 * i), *line_rows[i])
            done_line = True
        elif rows == 1 and cols == 6:
            # every point has a block (the fixed one too): the free point is
            # the one at the far end's position
            x = struct.unpack_from("<3d", body, 8 * pos)
            if abs(x[0] - point_row[0]) + abs(x[2] - point_row[2]) < 1e-9 * (1 + abs(point_row[0]) + abs(point_row[2])):
                struct.pack_into("<6d", body, 8 * pos, *point_row)
                done_point = True
    if not (done_line and done_point):
        raise SystemExit("compare: line or point block not found in the state file")
    open(path, "wb").write(head + bytes(body))


def hermite(ts, s, u):
    def f(t):
        k = min(max(int(np.searchsorted(ts, t, side="right")) - 1, 0), len(ts) - 2)
        h = ts[k + 1] - ts[k]
        x = (t - ts[k]) / h
        h00 = 2 * x**3 - 3 * x**2 + 1; h10 = x**3 - 2 * x**2 + x
        h01 = -2 * x**3 + 3 * x**2; h11 = x**3 - x**2
        return h00 * s[k] + h10 * h * u[k] + h01 * s[k + 1] + h11 * h * u[k + 1]
    return f


def _incref(obj):
    import ctypes
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


def run_moordyn(spec, tr, N, dt, H, workdir):
    """One MoorDyn run of the spec with N segments, dtM = dt, outer step H,
    its length driven by tros's s(t). tros (x, y) -> MoorDyn (x, 0, z = y)."""
    import moordyn
    t = spec["tether"][0]
    mu, ea = float(t["mass_per_length"]), float(t["axial_stiffness"])
    g = -float(spec.get("gravity", {}).get("uniform", [0.0, 0.0])[1])
    anchor = next(a for a in spec["anchor"] if a["name"] == t["from"])
    far = next(nd for nd in spec["node"] if nd["name"] == t["to"])
    M = float(far["mass"])
    ax, az = map(float, anchor["position"])
    s0 = float(tr["s"][0])
    bx, bz, bvx, bvz = tr["end"][0]
    d = dict(name=spec["model"]["name"], mpl=mu, ea=ea, ax=ax, az=az, bx=float(bx), bz=float(bz),
             bm=M, L0=s0, n=N, dt=dt, g=g)
    tmp = tempfile.TemporaryDirectory(dir=workdir)
    inp = os.path.join(tmp.name, "line.txt")
    with open(inp, "w") as f:
        f.write(INPUT.format(**d))
    # the start: tros's far end; interior nodes on MoorDyn's own static shape
    # (crane) or straight with interpolated velocities (as-given)
    A = np.array([ax, az]); B = np.array([bx, bz]); VB = np.array([bvx, bvz])
    rows = []
    if spec.get("initial", {}).get("state") == "static":
        ls = s0 / N
        # segment j (nodes j, j+1) carries everything below it
        Tj = [g * (M + mu * ls * (N - 1 - j) + 0.5 * mu * ls) for j in range(N)]
        stretched = np.array([ls * (1 + T / ea) for T in Tj])
        cum = np.cumsum(stretched)
        e = (B - A) / np.linalg.norm(B - A)
        scale = np.linalg.norm(B - A) / cum[-1]  # = 1 to rounding if tros's statics agree
        for i in range(1, N):
            p = A + e * cum[i - 1] * scale
            rows.append((p[0], 0.0, p[1], 0.0, 0.0, 0.0))
        static_mismatch = abs(scale - 1.0)
    else:
        for i in range(1, N):
            p = A + (B - A) * i / N
            v = VB * i / N
            rows.append((p[0], 0.0, p[1], v[0], 0.0, v[1]))
        static_mismatch = 0.0
    saved = os.dup(1)
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    try:
        sys_ = moordyn.Create(inp)
        moordyn.SetVerbosity(sys_, moordyn.LEVEL_ERR)
        if moordyn.Init_NoIC(sys_, [], []) != 0:
            raise SystemExit("compare: MoorDyn Init failed")
        st = os.path.join(tmp.name, "state.bin")
        moordyn.SaveState(sys_, st)
        write_state(st, N, rows, (float(bx), 0.0, float(bz), float(bvx), 0.0, float(bvz)))
        moordyn.LoadState(sys_, st)
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    line = moordyn.GetLine(sys_, 1)
    point = moordyn.GetPoint(sys_, 2)
    sfun = hermite(tr["t"], tr["s"], tr["u"])
    t_out = tr["t"]
    t_end = float(t_out[-1])
    nsteps = int(round(t_end / H))
    every = {int(round(tt / H)): i for i, tt in enumerate(t_out)}
    K = len(t_out)
    P = np.zeros((K, 2)); KE = np.zeros(K); Hl = np.zeros(K); Htot = np.zeros(K)
    end = np.zeros((K, 4)); ten = np.zeros(K); s_md = np.zeros(K)

    def sample(i):
        s = moordyn.GetLineUnstretchedLength(line)
        s_md[i] = s
        for j in range(1, N + 1):
            p = moordyn.GetLineNodePos(line, j)
            v = moordyn.GetLineNodeVel(line, j)
            m = mu * s / N * (0.5 if j == N else 1.0)
            x, y, vx, vy = p[0], p[2], v[0], v[2]
            P[i] += m * np.array([vx, vy])
            KE[i] += 0.5 * m * (vx * vx + vy * vy)
            Hl[i] += m * (x * vy - y * vx)
        p = moordyn.GetPointPos(point); v = moordyn.GetPointVel(point)
        end[i] = (p[0], p[2], v[0], v[2])
        Htot[i] = Hl[i] + M * (p[0] * v[2] - p[2] * v[0])
        ten[i] = float(np.linalg.norm(moordyn.GetLineNodeTen(line, 0)))

    # the loaded state reaches the line objects at the first step; sample 0
    # is the start we wrote
    first = True
    wall = 0.0
    tt = 0.0
    for k in range(0, nsteps):
        t1 = (k + 1) * H
        sa, sb = sfun(tt), sfun(t1)
        moordyn.SetLineUnstretchedLength(line, sa)
        moordyn.SetLineUnstretchedLengthVel(line, (sb - sa) / H)
        # cmoordyn's line_set_ulen / line_set_ulenv `return Py_None;` without
        # Py_INCREF: every call steals a reference to None, and CPython 3.11
        # aborts ("none_dealloc") after some thousands of calls. Give them back.
        _incref(None)
        _incref(None)
        c0 = time.perf_counter()
        moordyn.Step(sys_, [], [], tt, H)
        wall += time.perf_counter() - c0
        if first:
            first = False
        tt = t1
        if (k + 1) in every:
            sample(every[k + 1])
    # t = 0 from the written start
    s = s0
    for j in range(1, N + 1):
        if j < N:
            x, _, y, vx, _, vy = rows[j - 1]
        else:
            x, y, vx, vy = bx, bz, bvx, bvz
        m = mu * s / N * (0.5 if j == N else 1.0)
        P[0] += m * np.array([vx, vy]); KE[0] += 0.5 * m * (vx * vx + vy * vy)
        Hl[0] += m * (x * vy - y * vx)
    end[0] = (bx, bz, bvx, bvz)
    Htot[0] = Hl[0] + M * (bx * bvz - bz * bvx)
    ten[0] = np.nan
    s_md[0] = s0
    moordyn.Close(sys_)
    return dict(t=t_out, s=s_md, P=P, KE=KE, H=Hl, Htot=Htot, end=end, tension=ten, wall_s=wall,
                N=N, dt=dt, static_mismatch=static_mismatch)


# ---------------------------------------------------------------- report
def summarise(case, spec, tr, mds):
    t = spec["tether"][0]
    mu = float(t["mass_per_length"])
    out = dict(case=case, mu=mu)
    s, u = tr["s"], tr["u"]
    if case == "crane":
        # vertical: closed form for the deployed rope moving with the load
        P_cf = -mu * s * u               # downward payout -> negative y momentum
        KE_cf = 0.5 * mu * s * u * u
        moving = np.abs(u) > 0.5 * np.max(np.abs(u))
        def ratios(P, KE):
            return dict(P_over_closed_form_median=float(np.median(P[moving, 1] / P_cf[moving])),
                        KE_over_closed_form_median=float(np.median(KE[moving] / KE_cf[moving])))
        out["moving_samples"] = int(moving.sum())
        lower = (tr["t"] >= 4.0) & (tr["t"] <= 20.0)
        haul = (tr["t"] >= 29.0) & (tr["t"] <= 41.0)
        hold = (tr["t"] >= 22.5) & (tr["t"] <= 26.5)
        M = float(next(nd for nd in spec["node"] if nd["name"] == t["to"])["mass"])
        g = -float(spec["gravity"]["uniform"][1])
        def phases(P, KE, ten):
            d = {}
            for nm, sel in (("lowering_4_20s", lower), ("hauling_29_41s", haul)):
                d[nm] = dict(P_integral_over_closed_form=float(np.sum(P[sel, 1]) / np.sum(P_cf[sel])),
                             KE_integral_over_closed_form=float(np.sum(KE[sel]) / np.sum(KE_cf[sel])),
                             mean_top_tension_N=float(np.mean(ten[sel])))
            d["hold_22.5_26.5s_mean_KE_J"] = float(np.mean(KE[hold]))
            return d
        out["closed_form_mean_weight_below_N"] = {
            "lowering_4_20s": float(np.mean((M + mu * s[lower]) * g)),
            "hauling_29_41s": float(np.mean((M + mu * s[haul]) * g))}
        out["tros"] = ratios(tr["P"], tr["KE"])
        out["tros"]["phases"] = phases(tr["P"], tr["KE"], tr["tension"])
        out["tros"]["P_over_closed_form_range"] = [float(np.min(tr["P"][moving, 1] / P_cf[moving])),
                                                   float(np.max(tr["P"][moving, 1] / P_cf[moving]))]
        # peak values
        i = int(np.argmax(np.abs(u) * s))
        out["at_peak_mu_s_u"] = dict(t=float(tr["t"][i]), s=float(s[i]), u=float(u[i]),
                                     P_closed=float(P_cf[i]), KE_closed=float(KE_cf[i]),
                                     P_tros=float(tr["P"][i, 1]), KE_tros=float(tr["KE"][i]))
        for md in mds:
            r = ratios(md["P"], md["KE"])
            r["phases"] = phases(md["P"], md["KE"], md["tension"])
            r["KE_theory_rescaled_(2N^2+1)/(6N^2)"] = (2 * md["N"]**2 + 1) / (6 * md["N"]**2)
            r["P_md"] = float(md["P"][i, 1]); r["KE_md"] = float(md["KE"][i])
            ok = ~np.isnan(md["tension"])
            r["top_tension_minus_tros_exit_tension_max_abs_N"] = float(np.max(np.abs(md["tension"][ok] - tr["tension"][ok])))
            r["load_y_minus_tros_max_abs_m"] = float(np.max(np.abs(md["end"][:, 1] - tr["end"][:, 1])))
            r["load_vy_minus_tros_max_abs"] = float(np.max(np.abs(md["end"][:, 3] - tr["end"][:, 3])))
            r["wall_s"] = md["wall_s"]; r["dtM"] = md["dt"]
            r["static_start_mismatch"] = md["static_mismatch"]
            out[f"moordyn_N{md['N']}"] = r
    else:
        h0 = tr["Htot"][0]
        r0 = np.hypot(*tr["end"][0, :2])
        phid0 = (tr["end"][0, 0] * tr["end"][0, 3] - tr["end"][0, 1] * tr["end"][0, 2]) / r0**2
        def rates(end):
            r = np.hypot(end[:, 0], end[:, 1])
            phid = (end[:, 0] * end[:, 3] - end[:, 1] * end[:, 2]) / r**2
            return r, phid
        r, phid = rates(tr["end"])
        cf = phid0 * r0**2 / r**2
        out["tros"] = dict(H_total_rel_drift_max=float(np.max(np.abs(tr["Htot"] / h0 - 1))),
                           min_exit_tension_N=float(np.min(tr["tension"][1:])),
                           phidot_end_over_massless_closed_form=float(phid[-1] / cf[-1]),
                           H_tether_end=float(tr["H"][-1]), r_end=float(r[-1]))
        out["H0"] = float(h0)
        for md in mds:
            rm, phm = rates(md["end"])
            cfm = phid0 * r0**2 / rm**2
            out[f"moordyn_N{md['N']}"] = dict(
                H_total_over_H0_end=float(md["Htot"][-1] / h0),
                H_total_rel_drift_max=float(np.max(np.abs(md["Htot"] / h0 - 1))),
                phidot_end_over_massless_closed_form=float(phm[-1] / cfm[-1]),
                phidot_end_over_tros=float(phm[-1] / phid[-1]),
                H_gain=float(md["Htot"][-1] - md["Htot"][0]),
                # rescaled mesh, straight line turning with the end mass: new mass
                # mu u dt appears at every node with the node's angular momentum,
                # dH/dt = mu u (r^2 phi') (2N^2+1)/(6N^2)
                H_gain_predicted=float(mu * (s[-1] - s[0]) * (2 * md["N"]**2 + 1) / (6 * md["N"]**2)
                                       * phid0 * r0**2),
                first_slack_t=float(md["t"][1:][md["tension"][1:] <= 0.0][0]) if np.any(md["tension"][1:] <= 0.0) else None,
                H_tether_end=float(md["H"][-1]), r_end=float(rm[-1]),
                radial_momentum_tether_end=float((md["P"][-1] @ md["end"][-1, :2]) / rm[-1]),
                wall_s=md["wall_s"], dtM=md["dt"])
        out["tros"]["radial_momentum_tether_end"] = float((tr["P"][-1] @ tr["end"][-1, :2]) / r[-1])
        out["mu_s_u_end"] = float(mu * s[-1] * u[-1])
    return out


def plot(case, tr, mds, out):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    mu = None
    fig, axs = plt.subplots(2, 2, figsize=(11, 7), constrained_layout=True)
    t = tr["t"]
    if case == "crane":
        s, u = tr["s"], tr["u"]
        mu = tr["mu"]
        ax = axs[0, 0]
        ax.plot(t, mu * s * u, "k--", label="closed form μ s u")
        ax.plot(t, -tr["P"][:, 1], label="tros (material nodes)")
        for md in mds:
            ax.plot(t, -md["P"][:, 1], label=f"MoorDyn N={md['N']}")
        ax.set_ylabel("tether momentum, downward (kg m/s)"); ax.legend(fontsize=8)
        ax = axs[0, 1]
        ax.plot(t, 0.5 * mu * s * u * u, "k--", label="closed form ½ μ s u²")
        ax.plot(t, tr["KE"], label="tros")
        for md in mds:
            ax.plot(t, md["KE"], label=f"MoorDyn N={md['N']}")
        ax.set_ylabel("tether kinetic energy (J)"); ax.legend(fontsize=8)
        ax = axs[1, 0]
        ax.plot(t, tr["tension"], lw=0.6, label="tros exit tension")
        for md in mds:
            ax.plot(t, md["tension"], lw=0.6, label=f"MoorDyn N={md['N']} top segment")
        ax.set_ylabel("tension at the sheave (N)"); ax.set_xlabel("t (s)"); ax.legend(fontsize=8)
        ax = axs[1, 1]
        for md in mds:
            ax.plot(t, md["end"][:, 1] - tr["end"][:, 1], label=f"MoorDyn N={md['N']} − tros")
        ax.set_ylabel("load height difference (m)"); ax.set_xlabel("t (s)"); ax.legend(fontsize=8)
    else:
        h0 = tr["Htot"][0]
        ax = axs[0, 0]
        ax.plot(t, tr["Htot"] / h0 - 1, label="tros")
        for md in mds:
            ax.plot(t, md["Htot"] / h0 - 1, label=f"MoorDyn N={md['N']}")
        ax.set_ylabel("H about the hub / H(0) − 1"); ax.legend(fontsize=8)
        ax = axs[0, 1]
        def phid(end):
            r = np.hypot(end[:, 0], end[:, 1])
            return r, (end[:, 0] * end[:, 3] - end[:, 1] * end[:, 2]) / r**2
        r0, p0 = phid(tr["end"][:1])
        r, p = phid(tr["end"])
        ax.plot(t, p / (p0 * r0**2 / r**2) - 1, label="tros")
        for md in mds:
            rm, pm = phid(md["end"])
            ax.plot(t, pm / (p0 * r0**2 / rm**2) - 1, label=f"MoorDyn N={md['N']}")
        ax.set_ylabel("end mass φ̇ / (φ̇₀ r₀²/r²) − 1"); ax.legend(fontsize=8)
        ax = axs[1, 0]
        ax.plot(t, tr["H"], label="tros")
        for md in mds:
            ax.plot(t, md["H"], label=f"MoorDyn N={md['N']}")
        ax.set_ylabel("tether's own H about the hub (kg m²/s)"); ax.set_xlabel("t (s)"); ax.legend(fontsize=8)
        ax = axs[1, 1]
        ax.plot(t, tr["tension"], lw=0.6, label="tros exit tension")
        for md in mds:
            ax.plot(t, md["tension"], lw=0.6, label=f"MoorDyn N={md['N']}")
        ax.set_ylabel("tension at the hub (N)"); ax.set_xlabel("t (s)"); ax.legend(fontsize=8)
    fig.suptitle(f"{case}: tros material nodes vs MoorDyn rescaled segments")
    path = out / f"{case}.png"
    fig.savefig(path, dpi=110)
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tros", default=str(Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release/tros"))
    ap.add_argument("--cases", default="crane,spin")
    ap.add_argument("--segments", default="10,40")
    ap.add_argument("--out", default=str(HERE / "results"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    from importlib.metadata import version
    report = dict(moordyn=version("moordyn"), numpy=np.__version__, python=sys.version.split()[0],
                  cases={})
    for case in a.cases.split(","):
        spec_path = CASES[case]
        spec = tomllib.loads(spec_path.read_text())
        tdir = Path(tempfile.mkdtemp(prefix=f"tros-{case}-"))
        wall = run_tros(a.tros, spec_path, tdir)
        tr = tros_series(tdir, spec)
        tr["mu"] = float(spec["tether"][0]["mass_per_length"])
        mds = []
        for N in (int(x) for x in a.segments.split(",")):
            ea, mu = float(spec["tether"][0]["axial_stiffness"]), tr["mu"]
            # RK4 step: well inside the stability limit of the shortest segment
            lmin = float(np.min(tr["s"])) / N
            omega = 2.0 * np.sqrt(ea / (mu * lmin * lmin))
            lim = 1.0 / omega                # RK4 is stable to 2.8/ω
            k = np.floor(np.log10(lim))
            dt = max(c * 10.0**k for c in (1, 2, 5) if c * 10.0**k <= lim)
            dt = float(min(dt, 1e-3))
            H = float(tr["t"][1] - tr["t"][0])
            H = H / max(1, int(round(H / max(dt, 1e-3))))
            print(f"{case}: MoorDyn N={N} dtM={dt:g} s, outer H={H:g} s", file=sys.stderr)
            mds.append(run_moordyn(spec, tr, N, dt, H, None))
        rep = summarise(case, spec, tr, mds)
        rep["tros_wall_s"] = wall
        rep["spec"] = str(spec_path.relative_to(ROOT))
        report["cases"][case] = rep
        p = plot(case, tr, mds, out)
        print(json.dumps(rep, indent=1), file=sys.stderr)
        # the series, for the record
        with open(out / f"{case}.csv", "w", newline="") as f:
            w = csv.writer(f)
            hdr = ["t", "s", "u", "tros_Py", "tros_KE", "tros_H", "tros_Htot", "tros_tension",
                   "tros_end_x", "tros_end_y"]
            for md in mds:
                n = md["N"]
                hdr += [f"md{n}_Py", f"md{n}_KE", f"md{n}_H", f"md{n}_Htot", f"md{n}_tension",
                        f"md{n}_end_x", f"md{n}_end_y"]
            w.writerow(hdr)
            for i in range(len(tr["t"])):
                row = [tr["t"][i], tr["s"][i], tr["u"][i], tr["P"][i, 1], tr["KE"][i], tr["H"][i],
                       tr["Htot"][i], tr["tension"][i], tr["end"][i, 0], tr["end"][i, 1]]
                for md in mds:
                    row += [md["P"][i, 1], md["KE"][i], md["H"][i], md["Htot"][i], md["tension"][i],
                            md["end"][i, 0], md["end"][i, 1]]
                w.writerow([f"{x:.10g}" for x in row])
    with open(out / "summary.json", "w") as f:
        json.dump(report, f, indent=1)
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
