#!/usr/bin/env python3
"""Plots of a gaze_monitor recording (docs/RECORDING.md).

    plot_recording.py --db DIR/recording.sqlite --out DIR

Writes into --out:
  pointing_error.png  true pointing error and |dtheta| pan/tilt over time, status bands
  joints.png          joint positions over time with their limits
  eyes.png            a two-eye head (--model 7dof): both eyes' true pointing errors and the
                      vergence error, from eyes.csv that gaze_monitor's report writes beside
  latency.png         histograms: capture->command, command->servo, compute time, wake-up lateness

Only the cycles of the controller whose commands reached the servos (owner = 1)
are plotted. Time is the trajectory's time when the recording has the true
target (gaze/target_truth), else the time since the first cycle.

Exit status: 0 plots written, 2 bad arguments or unreadable recording,
3 matplotlib is not available (gaze_monitor then only warns).
"""
import argparse
import json
import math
import os
import pathlib
import sqlite3
import sys

STATUS_NAMES = {0: "WAITING_FOR_TARGET", 1: "TRACKING", 2: "COASTING", 3: "TARGET_LOST", 4: "NO_JOINT_STATE"}
STATUS_COLOURS = {0: "#dddddd", 1: None, 2: "#ffe08a", 3: "#f4a3a3", 4: "#b0c4ff"}


def segments(db_path):
    """The closed segments of DIR/recording.sqlite (DIR/recording.NNNNNN.sqlite,
    oldest first, recorder.hpp "Retention"), then the recording itself."""
    p = pathlib.Path(db_path)
    closed = []
    if p.name == "recording.sqlite":
        closed = sorted(q for q in p.parent.glob("recording.[0-9][0-9][0-9][0-9][0-9][0-9].sqlite"))
    return closed + [p]


def connect(path):
    # Read-write (never creating): the last connection to close then removes
    # the -wal/-shm files; a read-only one would leave them behind.
    uri = pathlib.Path(path).resolve().as_uri()
    try:
        return sqlite3.connect(uri + "?mode=rw", uri=True)
    except sqlite3.OperationalError:
        return sqlite3.connect(uri + "?mode=ro", uri=True)


def load(db_path):
    con = connect(db_path)
    meta = dict(con.execute("SELECT key, value FROM meta"))
    con.close()
    joints = json.loads(meta.get("joints", "[]"))
    n = len(joints) if joints else 8
    cols = ["cycle_time_ns", "trajectory_time_s", "pointing_error_deg", "dtheta_pan_rad", "dtheta_tilt_rad", "status",
            "observation_is_new", "capture_to_command_ms", "command_to_servo_ms", "compute_time_us", "wake_lateness_us"]
    cols += ["q%d_rad" % (i + 1) for i in range(n)]
    rows = []
    for seg in segments(db_path):
        con = connect(seg)
        rows += con.execute("SELECT %s FROM cycles WHERE owner = 1 ORDER BY cycle_time_ns, id" % ", ".join(cols)).fetchall()
        con.close()
    data = {c: [r[i] for r in rows] for i, c in enumerate(cols)}
    has_truth = any(v is not None for v in data["trajectory_time_s"])
    if has_truth:
        keep = [i for i, v in enumerate(data["trajectory_time_s"]) if v is not None]
        data = {c: [v[i] for i in keep] for c, v in data.items()}
        t = data["trajectory_time_s"]
    else:
        t0 = data["cycle_time_ns"][0] if data["cycle_time_ns"] else 0
        t = [(v - t0) * 1e-9 for v in data["cycle_time_ns"]]
    return meta, joints, n, data, t, has_truth


def status_bands(ax, t, status):
    """Shades the spans where the status was not TRACKING."""
    if not t:
        return
    start = 0
    for k in range(1, len(t) + 1):
        if k == len(t) or status[k] != status[start]:
            colour = STATUS_COLOURS.get(status[start], "#cccccc")
            if colour:
                # to the next cycle, so that a single cycle shows too
                ax.axvspan(t[start], t[k] if k < len(t) else t[k - 1], color=colour, alpha=0.6, lw=0,
                           label=STATUS_NAMES.get(status[start], str(status[start])))
            start = k
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles))
    if unique:
        ax.legend(unique.values(), unique.keys(), loc="upper right", fontsize=7)


