#!/usr/bin/env python3
"""Reliability plot of reported uncertainty: error against the reported 68% radius, as SVG.

usage: scripts/reliability_plot.py OUT.svg SPLIT.tsv ROLE LABEL=ESTIMATES.jsonl [LABEL=...]

For each waypoint of the role's traces: the error of the estimate interpolated at its time and
the radius of the latest estimate at or before it, as ../shared/tools/score-estimates pairs them
(an estimate on another floor counts as an error beyond any radius).
Per estimate file, the waypoints are cut into 8 bins of equal count by radius; each bin is
drawn at (its median radius, its 68th-percentile error). A calibrated estimator lies on the
diagonal: there, 68% of the errors are within the radius. Also prints, per file and bin, the
radius range, the share of errors within the radius and the bin's 68th-percentile error.
Stdlib only; needs the shared data ($XINS_DATA, default ../shared/data/ilc20).
"""
import bisect
import collections
import gzip
import json
import os
import sys

DATA = os.environ.get("XINS_DATA", os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                "..", "..", "shared", "data", "ilc20"))
COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"]
BINS = 8
INF = float("inf")  # the error of a waypoint whose estimate is on another floor


def pairs(est_path, split, role):
    """(radius, error) per waypoint of the role's traces that have estimates."""
    est = collections.defaultdict(list)
    for line in open(est_path):
        e = json.loads(line)
        if "x" in e and "uncertainty" in e and "revised" not in e:
            est[e["trace"]].append((float(e["t"]), float(e["x"]), float(e["y"]),
                                    float(e["uncertainty"]), str(e.get("floor"))))
    out = []
    for row in open(split).read().split("\n")[1:]:
        r = row.split("\t")
        if len(r) < 4 or r[3] != role or r[2] not in est:
            continue
        e = sorted(est[r[2]])
        ts = [v[0] for v in e]
        with gzip.open(os.path.join(DATA, "site2", r[1], "traces", r[2] + ".txt.gz"), "rt",
                       errors="replace") as f:
            for line in f:
                p = line.rstrip("\n").split("\t")
                if len(p) < 4 or p[1] != "TYPE_WAYPOINT":
                    continue
                t, wx, wy = float(p[0]), float(p[2]), float(p[3])
                i = bisect.bisect_right(ts, t)
                a, b = e[max(i - 1, 0)], e[min(i, len(e) - 1)]
                w = 0.0 if b[0] == a[0] else min(max((t - a[0]) / (b[0] - a[0]), 0.0), 1.0)
                x, y = a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])
                latest = e[max(i - 1, 0)]
                error = ((x - wx) ** 2 + (y - wy) ** 2) ** 0.5 if latest[4] == r[1] else INF
                out.append((latest[3], error))
    return out


def quantile(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * len(v)))]


def bins(points):
    points = sorted(points)
    n = len(points)
    return [points[k * n // BINS:(k + 1) * n // BINS] for k in range(BINS) if n >= BINS]


def svg(series, out_path, title):
    size, pad = 420, 50
    values = [v for _, bs in series for b in bs
              for v in (quantile([e for _, e in b], 0.68), b[len(b) // 2][0]) if v < INF]
    top = max([5.0] + values) * 1.1  # a bin whose p68 is on another floor sits on the top edge

    def px(v):
        return pad + v / top * (size - 2 * pad)

    def py(v):
        return size - pad - v / top * (size - 2 * pad)
    s = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" '
         'font-size="12">' % (size, size), '<rect width="100%" height="100%" fill="white"/>',
         '<text x="%d" y="20" text-anchor="middle">%s</text>' % (size // 2, title),
         '<line x1="%f" y1="%f" x2="%f" y2="%f" stroke="#999" stroke-dasharray="4"/>' %
         (px(0), py(0), px(top), py(top)),
         '<rect x="%d" y="%d" width="%d" height="%d" fill="none" stroke="black"/>' %
         (pad, pad, size - 2 * pad, size - 2 * pad)]
    step = 5 if top <= 30 else 10
    for v in range(0, int(top) + 1, step):
        s.append('<text x="%f" y="%d" text-anchor="middle">%d</text>' % (px(v), size - pad + 15, v))
        s.append('<text x="%d" y="%f" text-anchor="end">%d</text>' % (pad - 5, py(v) + 4, v))
    s.append('<text x="%d" y="%d" text-anchor="middle">reported 68%% radius, median of the bin (m)'
             '</text>' % (size // 2, size - 12))
    s.append('<text x="14" y="%d" transform="rotate(-90 14 %d)" text-anchor="middle">'
             '68th-percentile error of the bin (m)</text>' % (size // 2, size // 2))
    for k, (label, bs) in enumerate(series):
        c = COLOURS[k % len(COLOURS)]
        pts = [(px(b[len(b) // 2][0]), py(min(quantile([e for _, e in b], 0.68), top)))
               for b in bs]
        s.append('<polyline fill="none" stroke="%s" stroke-width="2" points="%s"/>' %
                 (c, " ".join("%.1f,%.1f" % p for p in pts)))
        s.extend('<circle cx="%.1f" cy="%.1f" r="3" fill="%s"/>' % (x, y, c) for x, y in pts)
        s.append('<text x="%d" y="%d" fill="%s">%s</text>' % (pad + 8, pad + 16 + 15 * k, c, label))
    s.append("</svg>")
    with open(out_path, "w") as f:
        f.write("\n".join(s) + "\n")


def main(argv):
    if len(argv) < 4 or any("=" not in a for a in argv[3:]):
        sys.exit(__doc__)
    out_path, split, role = argv[:3]
    series = []
    for arg in argv[3:]:
        label, path = arg.split("=", 1)
        p = pairs(path, split, role)
        if len(p) < BINS:
            sys.exit("reliability_plot: %s has %d scored waypoints, fewer than %d" % (path, len(p), BINS))
        series.append((label, bins(p)))
        cover = sum(e <= r for r, e in p) / len(p)
        print("%s: %d waypoints, cover %.3f" % (label, len(p), cover))
        for b in series[-1][1]:
            print("  radius %5.1f-%5.1f m  cover %.2f  p68 error %5.1f m" %
                  (b[0][0], b[-1][0], sum(e <= r for r, e in b) / len(b),
                   quantile([e for _, e in b], 0.68)))
    svg(series, out_path, "%s, role %s" % (os.path.basename(split), role))


if __name__ == "__main__":
    main(sys.argv[1:])
