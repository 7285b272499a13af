#!/usr/bin/env python3
"""The bundled specs at their own settings: wall time, steps, RHS evaluations,
ns per RHS evaluation per element (whole run, integrator included), energy drift.
Usage: python3 bench/paper_runs.py [--repeat N]   (run from anywhere)
Each spec runs N times (default 5); the median wall time is reported."""
import json, pathlib, statistics, subprocess, sys, tempfile

root = pathlib.Path(__file__).resolve().parent.parent
repeat = int(sys.argv[sys.argv.index("--repeat") + 1]) if "--repeat" in sys.argv else 5
subprocess.run(["cargo", "build", "--release", "-q", "-p", "tros"], cwd=root, check=True)
tros = root / "target" / "release" / "tros"
print(f"| model | elements | accepted | rejected | RHS evaluations | wall (median of {repeat}) | ns / RHS / element | max energy drift (J) | relative to peak kinetic |")
print("|---|---|---|---|---|---|---|---|---|")
for spec in sorted((root / "model-spec" / "models").glob("*.toml")):
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            out = pathlib.Path(tmp) / "out"
            subprocess.run([str(tros), "run", str(spec), "--out", str(out), "--quiet", "--no-plots"],
                           check=True, stdout=subprocess.DEVNULL)
            s = json.loads((out / "summary.json").read_text())
            walls.append(s["integrator"]["wall_time_s"])
    i, a = s["integrator"], s["energy_audit"]
    wall = statistics.median(walls)
    ns = wall / i["rhs_evaluations"] / s["n_elements"] * 1e9
    print(f"| {s['model']} | {s['n_elements']} | {i['accepted_steps']:,} | {i['rejected_steps']:,} | "
          f"{i['rhs_evaluations']:,} | {wall:.3f} s | {ns:.1f} | {a['max_abs_drift']:.2e} | {a['relative_to_peak_kinetic']:.1e} |")