def finite(values):
    return [v for v in values if v is not None and math.isfinite(v)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True, help="the recording (recording.sqlite)")
    ap.add_argument("--out", required=True, help="output folder for the PNG files")
    args = ap.parse_args()
    if not os.path.exists(args.db):
        print("plot_recording.py: %s: no such recording" % args.db, file=sys.stderr)
        return 2
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        print("plot_recording.py: matplotlib is not available (%s)" % e, file=sys.stderr)
        return 3
    try:
        meta, joints, n, d, t, has_truth = load(args.db)
    except sqlite3.Error as e:
        print("plot_recording.py: %s: %s" % (args.db, e), file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    xlabel = "trajectory time [s]" if has_truth else "time since the first cycle [s]"
    title = "gaze_monitor %s %s" % (meta.get("start_time_utc", ""), meta.get("trajectory", ""))

    # Pointing error and task error.
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(10, 6))
    if has_truth:
        status_bands(a1, t, d["status"])
        a1.plot(t, [v if v is not None else math.nan for v in d["pointing_error_deg"]], "k-", lw=0.8)
        a1.set_ylabel("true pointing error [deg]")
    else:
        a1.text(0.5, 0.5, "no gaze/target_truth in this recording", ha="center", va="center", transform=a1.transAxes)
        status_bands(a1, t, d["status"])
    a1.set_title(title)
    a1.grid(alpha=0.3)
    a2.plot(t, [abs(v) * 180 / math.pi for v in d["dtheta_pan_rad"]], lw=0.8, label="|dtheta| pan")
    a2.plot(t, [abs(v) * 180 / math.pi for v in d["dtheta_tilt_rad"]], lw=0.8, label="|dtheta| tilt")
    a2.set_ylabel("task error (estimate) [deg]")
    a2.set_xlabel(xlabel)
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "pointing_error.png"), dpi=110)
    plt.close(fig)

    # Joints.
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(10, 1.5 * n + 1), squeeze=False)
    for i in range(n):
        ax = axes[i][0]
        q = [v * 180 / math.pi if v is not None else math.nan for v in d["q%d_rad" % (i + 1)]]
        ax.plot(t, q, lw=0.8)
        name = joints[i]["name"] if i < len(joints) else "q%d" % (i + 1)
        if i < len(joints):
            for lim in (joints[i]["q_min_rad"], joints[i]["q_max_rad"]):
                ax.axhline(lim * 180 / math.pi, color="r", ls="--", lw=0.6)
        ax.set_ylabel("%s\n[deg]" % name, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0][0].set_title(title + ": joint positions (limits dashed)")
    axes[-1][0].set_xlabel(xlabel)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "joints.png"), dpi=110)
    plt.close(fig)

    # Both eyes (a two-eye head: gaze_monitor's report wrote eyes.csv).
    eyes = os.path.join(args.out, "eyes.csv")
    if os.path.exists(eyes):
        import csv
        with open(eyes) as f:
            rows = [r for r in csv.DictReader(f)]
        te = [float(r["trajectory_time_s"]) for r in rows]
        fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(10, 5))
        a1.plot(te, [float(r["left_eye_error_deg"]) for r in rows], lw=0.8, label="left eye")
        a1.plot(te, [float(r["right_eye_error_deg"]) for r in rows], lw=0.8, ls="--", label="right eye")
        a1.set_ylabel("true pointing error [deg]")
        a1.set_title(title + " (both eyes)")
        a1.legend(fontsize=8)
        a1.grid(alpha=0.3)
        a2.plot(te, [float(r["vergence_error_deg"]) for r in rows], "k-", lw=0.8)
        a2.set_ylabel("vergence error [deg]")
        a2.set_xlabel("trajectory time [s]")
        a2.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(os.path.join(args.out, "eyes.png"), dpi=110)
        plt.close(fig)

    # Latency histograms.
    cap = finite([v for v, new in zip(d["capture_to_command_ms"], d["observation_is_new"]) if new])
    panels = [("capture -> command [ms] (new observations)", cap),
              ("command -> servo [ms]", finite(d["command_to_servo_ms"])),
              ("compute time [us]", finite(d["compute_time_us"])),
              ("wake-up lateness [us]", finite(d["wake_lateness_us"]))]
    fig, axes = plt.subplots(2, 2, figsize=(10, 6))
    for ax, (label, values) in zip([a for row in axes for a in row], panels):
        if values:
            ax.hist(values, bins=50)
            s = sorted(values)
            p50 = s[int(math.floor(0.5 * (len(s) - 1)))]
            p99 = s[int(math.floor(0.99 * (len(s) - 1)))]
            ax.set_title("p50 %.3g, p99 %.3g, max %.3g (n = %d)" % (p50, p99, s[-1], len(s)), fontsize=9)
        else:
            ax.text(0.5, 0.5, "no data", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "latency.png"), dpi=110)
    plt.close(fig)
    return 0


if __name__ == "__main__":
    sys.exit(main())
