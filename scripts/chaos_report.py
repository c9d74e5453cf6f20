#!/usr/bin/env python3
"""Judges a chaos run (scripts/chaos.sh; docs/FAULTS.md "Chaos").

    scripts/chaos_report.py OUT_DIR
    scripts/chaos_report.py OUT_DIR --markdown   (the per-kind table of OUT_DIR/chaos.json, for docs/FAULTS.md)

Reads OUT_DIR/faults.tsv (what was done, when), events.tsv (every service
start and exit, from the supervisors), js_watch.txt (every joint state the
servo gateway published, seen by an observer of its own on the servo
computer: seq, servo stamp, arrival, largest |velocity|, servo mode),
resources.tsv (RSS and descriptors every 10 s) and the monitors' recordings
(recordings/mon-N/*.sqlite, one folder per monitor start). For each fault:

- stop: whether the servo stopped the head (mode STOPPING), how fast after
  the fault that began and when the head was at rest (every |velocity|
  below 0.01 rad/s); a fault that stops commands must bring the head to rest
  within 150 ms;
- detected: by what (the servo's stop, the controller's status, a QoS
  counter, a clock-step counter, the supervisor seeing the exit, the
  monitor's own error) and how long after the fault;
- recovered: the controller's first TRACKING cycle after the fault's end
  (or after the faulted service was back), and how long that took;
- stale: servo applies of a command older than its lifespan (+5 ms);
then the recording's gaps outside every fault window (joint states the
observer saw that no recording holds), and the resources (flat or growing).
Prints the table, writes OUT_DIR/chaos.json; exit 0 when every goal of the
issue holds (every fault detected or without effect, 0 stale moves, every
fault recovered, no data lost outside fault windows, resources flat).
"""
import glob
import json
import os
import sqlite3
import statistics
import sys

AT_REST_RADPS = 0.01
REST_BOUND_S = 0.150
STOPPING = 2
LIFESPAN_S = 0.045
# The stall budget (tests/support/stall_budget.hpp): a timing bound is
# widened once by the machine's largest stall on the path (stall_watch),
# up to the cap; above it the fault is INCONCLUSIVE, never passed.
STALL_MARGIN_S = 0.010
STALL_CAP_S = 0.100
# The monitor commits a batch about once a second, at the latest after
# max(1 s, 2 batch_cycles T) = 1.98 s: a kill -9 or a full disk loses at most that.
COMMIT_INTERVAL_S = 1.98
# The faults whose recording window begins that much before the fault.
RECORDING_FAULTS = {("kill9", "gaze_monitor"), ("stop", "gaze_monitor"), ("disk", "recording")}


def load_tsv(path, header=True):
    rows = []
    if not os.path.exists(path):
        return rows
    with open(path) as f:
        lines = f.read().splitlines()
    for line in lines[1 if header else 0:]:
        if line.strip():
            rows.append(line.split("\t"))
    return rows


def load_js(path):
    js = []  # (rx_ns, stamp_ns, vmax, mode, applied_command_seq or -1)
    if not os.path.exists(path):
        return js
    with open(path) as f:
        for line in f:
            p = line.split()
            if len(p) >= 5:
                js.append((int(p[2]), int(p[1]), float(p[3]), int(p[4]), int(p[5]) if len(p) >= 6 else -1))
    js.sort()
    return js


def last_applied_ns(js, before_ns):
    """The servo's own view of the last fresh command before `before_ns`: the
    observer's first joint state carrying the last applied command seq (the
    seq stops advancing when the commands stop). None without that column."""
    import bisect
    i = bisect.bisect_left(js, (before_ns,)) - 1
    if i < 0 or js[i][4] < 0:
        return None
    seq = js[i][4]
    while i > 0 and js[i - 1][4] == seq and before_ns - js[i - 1][0] < int(5e9):
        i -= 1
    return js[i][0]


def load_stalls(path):
    stalls = []  # (end_ns, late_s)
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                p = line.split()
                if len(p) == 2:
                    stalls.append((int(p[0]), int(p[1]) * 1e-9))
    return stalls


def largest_stall(stalls, a_ns, b_ns):
    return max([late for end, late in stalls if a_ns <= end <= b_ns + int(late * 1e9)], default=0.0)


MONITOR_DISK_LINES = ("recording PAUSED", "disk LOW")


