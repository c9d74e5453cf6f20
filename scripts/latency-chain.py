#!/usr/bin/env python3
"""The latency chain of a recording, stage by stage: observation capture ->
gateway publish -> controller receive -> command publish -> servo apply, for
the owner's cycles that fused a new observation. Prints a markdown table
(p50, p99, max in ms) and how much of the chain is waiting for the next
30 ms control tick (publish -> receive: the controller takes observations at
its tick) and for the next 1 ms servo tick.

    scripts/latency-chain.py out/system/recording.sqlite
"""
import sqlite3
import sys


def pct(values, p):
    v = sorted(values)
    return v[int(p * (len(v) - 1))] if v else float("nan")


def main():
    if len(sys.argv) != 2:
        print(__doc__)
        return 2
    db = sqlite3.connect(f"file:{sys.argv[1]}?mode=ro", uri=True)
    rows = db.execute(
        "SELECT observation_capture_time_ns, observation_publish_time_ns, observation_receive_time_ns, "
        "command_publish_time_ns, servo_receive_time_ns, servo_apply_time_ns FROM cycles "
        "WHERE owner = 1 AND observation_is_new = 1 AND chain_complete = 1 AND apply_result IN (0, 1)").fetchall()
    if not rows:
        print("no complete cycles with a new observation in this recording")
        return 1
    ms = lambda a, b: (b - a) * 1e-6
    stages = [
        ("capture -> gateway publish (camera latency, simulated 40 ms)", [ms(r[0], r[1]) for r in rows]),
        ("gateway publish -> controller take (DDS hop + wait for the 30 ms tick)", [ms(r[1], r[2]) for r in rows]),
        ("controller take -> command publish (compute)", [ms(r[2], r[3]) for r in rows]),
        ("command publish -> servo arrival (DDS hop; stamped in the servo's receive thread)", [ms(r[3], r[4]) for r in rows]),
        ("servo arrival -> apply (at the next 1 ms tick, or at once between ticks: servo_gateway.apply_on_arrival)",
         [ms(r[4], r[5]) for r in rows]),
        ("command publish -> servo apply", [ms(r[3], r[5]) for r in rows]),
        ("capture -> command publish", [ms(r[0], r[3]) for r in rows]),
        ("capture -> servo apply (the whole chain)", [ms(r[0], r[5]) for r in rows]),
        ("gateway publish -> servo apply (what this system adds)", [ms(r[1], r[5]) for r in rows]),
    ]
    print(f"{len(rows)} cycles with a new observation\n")
    print("| stage | p50 [ms] | p99 [ms] | max [ms] |")
    print("|---|---|---|---|")
    for name, v in stages:
        print(f"| {name} | {pct(v, 0.5):.3f} | {pct(v, 0.99):.3f} | {max(v):.3f} |")
    added = [ms(r[1], r[5]) for r in rows]
    tick_wait = [ms(r[1], r[2]) for r in rows]
    share = sum(tick_wait) / sum(added) if sum(added) > 0 else float("nan")
    # Every applied command (not only the cycles with a new observation): at its tick or on arrival.
    try:
        ap = db.execute("SELECT apply_time_ns - receive_time_ns, tick_wait_ms, on_arrival FROM servo_applies "
                        "WHERE result IN (0, 1) AND tick_wait_ms IS NOT NULL").fetchall()
    except sqlite3.OperationalError:  # a recording from before the tick_wait_ms column
        ap = []
    if ap:
        waits = [a[0] * 1e-6 for a in ap]
        between = sum(1 for a in ap if a[2] == 1)
        print(f"\nAll {len(ap)} applied commands: arrival -> apply p50 {pct(waits, 0.5):.3f} ms, p99 {pct(waits, 0.99):.3f} ms, "
              f"max {max(waits):.3f} ms; {between} ({100 * between / len(ap):.1f} %) applied on arrival, between ticks; "
              f"the wait for the regular tick p50 {pct([a[1] for a in ap], 0.5):.3f} ms.")
    print(f"\nWaiting for the next 30 ms tick is {100 * share:.0f} % of the time the system adds after the gateway "
          f"(mean {sum(tick_wait) / len(tick_wait):.2f} ms of {sum(added) / len(added):.2f} ms; a uniform wait would be 15 ms).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
