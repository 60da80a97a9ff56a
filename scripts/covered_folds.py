#!/usr/bin/env python3
"""Held-out folds of a split's survey role that stay on surveyed ground, for tuning.

split-covered.tsv's test walks were chosen to go over surveyed ground (93% of their waypoints
within 1 m of a survey waypoint; ../shared/data/ilc20/README.md). Every 5th survey walk held out
(`scripts/eval.sh val-splits`) is not such a walk: taking it out of the survey leaves much of its
own path unsurveyed. So this picks, for each of K folds, survey walks whose waypoints lie within
RADIUS m of a waypoint of the survey walks left in (at least SHARE of them), at most one in
EVERY of a floor's survey walks, and writes OUT_DIR/NAME-cK.tsv with those walks in a `val` role.
Only survey walks are read: the test role is never looked at.

  scripts/covered_folds.py SPLIT OUT_DIR [--folds 2] [--every 3] [--radius 1.0] [--share 0.8]
"""
import argparse
import collections
import gzip
import math
import os


def waypoints(path):
    out = []
    with gzip.open(path, "rt", errors="replace") as f:
        for line in f:
            p = line.split("\t")
            if len(p) >= 4 and p[1] == "TYPE_WAYPOINT":
                out.append((float(p[2]), float(p[3])))
    return out


def near_other(x, y, cell, wps, radius, out):
    """Whether (x, y) lies within radius of a waypoint of a floor walk not in `out`."""
    cx, cy = int(x // radius), int(y // radius)
    return any(math.hypot(x - px, y - py) <= radius
               for dx in (-1, 0, 1) for dy in (-1, 0, 1)
               for o in cell.get((cx + dx, cy + dy), ()) if o not in out
               for px, py in wps[o])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("split")
    ap.add_argument("out_dir")
    ap.add_argument("--folds", type=int, default=2)
    ap.add_argument("--every", type=int, default=3)
    ap.add_argument("--radius", type=float, default=1.0)
    ap.add_argument("--share", type=float, default=0.8)
    a = ap.parse_args()
    root = os.path.dirname(os.path.abspath(a.split))
    rows = [l.rstrip("\n").split("\t") for l in open(a.split)]
    header, rows = rows[0], rows[1:]
    by_floor = collections.defaultdict(list)
    for r in rows:
        if r[3] == "survey":
            by_floor[(r[0], r[1])].append(r[2])
    wps = {}
    for (site, floor), ids in by_floor.items():
        for t in ids:
            wps[t] = waypoints(os.path.join(root, site, floor, "traces", t + ".txt.gz"))
    name = os.path.basename(a.split).rsplit(".", 1)[0]
    os.makedirs(a.out_dir, exist_ok=True)
    taken = set()
    for k in range(1, a.folds + 1):
        val = set()
        for key, ids in sorted(by_floor.items()):
            quota = len(ids) // a.every
            # Grid of the floor's survey waypoints, per walk, for the nearest-point test.
            cell = collections.defaultdict(set)
            for t in ids:
                for x, y in wps[t]:
                    cell[(int(x // a.radius), int(y // a.radius))].add(t)
            picked = []
            for t in sorted(ids, key=lambda t: (t in taken, t)):  # walks not yet held out first
                if len(picked) >= quota or not wps[t] or t in taken:
                    continue
                out = set(picked) | {t}
                near = sum(near_other(x, y, cell, wps, a.radius, out) for x, y in wps[t])
                if near >= a.share * len(wps[t]):
                    picked.append(t)
            val.update(picked)
        taken |= val
        path = os.path.join(a.out_dir, f"{name}-c{k}.tsv")
        with open(path, "w") as f:
            f.write("\t".join(header) + "\n")
            for r in rows:
                role = "val" if r[3] == "survey" and r[2] in val else r[3]
                f.write("\t".join(r[:3] + [role]) + "\n")
        print(f"{path}: {len(val)} val walks")


if __name__ == "__main__":
    main()