def monitor_pauses(out, faults):
    """The monitor's 'recording PAUSED' and 'disk LOW' log lines: (realtime [ns] (the log's clock: UTC, the
    fault's day), which)."""
    import datetime
    path = os.path.join(out, "logs", "gaze_monitor.log")
    times = []
    if not faults or not os.path.exists(path):
        return times
    day = datetime.datetime.fromtimestamp(int(faults[0][0]) * 1e-9, tz=datetime.timezone.utc).date()
    with open(path, errors="replace") as f:
        for line in f:
            what = next((w for w in MONITOR_DISK_LINES if w in line), None)
            if what is None or not line.startswith("["):
                continue
            try:
                t = datetime.datetime.strptime(line[1:13], "%H:%M:%S.%f").time()
            except ValueError:
                continue
            stamp = datetime.datetime.combine(day, t, tzinfo=datetime.timezone.utc)
            times.append((int(stamp.timestamp() * 1e9), what))
    return times


def recordings(out):
    dbs = []
    for path in sorted(glob.glob(os.path.join(out, "recordings", "mon-*", "*.sqlite"))):
        try:
            dbs.append(sqlite3.connect(f"file:{path}?mode=ro", uri=True))
        except sqlite3.Error:
            pass
    return dbs


def query(dbs, sql, args=()):
    rows = []
    for db in dbs:
        try:
            rows.extend(db.execute(sql, args).fetchall())
        except sqlite3.Error:
            pass  # a segment cut by a kill -9 or a full disk: what is readable counts
    return rows


# The clock steps of chaos.sh shift the realtime clock of the servo and the
# controller (their stamps) for good; the monitor and the observer keep the
# true clock. offset(node, t): the sum of the steps of that node before t.
STEPS = {"servo": [], "control": []}
SERVICE_NODE = {"servo_gateway": "servo", "gaze_controller": "control"}


def offset_ns(node, t_true_ns):
    return sum(step for t, step in STEPS.get(node, []) if t <= t_true_ns)


def true_ns(service, stamp_ns):
    node = SERVICE_NODE.get(service)
    if node is None:
        return stamp_ns
    t = stamp_ns
    for _ in range(3):  # the offset at the true instant
        t = stamp_ns - offset_ns(node, t)
    return t


def first_after(js, t_ns, pred, until_ns):
    import bisect
    i = bisect.bisect_left(js, (t_ns,))
    while i < len(js) and js[i][0] <= until_ns:
        if pred(js[i]):
            return js[i][0]
        i += 1
    return None


