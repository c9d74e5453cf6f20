#!/usr/bin/env python3
"""After scripts/two-ball-switch.sh: the pointing error to each ball per control
cycle, from the recorded joint angles (cycles.q1..q6) through the forward
kinematics of the 6-joint head (config/armar3_head_6dof.urdf, parsed here: the
camera's x axis is the pointing direction), against target 0's recorded truth
(cycles.truth_*) and the green ball's fixed point (--green). The red error is
checked against the monitor's own pointing_error_deg. For each switch in
OUT/switches.txt (sent_ns id gazectl-exit wall_ms): the time from the command
to within 1 deg and within --tol-deg of the new target, and the error over the
last second before the next switch (or the run's end). Events from
OUT/events.jsonl (gazectl events --json) are listed.

    scripts/two-ball-analysis.py OUT [--green X,Y,Z] [--urdf FILE] [--tol-deg 0.57]
"""
import argparse
import json
import math
import os
import sqlite3
import sys
import xml.etree.ElementTree as ET


def rot(axis, q):
    x, y, z = axis
    n = math.sqrt(x * x + y * y + z * z)
    x, y, z = x / n, y / n, z / n
    c, s, C = math.cos(q), math.sin(q), 1 - math.cos(q)
    return [[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C]]


def rpy(r, p, y):
    return mm(rot((0, 0, 1), y), mm(rot((0, 1, 0), p), rot((1, 0, 0), r)))


