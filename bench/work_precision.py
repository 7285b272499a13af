#!/usr/bin/env python3
"""Work-precision of tros against the tools a user would pick instead:
SciPy solve_ivp (RK45, DOP853) on the same lumped-mass tether written in
NumPy, and MoorDyn v2 (fixed-step RK4 / RK2) on the tension-only tether.

    python3 bench/work_precision.py [--quick] [--tools tros,scipy,moordyn]
        [--problems falling-5kg,towing,falling-5kg-tension-only]
        [--repeat N] [--plot-only] [--no-validate]

Runnable from anywhere.  Installs its peers itself: a venv at
target/bench-venv (created if missing) with `pip install numpy scipy
matplotlib moordyn`, then re-runs itself inside it; builds tros with
`cargo build --release -p tros`.  Nothing of a peer's code is committed.

Error: max over fixed checkpoints (every 1 s for falling-5kg, 0.1 s for
towing, 0.5 s up to 4.5 s -- before the first slack near 4.7 s -- for the
tension-only spec) and over the payload (falling-5kg, tension-only) or every
point (towing: its named nodes, tug and cargo, weigh 7 and 8 t and hardly
feel the tether) of the Euclidean position error against a reference:
tros dop853 at rtol 1e-13, atol 1e-13 (atol 1e-14 drives its step count
up 4x into rounding noise), cross-checked against tros dop853 at rtol 1e-12
and SciPy DOP853 at rtol 1e-13, atol 1e-13 (bench/results/validation.json).
Energy drift: max |E(t) - E(0)| over the output samples (every 0.01 s;
0.005 s for towing) of the whole run, for every tool alike.
Cost: wall time of the integration alone (tros: summary.json's
wall_time_s, which includes its per-step energy audit and sampling but not
process start or writing files; SciPy: the solve_ivp call; MoorDyn: the Step
calls), median of --repeat runs (runs longer than 5 s are repeated only
once); RHS evaluations; steps (accepted); peak RSS of the process (os.wait4).

Writes bench/results/{tros,scipy,moordyn}.csv (columns below), plus
validation.json and moordyn-stability.csv, and plots every CSV in
bench/results/ (other tools' rust-*.csv too) as work-precision-<problem>.png.
"""
import argparse
import csv
import glob
import json
import os
import pathlib
import statistics
import subprocess
import sys
import shutil
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
RESULTS = BENCH / "results"
PEERS = BENCH / "peers"
VENV = ROOT / "target" / "bench-venv"
VPY = VENV / "bin" / "python"
TROS = ROOT / "target" / "release" / "tros"
MODELS = ROOT / "model-spec" / "models"
COLUMNS = ["problem", "tool", "method", "rtol", "atol", "step", "wall_s", "rhs_evals", "steps",
           "payload_error_m", "energy_drift_J", "peak_rss_kb"]

# a problem is a bundled spec, optionally cut short (--t-end): the tension-only
# tether to 4.6 s is its smooth part, before the first slack near 4.7 s
SPEC_OF = {"falling-5kg-tension-only-to-4.6s": ("falling-5kg-tension-only", 4.6)}


def spec_of(problem):
    return SPEC_OF.get(problem, (problem, None))


CHECKPOINTS = {
    "falling-5kg": [float(t) for t in range(1, 13)],
    "towing": [round(0.1 * k, 10) for k in range(1, 19)],
    "falling-5kg-tension-only": [0.5 * k for k in range(1, 10)],
    "falling-5kg-tension-only-to-4.6s": [0.5 * k for k in range(1, 10)],
}
# whose positions the error is taken over: the payload, or for towing (two
# heavy sliding ends that barely feel the tether) every point of the system
ERROR_NODES = {"falling-5kg": "named", "towing": "all", "falling-5kg-tension-only": "named",
               "falling-5kg-tension-only-to-4.6s": "named"}
REF = dict(method="dop853", rtol=1e-13, atol=1e-13)
PAPER = dict(rtol=1e-11, atol=1e-12)
TENSION_ONLY = ("falling-5kg-tension-only", "falling-5kg-tension-only-to-4.6s")
# tros's settings beyond the method: "<method>[-rms][-step-across]" (solver.error_norm = "rms",
# solver.kinks = "step-across")
SUFFIX_FLAGS = {"rms": ["--error-norm", "rms"], "step-across": ["--kinks", "step-across"]}