def judge_fault(f, js, dbs, events, stalls, pauses):
    t0, t1, kind, target = int(f[0]), int(f[1]), f[2], f[3]
    param = f[4] if len(f) > 4 else ""
    r = {"start_ns": t0, "end_ns": t1, "kind": kind, "target": target, "parameter": param}
    horizon = t1 + int(3e9)
    # The servo's stop, judged from the observer's joint states.
    stop_ns = first_after(js, t0, lambda s: s[3] == STOPPING, t1 + int(0.5e9))
    if stop_ns is not None:
        rest_ns = first_after(js, stop_ns, lambda s: s[2] < AT_REST_RADPS, horizon)
        r["stop_begins_s"] = (stop_ns - t0) * 1e-9
        r["at_rest_s"] = None if rest_ns is None else (rest_ns - t0) * 1e-9
        # From the last fresh command: the servo's own view (the applied seq
        # stopped advancing; js_watch's sixth column), else estimated from the
        # stop (command_max_age_s after it), never before the fault began.
        applied_ns = last_applied_ns(js, stop_ns)
        r["last_command_from"] = "applied seq"
        if applied_ns is None:
            # The servo's apply records in the recordings (its receipt, its clock taken back to the true one).
            rx = [true_ns("servo_gateway", x[0]) for x in
                  query(dbs, "SELECT receive_time_ns FROM servo_applies WHERE result_name IN ('OK','CLAMPED') AND "
                        "receive_time_ns BETWEEN ? AND ?", (stop_ns - int(20e9), stop_ns + int(20e9))) if x[0] is not None]
            rx = [t for t in rx if t < stop_ns]
            applied_ns = max(rx) if rx and stop_ns - max(rx) < int(1e9) else None
            r["last_command_from"] = "servo_applies"
        if applied_ns is None:
            r["last_command_from"] = "stop - 45 ms"
        cmds_stop_ns = applied_ns if applied_ns is not None else min(stop_ns, max(t0, stop_ns - int(LIFESPAN_S * 1e9)))
        r["rest_after_commands_stopped_s"] = None if rest_ns is None else (rest_ns - cmds_stop_ns) * 1e-9
        # Fresh commands again before the head came to rest (a delay near the
        # staleness bound: some commands stale, some not): the stop was cut
        # short by a good command, and there is no rest to judge.
        resume_ns = first_after(js, stop_ns, lambda s: s[3] == 1, horizon)
        r["resumed_before_rest"] = resume_ns is not None and (rest_ns is None or resume_ns < rest_ns)
        # The machine's largest stall from the last fresh command to the rest (or the bound).
        end_ns = rest_ns if rest_ns is not None else cmds_stop_ns + int(REST_BOUND_S * 1e9)
        r["stall_s"] = largest_stall(stalls, cmds_stop_ns, end_ns)
    # Detection.
    det = []
    if stop_ns is not None:
        det.append(("servo stop (no fresh command)", (stop_ns - t0) * 1e-9))
    lost = query(dbs, "SELECT MIN(monitor_receive_time_ns), status_name FROM cycles WHERE monitor_receive_time_ns BETWEEN ? AND ? AND "
                 "status_name IN ('COASTING','TARGET_LOST','NO_TARGET','NO_JOINT_STATE','HOLD') GROUP BY status_name",
                 (t0, horizon))
    for t, name in lost:
        if t is not None:
            det.append((f"controller status {name}", (t - t0) * 1e-9))
    qos = query(dbs, "SELECT time_ns, service, service || ' ' || topic || ' ' || counter FROM qos_events WHERE time_ns BETWEEN ? AND ?",
                (t0 - int(10e9), horizon + int(10e9)))
    first_qos = {}
    for t, svc, what in qos:
        tt = true_ns(svc, t)
        if t0 <= tt <= horizon and (what not in first_qos or tt < first_qos[what]):
            first_qos[what] = tt
    for what, tt in first_qos.items():
        det.append((what, (tt - t0) * 1e-9))
    for e in events:
        if e[1] == "exit" and e[2] == target and t0 <= int(e[0]) <= horizon:
            det.append((f"supervisor: {target} exited ({e[4]})", (int(e[0]) - t0) * 1e-9))
    for what in MONITOR_DISK_LINES:
        for t, w in pauses:
            if w == what and t0 - int(1e9) <= t <= horizon:  # the log's millisecond stamp
                det.append((f"monitor: {what}", max(0.0, (t - t0) * 1e-9)))
                break
    if kind == "clock":
        steps = query(dbs, "SELECT MIN(monitor_receive_time_ns), service FROM health WHERE monitor_receive_time_ns BETWEEN ? AND ? "
                      "AND state LIKE '%steps%' AND state NOT LIKE '%steps 0%' GROUP BY service", (t0, horizon + int(10e9)))
        for t, svc in steps:
            if t is not None:
                det.append((f"{svc} clock-step counter", max(0.0, (t - t0) * 1e-9)))
    det.sort(key=lambda d: d[1])
    r["detected_by"] = det[0][0] if det else None
    r["detected_after_s"] = det[0][1] if det else None
    # Effect: a fault with no visible effect (a CPU hog beside SCHED_FIFO loops,
    # a little loss) is "harmless" when the controller kept TRACKING and the
    # servo never stopped.
    tracking = query(dbs, "SELECT COUNT(*), SUM(status_name = 'TRACKING') FROM cycles WHERE owner = 1 AND monitor_receive_time_ns BETWEEN ? AND ?",
                     (t0, t1 + int(0.5e9)))
    n_cycles = sum(t[0] or 0 for t in tracking)
    n_tracking = sum(t[1] or 0 for t in tracking)
    r["harmless"] = stop_ns is None and n_cycles > 0 and n_tracking == n_cycles
    lateness = query(dbs, "SELECT MAX(wake_lateness_us) FROM cycles WHERE monitor_receive_time_ns BETWEEN ? AND ?", (t0, t1))
    r["max_wake_lateness_ms"] = max([x[0] for x in lateness if x[0] is not None], default=None)
    if r["max_wake_lateness_ms"] is not None:
        r["max_wake_lateness_ms"] *= 1e-3
    # Recovery: the first TRACKING cycle after the fault is over (and the service is back).
    back_ns = t1
    for e in events:  # its restart, when this fault made it exit (not a later fault's)
        if e[1] == "start" and e[2] == target and t0 <= int(e[0]) <= horizon:
            back_ns = max(back_ns, int(e[0]))
            break
    rec = query(dbs, "SELECT MIN(monitor_receive_time_ns) FROM cycles WHERE owner = 1 AND status_name = 'TRACKING' AND monitor_receive_time_ns > ?",
                (back_ns,))
    times = [x[0] for x in rec if x[0] is not None]
    r["tracking_again_s"] = (min(times) - t1) * 1e-9 if times else None
    return r


