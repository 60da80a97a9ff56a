#!/usr/bin/python3
"""What the data allows a fusion to reach, whatever the filter: two oracles on a split's test role.

usage:
  scripts/fusion_bounds.py shift WIFI_ESTIMATES.jsonl SPLIT.tsv [ROLE]
  scripts/fusion_bounds.py magnetic SPLIT.tsv [ROLE] [BANDWIDTH_M]

shift: the best a fusion of WiFi fixes, a perfect dead reckoning and the walls can do. It is
given each walk's true shape (the waypoints' relative motion, i.e. a PDR without heading or step
error) and places it by one shift s, the one that fits the walk's WiFi fixes best (least squares
of fix - (waypoint + s), s on a 0.5 m grid within 15 m), among the shifts whose polyline crosses
no more walls (GeoJSON rings, as the floor plan builds them) than the true one. Its error is |s|
at every waypoint. "live" fits s to the fixes up to each waypoint, "smoothed" to the whole walk;
"no walls" drops the wall test. WIFI_ESTIMATES is `xins-replay --out` of a `--mode wifi_only`
run (scripts/eval.sh prints its path), read at each waypoint as the reference scorer does.

magnetic: how much position the magnetometer carries, at its most favourable: a map of the
field (magnitude, and the vertical and horizontal parts through the phone's own rotation vector)
from the survey role's walks at their interpolated waypoint positions (Gaussian kernel mean,
BANDWIDTH_M, default 1), then each test walk's 0.5 s field means compared with the map along its
true positions and along the same positions shifted 2, 4 and 6 m in a random direction. Prints
the share of walks whose true positions fit better (0.5 is chance).

Analysis only (not part of `make test`); needs python3-numpy and the shared data.
"""
import collections
import gzip
import json
import math
import os
import random
import sys

try:
    import numpy as np
except ImportError:
    sys.exit("fusion_bounds: needs numpy: apt-get install python3-numpy (and run /usr/bin/python3)")

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "ilc20")
DATA = os.environ.get("XINS_DATA", DATA)


def split_rows(split, role):
    rows = [r.split("\t") for r in open(split).read().split("\n")[1:] if r]
    return [(floor, trace, r) for _, floor, trace, r in rows if role is None or r == role]


def trace_lines(floor, trace):
    path = os.path.join(DATA, "site2", floor, "traces", trace + ".txt.gz")
    with gzip.open(path, "rt", errors="replace") as f:
        for line in f:
            if not line.startswith("#"):
                p = line.rstrip("\n").split("\t")
                if len(p) >= 3:
                    yield p


def waypoints(floor, trace):
    return [(int(p[0]), float(p[2]), float(p[3])) for p in trace_lines(floor, trace)
            if p[1] == "TYPE_WAYPOINT"]


# ---- shift ----------------------------------------------------------------------------------

def floor_walls(floor, cache={}):
    """The floor's wall segments (x0, y0, x1, y1) in floor meters."""
    if floor in cache:
        return cache[floor]
    d = os.path.join(DATA, "site2", floor)
    g = json.load(open(os.path.join(d, "geojson_map.json")))
    info = json.load(open(os.path.join(d, "floor_info.json")))["map_info"]

    def rings(geom):
        if geom["type"] == "Polygon":
            return geom["coordinates"]
        if geom["type"] == "MultiPolygon":
            return [r for poly in geom["coordinates"] for r in poly]
        return []
    outline = np.array([c for r in rings(g["features"][0]["geometry"]) for c in r], dtype=float)
    lo, hi = outline.min(0), outline.max(0)
    size = np.array([info["width"], info["height"]])
    segs = []
    for feature in g["features"]:
        for r in rings(feature["geometry"]):
            a = (np.array(r, dtype=float) - lo) / (hi - lo) * size
            segs.extend(np.hstack([a[:-1], a[1:]]))
    cache[floor] = np.array(segs)
    return cache[floor]


def crossings(poly, walls):
    """Proper intersections between the polyline's segments and the walls."""
    n = 0
    cx, cy, dx, dy = walls[:, 0], walls[:, 1], walls[:, 2], walls[:, 3]
    for (ax, ay), (bx, by) in zip(poly[:-1], poly[1:]):
        d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
        d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
        d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
        n += int(np.sum((d1 * d2 < 0) & (d3 * d4 < 0)))
    return n


def fixes_at(estimates, wps):
    """The estimate at each waypoint, interpolated in time as the reference scorer does."""
    et = np.array([e[0] for e in estimates])
    ex = np.array([e[1] for e in estimates])
    ey = np.array([e[2] for e in estimates])
    return np.array([(np.interp(t, et, ex), np.interp(t, et, ey)) for t, _, _ in wps])