def tros_methods(problem):
    """The tros settings swept on a problem: the three methods, RKF45 with SciPy's RMS norm where
    SciPy is the peer, and stepping across the kinks where there are some."""
    ms = ["rkf45", "dopri5", "dop853"]
    if problem not in TENSION_ONLY:
        ms.append("rkf45-rms")
    elif problem == "falling-5kg-tension-only":
        ms += ["rkf45-step-across", "dopri5-step-across"]
    return ms


def tros_flags(label):
    method, _, rest = label.partition("-")
    flags = []
    for suffix, f in SUFFIX_FLAGS.items():
        if suffix in rest:
            flags += f
    return method, flags


ENV1 = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")


def ensure_venv():
    """Re-exec inside target/bench-venv, creating it first if needed."""
    if pathlib.Path(sys.prefix).resolve() == VENV.resolve():
        return
    if not VPY.exists():
        print(f"creating {VENV} ...", flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(VPY), "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
    have = subprocess.run([str(VPY), "-c", "import numpy, scipy, matplotlib, moordyn"],
                          stderr=subprocess.DEVNULL).returncode == 0
    if not have:
        subprocess.run([str(VPY), "-m", "pip", "install", "-q", "numpy", "scipy", "matplotlib", "moordyn"],
                       check=True)
    os.execv(str(VPY), [str(VPY), str(pathlib.Path(__file__).resolve())] + sys.argv[1:])


def build_tros(binary=None):
    """Build tros and run a private copy of the binary, so that a rebuild by
    someone else in the same working tree cannot swap it mid-run."""
    global TROS
    if binary:
        TROS = pathlib.Path(binary).resolve()
        return
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "tros"], cwd=ROOT, check=True)
    import hashlib
    src = ROOT / "target" / "release" / "tros"
    digest = hashlib.sha256(src.read_bytes()).hexdigest()[:12]
    dst = ROOT / "target" / "bench-tros" / f"tros-{digest}"
    if not dst.exists():
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)
    TROS = dst
    log(f"tros binary: {dst}")


def run_child(cmd, cwd=None):
    """Run a command; return (stdout, process wall s, peak RSS kB, returncode)."""
    with tempfile.TemporaryFile() as out:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.PIPE, cwd=cwd, env=ENV1)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        err = p.stderr.read().decode(errors="replace")
        p.stderr.close()
        out.seek(0)
        text = out.read().decode()
    if p.returncode != 0:
        sys.stderr.write(f"{' '.join(map(str, cmd))}\n{err}\n")
    return text, wall, ru.ru_maxrss, p.returncode


# ---------------------------------------------------------------- tros
def tros_run(problem, method, rtol, atol, checkpoints, keep=None):
    name, t_end = spec_of(problem)
    spec = MODELS / f"{name}.toml"
    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "out"
        base, flags = tros_flags(method)
        cmd = [str(TROS), "run", str(spec), "--method", base, "--rtol", repr(rtol), "--atol", repr(atol),
               "--out", str(out), "--quiet", "--no-plots"] + flags + (["--t-end", repr(t_end)] if t_end else [])
        _, pwall, rss, rc = run_child(cmd)
        if rc != 0 or not (out / "summary.json").exists():
            return dict(status=f"exit {rc}", wall_s=None, rss=rss)
        s = json.loads((out / "summary.json").read_text())
        named = {n["name"] for n in tomllib_load(spec).get("node", [])}
        pay = {}
        want = {round(c, 9): c for c in checkpoints}
        with open(out / "nodes.csv") as f:
            r = csv.reader(f)
            next(r)
            for row in r:
                t = round(float(row[0]), 9)
                if t in want and (row[1] in named or keep == "all"):
                    pay.setdefault(repr(want[t]), {})[row[1]] = [float(row[2]), float(row[3])]
        e0, drift = None, 0.0
        with open(out / "energy.csv") as f:
            r = csv.reader(f)
            next(r)
            for row in r:
                e = float(row[5])
                if e0 is None:
                    e0 = e
                drift = max(drift, abs(e - e0))
        i = s["integrator"]
        return dict(status=s["outcome"]["status"], wall_s=i["wall_time_s"], process_wall_s=pwall,
                    rhs_evals=i["rhs_evaluations"], steps=i["accepted_steps"], rejected=i["rejected_steps"],
                    events=i["events_located"], energy_drift_J=drift, energy0_J=e0,
                    audit_drift_J=s["energy_audit"]["max_abs_drift"], payload=pay, rss=rss)