def recording_gaps(js, dbs, windows):
    """Joint states the observer saw that no recording holds, outside fault windows."""
    recorded = set(x[0] for x in query(dbs, "SELECT stamp_ns FROM joint_states"))
    every_n = query(dbs, "SELECT value FROM meta WHERE key = 'joint_state_every_n'")
    if every_n and every_n[0][0] not in ("1", 1):
        return {"checked": False, "why": "recording keeps 1 in N joint states"}
    # From the first joint state a monitor recorded (before it, the system was starting).
    first = next((s[0] for s in js if s[1] in recorded), None)
    missing = [s for s in js if s[1] not in recorded and first is not None and s[0] >= first]

    def in_window(t):
        return any(a <= t <= b for a, b in windows)

    outside = [s for s in missing if not in_window(s[0])]
    gaps, start, last = [], None, None
    for s in outside:
        if start is None or s[0] - last > 50_000_000:
            if start is not None:
                gaps.append((start, last))
            start = s[0]
        last = s[0]
    if start is not None:
        gaps.append((start, last))
    return {"checked": True, "seen": len(js), "recorded": len(js) - len(missing), "missing_in_fault_windows": len(missing) - len(outside),
            "missing_outside": len(outside), "gaps_outside": [((a - js[0][0]) * 1e-9, (b - a) * 1e-9) for a, b in gaps[:20]]}