def mm(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def mv(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def chain(urdf, base="head_base", tip="camera"):
    joints = {}
    for j in ET.parse(urdf).getroot().iter("joint"):
        o = j.find("origin")
        xyz = [float(v) for v in (o.get("xyz", "0 0 0").split() if o is not None else "0 0 0".split())]
        ang = [float(v) for v in (o.get("rpy", "0 0 0").split() if o is not None else "0 0 0".split())]
        ax = j.find("axis")
        joints[j.find("child").get("link")] = dict(parent=j.find("parent").get("link"), type=j.get("type"), xyz=xyz,
                                                   rpy=ang, axis=[float(v) for v in ax.get("xyz").split()] if ax is not None else None)
    out, link = [], tip
    while link != base:
        out.append(joints[link])
        link = joints[link]["parent"]
    return out[::-1]


def fk(ch, q):
    R = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    p = [0.0, 0.0, 0.0]
    k = 0
    for j in ch:
        p = [a + b for a, b in zip(p, mv(R, j["xyz"]))]
        R = mm(R, rpy(*j["rpy"]))
        if j["type"] in ("revolute", "continuous"):
            R = mm(R, rot(j["axis"], q[k]))
            k += 1
    return p, [R[0][0], R[1][0], R[2][0]]


def angle_deg(p, n, target):
    d = [t - a for t, a in zip(target, p)]
    nd = math.sqrt(sum(c * c for c in d))
    return math.degrees(math.acos(max(-1.0, min(1.0, sum(a * b for a, b in zip(n, d)) / nd))))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--green", default="1.0,0.3,0.2")
    ap.add_argument("--urdf", default=os.path.join(os.path.dirname(__file__), "..", "config", "armar3_head_6dof.urdf"))
    ap.add_argument("--tol-deg", type=float, default=0.57, help="reached tolerance (goals.tolerance_rad 0.01)")
    a = ap.parse_args()
    green = [float(v) for v in a.green.split(",")]
    ch = chain(a.urdf)
    db = sqlite3.connect(f"file:{os.path.join(a.out, 'recording.sqlite')}?mode=ro", uri=True)
    rows = db.execute("select cycle_time_ns, q1_rad, q2_rad, q3_rad, q4_rad, q5_rad, q6_rad, truth_x_m, truth_y_m, truth_z_m, "
                      "pointing_error_deg, status_name, estimate_x_m, estimate_y_m, estimate_z_m from cycles "
                      "where owner = 1 or owner is null order by cycle_time_ns").fetchall()
    cyc, check = [], []
    for r in rows:
        if r[1] is None:
            continue
        p, n = fk(ch, r[1:7])
        red = angle_deg(p, n, r[7:10]) if r[7] is not None else None
        if red is not None and r[10] is not None:
            check.append(abs(red - r[10]))
        cyc.append(dict(t=r[0], red=red, green=angle_deg(p, n, green), status=r[11], est=r[12:15]))
    if not cyc:
        print("no cycles with joint angles")
        return 1
    print(f"{len(cyc)} cycles; forward kinematics against the monitor's pointing_error_deg (red, target 0): "
          f"max |difference| {max(check) if check else float('nan'):.4f} deg over {len(check)} cycles\n")
    sw = []
    sp = os.path.join(a.out, "switches.txt")
    if os.path.exists(sp):
        for line in open(sp):
            f = line.split()
            if len(f) >= 3:
                sw.append((int(f[0]), int(f[1]), int(f[2]), int(f[3]) if len(f) > 3 else None))
    # The run: from the trajectory's start (the first truth sample) to the last cycle with the truth.
    # The controller's acceptance of each switch (GOAL_ACCEPTED in events.jsonl, by target id in
    # order): the times below count from it; the gazectl invocation (sent_ns) includes its start-up
    # and DDS discovery.
    accepted = []
    ep = os.path.join(a.out, "events.jsonl")
    if os.path.exists(ep):
        for line in open(ep):
            try:
                e = json.loads(line)
            except ValueError:
                continue
            if e.get("type") == "GOAL_ACCEPTED":
                accepted.append((int(e["stamp_ns"]), int(e.get("target_id", -1))))
    def acceptance(sent_ns, tid):
        return next((t for t, i in accepted if i == tid and t >= sent_ns), None)
    t_end = max((c["t"] for c in cyc if c["red"] is not None), default=cyc[-1]["t"])
    t_run0 = db.execute("select min(stamp_ns) from truth").fetchone()[0] or cyc[0]["t"]
    print("| switch | sent at [s of the trajectory] | accepted after [s] | gazectl --wait exit, wall [ms] | error to the new ball at the acceptance [deg] | within 1 deg after the acceptance [s] | "
          f"within {a.tol_deg} deg after [s] | final error (last 1 s before the next switch) mean / max [deg] | error to the other ball then [deg] |")
    print("|---|---|---|---|---|---|---|---|---|")
    t0 = t_run0
    for i, (ns, tid, rc, wall) in enumerate(sw):
        nxt = sw[i + 1][0] if i + 1 < len(sw) else t_end
        key, other = ("green", "red") if tid == 1 else ("red", "green")
        acc = acceptance(ns, tid)
        t_ref = acc if acc is not None else ns
        seg = [c for c in cyc if t_ref <= c["t"] <= nxt and c[key] is not None]
        if not seg:
            continue
        e0 = seg[0][key]
        w1 = next((c["t"] for c in seg if c[key] < 1.0), None)
        wt = next((c["t"] for c in seg if c[key] < a.tol_deg), None)
        last = [c for c in seg if c["t"] >= nxt - 1e9]
        fe = [c[key] for c in last if c[key] is not None] or [float("nan")]
        fo = [c[other] for c in last if c[other] is not None]
        s = lambda t: "never" if t is None else f"{(t - t_ref) * 1e-9:.2f}"
        acc_s = "n/a (no event)" if acc is None else f"{(acc - ns) * 1e-9:.2f}"
        print(f"| track {tid} ({key}) | {(ns - t0) * 1e-9:.2f} | {acc_s} | {rc}, {wall} | {e0:.2f} | {s(w1)} | {s(wt)} | "
              f"{sum(fe) / len(fe):.2f} / {max(fe):.2f} | {sum(fo) / len(fo) if fo else float('nan'):.1f} |")
    if os.path.exists(ep):
        print("\nEvents (gazectl events --json):")
        for line in open(ep):
            line = line.strip()
            if line:
                print("  " + line[:300])
    return 0


if __name__ == "__main__":
    sys.exit(main())