def tomllib_load(path):
    import tomllib
    with open(path, "rb") as f:
        return tomllib.load(f)


# ---------------------------------------------------------------- peers
def peer_run(script, args):
    text, pwall, rss, rc = run_child([sys.executable, str(PEERS / script)] + [str(a) for a in args])
    if rc != 0 or not text.strip():
        return dict(status=f"exit {rc}", wall_s=None, rss=rss)
    d = json.loads(text.strip().splitlines()[-1])
    d["rss"] = rss
    d["process_wall_s"] = pwall
    return d


def scipy_run(problem, method, rtol, atol, checkpoints, all_nodes=False):
    name, t_end = spec_of(problem)
    args = ([MODELS / f"{name}.toml"] + (["--t-end", repr(t_end)] if t_end else []) + ["--method", method, "--rtol", repr(rtol), "--atol", repr(atol),
            "--checkpoints", ",".join(map(repr, checkpoints))])
    return peer_run("scipy_peer.py", args + (["--all-nodes"] if all_nodes else []))


def moordyn_run(problem, scheme, dt, checkpoints, blowup=None):
    name, t_end = spec_of(problem)
    args = [MODELS / f"{name}.toml", "--dt", repr(dt), "--scheme", scheme,
            "--checkpoints", ",".join(map(repr, checkpoints))]
    if blowup is not None:
        args += ["--blowup", repr(blowup)]
    if t_end is not None:
        args += ["--t-end", repr(t_end)]
    return peer_run("moordyn_peer.py", args)


# ---------------------------------------------------------------- helpers
def pos_error(payload, ref):
    """max over checkpoints and nodes of |x - x_ref|; None if any is missing."""
    err = 0.0
    for c, nodes in ref.items():
        got = payload.get(c)
        if got is None:
            return None
        for nm, x in nodes.items():
            if nm not in got:
                continue
            dx = got[nm][0] - x[0]
            dy = got[nm][1] - x[1]
            err = max(err, (dx * dx + dy * dy) ** 0.5)
    return err


def repeated(fn, repeat, slow=5.0):
    """Run fn() up to `repeat` times (once if it takes > slow s); return the
    last result with the median wall time and the number of runs."""
    walls, res = [], None
    for k in range(repeat):
        res = fn()
        if res.get("wall_s") is None or res.get("status") not in ("completed", None):
            break
        walls.append(res["wall_s"])
        if res["wall_s"] > slow:
            break
    if walls:
        res["wall_s"] = statistics.median(walls)
    res["runs"] = len(walls)
    return res


def row(problem, tool, method, rtol, atol, step, res, ref):
    done = res.get("status") == "completed"
    err = pos_error(res.get("payload", {}), ref) if done else None
    if not done:  # a diverged run: its planned counts would mislead
        res = dict(res, rhs_evals=None, steps=None)
    f = lambda v, fmt: "" if v is None else fmt.format(v)  # noqa: E731
    return dict(problem=problem, tool=tool, method=method, rtol=f(rtol, "{:g}"), atol=f(atol, "{:g}"),
                step=f(step, "{:g}"), wall_s=f(res.get("wall_s"), "{:.6g}"),
                rhs_evals=f(res.get("rhs_evals"), "{:d}"), steps=f(res.get("steps"), "{:d}"),
                payload_error_m=f(err, "{:.3e}"), energy_drift_J=f(res.get("energy_drift_J"), "{:.3e}"),
                peak_rss_kb=f(res.get("rss"), "{:d}"))