def resources(rows):
    """RSS and descriptors of each service, judged on its longest-lived process
    (a restart starts low and grows to its steady state: not a leak)."""
    by = {}
    for t, name, pid, rss, fds in rows:
        by.setdefault(name, {}).setdefault(int(pid), []).append((int(t), int(rss), int(fds)))
    out = {}
    for name, pids in by.items():
        pid, s = max(pids.items(), key=lambda kv: len(kv[1]))
        s.sort()
        n = len(s)
        if n < 8:
            out[name] = {"samples": n, "restarts": len(pids) - 1, "verdict": "too short"}
            continue
        q2 = s[n // 4: n // 2]
        q4 = s[3 * n // 4:]
        rss2, rss4 = statistics.median(x[1] for x in q2), statistics.median(x[1] for x in q4)
        fd2, fd4 = max(x[2] for x in q2), max(x[2] for x in q4)
        flat = rss4 <= rss2 + max(0.05 * rss2, 2048) and fd4 <= fd2 + 2
        out[name] = {"samples": n, "pid": pid, "span_s": round((s[-1][0] - s[0][0]) * 1e-9), "rss_kb_q2": rss2,
                     "rss_kb_q4": rss4, "rss_kb_max": max(x[1] for x in s), "fds_q2": fd2, "fds_q4": fd4,
                     "restarts": len(pids) - 1, "verdict": "flat" if flat else "growing"}
    return out


def monitor_kill_losses(js, dbs, faults):
    """For each kill -9 of the monitor: how much it had not committed (the
    observer's joint states before the kill that no recording holds, from the
    last one recorded to the kill) [s]."""
    import bisect
    recorded = set(x[0] for x in query(dbs, "SELECT stamp_ns FROM joint_states"))
    out = []
    for f in faults:
        if f[2] != "kill9" or f[3] != "gaze_monitor":
            continue
        t0 = int(f[0])
        i = bisect.bisect_left(js, (t0,)) - 1
        last = None
        while i >= 0 and js[i][0] >= t0 - int(10e9):
            if js[i][1] in recorded:
                last = js[i][0]
                break
            i -= 1
        out.append(None if last is None else (t0 - last) * 1e-9)
    return out


def by_kind(results):
    """Per kind of fault: how many, detected, stops and rests, back to TRACKING."""
    kinds = {}
    for r in results:
        k = kinds.setdefault(r["kind"], {"faults": 0, "detected": 0, "harmless": 0, "detect_s": [], "stops": 0,
                                         "rest_s": [], "tracking_s": [], "never_recovered": 0})
        k["faults"] += 1
        if r["detected_by"]:
            k["detected"] += 1
            k["detect_s"].append(r["detected_after_s"])
        elif r["harmless"]:
            k["harmless"] += 1
        if r.get("stop_begins_s") is not None:
            k["stops"] += 1
            if not r.get("resumed_before_rest") and r.get("rest_after_commands_stopped_s") is not None:
                k["rest_s"].append(r["rest_after_commands_stopped_s"])
        if r["tracking_again_s"] is None:
            k["never_recovered"] += 1
        else:
            k["tracking_s"].append(r["tracking_again_s"])
    for k in kinds.values():
        for key in ("detect_s", "rest_s", "tracking_s"):
            v = k.pop(key)
            k[key.replace("_s", "") + "_median_s"] = round(statistics.median(v), 3) if v else None
            k[key.replace("_s", "") + "_max_s"] = round(max(v), 3) if v else None
    return kinds


def markdown(out):
    """The per-card table (kind and target) of OUT/chaos.json, for docs/FAULTS.md."""
    j = json.load(open(os.path.join(out, "chaos.json")))
    cards = {}
    for f in j["faults"]:
        cards.setdefault((f["kind"], f["target"]), []).append(f)
    med = lambda v: "-" if not v else f"{statistics.median(v):.3f} / {max(v):.3f}"
    print("| fault | target | n | detected by (count) | detected after, median / max [s] | servo stops (run to rest) | "
          "at rest after the last command, median / max [s] | TRACKING again, median / max [s] | never back |")
    print("|---|---|---|---|---|---|---|---|---|")
    for (kind, target), fs in sorted(cards.items()):
        dets = {}
        for f in fs:
            d = f["detected_by"] or ("harmless" if f["harmless"] else "NOT DETECTED")
            d = d.split(" (")[0]
            if any(d.startswith(w) for w in ("gaze_controller ", "servo_gateway ", "vision_gateway ", "gaze_monitor ")) \
                    and "clock-step" not in d:
                d = d.split(" ")[0] + " QoS counter"
            dets[d] = dets.get(d, 0) + 1
        stops = [f for f in fs if f.get("stop_begins_s") is not None]
        rests = [f["rest_after_commands_stopped_s"] for f in stops
                 if not f.get("resumed_before_rest") and f.get("rest_after_commands_stopped_s") is not None]
        print(f"| {kind} | {target} | {len(fs)} | " + ", ".join(f"{d} ({n})" for d, n in sorted(dets.items(), key=lambda x: -x[1])) +
              f" | {med([f['detected_after_s'] for f in fs if f['detected_after_s'] is not None])} | {len(stops)} ({len(rests)}) | "
              f"{med(rests)} | {med([f['tracking_again_s'] for f in fs if f['tracking_again_s'] is not None])} | "
              f"{sum(1 for f in fs if f['tracking_again_s'] is None)} |")
    return 0


def main():
    if len(sys.argv) == 3 and sys.argv[2] == "--markdown":
        return markdown(sys.argv[1])
    out = sys.argv[1]
    faults = load_tsv(os.path.join(out, "faults.tsv"))
    events = load_tsv(os.path.join(out, "events.tsv"), header=False)
    js = load_js(os.path.join(out, "js_watch.txt"))
    dbs = recordings(out)
    stalls = load_stalls(os.path.join(out, "stalls.txt"))
    pauses = monitor_pauses(out, faults)
    for f in faults:
        if f[2] == "clock":
            STEPS[f[3]].append((int(f[0]), int(float(f[4]) * 1e9)))
    results = [judge_fault(f, js, dbs, events, stalls, pauses) for f in faults]
    # A stale move: a command applied (OK, CLAMPED) longer than its lifespan
    # (+5 ms) after it was written, both stamps taken back to the true clock
    # with the steps of their computers in force when they were taken: those
    # in force at the monitor's receipt of the apply record (true clock), less
    # 5 ms for the apply and 100 ms for the command. Mapping a stamp alone
    # back is ambiguous for as long as a backward step lasts (a stamp taken
    # 4 s after a -4.85 s step reads as before it: that made 191 applies of
    # the first hour run look 4.1-4.9 s old). A step in the last 0.35 s before
    # the receipt may or may not have been in force when a stamp was taken:
    # such an apply is judged under each reading (every step of the window in
    # force or not), and is stale only when no reading gives it an age in
    # [-5 ms, lifespan + 5 ms]. (In the second hour run: 16 applies, each a
    # command stamped just after a backward step of the control clock; 3.99 s
    # old under the default reading, 0.1-0.3 ms under the other.)
    applies = query(dbs, "SELECT command_stamp_ns, apply_time_ns, monitor_receive_time_ns FROM servo_applies "
                    "WHERE result_name IN ('OK','CLAMPED')")
    bound_s = LIFESPAN_S + 0.005
    window_ns = int(0.35e9)

    def readings(node, mon):
        """The offsets the node's stamp may carry: with the steps of the last 0.35 s before mon in force or not."""
        times = [mon - window_ns] + [t for t, _ in STEPS.get(node, []) if mon - window_ns < t <= mon]
        return {offset_ns(node, t) for t in times}

    stale_times, ages, reread = [], [], []
    for cmd, app, mon in applies:
        if cmd is None or app is None or mon is None:
            continue
        app_true = app - offset_ns("servo", mon - int(5e6))
        cmd_true = cmd - offset_ns("control", mon - int(100e6))
        age_s = (app_true - cmd_true) * 1e-9
        if age_s > bound_s or age_s < -0.005:
            alt = sorted(((app - so) - (cmd - co)) * 1e-9 for so in readings("servo", mon) for co in readings("control", mon))
            plausible = [a for a in alt if -0.005 <= a <= bound_s]
            if plausible:
                reread.append(plausible[-1])
                age_s = plausible[-1]
        ages.append(age_s)
        if age_s > bound_s:
            stale_times.append(mon)
    ages.sort()
    age_stats = {"applies": len(ages), "p50_ms": round(ages[len(ages) // 2] * 1e3, 2) if ages else None,
                 "max_ms": round(ages[-1] * 1e3, 2) if ages else None}
    n_stale = len(stale_times)
    # Fault windows for the recording: the fault, then 5 s (a restart: 1 s, and the monitor's start).
    # The monitor's own faults (and a full disk) lose what it had not committed: from a commit interval before.
    windows = [(int(f[0]) - (int(COMMIT_INTERVAL_S * 1e9) if (f[2], f[3]) in RECORDING_FAULTS else 0), int(f[1]) + int(5e9))
               for f in faults]
    gaps = recording_gaps(js, dbs, windows)
    res = resources(load_tsv(os.path.join(out, "resources.tsv"), header=False))

    print(f"{'t [s]':>7} {'fault':<7} {'target':<16} {'param':<12} {'detected by':<44} {'after [s]':>9} "
          f"{'stop [s]':>8} {'rest [s]':>8} {'tracking [s]':>12}")
    print("(after: since the fault began; stop: the servo's stop began; rest: the head at rest after the last fresh command; "
          "tracking: TRACKING again after the fault ended)")
    t_first = int(faults[0][0]) if faults else 0
    undetected = never_recovered = slow_rest = inconclusive = 0
    not_applied = [r for r in results if r["parameter"].startswith("NOT-APPLIED")]
    for r in results:
        det = r["detected_by"] or ("harmless" if r["harmless"] else "NOT DETECTED")
        if r["detected_by"] is None and not r["harmless"]:
            undetected += 1
        if r["tracking_again_s"] is None:
            never_recovered += 1
        if r["kind"] in ("kill9", "stop") and r["target"] == "gaze_controller" and r.get("stop_begins_s") is None:
            # Its commands stopped for certain (no standby here): the servo must stop the head.
            r["no_stop"] = True
            slow_rest += 1
        if r.get("stop_begins_s") is not None and not r.get("resumed_before_rest"):
            rest, stall = r.get("rest_after_commands_stopped_s"), r.get("stall_s", 0.0)
            widen = stall if STALL_MARGIN_S < stall <= STALL_CAP_S else 0.0
            r["rest_bound_s"] = REST_BOUND_S + widen
            if rest is None or rest > REST_BOUND_S + widen:
                if stall > STALL_CAP_S:
                    r["inconclusive"] = f"machine stall {stall * 1e3:.0f} ms > cap {STALL_CAP_S * 1e3:.0f} ms"
                    inconclusive += 1
                else:
                    slow_rest += 1
        fmt = lambda v, w: f"{v:>{w}.3f}" if isinstance(v, float) else f"{'-':>{w}}"
        print(f"{(r['start_ns'] - t_first) * 1e-9:7.1f} {r['kind']:<7} {r['target']:<16} {r['parameter']:<12} {det[:44]:<44} "
              f"{fmt(r['detected_after_s'], 9)} {fmt(r.get('stop_begins_s'), 8)} "
              f"{'resumed' if r.get('resumed_before_rest') else fmt(r.get('rest_after_commands_stopped_s'), 8):>8} "
              f"{fmt(r['tracking_again_s'], 12)}")
    print(f"\nfaults {len(results)}; not detected {undetected}; never back to TRACKING {never_recovered}; "
          f"head not at rest within {REST_BOUND_S * 1e3:.0f} ms after a stop (or a controller fault without a stop) {slow_rest}; "
          f"stale commands applied {n_stale}; {len(reread)} applies judged under a clock step's other reading"
          f"{' (then %.1f-%.1f ms old)' % (min(reread) * 1e3, max(reread) * 1e3) if reread else ''}; "
          f"command ages at apply: {json.dumps(age_stats)}")
    losses = monitor_kill_losses(js, dbs, faults)
    known = [x for x in losses if x is not None]
    print(f"recording: {json.dumps(gaps)}")
    print(f"monitor kill -9: {len(losses)}; not committed before the kill: "
          f"{'max %.2f s, median %.2f s' % (max(known), statistics.median(known)) if known else '-'} "
          f"(bound: the commit interval {COMMIT_INTERVAL_S} s)")
    print(f"recording pauses (full disk) in the monitor's log: {sum(w == 'recording PAUSED' for _, w in pauses)}; "
          f"disk LOW warnings: {sum(w == 'disk LOW' for _, w in pauses)}")
    kinds = by_kind(results)
    for name, k in sorted(kinds.items()):
        print(f"kind {name}: {json.dumps(k)}")
    big = [late for _, late in stalls if late > STALL_MARGIN_S]
    print(f"machine stalls (stall_watch, > 10 ms): {len(stalls)}; above {STALL_MARGIN_S * 1e3:.0f} ms: {len(big)}"
          f"{'; largest %.0f ms' % (max(big) * 1e3) if big else ''}; inconclusive faults {inconclusive}")
    for name, v in sorted(res.items()):
        print(f"resources {name}: {json.dumps(v)}")
    loss_ok = all(x is not None and x <= COMMIT_INTERVAL_S for x in losses)
    # A harness that could not inject a fault proves nothing about it.
    if not_applied:
        print(f"faults NOT APPLIED (the harness failed to inject them): {len(not_applied)}")
    ok = (not not_applied and undetected == 0 and never_recovered == 0 and slow_rest == 0 and n_stale == 0 and
          (not gaps.get("checked") or gaps["missing_outside"] == 0) and loss_ok and
          all(v.get("verdict") != "growing" for v in res.values()))
    with open(os.path.join(out, "chaos.json"), "w") as f:
        json.dump({"faults": results, "stale_applied": n_stale, "applies_reread_at_a_clock_step": len(reread), "command_age_at_apply": age_stats,
                   "recording": gaps, "monitor_kill_uncommitted_s": losses, "recording_pauses": sum(w == "recording PAUSED" for _, w in pauses),
                   "disk_low_warnings": sum(w == "disk LOW" for _, w in pauses),
                   "resources": res, "by_kind": kinds, "machine_stalls": len(stalls), "inconclusive": inconclusive,
                   "not_applied": len(not_applied), "undetected": undetected, "never_recovered": never_recovered, "slow_rest": slow_rest, "ok": ok}, f, indent=1)
    if ok and inconclusive:
        print(f"chaos: INCONCLUSIVE ({inconclusive} faults judged during a machine stall above the cap): run it again")
        return 3
    print("chaos: every goal met" if ok else "chaos: goals NOT met")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
