#!/usr/bin/env python3
"""The quality table of docs/QUALITY.md: every motion class of the trajectory
suite (several seeds each) and the paper's trajectory, with every variant of
the paper's ladder, the ideal-sensing floor (gaze_sim --sensing ideal) and
the tuned-filter reference: the full controller with its estimator replaced
by the paper's single Kalman filter at a fixed sigma_Q (gaze_sim
--fixed-sigma-q), the best of TUNED_SIGMA_Q per class in hindsight (the same
sigma_Q for every seed of a class): what the camera leaves to a filter that
knows the kind of motion in advance.

Usage: scripts/quality-table.sh [--seeds N] [--config FILE] [--latency S] [--dropout P] [--out DIR] [--no-tuned]
Prints a Markdown table (per class: mean over the seeds of rms and p95, the
largest max) and the per-seed goal checks; exit 0 always (the goals are
asserted by tests/quality_test.cpp)."""
import argparse, json, os, subprocess, sys, tempfile
from concurrent.futures import ThreadPoolExecutor

CLASSES = ["paper", "multisine", "stopgo", "steps", "depth", "elevation", "figure8", "drift", "walk"]
VARIANTS = ["feedback", "feedforward", "adaptive", "weighted", "full"]
TUNED_SIGMA_Q = [0.03, 0.1, 0.3, 1.0, 3.0, 8.0, 16.0, 32.0, 64.0]  # [m/s^2.5]

ap = argparse.ArgumentParser()
ap.add_argument("--seeds", type=int, default=3)
ap.add_argument("--config", default=None)
ap.add_argument("--latency", type=float, default=None)
ap.add_argument("--dropout", type=float, default=None)
ap.add_argument("--sim", default="build/bin/gaze_sim")
ap.add_argument("--out", default=None)
ap.add_argument("--classes", default=",".join(CLASSES))
ap.add_argument("--no-tuned", action="store_true", help="skip the tuned-filter reference (9 more runs per class and seed)")
args = ap.parse_args()
out = args.out or tempfile.mkdtemp(prefix="quality-")
os.makedirs(out, exist_ok=True)
classes = args.classes.split(",")

def run(cls, seed, variant, sensing):
    # The paper's trajectory is one motion: its seeds are the camera's noise seeds.
    traj = "paper" if cls == "paper" else "%s:%d" % (cls, seed)
    path = os.path.join(out, "%s_%d_%s_%s.json" % (cls, seed, variant, sensing))
    cmd = [args.sim, "--quiet", "--trajectory", traj, "--variant", variant.split("@")[0], "--seed", str(seed),
           "--summary-json", path]
    if sensing.startswith("fixed:"):  # the tuned-filter reference at one sigma_Q
        cmd += ["--fixed-sigma-q", sensing.split(":")[1]]
    else:
        cmd += ["--sensing", sensing]
    if args.config: cmd += ["--config", args.config]
    if args.latency is not None: cmd += ["--latency", str(args.latency)]
    if args.dropout is not None: cmd += ["--dropout", str(args.dropout)]
    subprocess.run(cmd, check=True)
    return (cls, seed, variant, sensing), json.load(open(path))

jobs = [(c, s, v, "camera") for c in classes for s in range(1, args.seeds + 1) for v in VARIANTS]
jobs += [(c, s, "full", "ideal") for c in classes for s in range(1, args.seeds + 1)]
if not args.no_tuned:
    jobs += [(c, s, "full", "fixed:%g" % q) for c in classes for s in range(1, args.seeds + 1) for q in TUNED_SIGMA_Q]
with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as ex:
    res = dict(ex.map(lambda j: run(*j), jobs))

def agg(cls, variant, sensing):
    rs = [res[(cls, s, variant, sensing)]["pointing_error_deg"] for s in range(1, args.seeds + 1)]
    n = len(rs)
    return sum(r["rms"] for r in rs) / n, sum(r["p95"] for r in rs) / n, max(r["max"] for r in rs)

def tuned(cls):
    """(rms, p95, max, sigma_Q) of the best fixed sigma_Q for the class (lowest mean rms over the seeds)."""
    best = min(TUNED_SIGMA_Q, key=lambda q: agg(cls, "full", "fixed:%g" % q)[0])
    return (*agg(cls, "full", "fixed:%g" % best), best)

opts = []
if args.latency is not None: opts.append("latency %.3f s" % args.latency)
if args.dropout is not None: opts.append("dropout %.2f" % args.dropout)
print("Pointing error against the true target [deg], rms / p95 / max; rms and p95 are means over seeds 1..%d, max the largest%s."
      % (args.seeds, (" (" + ", ".join(opts) + ")") if opts else ""))
print()
tuned_head = "" if args.no_tuned else " tuned filter (sigma_Q) | full / tuned |"
print("| class | " + " | ".join(VARIANTS) + " | ideal floor |" + tuned_head + " full / floor | full / feedback |")
print("|---|" + "---|" * (len(VARIANTS) + (3 if args.no_tuned else 5)))
for c in classes:
    cells = ["%.2f / %.2f / %.2f" % agg(c, v, "camera") for v in VARIANTS]
    floor = agg(c, "full", "ideal")
    full, fb = agg(c, "full", "camera"), agg(c, "feedback", "camera")
    tuned_cells = ""
    if not args.no_tuned:
        t = tuned(c)
        tuned_cells = " %.2f / %.2f / %.2f (%g) | %.2f |" % (*t, full[0] / t[0])
    print("| %s | %s | %.2f / %.2f / %.2f |%s %.2f | %.2f |" % (c, " | ".join(cells), *floor, tuned_cells, full[0] / floor[0], full[0] / fb[0]))
print()
print("Per seed: full rms / floor rms, full rms / feedback rms,%s limit violations (position, velocity) of the full controller:"
      % ("" if args.no_tuned else " full rms / tuned-filter rms (the class's sigma_Q),"))
print()
worst_floor, worst_fb, worst_tuned, viol = 0.0, 0.0, 0.0, 0
for c in classes:
    row = []
    q = None if args.no_tuned else tuned(c)[3]
    for s in range(1, args.seeds + 1):
        f = res[(c, s, "full", "camera")]
        r_floor = f["pointing_error_deg"]["rms"] / res[(c, s, "full", "ideal")]["pointing_error_deg"]["rms"]
        r_fb = f["pointing_error_deg"]["rms"] / res[(c, s, "feedback", "camera")]["pointing_error_deg"]["rms"]
        v = f["joint_limit_violations"] + f["velocity_limit_violations"]
        worst_floor, worst_fb, viol = max(worst_floor, r_floor), max(worst_fb, r_fb), viol + v
        r_tuned = ""
        if q is not None:
            rt = f["pointing_error_deg"]["rms"] / res[(c, s, "full", "fixed:%g" % q)]["pointing_error_deg"]["rms"]
            worst_tuned = max(worst_tuned, rt)
            r_tuned = " %.2f," % rt
        row.append("seed %d: %.2f, %.2f,%s %d/%d" % (s, r_floor, r_fb, r_tuned, f["joint_limit_violations"], f["velocity_limit_violations"]))
    print("- %s: %s" % (c, "; ".join(row)))
print()
print("Worst full / floor %.2f, worst full / feedback %.2f,%s limit violations %d. JSON summaries in %s"
      % (worst_floor, worst_fb, "" if args.no_tuned else " worst full / tuned filter %.2f," % worst_tuned, viol, out))