def shift(est_path, split, role):
    est = collections.defaultdict(list)
    for line in open(est_path):
        e = json.loads(line)
        if "x" in e and "revised" not in e:
            est[e["trace"]].append((e["t"], e["x"], e["y"]))
    grid = np.arange(-15, 15.01, 0.5)
    cand = np.array([(sx, sy) for sx in grid for sy in grid])
    out = collections.defaultdict(list)
    for floor, trace, _ in split_rows(split, role):
        if trace not in est:
            continue
        wps = waypoints(floor, trace)
        truth = np.array([(x, y) for _, x, y in wps])
        err = fixes_at(sorted(est[trace]), wps) - truth
        lo, hi = truth.min(0) - 20, truth.max(0) + 20
        w = floor_walls(floor)
        w = w[(np.maximum(w[:, 0], w[:, 2]) > lo[0]) & (np.minimum(w[:, 0], w[:, 2]) < hi[0]) &
              (np.maximum(w[:, 1], w[:, 3]) > lo[1]) & (np.minimum(w[:, 1], w[:, 3]) < hi[1])]
        base = [crossings(truth[:k + 1], w) for k in range(len(truth))]
        # valid[c, k]: shift c keeps the first k + 1 waypoints' track within the true one's walls.
        valid = np.zeros((len(cand), len(truth)), bool)
        for c, s in enumerate(cand):
            moved = truth + s
            for k in range(len(truth)):
                if crossings(moved[:k + 1], w) > base[k]:
                    break
                valid[c, k] = True
        for k in range(len(truth)):
            for name, upto in (("live", k + 1), ("smoothed", len(truth))):
                sse = ((err[None, :upto, :] - cand[:, None, :]) ** 2).sum((1, 2))
                out[name + ", no walls"].append(math.hypot(*err[:upto].mean(0)))
                sse[~valid[:, upto - 1]] = np.inf
                out[name + ", walls"].append(math.hypot(*cand[np.argmin(sse)]))
            out["the WiFi fixes themselves"].append(math.hypot(*err[k]))
    for name, v in out.items():
        print("%-26s mean error %.2f m over %d waypoints" % (name, float(np.mean(v)), len(v)))


# ---- magnetic -------------------------------------------------------------------------------

def field_samples(floor, trace):
    """(t_ms, x, y, |B|, B_up, B_horizontal) per 0.5 s of the walk, at interpolated positions."""
    samples, rv, wps = [], None, []
    for p in trace_lines(floor, trace):
        kind = p[1]
        if kind == "TYPE_ROTATION_VECTOR" and len(p) >= 5:
            rv = [float(v) for v in p[2:5]]
        elif kind == "TYPE_MAGNETIC_FIELD" and rv is not None and len(p) >= 5:
            x, y, z = rv
            w = math.sqrt(max(0.0, 1 - x * x - y * y - z * z))
            up = np.array([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)])
            b = np.array([float(v) for v in p[2:5]])
            vertical = float(up @ b)
            mag = float(np.linalg.norm(b))
            samples.append((int(p[0]), mag, vertical, math.sqrt(max(0.0, mag * mag - vertical ** 2))))
        elif kind == "TYPE_WAYPOINT":
            wps.append((int(p[0]), float(p[2]), float(p[3])))
    if len(wps) < 2 or not samples:
        return []
    wt, wx, wy = (np.array([w[i] for w in wps]) for i in range(3))
    bins = collections.defaultdict(list)
    for s in samples:
        if wt[0] <= s[0] <= wt[-1]:
            bins[s[0] // 500].append(s)
    out = []
    for _, v in sorted(bins.items()):
        t = float(np.mean([s[0] for s in v]))
        m = np.mean([s[1:] for s in v], axis=0)
        out.append((t, float(np.interp(t, wt, wx)), float(np.interp(t, wt, wy)), *m))
    return out


def magnetic(split, role, bandwidth):
    random.seed(1)
    survey, test = collections.defaultdict(list), collections.defaultdict(list)
    for floor, trace, r in split_rows(split, None):
        if r == "survey":
            survey[floor].extend(field_samples(floor, trace))
        elif r == role:
            test[floor].append(field_samples(floor, trace))
    wins = collections.defaultdict(lambda: [0, 0])
    for floor, walks in test.items():
        pts = np.array(survey[floor])
        if len(pts) == 0:
            continue

        def map_at(x, y):
            k = np.exp(-((pts[:, 1] - x) ** 2 + (pts[:, 2] - y) ** 2) / (2 * bandwidth ** 2))
            return None if k.sum() < 0.5 else (k[:, None] * pts[:, 3:6]).sum(0) / k.sum()
        for walk in walks:
            for off in (2, 4, 6):
                a = random.uniform(0, 2 * math.pi)
                d = off * np.array([math.cos(a), math.sin(a)])
                r0, r1 = [], []
                for s in walk[::2]:
                    m0, m1 = map_at(s[1], s[2]), map_at(s[1] + d[0], s[2] + d[1])
                    if m0 is not None and m1 is not None:
                        r0.append(np.array(s[3:6]) - m0)
                        r1.append(np.array(s[3:6]) - m1)
                if len(r0) < 5:
                    continue
                r0, r1 = np.array(r0), np.array(r1)
                for c, name in enumerate(("magnitude", "vertical", "horizontal")):
                    tally = wins[(off, name)]
                    tally[0] += int((r0[:, c] ** 2).sum() < (r1[:, c] ** 2).sum())
                    tally[1] += 1
    for (off, name), (won, n) in sorted(wins.items()):
        print("shift %d m  %-10s  the true positions fit better in %.2f of %d walks" %
              (off, name, won / n, n))


if __name__ == "__main__":
    a = sys.argv[1:]
    if len(a) >= 3 and a[0] == "shift":
        shift(a[1], a[2], a[3] if len(a) > 3 else "test")
    elif len(a) >= 2 and a[0] == "magnetic":
        magnetic(a[1], a[2] if len(a) > 2 else "test", float(a[3]) if len(a) > 3 else 1.0)
    else:
        sys.exit(__doc__)
