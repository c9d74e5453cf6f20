#!/usr/bin/env python3
"""The noise of the observations one run of the distributed system published,
against the truth: for deploy/launch.sh runs (--camera render or sim).

    scripts/observation-noise.py [options] OUT_DIR [OUT_DIR ...]

Each OUT_DIR holds the launcher's observations.csv (capture_time_s since the
trajectory's start, seq, x_m, y_m, z_m, target_id: what the vision gateway
published, in the head base frame B) and the monitor's recording.sqlite
(table truth: the true target 0, trajectory_time_s, x/y/z every 10 ms; table
observations: capture/publish/receive stamps). Each observation of target 0 is
matched with the truth at its capture time (linear interpolation of the truth
table; observations outside it are skipped) and the error e = observed - true
is reported per axis of B: bias (mean), std-dev, rms, max |e|, the count of
outliers (|e| > --outlier-m on any axis, left out of bias and std-dev), the
error's dependence on depth (bins of the true x), a timing check (the time
offset dt that best explains e as v dt, v the true velocity: 0 when the
capture time is the instant the camera saw), and the camera's latency
(capture -> publish from the recording). With several OUT_DIRs the errors are
pooled. The reference noise is camera.sigma_m (the 3-D noise camera's model)
and the stereo model of the pixel pipeline: depth std-dev x^2 / (f b) sqrt(2)
sigma_px, lateral (x / f) sigma_px / sqrt(2).

Standard library only (no numpy); --plot FILE.png draws the errors (matplotlib).
"""
import argparse
import bisect
import csv
import math
import os
import sqlite3
import sys

AXES = ("x", "y", "z")


def load_truth(db):
    rows = db.execute("select trajectory_time_s, x_m, y_m, z_m from truth order by trajectory_time_s").fetchall()
    return [r[0] for r in rows], [r[1:] for r in rows]


def truth_at(ts, ps, t):
    """Linear interpolation of the truth at t [s]; None outside the table (or across a gap > 50 ms)."""
    i = bisect.bisect_right(ts, t)
    if i == 0 or i >= len(ts):
        return None
    t0, t1 = ts[i - 1], ts[i]
    if t1 - t0 > 0.05 or t1 <= t0:
        return None
    a = (t - t0) / (t1 - t0)
    return tuple(p0 + a * (p1 - p0) for p0, p1 in zip(ps[i - 1], ps[i]))


def velocity_at(ts, ps, t, h=0.02):
    a, b = truth_at(ts, ps, t - h), truth_at(ts, ps, t + h)
    if a is None or b is None:
        return None
    return tuple((q - p) / (2 * h) for p, q in zip(a, b))


def quantile(v, q):
    if not v:
        return float("nan")
    s = sorted(v)
    return s[min(len(s) - 1, max(0, int(round(q * (len(s) - 1)))))]


def stats(v):
    n = len(v)
    if n == 0:
        return dict(n=0, mean=float("nan"), std=float("nan"), rms=float("nan"), maxabs=float("nan"))
    m = sum(v) / n
    var = sum((x - m) ** 2 for x in v) / (n - 1) if n > 1 else float("nan")
    return dict(n=n, mean=m, std=math.sqrt(var), rms=math.sqrt(sum(x * x for x in v) / n), maxabs=max(abs(x) for x in v))


