#!/usr/bin/env python3
"""How far the survey is from where people walk: the coverage bound on fingerprinting.

For every waypoint of the traces of one role (default: test) in an ILC 2.0 site, the distance to
the nearest survey path on its floor (each survey trace's waypoints joined in time order, the
path its fingerprints lie on). A fix that always landed on the survey path nearest to the truth,
on the right floor, would have this as its error: the mean is what a fingerprint method scores
before any WiFi noise, since away from the paths a heat map holds only its prior.

With --estimates FILE (an `xins-replay --out` file), the mean error of those estimates per band
of that distance too (the estimate at a waypoint interpolated as score-estimates does).

  scripts/survey_coverage.py [--split FILE] [--role test] [--survey-role survey]
                             [--estimates FILE] [SITE_DIR]
"""
import argparse
import bisect
import collections
import gzip
import json
import math
import os
import sys


def waypoints(path):
    out = []
    with gzip.open(path, "rt", errors="replace") as f:
        for line in f:
            p = line.rstrip("\n").split("\t")
            if len(p) >= 4 and p[1] == "TYPE_WAYPOINT":
                try:
                    out.append((float(p[0]), float(p[2]), float(p[3])))
                except ValueError:
                    pass
    out.sort()
    return out


def segment_distance(px, py, ax, ay, bx, by):
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * dx + (py - ay) * dy) / length2))
    return math.hypot(px - ax - t * dx, py - ay - t * dy)


def path_distance(x, y, paths):
    best = math.inf
    for w in paths:
        if len(w) == 1:
            best = min(best, math.hypot(x - w[0][1], y - w[0][2]))
        for (_, ax, ay), (_, bx, by) in zip(w, w[1:]):
            best = min(best, segment_distance(x, y, ax, ay, bx, by))
    return best


def estimate_at(rows, ts, t):
    """Position and floor at time t from sorted (t, x, y, floor) rows and their times ts, as
    score-estimates reads them: before the first, the first; after the last, the last; else
    linear in time."""
    i = bisect.bisect_right(ts, t)
    if i == 0:
        return rows[0][1:]
    if i == len(rows):
        return rows[-1][1:]
    (t0, x0, y0, f0), (t1, x1, y1, _) = rows[i - 1], rows[i]
    a = 0.0 if t1 == t0 else (t - t0) / (t1 - t0)
    return x0 + a * (x1 - x0), y0 + a * (y1 - y0), f0


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    data = os.path.normpath(os.path.join(here, "..", "..", "shared", "data", "ilc20"))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("site", nargs="?", default=os.path.join(data, "site2"))
    ap.add_argument("--split", default=os.path.join(data, "split.tsv"))
    ap.add_argument("--role", default="test")
    ap.add_argument("--survey-role", default="survey")
    ap.add_argument("--estimates")
    args = ap.parse_args()
    if not os.path.isdir(args.site) or not os.path.isfile(args.split):
        sys.exit(f"survey_coverage: need a site directory and split.tsv (got {args.site}, "
                 f"{args.split})")
    site = os.path.basename(os.path.normpath(args.site))
    role = {}
    with open(args.split) as f:
        for line in f:
            r = line.rstrip("\n").split("\t")
            if len(r) >= 4 and r[0] == site:
                role[r[2]] = r[3]
    paths = collections.defaultdict(list)
    walks = []
    for floor in sorted(os.listdir(args.site)):
        traces = os.path.join(args.site, floor, "traces")
        if not os.path.isdir(traces):
            continue
        for name in sorted(os.listdir(traces)):
            trace = name.split(".")[0]
            if role.get(trace) == args.survey_role:
                w = waypoints(os.path.join(traces, name))
                if w:
                    paths[floor].append(w)
            elif role.get(trace) == args.role:
                walks.append((trace, floor, waypoints(os.path.join(traces, name))))
    estimates = collections.defaultdict(list)
    if args.estimates:
        with open(args.estimates) as f:
            for line in f:
                e = json.loads(line)
                estimates[e["trace"]].append((float(e["t"]), float(e["x"]), float(e["y"]),
                                              e.get("floor")))
        for rows in estimates.values():
            rows.sort(key=lambda r: r[0])
    bands = [(0, 2), (2, 5), (5, 10), (10, math.inf)]
    by_band = collections.defaultdict(list)
    distances = []
    for trace, floor, wps in walks:
        rows = estimates.get(trace)
        ts = [r[0] for r in rows] if rows else []
        for t, x, y in wps:
            d = path_distance(x, y, paths[floor])
            distances.append(d)
            if rows:
                ex, ey, ef = estimate_at(rows, ts, t)
                band = next(k for k, (lo, hi) in enumerate(bands) if lo <= d < hi)
                by_band[band].append((math.hypot(ex - x, ey - y), ef == floor))
    if not distances:
        sys.exit(f"survey_coverage: no waypoints in role {args.role!r}")
    s = sorted(distances)
    n = len(s)
    print(f"{site} {args.role}: {n} waypoints of {len(walks)} traces; distance to the nearest "
          f"{args.survey_role} path on their floor: mean {sum(s) / n:.2f} m, median "
          f"{s[n // 2]:.2f}, p75 {s[3 * n // 4]:.2f}, over 5 m {sum(d > 5 for d in s) / n:.2f}, "
          f"over 10 m {sum(d > 10 for d in s) / n:.2f}")
    for k, (lo, hi) in enumerate(bands):
        v = by_band.get(k)
        if not v:
            continue
        label = f"{lo}-{hi} m" if hi != math.inf else f">= {lo} m"
        print(f"  {label:8} {len(v) / n:5.2f} of the waypoints: mean error "
              f"{sum(e for e, _ in v) / len(v):5.1f} m, floor accuracy "
              f"{sum(f for _, f in v) / len(v):.2f}")


if __name__ == "__main__":
    main()