def write_csv(name, rows, problems=None):
    """Write rows; rows of problems not run this time are kept from the old file."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    if problems is not None and (RESULTS / name).exists():
        with open(RESULTS / name) as f:
            old = [r for r in csv.DictReader(f) if r["problem"] not in problems]
        rows = old + rows
    with open(RESULTS / name, "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {RESULTS / name} ({len(rows)} rows)", flush=True)


def log(*a):
    print(*a, flush=True)


# ---------------------------------------------------------------- plots
def plot_all():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = []
    own = {"tros.csv", "scipy.csv", "moordyn.csv"}
    for path in sorted(glob.glob(str(RESULTS / "*.csv"))):
        with open(path) as f:
            r = csv.DictReader(f)
            if not set(COLUMNS) <= set(r.fieldnames or []):
                continue  # not a work-precision table (build times, checkpoints, ...)
            src = os.path.basename(path)
            for x in r:
                if x["method"].endswith("-reference"):
                    continue
                x["source"] = "" if src in own else src
                rows.append(x)
    problems = sorted({r["problem"] for r in rows})
    colors = {"tros": "tab:blue", "scipy": "tab:orange", "moordyn": "tab:green"}
    spare = ["tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray"]
    markers = ["o", "s", "^", "D", "v", "P", "X", "*", "h", "<", ">"]
    floor = 1e-12
    for problem in problems:
        pr = [r for r in rows if r["problem"] == problem and r["payload_error_m"] and r["wall_s"]]
        if not pr:
            continue
        series = {}
        for r in pr:
            series.setdefault((r["source"], r["tool"], r["method"]), []).append(r)
        fig, axes = plt.subplots(1, 2, figsize=(13, 6.5), sharey=True)
        handles = []
        for si, ((src, tool, method), rs) in enumerate(sorted(series.items())):
            if rs[0]["rtol"]:
                rs.sort(key=lambda r: -float(r["rtol"]))
            else:
                rs.sort(key=lambda r: -float(r["step"] or 0))
            if src:
                key = src + tool
                if key not in colors:
                    colors[key] = spare[len([k for k in colors if k not in ("tros", "scipy", "moordyn")]) % len(spare)]
                color, ls, mfc = colors[key], ":", "none"
                label = f"{tool} {method} [{src}]"
            else:
                color, ls, mfc = colors.get(tool, "black"), "-" if tool == "tros" else "--", None
                label = f"{tool} {method}" + (" (fixed step)" if tool == "moordyn" else "")
            mk = markers[si % len(markers)]
            for ax, xcol in zip(axes, ("wall_s", "rhs_evals")):
                pts = [(float(r[xcol]), max(float(r["payload_error_m"]), floor), r) for r in rs if r[xcol]]
                if not pts:
                    continue
                h, = ax.loglog([p[0] for p in pts], [p[1] for p in pts], marker=mk, ms=5, color=color,
                               mfc=mfc, label=label, lw=1.2, ls=ls)
                if ax is axes[0]:
                    handles.append(h)
                for x, y, r in pts:
                    if r["rtol"] and r["atol"] and abs(float(r["rtol"]) / PAPER["rtol"] - 1) < 1e-6 \
                            and abs(float(r["atol"]) / PAPER["atol"] - 1) < 1e-6:
                        ax.loglog([x], [y], marker="o", ms=12, mfc="none", mec="black", mew=1.3)
        axes[0].set_xlabel("wall time of the integration (s), median")
        axes[1].set_xlabel("right-hand-side evaluations")
        who = "every point" if ERROR_NODES.get(problem) == "all" else "payload"
        axes[0].set_ylabel(f"max position error ({who}) at the checkpoints (m)")
        for ax in axes:
            ax.grid(True, which="both", alpha=0.3)
        fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8, frameon=False)
        fig.suptitle(f"{problem}: work-precision. Black ring: the paper's tolerances (atol 1e-12, rtol 1e-11); "
                     f"errors below {floor:g} m (the reference's resolution) drawn at {floor:g}", fontsize=10)
        fig.tight_layout(rect=(0, 0.04 + 0.025 * ((len(handles) + 2) // 3), 1, 1))
        out = RESULTS / f"work-precision-{problem}.png"
        fig.savefig(out, dpi=110)
        plt.close(fig)
        log(f"wrote {out}")


# ---------------------------------------------------------------- summary
def read_rows(name):
    p = RESULTS / name
    if not p.exists():
        return []
    with open(p) as f:
        return list(csv.DictReader(f))


def fnum(v):
    return float(v) if v not in ("", None) else None


def cheapest_within(rows, err):
    """The fastest completed row whose error is <= err."""
    ok = [r for r in rows if fnum(r["payload_error_m"]) is not None and fnum(r["payload_error_m"]) <= err]
    return min(ok, key=lambda r: fnum(r["wall_s"])) if ok else None


def machine():
    info = {}
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
    except OSError:
        pass
    info["cores"] = os.cpu_count()
    info["date"] = subprocess.run(["date"], capture_output=True, text=True).stdout.strip()
    import numpy, scipy  # noqa: E401
    from importlib.metadata import version
    info["python"] = sys.version.split()[0]
    info["numpy"], info["scipy"], info["moordyn"] = numpy.__version__, scipy.__version__, version("moordyn")
    info["tros_commit"] = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                         capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", str(ROOT), "diff", "--quiet", "HEAD", "--", "cli", "codegen", "runtime",
                            "model-spec", "generated", "Cargo.toml", "Cargo.lock"]).returncode != 0
    info["tros_built_from"] = "the working tree, with uncommitted changes" if dirty else "HEAD"
    info["tros_binary"] = TROS.name
    info["rustc"] = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    return info


def summarize():
    tros, sp, md = read_rows("tros.csv"), read_rows("scipy.csv"), read_rows("moordyn.csv")
    out = {"machine": machine()}

    def at(rows, problem, method, rtol, atol):
        for r in rows:
            if (r["problem"], r["method"]) == (problem, method) and r["rtol"] and \
                    abs(float(r["rtol"]) / rtol - 1) < 1e-9 and abs(float(r["atol"]) / atol - 1) < 1e-9:
                return r
        return None

    for problem in ("falling-5kg", "towing"):
        srk = at(sp, problem, "RK45", PAPER["rtol"], PAPER["atol"])
        if not srk:
            continue
        g = out.setdefault(problem, {})
        g["scipy_RK45_paper"] = srk
        for m in tros_methods(problem):
            t = at(tros, problem, m, PAPER["rtol"], PAPER["atol"])
            if t:
                g[f"tros_{m}_paper"] = dict(t, speedup_vs_scipy_RK45=fnum(srk["wall_s"]) / fnum(t["wall_s"]),
                                           error_le_scipy=fnum(t["payload_error_m"]) <= fnum(srk["payload_error_m"]))
        pr = [r for r in tros if r["problem"] == problem]
        for ms in ("RK45", "DOP853"):
            for r in [r for r in sp if (r["problem"], r["method"]) == (problem, ms)]:
                c = cheapest_within(pr, fnum(r["payload_error_m"]) or 0.0)
                g.setdefault(f"matched_{ms}", []).append(dict(
                    rtol=r["rtol"], scipy_wall_s=fnum(r["wall_s"]), scipy_error_m=fnum(r["payload_error_m"]),
                    tros=c and f"{c['method']} rtol {c['rtol']}", tros_wall_s=c and fnum(c["wall_s"]),
                    tros_error_m=c and fnum(c["payload_error_m"]),
                    speedup=c and fnum(r["wall_s"]) / fnum(c["wall_s"])))
    for problem in TENSION_ONLY:
        pr = [r for r in tros if r["problem"] == problem]
        if md and pr:
            g = out.setdefault(problem, {})
            for r in md:
                if r["problem"] != problem or not r["payload_error_m"]:
                    continue  # diverged runs have no error and are not matched
                e = fnum(r["payload_error_m"])
                c = cheapest_within(pr, e) if e is not None else None
                cd = None
                if fnum(r["energy_drift_J"]) is not None:
                    okd = [t for t in pr if fnum(t["energy_drift_J"]) <= fnum(r["energy_drift_J"])]
                    cd = min(okd, key=lambda t: fnum(t["wall_s"])) if okd else None
                g.setdefault("matched_moordyn", []).append(dict(
                    scheme=r["method"], step=r["step"], moordyn_wall_s=fnum(r["wall_s"]), moordyn_error_m=e,
                    moordyn_drift_J=fnum(r["energy_drift_J"]),
                    tros_same_error=c and f"{c['method']} rtol {c['rtol']}", tros_wall_s=c and fnum(c["wall_s"]),
                    speedup=c and fnum(r["wall_s"]) / fnum(c["wall_s"]),
                    tros_same_drift=cd and f"{cd['method']} rtol {cd['rtol']}",
                    tros_wall_same_drift_s=cd and fnum(cd["wall_s"]),
                    speedup_same_drift=cd and fnum(r["wall_s"]) / fnum(cd["wall_s"])))
    (RESULTS / "summary.json").write_text(json.dumps(out, indent=1))
    log(f"wrote {RESULTS / 'summary.json'}")
    return out


# ---------------------------------------------------------------- head to head
def head_to_head(rounds):
    """The comparisons behind the goals, re-measured interleaved (A, B, A, B,
    ...) so that both sides see the same load on a shared machine."""
    tros, md = read_rows("tros.csv"), read_rows("moordyn.csv")
    pairs = []
    for problem in ("falling-5kg", "towing"):
        rt, at = PAPER["rtol"], PAPER["atol"]
        sides = [("tros", m, (lambda m=m, p=problem, rt=rt, at=at:
                               tros_run(p, m, rt, at, CHECKPOINTS[p], keep=ERROR_NODES[p])))
                 for m in ("rkf45", "rkf45-rms", "dop853")]
        sides += [("scipy", m, (lambda m=m, p=problem, rt=rt, at=at:
                                scipy_run(p, m, rt, at, CHECKPOINTS[p], all_nodes=ERROR_NODES[p] == "all")))
                  for m in ("RK45", "DOP853")]
        pairs.append((problem, sides))
    for problem in TENSION_ONLY:
        prt = [r for r in tros if r["problem"] == problem]
        sides = []
        for r in md:
            if r["problem"] != problem or r["method"] != "RK4" or not r["payload_error_m"] \
                    or float(r["step"]) not in (0.001, 0.0005):
                continue
            c = cheapest_within(prt, float(r["payload_error_m"]))
            dt = float(r["step"])
            sides.append(("moordyn", f"RK4 dt {dt:g}",
                          lambda dt=dt, p=problem: moordyn_run(p, "RK4", dt, CHECKPOINTS[p], blowup=0.1)))
            picks = [c]
            if problem == "falling-5kg-tension-only" and r["energy_drift_J"]:
                # the whole run is also matched on its energy error
                okd = [t for t in prt if t["energy_drift_J"] and t["wall_s"]
                       and float(t["energy_drift_J"]) <= float(r["energy_drift_J"])]
                picks.append(min(okd, key=lambda t: float(t["wall_s"])) if okd else None)
            for c in picks:
                if not c:
                    continue
                m, rt, at = c["method"], float(c["rtol"]), float(c["atol"])
                label = f"{m} rtol {rt:g}"
                if any(x[:2] == ("tros", label) for x in sides):
                    continue
                sides.append(("tros", label,
                              lambda m=m, rt=rt, at=at, p=problem: tros_run(p, m, rt, at, CHECKPOINTS[p])))
        if sides:
            pairs.append((problem, sides))
    out = {}
    for problem, sides in pairs:
        walls = {(t, m): [] for t, m, _ in sides}
        last = {}
        for k in range(rounds):
            for t, m, fn in sides:
                res = fn()
                walls[(t, m)].append(res.get("wall_s"))
                last[(t, m)] = res
                log(f"  [{problem}] round {k + 1}: {t} {m}: {res.get('wall_s')} s")
        ref = refs_cache(problem)
        out[problem] = {f"{t} {m}": dict(walls_s=w, median_s=statistics.median(w),
                                          rhs_evals=last[(t, m)].get("rhs_evals"),
                                          steps=last[(t, m)].get("steps"),
                                          error_m=pos_error(last[(t, m)].get("payload", {}), ref),
                                          energy_drift_J=last[(t, m)].get("energy_drift_J"))
                        for (t, m), w in walls.items() if all(x is not None for x in w)}
    (RESULTS / "head-to-head.json").write_text(json.dumps(out, indent=1))
    log(f"wrote {RESULTS / 'head-to-head.json'}")
    for problem, d in out.items():
        log(f"{problem}:")
        for k, v in d.items():
            log(f"  {k:28s} median {v['median_s']:.4g} s  error {v['error_m']!s:>10}  RHS {v['rhs_evals']}")


_REFS = {}


def refs_cache(problem):
    """Reference positions (the checkpoints' error nodes) for a problem."""
    if problem not in _REFS:
        ref = tros_run(problem, REF["method"], REF["rtol"], REF["atol"], CHECKPOINTS[problem], keep="all")
        named = {n["name"] for n in tomllib_load(MODELS / f"{spec_of(problem)[0]}.toml").get("node", [])}
        if ERROR_NODES[problem] == "named":
            _REFS[problem] = {c: {nm: x for nm, x in nodes.items() if nm in named}
                              for c, nodes in ref["payload"].items()}
        else:
            _REFS[problem] = ref["payload"]
    return _REFS[problem]


# ---------------------------------------------------------------- main
def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer tolerances and steps, one repeat of SciPy, no cross-check")
    ap.add_argument("--tools", default="tros,scipy,moordyn")
    ap.add_argument("--problems", default="falling-5kg,towing,falling-5kg-tension-only,falling-5kg-tension-only-to-4.6s")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--tros", help="use this tros binary instead of building one")
    ap.add_argument("--plot-only", action="store_true")
    ap.add_argument("--validate-only", action="store_true", help="only the reference and its cross-checks")
    ap.add_argument("--head-to-head", type=int, metavar="ROUNDS", default=None,
                    help="only re-measure the goal comparisons, interleaved, ROUNDS times (uses the CSVs)")
    ap.add_argument("--no-validate", action="store_true", help="skip the SciPy DOP853 cross-check of the reference")
    a = ap.parse_args()
    ensure_venv()
    if a.plot_only:
        plot_all()
        summarize()
        return
    tools = a.tools.split(",")
    problems = a.problems.split(",")
    build_tros(a.tros)
    if a.head_to_head:
        head_to_head(a.head_to_head)
        return
    RESULTS.mkdir(parents=True, exist_ok=True)
    if a.quick:
        rtols = [1e-5, 1e-7, 1e-9, 1e-11]
        scipy_rtols = [1e-5, 1e-8, 1e-11]
        md_steps = [0.01 / k for k in (7, 10, 20, 50)]
        repeat = min(a.repeat, 3)
    else:
        rtols = [1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12]
        scipy_rtols = rtols
        md_steps = [0.01 / k for k in (6, 7, 8, 10, 14, 20, 30, 50, 100)]
        repeat = a.repeat
    tol = lambda r: (r, r / 10.0)  # noqa: E731  atol = rtol / 10 (1e-11 -> the paper's 1e-12)

    validation = {}
    vpath = RESULTS / "validation.json"
    if vpath.exists():
        validation = json.loads(vpath.read_text())
    refs = {}
    for problem in problems:
        cps = CHECKPOINTS[problem]
        log(f"[{problem}] reference: tros {REF}")
        ref = tros_run(problem, REF["method"], REF["rtol"], REF["atol"], cps, keep="all")
        if ref.get("status") != "completed":
            raise SystemExit(f"reference run failed: {ref}")
        named = {n["name"] for n in tomllib_load(MODELS / f"{spec_of(problem)[0]}.toml").get("node", [])}
        if ERROR_NODES[problem] == "named":
            refs[problem] = {c: {nm: x for nm, x in nodes.items() if nm in named}
                             for c, nodes in ref["payload"].items()}
        else:
            refs[problem] = ref["payload"]
        v = validation.setdefault(problem, {})
        v["reference"] = dict(REF, wall_s=ref["wall_s"], rhs_evals=ref["rhs_evals"], steps=ref["steps"],
                              energy_drift_J=ref["energy_drift_J"], energy0_J=ref["energy0_J"])
        loose = tros_run(problem, "dop853", 1e-12, 1e-13, cps, keep="all")
        v["tros_dop853_rtol1e-12_vs_reference_m"] = pos_error(loose["payload"], ref["payload"])
        log(f"  tros dop853 1e-12 vs reference (all nodes): {v['tros_dop853_rtol1e-12_vs_reference_m']:.3e} m")
        # (not on the whole tension-only run: SciPy needs ~8 min to step across its kinks at 1e-13)
        if (("scipy" in tools and not a.no_validate and not a.quick) or a.validate_only) \
                and problem != "falling-5kg-tension-only":
            log(f"  cross-check: SciPy DOP853 rtol {REF['rtol']:g} atol {REF['atol']:g} (all nodes)")
            sp = scipy_run(problem, "DOP853", REF["rtol"], REF["atol"], cps, all_nodes=True)
            v["scipy_dop853_rtol1e-13_vs_reference_m"] = pos_error(sp["payload"], ref["payload"])
            v["scipy_energy0_J"] = sp.get("energy0_J")
            v["scipy_dop853_wall_s"] = sp.get("wall_s")
            log(f"  SciPy DOP853 1e-13 vs tros reference (all nodes): "
                f"{v['scipy_dop853_rtol1e-13_vs_reference_m']:.3e} m; E(0) scipy {sp.get('energy0_J')!r} "
                f"tros {ref['energy0_J']!r}")
        vpath.write_text(json.dumps(validation, indent=1, sort_keys=True))
    if a.validate_only:
        return

    if "tros" in tools:
        rows = []
        for problem in problems:
            for method in tros_methods(problem):
                for r in rtols:
                    rt, at = tol(r)
                    res = repeated(lambda: tros_run(problem, method, rt, at, CHECKPOINTS[problem],
                                                    keep=ERROR_NODES[problem]), repeat)
                    rows.append(row(problem, "tros", method, rt, at, None, res, refs[problem]))
                    log(f"[{problem}] tros {method} rtol {rt:g}: {res.get('wall_s')} s, "
                        f"err {rows[-1]['payload_error_m']} m, drift {rows[-1]['energy_drift_J']} J")
        write_csv("tros.csv", rows, problems)

    if "scipy" in tools:
        rows = []
        for problem in problems:
            if problem in TENSION_ONLY:
                continue  # MoorDyn's problem; SciPy would integrate across the kinks blindly
            for method in ("RK45", "DOP853"):
                for r in scipy_rtols:
                    if method == "RK45" and r < PAPER["rtol"]:
                        continue  # RK45 below the paper's tolerance: minutes per point
                    rt, at = tol(r)
                    paper = (rt, at) == (PAPER["rtol"], PAPER["atol"])
                    res = repeated(lambda: scipy_run(problem, method, rt, at, CHECKPOINTS[problem],
                                                     all_nodes=ERROR_NODES[problem] == "all"),
                                   1 if a.quick else min(repeat, 3), slow=1e9 if paper else 5.0)
                    rows.append(row(problem, "scipy", method, rt, at, None, res, refs[problem]))
                    log(f"[{problem}] scipy {method} rtol {rt:g}: {res.get('wall_s')} s ({res.get('runs')} runs), "
                        f"{res.get('rhs_evals')} RHS, {res.get('steps')} steps, "
                        f"err {rows[-1]['payload_error_m']} m, drift {rows[-1]['energy_drift_J']} J")
        write_csv("scipy.csv", rows, problems)

    if "moordyn" in tools:
        rows = []
        for problem in [p for p in problems if p in TENSION_ONLY]:
            for scheme in ("RK4",) if a.quick else ("RK4", "RK2"):
                for dt in md_steps:
                    res = repeated(lambda: moordyn_run(problem, scheme, dt, CHECKPOINTS[problem], blowup=0.1),
                                   repeat)
                    rows.append(row(problem, "moordyn", scheme, None, None, dt, res, refs[problem]))
                    log(f"[{problem}] moordyn {scheme} dt {dt:.4g}: {res.get('wall_s')} s, {res.get('status')}, "
                        f"err {rows[-1]['payload_error_m']} m, drift {rows[-1]['energy_drift_J']} J")
        write_csv("moordyn.csv", rows, problems)
    if "moordyn" in tools and "falling-5kg-tension-only" in problems:
        problem = "falling-5kg-tension-only"
        # stability: the largest fixed step that runs the 12 s without blowing up
        srows = []
        grid = [1e-4, 2e-4, 5e-4, 1e-3, 1.2e-3, 1.4e-3, 1.5e-3, 1.55e-3, 1.6e-3, 1.65e-3, 1.7e-3, 1.8e-3, 2e-3, 2.5e-3]
        for scheme in ("RK4",) if a.quick else ("RK4", "RK2"):
            for dt in grid:
                res = moordyn_run(problem, scheme, dt, [], blowup=0.1)
                srows.append(dict(scheme=scheme, step=f"{dt:g}", status=res.get("status"),
                                  t_reached=res.get("t_reached"), energy_drift_J=f"{res.get('energy_drift_J', 0):.3e}",
                                  peak_kinetic_J=f"{res.get('peak_kinetic_J', 0):.6g}"))
                log(f"  stability {scheme} dt {dt:g}: {res.get('status')}, drift {res.get('energy_drift_J'):.3g} J")
        with open(RESULTS / "moordyn-stability.csv", "w", newline="") as f:
            w = csv.DictWriter(f, list(srows[0]))
            w.writeheader()
            w.writerows(srows)
    plot_all()
    summarize()
    if not a.quick and set(tools) >= {"tros", "scipy", "moordyn"}:
        log("head to head (interleaved, 3 rounds):")
        head_to_head(3)


if __name__ == "__main__":
    main()