def load_run(d, target_id, settle_s):
    db = sqlite3.connect(f"file:{os.path.join(d, 'recording.sqlite')}?mode=ro", uri=True)
    ts, ps = load_truth(db)
    cols = [r[1] for r in db.execute("pragma table_info(observations)")]
    has_cov = any("cov" in c for c in cols)
    lat = [r[0] for r in db.execute("select capture_to_publish_ms from observations where capture_to_publish_ms is not null")]
    cfg = dict(db.execute("select key, value from meta").fetchall())
    out = []
    with open(os.path.join(d, "observations.csv")) as f:
        rd = csv.DictReader(f)
        csv_cov = [c for c in (rd.fieldnames or []) if "cov" in c]
        for r in rd:
            if int(r.get("target_id") or 0) != target_id:
                continue
            t = float(r["capture_time_s"])
            if t < settle_s:
                continue
            p_true = truth_at(ts, ps, t)
            if p_true is None:
                continue
            obs = (float(r["x_m"]), float(r["y_m"]), float(r["z_m"]))
            out.append(dict(t=t, obs=obs, true=p_true, e=tuple(o - p for o, p in zip(obs, p_true)),
                            v=velocity_at(ts, ps, t)))
    return out, lat, has_cov or bool(csv_cov), cfg.get("trajectory", "?")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dirs", nargs="+", metavar="OUT_DIR")
    ap.add_argument("--target-id", type=int, default=0, help="the target whose truth is recorded (default 0)")
    ap.add_argument("--settle-s", type=float, default=0.0, help="skip observations before this trajectory time [s]")
    ap.add_argument("--outlier-m", type=float, default=0.10, help="|e| above this on any axis: an outlier [m]")
    ap.add_argument("--sigma-m", type=float, nargs=3, default=[0.0156, 0.0088, 0.0050],
                    help="camera.sigma_m to compare with [m] (default: the shipped config)")
    ap.add_argument("--focal-px", type=float, default=500.0, help="stereo model: focal length [px] (built-in calibration)")
    ap.add_argument("--baseline-m", type=float, default=0.093, help="stereo model: baseline [m] (built-in calibration)")
    ap.add_argument("--pixel-sigma-px", type=float, default=0.3, help="stereo model: centroid noise (stereo.pixel_sigma_px)")
    ap.add_argument("--depth-bin-m", type=float, default=0.25, help="width of the depth bins [m]")
    ap.add_argument("--plot", metavar="FILE.png", help="plot the errors against time and depth")
    a = ap.parse_args()

    rows, lat, cov_recorded, trajs = [], [], False, []
    for d in a.dirs:
        r, l, c, tr = load_run(d, a.target_id, a.settle_s)
        rows += r
        lat += l
        cov_recorded |= c
        trajs.append(f"{os.path.basename(os.path.normpath(d))} ({tr}, {len(r)} matched)")
    if not rows:
        print("observation-noise.py: no observation matched the truth", file=sys.stderr)
        return 1
    good = [r for r in rows if max(abs(x) for x in r["e"]) <= a.outlier_m]
    print(f"Runs: {', '.join(trajs)}")
    print(f"Observations of target {a.target_id} matched with the truth: {len(rows)}; outliers (|e| > {a.outlier_m} m "
          f"on an axis): {len(rows) - len(good)}\n")
    print("| axis of B | bias [mm] | std-dev [mm] | rms [mm] | max abs [mm] | camera.sigma_m [mm] | std-dev / sigma_m |")
    print("|---|---|---|---|---|---|---|")
    for k, ax in enumerate(AXES):
        s = stats([r["e"][k] for r in good])
        sm = a.sigma_m[k]
        print(f"| {ax} | {s['mean']*1e3:+.2f} | {s['std']*1e3:.2f} | {s['rms']*1e3:.2f} | {s['maxabs']*1e3:.1f} | "
              f"{sm*1e3:.1f} | {s['std']/sm if sm > 0 else float('nan'):.2f} |")
    # Correlation between the axes (the stereo error is along the viewing ray).
    ex = [[r["e"][k] for r in good] for k in range(3)]
    def corr(i, j):
        si, sj = stats(ex[i]), stats(ex[j])
        if len(good) < 3 or si["std"] == 0 or sj["std"] == 0:
            return float("nan")
        return sum((u - si["mean"]) * (v - sj["mean"]) for u, v in zip(ex[i], ex[j])) / ((len(good) - 1) * si["std"] * sj["std"])
    print(f"\nCorrelation of the errors: xy {corr(0, 1):+.2f}, xz {corr(0, 2):+.2f}, yz {corr(1, 2):+.2f}")

    # Depth dependence, with the stereo model.
    f, b, sp = a.focal_px, a.baseline_m, a.pixel_sigma_px
    bins = {}
    for r in good:
        bins.setdefault(math.floor(r["true"][0] / a.depth_bin_m), []).append(r)
    print(f"\nBy depth (true x, bins of {a.depth_bin_m} m); model: depth x^2/(f b) sqrt(2) {sp} px, lateral (x/f) {sp} px/sqrt(2), "
          f"f {f:.0f} px, b {b} m\n")
    print("| true x [m] | n | bias x [mm] | std x [mm] | model x [mm] | std y [mm] | std z [mm] | model y,z [mm] |")
    print("|---|---|---|---|---|---|---|---|")
    for k in sorted(bins):
        g = bins[k]
        xm = sum(r["true"][0] for r in g) / len(g)
        sx, sy, sz = (stats([r["e"][i] for r in g]) for i in range(3))
        mx = xm * xm / (f * b) * math.sqrt(2) * sp
        ml = xm / f * sp / math.sqrt(2)
        print(f"| {xm:.2f} | {len(g)} | {sx['mean']*1e3:+.2f} | {sx['std']*1e3:.2f} | {mx*1e3:.2f} | {sy['std']*1e3:.2f} | "
              f"{sz['std']*1e3:.2f} | {ml*1e3:.2f} |")

    # Timing: e = v dt + noise (least squares over the moving samples, speed > 0.1 m/s).
    mv = [r for r in good if r["v"] is not None and math.sqrt(sum(c * c for c in r["v"])) > 0.1]
    if len(mv) >= 10:
        num = sum(sum(e * v for e, v in zip(r["e"], r["v"])) for r in mv)
        den = sum(sum(v * v for v in r["v"]) for r in mv)
        dt = num / den
        print(f"\nTiming: over {len(mv)} observations of a moving target (> 0.1 m/s), the error is best explained as "
              f"v * dt with dt = {dt*1e3:+.2f} ms (positive: the observation shows the target later than its capture time)")
        # the lateral error (y, z) of a moving target vs at rest
        rest = [r for r in good if r["v"] is not None and math.sqrt(sum(c * c for c in r["v"])) < 0.02]
        for name, g in (("moving (> 0.1 m/s)", mv), ("at rest (< 0.02 m/s)", rest)):
            if g:
                s = [stats([r["e"][i] for r in g]) for i in range(3)]
                print(f"  {name}: n {len(g)}, std x/y/z {s[0]['std']*1e3:.2f} / {s[1]['std']*1e3:.2f} / {s[2]['std']*1e3:.2f} mm")
    else:
        print("\nTiming: too few observations of a moving target for the v * dt fit")

    if lat:
        print(f"\nLatency capture -> publish (recording, {len(lat)} observations): p50 {quantile(lat, 0.5):.2f} ms, "
              f"p99 {quantile(lat, 0.99):.2f} ms, max {max(lat):.2f} ms")
    print("\nObservation covariance (TargetObservation.covariance_m2): " +
          ("recorded" if cov_recorded else "NOT recorded (neither the recording's observations table nor observations.csv "
                                           "has it): its mean cannot be reported from a run"))
    if a.plot:
        try:
            import matplotlib
        except ImportError:
            print("\n--plot: matplotlib is not installed for this python3 (apt-get install python3-matplotlib)", file=sys.stderr)
            return 2
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axs = plt.subplots(2, 1, figsize=(9, 7))
        for k, ax in enumerate(AXES):
            axs[0].plot([r["t"] for r in rows], [r["e"][k] * 1e3 for r in rows], ".", ms=2, label=f"e_{ax}")
            axs[1].plot([r["true"][0] for r in good], [r["e"][k] * 1e3 for r in good], ".", ms=2, label=f"e_{ax}")
        axs[0].set_xlabel("capture time [s]"); axs[0].set_ylabel("error [mm]"); axs[0].legend()
        axs[1].set_xlabel("true depth x [m]"); axs[1].set_ylabel("error [mm]"); axs[1].legend()
        fig.tight_layout(); fig.savefig(a.plot, dpi=100)
        print(f"\nplot: {a.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
