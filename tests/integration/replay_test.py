#!/usr/bin/env python3
"""Integration test of xins-replay against the real xinsd: a simulated venue built with
xins-sim and xins-survey import-ilc, a simulated walk replayed through Locator.Track, and the
--plot SVGs (floor plan from MapAdmin.GetFloor, estimate track, waypoints) read back with
Python's XML parser and checked against the estimates (--out) and the trace's waypoints.

    replay_test.py --xinsd build/bin/xinsd --bin-dir build/bin --proto-dir proto
"""
import gzip
import json
import math
import os
import re
import sqlite3
import subprocess
import sys
import time
import unittest
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import create_sim_venue  # noqa: E402

SVG = "{http://www.w3.org/2000/svg}"


def path_vertices(d):
    """[(x, y), ...] of an SVG path's d attribute as SvgPlot writes it (M/L/Z only)."""
    nums = [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", d)]
    return list(zip(nums[0::2], nums[1::2]))


def by_class(root, tag, cls):
    return [e for e in root.iter(SVG + tag) if e.get("class") == cls]


def waypoints_of(trace):
    with gzip.open(trace, "rt") as f:
        return [(float(p[2]), float(p[3])) for p in (line.split("\t") for line in f)
                if len(p) >= 4 and p[1] == "TYPE_WAYPOINT"]


def waypoints_with_time(trace):
    with gzip.open(trace, "rt") as f:
        return [(int(p[0]), float(p[2]), float(p[3])) for p in (line.split("\t") for line in f)
                if len(p) >= 4 and p[1] == "TYPE_WAYPOINT"]


def truth_track(wps, step_ms=100):
    """The walker's true position every step_ms, linear between the waypoints."""
    for (t0, x0, y0), (t1, x1, y1) in zip(wps, wps[1:]):
        for t in range(t0, t1, step_ms):
            a = (t - t0) / (t1 - t0)
            yield t, x0 + a * (x1 - x0), y0 + a * (y1 - y0)


class ReplayTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "replay_test_"

    def start_xinsd(self):
        # xins-replay is a load test from one address: its looped passes start sessions faster
        # than one visitor's quota (peer_limits.h) allows, so the suite raises it by flag, as
        # scripts/eval.sh load does.
        return base.Xinsd(self.dir, extra=["--session-starts-per-peer-per-min", "100000",
                                           "--bytes-per-peer-per-s", "1e9"]).start()

    def setUp(self):
        super().setUp()
        self.walk = create_sim_venue(self, "sim", base.ARGS.bin_dir, os.path.join(self.dir, "data"))

    def replay(self, *extra, ok=True):
        cmd = [os.path.join(base.ARGS.bin_dir, "xins-replay"), "--server", self.server.grpc,
               "--venue", "sim", *extra]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        self.last_stderr = r.stderr
        if ok:
            self.assertEqual(r.returncode, 0, f"{r.stdout}\n{r.stderr}")
        return r

    def test_plot_draws_the_floor_plan_the_estimates_and_the_waypoints(self):
        plots = os.path.join(self.dir, "plots")  # created by xins-replay
        est = os.path.join(self.dir, "est.jsonl")
        r = self.replay("--plot", plots, "--admin-token-file", self.server.token_file,
                        "--out", est, self.walk)
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        with open(est) as f:
            estimates = [json.loads(line) for line in f]
        self.assertGreater(len(estimates), 20)
        floors = sorted({e["floor"] for e in estimates} | {"F1"})  # F1: the walk's waypoints
        files = sorted(os.listdir(plots))
        self.assertEqual(files, [f"walk7-{f}.svg" for f in floors])
        self.assertEqual(summary["plots"], len(files))

        root = ET.parse(os.path.join(plots, "walk7-F1.svg")).getroot()
        self.assertEqual(root.tag, SVG + "svg")
        outline = by_class(root, "path", "floor-outline")
        self.assertEqual(len(outline), 1, "the floor plan came from MapAdmin.GetFloor")
        # Every other polygon feature of the uploaded GeoJSON is an obstacle (xins:landmark
        # ones aside), one path per ring.
        with open(os.path.join(self.dir, "data", "sim-site", "F1", "geojson_map.json")) as f:
            features = json.load(f)["features"][1:]
        rings = sum(len(ft["geometry"]["coordinates"]) for ft in features
                    if ft["geometry"]["type"] == "Polygon"
                    and "xins:landmark" not in ft.get("properties", {}))
        self.assertGreater(rings, 0)
        self.assertEqual(len(by_class(root, "path", "floor-obstacle")), rings)

        # The outline's bounding box is the floor's extent: [0, W] x [0, H] metres, drawn with
        # north up. From it, metres -> SVG user units.
        with open(os.path.join(self.dir, "data", "sim-site", "F1", "floor_info.json")) as f:
            info = json.load(f)["map_info"]
        xs, ys = zip(*path_vertices(outline[0].get("d")))
        sx = (max(xs) - min(xs)) / info["width"]
        sy = (max(ys) - min(ys)) / info["height"]
        self.assertAlmostEqual(sx, sy, delta=0.01)

        def to_svg(x, y):
            return min(xs) + x * sx, max(ys) - y * sy

        on_f1 = [e for e in estimates if e["floor"] == "F1"]
        tracks = [p for p in by_class(root, "path", "series-path")
                  if p.get("data-name").startswith("estimates")]
        self.assertEqual(len(tracks), 1)
        self.assertEqual(tracks[0].get("data-name"), f"estimates ({len(on_f1)})")
        drawn = path_vertices(tracks[0].get("d"))
        self.assertGreater(len(drawn), 5)
        self.assertLessEqual(len(drawn), len(on_f1))  # decimated, never invented
        for got, e in ((drawn[0], on_f1[0]), (drawn[-1], on_f1[-1])):
            want = to_svg(e["x"], e["y"])
            self.assertAlmostEqual(got[0], want[0], delta=0.1)
            self.assertAlmostEqual(got[1], want[1], delta=0.1)

        # The waypoints (truth), one marker each, where the trace has them.
        wps = waypoints_of(self.walk)
        groups = [g for g in root.iter(SVG + "g")
                  if g.get("class") == "points" and g.get("data-name").startswith("waypoints")]
        self.assertEqual(len(groups), 1)
        markers = [c for c in groups[0] if c.get("class") == "marker"]
        self.assertEqual(len(markers), len(wps))
        for c, (x, y) in zip(markers, wps):
            want = to_svg(x, y)
            self.assertAlmostEqual(float(c.get("cx")), want[0], delta=0.05)
            self.assertAlmostEqual(float(c.get("cy")), want[1], delta=0.05)
        # Uncertainty circles: the first estimate's, then at most one per 10 s of trace time.
        circles = by_class(root, "circle", "uncertainty")
        span_s = (on_f1[-1]["t"] - on_f1[0]["t"]) / 1000
        self.assertGreaterEqual(len(circles), 2)
        self.assertLessEqual(len(circles), span_s / 10 + 1)
        c0 = to_svg(on_f1[0]["x"], on_f1[0]["y"])
        self.assertAlmostEqual(float(circles[0].get("cx")), c0[0], delta=0.1)
        self.assertAlmostEqual(float(circles[0].get("r")), on_f1[0]["uncertainty"] * sx,
                               delta=0.1)

        legend = [t.text for g in by_class(root, "g", "legend") for t in g.iter(SVG + "text")]
        self.assertIn(f"estimates ({len(on_f1)})", legend)
        self.assertIn(f"waypoints ({len(wps)}, truth)", legend)
        self.assertEqual(len(by_class(root, "g", "scale-bar")), 1)

    def test_plot_without_the_token_warns_and_draws_no_floor_plan(self):
        plots = os.path.join(self.dir, "plots-no-token")
        r = self.replay("--plot", plots, self.walk)
        self.assertIn("without --admin-token-file", r.stderr)
        root = ET.parse(os.path.join(plots, "walk7-F1.svg")).getroot()
        self.assertEqual(by_class(root, "path", "floor-outline"), [])
        self.assertTrue([p for p in by_class(root, "path", "series-path")
                         if p.get("data-name").startswith("estimates")])

    def test_plot_with_a_wrong_token_says_why_the_plan_is_missing(self):
        bad = os.path.join(self.dir, "bad-token")
        with open(bad, "w") as f:
            f.write("not-the-token-0123456789\n")
        plots = os.path.join(self.dir, "plots-bad-token")
        r = self.replay("--plot", plots, "--admin-token-file", bad, self.walk)
        self.assertIn("UNAUTHENTICATED", r.stderr)
        root = ET.parse(os.path.join(plots, "walk7-F1.svg")).getroot()
        self.assertEqual(by_class(root, "path", "floor-outline"), [])

    def test_ramp_starts_every_worker_within_the_run(self):
        # 3 workers over 1.5 s (at 0, 0.5 and 1 s) in a 2.5 s real-time load test: each starts
        # at least one session, none fails, and the run lasts the duration.
        r = self.replay("--concurrency", "3", "--ramp", "1.5", "--duration", "2.5",
                        "--speed", "realtime", self.walk)
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        self.assertGreaterEqual(summary["sessions"], 3)
        self.assertEqual(summary["failed"], 0)
        self.assertGreater(summary["batches"], 0)
        self.assertGreaterEqual(summary["wall_s"], 2.5)
        for bad in ("-1", "x", "7200"):
            r = self.replay("--ramp", bad, self.walk, ok=False)
            self.assertEqual(r.returncode, 2)
            self.assertIn("xins-replay: --ramp: ", r.stderr)

    def test_latency_log_has_a_line_per_answered_batch(self):
        # --latency-log: one JSON line per latency sample of the summary, with the batch's
        # sequence number, its send time within the run, and the latency the histogram counts.
        log = os.path.join(self.dir, "latency.jsonl")
        t0 = time.time() * 1000
        r = self.replay("--latency-log", log, self.walk)
        t1 = time.time() * 1000
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        with open(log) as f:
            lines = [json.loads(line) for line in f]
        self.assertEqual(len(lines), summary["latency_ms"]["samples"])
        self.assertGreater(len(lines), 0)
        self.assertEqual({e["trace"] for e in lines}, {"walk7"})
        seqs = [e["batch_seq"] for e in lines]
        self.assertEqual(len(set(seqs)), len(seqs), "a batch answered twice")
        for e in lines:
            self.assertTrue(t0 <= e["sent_unix_ms"] <= t1, e)
            self.assertGreaterEqual(e["latency_ms"], 0)
        self.assertAlmostEqual(max(e["latency_ms"] for e in lines), summary["latency_ms"]["max"],
                               delta=0.01)
        r = self.replay("--latency-log", os.path.join(self.dir, "no", "such", "dir.jsonl"),
                        self.walk, ok=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("cannot write", r.stderr)

    def test_looped_passes_replay_the_whole_trace_each_time(self):
        # With --duration the trace is loaded once and shared by its passes; thinning the scans
        # for --obey-scan-hints must not eat into the next pass's (scans_total counts each
        # pass's scans before the thinning).
        once = json.loads(self.replay("--obey-scan-hints", self.walk).stdout.strip().splitlines()[-1])
        self.assertGreater(once["scans_total"], once["scans_sent"])
        # Long enough for three passes at the pace of the single one (a sanitizer build on a
        # busy machine takes a second or more a pass).
        duration = max(3, math.ceil(3.5 * once["wall_s"]) + 1)
        r = self.replay("--obey-scan-hints", "--duration", str(duration), self.walk)
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        self.assertEqual(summary["failed"], 0)
        self.assertGreaterEqual(summary["sessions"], 3)
        # Every pass but the last (cut at the deadline) saw all of the trace's scans.
        self.assertGreaterEqual(summary["scans_total"], (summary["sessions"] - 1) * once["scans_total"])

    def guided(self, destination, *extra):
        """Replays the walk guided to `destination`; its guided estimates (--out) and summary."""
        est = os.path.join(self.dir, "guided.jsonl")
        r = self.replay("--destination", destination, "--out", est, *extra, self.walk)
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        self.assertEqual(summary["failed"], 0, r.stdout + r.stderr)
        with open(est) as f:
            lines = [json.loads(line) for line in f]
        return [e for e in lines if "guidance" in e], summary

    def test_a_walker_who_turns_away_from_the_route_is_rerouted_within_three_seconds(self):
        # The walk goes north from the block's south-west corner (0.9, 0.9), round the block
        # clockwise. Guided to (6, 0.9), 5 m east along the south corridor, it turns away from
        # the route at once: the session reroutes, and, once round the block, arrives.
        guided, summary = self.guided("point:F1,6,0.9")
        self.assertGreater(len(guided), 100)
        g = summary["guidance"]
        self.assertGreaterEqual(g["reroutes"], 1, g)
        self.assertEqual(g["out_of_order"], 0, g)
        self.assertEqual(g["arrived"], 1, g)
        self.assertEqual(guided[0]["guidance"]["route_seq"], 1)
        # Leaving the route: the walker (the trace's waypoints, the truth) more than 5 m from
        # the first route, which runs along the south corridor (y 0.9) from x 0.9 to 6. The
        # reroute comes within 3 s of sensor time of that.
        wps = waypoints_with_time(self.walk)
        left_t = next(t for t, x, y in truth_track(wps)
                      if math.hypot(max(0.9 - x, 0, x - 6), y - 0.9) > 5.0)
        rerouted = next(e for e in guided if e["guidance"]["rerouted"])
        self.assertGreaterEqual(rerouted["t"], left_t)
        self.assertLessEqual(rerouted["t"] - left_t, 3000, rerouted)
        self.assertEqual(rerouted["guidance"]["route_seq"], 2)
        # Arrived near the goal, and nothing left to walk then.
        arrived = next(e for e in guided if e["guidance"]["arrived"])
        self.assertLess(math.hypot(arrived["x"] - 6, arrived["y"] - 0.9), 4.0, (arrived, g, self.last_stderr))
        self.assertEqual(arrived["guidance"]["distance_left"], 0)

    def test_a_walk_guided_to_its_own_end_fires_its_instructions_in_order(self):
        guided, summary = self.guided("last-waypoint")
        g = summary["guidance"]
        self.assertGreaterEqual(g["fired"], 2, g)
        self.assertEqual(g["out_of_order"], 0, g)
        self.assertEqual(g["no_route"], 0, g)
        # The distance left shrinks as the walk goes, to the end.
        self.assertLess(guided[-1]["guidance"]["distance_left"], 5.0)

    def test_an_unknown_destination_is_refused_with_its_reason(self):
        r = self.replay("--destination", "no-such-shop", self.walk, ok=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("no place 'no-such-shop'", r.stdout + r.stderr)
        r = self.replay("--destination", "point:F1,x,2", self.walk, ok=False)
        self.assertEqual(r.returncode, 1, r.stdout + r.stderr)
        self.assertIn("point:FLOOR,X,Y", r.stdout + r.stderr)

    def test_pdr_only_starts_at_the_first_waypoint_when_asked(self):
        # pdr_only needs an initial position, which an ILC trace does not carry: refused with the
        # server's reason, unless --start-at-first-waypoint gives the trace's first waypoint.
        r = self.replay("--mode", "pdr_only", self.walk, ok=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("initial_position", r.stdout + r.stderr)
        est = os.path.join(self.dir, "pdr.jsonl")
        r = self.replay("--mode", "pdr_only", "--start-at-first-waypoint", "--out", est, self.walk)
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        self.assertEqual(summary["failed"], 0)
        with open(est) as f:
            first = json.loads(f.readline())
        wp = None
        with gzip.open(self.walk, "rt") as f:
            for line in f:
                p = line.rstrip("\n").split("\t")
                if len(p) >= 4 and p[1] == "TYPE_WAYPOINT":
                    wp = (float(p[2]), float(p[3]))
                    break
        self.assertEqual(first["floor"], "F1")
        self.assertLess(math.hypot(first["x"] - wp[0], first["y"] - wp[1]), 1.5)
        # Steps and walls from a known start track the simulated walk closely.
        self.assertLess(summary["mean_error_m"], 3.0)

    def test_scan_hints_are_obeyed_faster_than_real_time(self):
        # The simulated walk is tracked within a meter or so, so the server asks for a scan
        # every 20 s or so; at full speed the replay must still wait for each answer before it
        # decides on the next scan (it used to send every batch before the first answer came,
        # and so every scan).
        full = json.loads(self.replay(self.walk).stdout.strip().splitlines()[-1])
        r = self.replay("--obey-scan-hints", self.walk)
        hinted = json.loads(r.stdout.strip().splitlines()[-1])
        self.assertEqual(hinted["failed"], 0)
        self.assertEqual(hinted["scans_total"], full["scans_total"])
        self.assertEqual(full["scans_sent"], full["scans_total"])
        self.assertGreaterEqual(hinted["scans_sent"], 1)
        # (3 of 21 sent here; 14 before the replay waited for the answers.)
        self.assertLessEqual(4 * hinted["scans_sent"], hinted["scans_total"])
        self.assertAlmostEqual(hinted["scan_energy_j"], 8.4 * hinted["scans_sent"], places=3)

    def test_a_returning_walker_starts_from_its_learnt_step_scale(self):
        # The walk's session stores its walker's step-length scale (device_walkers, keyed by the
        # replay's device id) when its stream closes; the device's next session starts from it
        # and says so in TrackStarted.
        l = base.pb["locator_pb2"]
        fresh = next(iter(self.locator.Track(iter([l.TrackRequest(start=l.TrackStart(
            venue_id="sim", device_id="new-phone"))]), timeout=30)))
        self.assertEqual((fresh.started.step_scale, fresh.started.step_scale_steps), (1.0, 0.0))
        self.replay(self.walk)
        with sqlite3.connect(f"file:{self.server.db}?mode=ro", uri=True) as db:
            rows = db.execute("SELECT device_id, step_scale, steps FROM device_walkers").fetchall()
        self.assertEqual(len(rows), 1, rows)
        device, scale, steps = rows[0]
        self.assertTrue(device.startswith("replay-"), device)
        self.assertGreater(steps, 50)
        self.assertTrue(0.7 < scale < 1.5, scale)
        again = next(iter(self.locator.Track(iter([l.TrackRequest(start=l.TrackStart(
            venue_id="sim", device_id=device))]), timeout=30)))
        self.assertEqual(again.started.step_scale, scale)
        self.assertEqual(again.started.step_scale_steps, steps)
        # A row out of range (not written by xinsd) is ignored: the device starts afresh.
        with sqlite3.connect(self.server.db) as db:
            db.execute("UPDATE device_walkers SET step_scale = 99 WHERE device_id = ?", (device,))
        odd = next(iter(self.locator.Track(iter([l.TrackRequest(start=l.TrackStart(
            venue_id="sim", device_id=device))]), timeout=30)))
        self.assertEqual((odd.started.step_scale, odd.started.step_scale_steps), (1.0, 0.0))

        # --device-id replays every trace as one phone: its second walk adds to the first's.
        self.replay("--device-id", "one-phone", self.walk, self.walk)
        with sqlite3.connect(f"file:{self.server.db}?mode=ro", uri=True) as db:
            (both,) = db.execute("SELECT steps FROM device_walkers "
                                 "WHERE device_id = 'one-phone'").fetchone()
        self.assertEqual(both, 2 * steps)

    def test_plot_flag_errors_are_usage_errors(self):
        a_file = os.path.join(self.dir, "a-file")
        open(a_file, "w").close()
        r = self.replay("--plot", a_file, self.walk, ok=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("not a directory", r.stderr)
        r = self.replay("--admin-token-file", self.server.token_file, self.walk, ok=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("only used with --plot", r.stderr)

    def test_help_and_usage_errors(self):
        r = self.replay("--help", ok=False)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertTrue(r.stdout.startswith("Replays recorded traces"), r.stdout)
        self.assertIn("Usage: xins-replay [OPTIONS] TRACE...", r.stdout)
        for flag in ("--server HOST:PORT", "--venue ID", "--speed max|realtime|FACTOR",
                     "--mode full|pdr_wifi|wifi_only|pdr_only", "--plot DIR", "--device-id ID"):
            self.assertIn(flag, r.stdout)
        self.assertEqual(r.stderr, "")
        # Every usage error: exit 2, `xins-replay: MESSAGE` naming the flag and the pointer to
        # --help on stderr, nothing on stdout (nothing sent).
        for args, says in ((["--bogus", self.walk], "unknown flag --bogus"),
                           (["--concurrency", "0", self.walk], "--concurrency: must be at least 1"),
                           (["--concurrency", "0x10", self.walk], "--concurrency: '0x10' is not"),
                           (["--batch-ms=1.5", self.walk], "--batch-ms: '1.5' is not"),
                           (["--seed", "-1", self.walk], "--seed: '-1' is not a whole number"),
                           (["--speed", "0", self.walk], "--speed: must be max, realtime or"),
                           (["--speed=fast", self.walk], "--speed: must be max, realtime or"),
                           (["--mode", "1", self.walk], "--mode: must be full, pdr_wifi"),
                           (["--smoothing-lag", "inf", self.walk], "--smoothing-lag: "),
                           (["--duration", "-1", self.walk], "--duration: must be at least 0"),
                           (["--min-particles", "-5", self.walk], "--min-particles: "),
                           (["--plot", "", self.walk], "--plot: must not be empty"),
                           (["--device-id", "p" * 129, self.walk], "--device-id: must be at most"),
                           ([self.walk, "--out"], "--out"),
                           ([], "TRACE is required")):
            r = self.replay(*args, ok=False)
            self.assertEqual(r.returncode, 2, args)
            self.assertTrue(r.stderr.startswith("xins-replay: "), (args, r.stderr))
            self.assertIn(says, r.stderr, args)
            self.assertIn("Run 'xins-replay --help' for the usage.", r.stderr, args)
            self.assertEqual(r.stdout, "", args)
        # --flag=VALUE works as --flag VALUE, and the last of a repeated flag wins (scripts/eval.sh
        # puts its own --mode before the caller's).
        r = self.replay("--venue=elsewhere", "--venue=sim", "--speed=max", "--mode", "pdr_only",
                        "--mode=full", "--seed=07", self.walk)
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        self.assertEqual((summary["sessions"], summary["failed"]), (1, 0))


if __name__ == "__main__":
    base.main(("--bin-dir",))
