#!/usr/bin/env python3
"""Runs the Python example client (clients/python/xins_example.py) against the real xinsd on a
simulated venue (xins-sim + xins-survey import-ilc), with a simulated walk as its trace, and
checks what it printed: a Locate fix, TrackStarted and estimates with finite positions.

The stubs are generated once, at test time, into --stubs-dir (the build dir's python/), with
clients/python/xins_stubs.py; the fixture and the example both use them.

    python_example_test.py --xinsd build/bin/xinsd --bin-dir build/bin --proto-dir proto \\
        --example clients/python/xins_example.py --stubs-dir build/python
"""
import argparse
import json
import math
import os
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import create_sim_venue  # noqa: E402

ARGS = None


class PythonExampleTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "python_example_test_"

    def run_example(self, venue, trace, seconds=20):
        cmd = [sys.executable, ARGS.example, "--server", self.server.grpc, "--venue", venue,
               "--trace", trace, "--seconds", str(seconds), "--stubs-dir", ARGS.stubs_dir,
               "--proto-dir", ARGS.proto_dir]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=120)

    def test_locate_and_track_print_finite_estimates(self):
        walk = create_sim_venue(self, "sim", ARGS.bin_dir, os.path.join(self.dir, "data"))
        r = self.run_example("sim", walk)
        self.assertEqual(r.returncode, 0, f"{r.stdout}\n{r.stderr}")
        lines = [json.loads(line) for line in r.stdout.splitlines()]
        kinds = [next(iter(o)) for o in lines]
        self.assertEqual(kinds[0], "locate")
        self.assertEqual(kinds[1], "started")
        self.assertEqual(lines[1]["started"]["mode"], "TRACK_MODE_FULL")
        self.assertGreater(lines[1]["started"]["map_version"], 0)
        self.assertEqual(lines[1]["started"]["step_scale"], 1.0, "a new device's scale")
        fix = lines[0]["locate"]
        self.assertTrue(math.isfinite(fix["x_m"]) and math.isfinite(fix["y_m"]), fix)
        estimates = [o["estimate"] for o in lines if "estimate" in o]
        self.assertGreaterEqual(len(estimates), 1)
        for e in estimates:
            self.assertTrue(math.isfinite(e["x_m"]) and math.isfinite(e["y_m"]), e)
            self.assertIn(e["floor"], ("F1", "F2"))
        # The simulated floor is 11.95 m x 16.95 m: the estimates lie on it.
        last = estimates[-1]
        self.assertTrue(-1 <= last["x_m"] <= 13 and -1 <= last["y_m"] <= 18, last)
        # Fixed-lag revisions come beside the live estimates, and the half-closed stream ends
        # with the whole walk smoothed.
        self.assertIn("revised", kinds)
        self.assertEqual(kinds[-1], "smoothed")
        self.assertGreater(lines[-1]["smoothed"], len([k for k in kinds if k == "revised"]))

    def test_unknown_venue_is_a_clear_error(self):
        walk = os.path.join(self.dir, "walk.txt.gz")
        subprocess.run([os.path.join(ARGS.bin_dir, "xins-sim"), "walk", "--seed", "3", "--out",
                        walk], check=True, capture_output=True, timeout=60)
        r = self.run_example("no-such-venue", walk)
        self.assertEqual(r.returncode, 1, r.stdout)
        self.assertIn("NOT_FOUND", r.stderr)


def main():
    global ARGS
    parser = argparse.ArgumentParser()
    for flag in ("--xinsd", "--bin-dir", "--proto-dir", "--example", "--stubs-dir"):
        parser.add_argument(flag, required=True)
    ARGS, rest = parser.parse_known_args()
    base.ARGS = ARGS
    base.generate_stubs(ARGS.proto_dir, ARGS.stubs_dir)
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)


if __name__ == "__main__":
    main()
