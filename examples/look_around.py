#!/usr/bin/env python3
"""look_around.py: the Python client's example (README "Write an application").

Looks at two points in turn, waits for each motion to be done, then prints
every event the controller sent meanwhile (the waits take none of them).
Exit status: 0 both reached, 1 one was not, 2 the client could not start,
4 no controller. Configuration, model and DDS domain from the environment
(GAZE_CONFIG, GAZE_MODEL, GAZE_DDS_DOMAIN, CYCLONEDDS_URI); the module from
PYTHONPATH=PREFIX/lib/python3/dist-packages when not installed under /usr.
"""
import math
import sys

import gaze

try:
    head = gaze.Client()
except gaze.Error as e:
    print(f"look_around.py: {e}", file=sys.stderr)
    sys.exit(2)
if not head.wait_for_controller(5.0):
    print(f"look_around.py: no gaze controller on DDS domain {head.domain}", file=sys.stderr)
    sys.exit(4)

reached = 0
for x, y, z in [(1.0, 0.3, 0.2), (1.0, -0.3, 0.0)]:
    goal = head.look_at(x, y, z)
    r = head.wait_motion_done(goal, timeout=10.0)
    print(f"look at ({x:.2f}, {y:.2f}, {z:.2f}) m: goal {goal} {r.outcome.name}, "
          f"error {math.degrees(r.error_rad):.2f} deg {r.text}")
    reached += r.outcome == gaze.Outcome.DONE

mine = others = 0
for e in head.events(timeout=0.2):
    print(f"event {e.type:16} client {e.client_id} goal {e.goal_seq}{' (mine)' if e.mine else ''}: {e.text}")
    if e.mine:
        mine += 1
    else:
        others += 1
print(f"{reached} of 2 points reached; events: {mine} of my goals, {others} of others")
sys.exit(0 if reached == 2 else 1)
