#!/usr/bin/env python3
"""The Python client (module gaze) against the running system (tests/sdk_install_test.sh
starts it from the installed prefix). Every call of the module: look_at, look_at_angles,
look_at_pixel, track, hold, home, relax, wait_accepted, wait_motion_done, status, events as an iterator,
on_event, locks by name, gaze.Error. The goal in force is also read with the installed
gazectl (another client, another process) as the reference for what the module sent.
usage: python_client_test.py GAZECTL
"""
import json
import math
import subprocess
import sys

import gaze

gazectl = sys.argv[1]
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


def gazectl_goal():
    out = subprocess.run([gazectl, "status", "--json"], capture_output=True, text=True, timeout=20)
    return json.loads(out.stdout)["goal"] if out.returncode == 0 else {}


try:
    gaze.Client(config="/nonexistent/gaze.yaml")
    check(False, "a missing configuration raises gaze.Error")
except gaze.Error as e:
    check("/nonexistent/gaze.yaml" in str(e), f"a missing configuration raises gaze.Error ({e})")

lines = []
head = gaze.Client(log=lambda level, line: lines.append((level, line)), log_level="info")
check(any("DDS domain" in l for _, l in lines), f"the log callback gets the client's lines ({len(lines)})")
check(head.wait_for_controller(10.0), "a controller found")
check(head.joint_names[:1] == ["neck_1_pitch"], f"joint names {head.joint_names}")

p = (1.0, 0.25, 0.15)
g = head.look_at(*p)
r = head.wait_motion_done(g, timeout=10.0)
check(r.outcome == gaze.Outcome.DONE and bool(r), f"look_at {p}: {r}")
s = head.status(2.0)
check(s is not None and s.goal_mode == "LOOK_AT_POINT" and s.goal_is_mine and s.goal_seq == g,
      f"status: the goal in force is this look_at ({s.goal_mode if s else None})")
if s:
    d = math.dist(s.fixation_point_m, p)
    check(d < 0.05, f"fixation point {tuple(round(v, 3) for v in s.fixation_point_m)} within 0.05 m of {p} ({d:.3f} m)")
ref = gazectl_goal()
check(ref.get("client_id") == head.client_id and ref.get("goal_seq") == g and ref.get("mode") == "LOOK_AT_POINT",
      f"gazectl status sees this client's goal ({ref})")

a = head.look_at_angles(0.2, 0.1)
check(head.wait_motion_done(a, 10.0).outcome == gaze.Outcome.DONE, "look_at_angles(0.2, 0.1) done")
bad = head.look_at(-1.0, 0.0, 0.0)
rb = head.wait_accepted(bad, 3.0)
check(rb.outcome == gaze.Outcome.REJECTED and rb.reason == "not in front of the head" and "behind the head" in rb.text,
      f"a point behind the head: {rb} ({rb.reason})")
lk = head.look_at(1.0, 0.1, 0.05, lock=["neck"])
check(head.wait_motion_done(lk, 10.0).outcome == gaze.Outcome.DONE, "look_at with the neck locked (by name) done")
try:
    head.look_at(1.0, 0.0, 0.0, lock="nose")
    check(False, "an unknown joint name raises ValueError")
except ValueError as e:
    check("nose" in str(e), f"an unknown joint name raises ValueError ({e})")
px = head.look_at_pixel(320.0, 240.0, 1.0)
check(head.wait_motion_done(px, 10.0).outcome == gaze.Outcome.DONE, "look_at_pixel at the image centre, 1 m: done")
out = head.look_at_pixel(5000.0, 240.0, 1.0)
ro = head.wait_accepted(out, 3.0)
check(ro.outcome == gaze.Outcome.REJECTED and ro.reason == "pixel outside the image", f"a pixel outside the image: {ro}")
h = head.hold()
check(head.wait_accepted(h, 3.0).outcome == gaze.Outcome.ACCEPTED, "hold accepted")
hm = head.home()
check(head.wait_motion_done(hm, 10.0).outcome == gaze.Outcome.DONE, "home done")
t = head.track(0)
check(head.wait_accepted(t, 3.0).outcome == gaze.Outcome.ACCEPTED, "track(0) accepted")
check(gazectl_goal().get("mode") == "TRACK_TARGET", "gazectl status sees TRACK_TARGET")

sent = [g, a, bad, lk, px, out, h, hm, t]
events = list(head.events(timeout=0.5))
mine = [e for e in events if e.mine]
for seq in sent:
    types = [e.type for e in mine if e.goal_seq == seq]
    answer = "GOAL_REJECTED" if seq in (bad, out) else "GOAL_ACCEPTED"
    check(answer in types, f"goal {seq}: {answer} reached the iterator after the waits ({types})")
check(all(e.client_id == head.client_id for e in mine), "mine events carry this client's id")
check(all(not e.mine for e in events if e.client_id != head.client_id), "other events are not mine")

got = []
head.on_event(got.append)
rx = head.relax()
check(head.wait_accepted(rx, 3.0).outcome == gaze.Outcome.ACCEPTED, "relax accepted")
check(any(e.type == "GOAL_ACCEPTED" and e.goal_seq == rx for e in got), f"on_event got relax's GOAL_ACCEPTED ({len(got)} events)")
check(head.next_event(0.0) is None, "with a callback, next_event returns None")
head.on_event(None)

print("PASS" if not failures else f"FAIL: {len(failures)} checks")
sys.exit(1 if failures else 0)
