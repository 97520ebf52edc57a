#!/usr/bin/env python3
"""Writes the example uploads of the README's walkthrough (examples/walkthrough.sh) into this
directory: trial.csv, trial.f32 and demo.json.

Each trial is a smooth 7-joint reach of the LWR 4+ from a rest posture to a goal and back,
with a pause between (two sub-movements, a boundary at 1.8 s), sampled at 100 Hz: minimum-jerk
profiles of 1.5 s, a 0.5 s pause, 1.5 s back. The second trial of demo.json bows out a little
(as a second demonstration of the same movement would). Run it again after changing it:

    python3 examples/make.py
"""
import json
import math
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
REST = [0.0, 0.3, 0.0, -1.2, 0.0, 0.6, 0.0]
GOAL = [0.6, 0.7, -0.3, -0.6, 0.4, 0.2, 0.5]


def min_jerk(s):
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


def trial(hz=100.0, bow=0.0):
    reach, pause, back = 1.5, 0.5, 1.5
    n = int((reach + pause + back) * hz) + 1
    t, q = [], []
    for k in range(n):
        time = k / hz
        if time <= reach:
            a = min_jerk(time / reach)
        elif time <= reach + pause:
            a = 1.0
        else:
            a = 1.0 - min_jerk((time - reach - pause) / back)
        row = [
            round(r + a * (g - r) + bow * math.sin(math.pi * a) * (j + 1) / 7, 6)
            for j, (r, g) in enumerate(zip(REST, GOAL))
        ]
        t.append(round(time, 6))
        q.append(row)
    return t, q


def main():
    t, q = trial()
    with open(os.path.join(HERE, "trial.csv"), "w") as f:
        f.write("t,j1,j2,j3,j4,j5,j6,j7\n")
        for time, row in zip(t, q):
            f.write(",".join(str(v) for v in [time] + row) + "\n")
    # One trial as raw little-endian f32 rows of 7 joints (the time step goes in x-time-step).
    with open(os.path.join(HERE, "trial.f32"), "wb") as f:
        for row in q:
            f.write(struct.pack("<7f", *row))
    trials = []
    for bow in (0.0, 0.02):
        t, q = trial(bow=bow)
        trials.append({"t": t, "joints": q})
    demo = {
        "trials": trials,
        "boundaries": [1.8],
        "options": {"layout": "equal", "regression": "ls", "max_nde": 0.05,
                    "spaces": ["joint", "cartesian"]},
    }
    with open(os.path.join(HERE, "demo.json"), "w") as f:
        json.dump(demo, f, separators=(",", ":"))
        f.write("\n")


if __name__ == "__main__":
    main()
