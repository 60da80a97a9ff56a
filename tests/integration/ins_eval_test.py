#!/usr/bin/env python3
"""xins-ins-eval (issue 3's real-trace figures) on a simulated walk whose waypoints the simulator
knows: one JSON line per trace (its step distance against the path through its waypoints) and a
summary of medians; --weinberg-k scales every step.

    ins_eval_test.py --bin-dir build/bin
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import unittest

BIN = None


def run(*args):
    p = subprocess.run([os.path.join(BIN, args[0]), *args[1:]], capture_output=True, text=True,
                       timeout=120)
    return p.returncode, [json.loads(l) for l in p.stdout.splitlines() if l.strip()], p.stderr


class InsEvalTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.TemporaryDirectory()
        cls.trace = os.path.join(cls.dir.name, "walk.txt.gz")
        code, _, err = run("xins-sim", "walk", "--seed", "3", "--placement", "hand",
                           "--direction", "cw", "--laps", "2", "--out", cls.trace, "--truth",
                           os.path.join(cls.dir.name, "truth.jsonl"))
        assert code == 0, err

    @classmethod
    def tearDownClass(cls):
        cls.dir.cleanup()

    def test_per_trace_line_and_summary(self):
        code, lines, err = run("xins-ins-eval", self.trace)
        self.assertEqual(code, 0, err)
        self.assertEqual(len(lines), 2, lines)
        trace, summary = lines
        self.assertEqual(trace["trace"], "walk")
        self.assertGreater(trace["waypoints"], 10)
        # Two laps of the paper's 5.35 m x 13.35 m block and its corridor: tens of meters.
        self.assertGreater(trace["path_m"], 50)
        self.assertAlmostEqual(trace["step_distance_error"],
                               abs(trace["steps_m"] - trace["path_m"]) / trace["path_m"], places=2)
        self.assertLess(trace["step_distance_error"], 0.15)
        self.assertEqual(summary["traces"], 1)
        self.assertEqual(summary["median_trace_step_distance_error"],
                         trace["step_distance_error"])
        self.assertGreater(summary["segments"], 5)
        self.assertLess(summary["median_attitude_yaw_error_deg"], 15)

    def test_the_step_constant_scales_the_steps(self):
        # Weinberg's own model (no intercept, no cadence term): the constant scales every step;
        # no step reaches the 0.2 or 1.4 m clamps.
        plain = ["--weinberg-intercept", "0", "--weinberg-cadence", "0"]
        code, base, err = run("xins-ins-eval", *plain, "--weinberg-k", "0.39", self.trace)
        self.assertEqual(code, 0, err)
        code, doubled, err = run("xins-ins-eval", *plain, "--weinberg-k", "0.78", self.trace)
        self.assertEqual(code, 0, err)
        self.assertAlmostEqual(doubled[0]["steps_m"], 2 * base[0]["steps_m"], delta=0.1)
        # The default model (steps.h) is not that one.
        _, default, _ = run("xins-ins-eval", self.trace)
        self.assertNotAlmostEqual(default[0]["steps_m"], base[0]["steps_m"], delta=0.5)

    def test_steps_out_lists_the_steps_that_the_trace_figure_adds_up(self):
        out = os.path.join(self.dir.name, "steps.jsonl")
        code, lines, err = run("xins-ins-eval", "--steps-out", out, self.trace)
        self.assertEqual(code, 0, err)
        with open(out) as f:
            steps = [json.loads(l) for l in f]
        self.assertGreater(len(steps), 50)
        self.assertEqual({s["trace"] for s in steps}, {"walk"})
        self.assertAlmostEqual(sum(s["length_m"] for s in steps), lines[0]["steps_m"], delta=0.05)
        times = [s["t_ms"] for s in steps]
        self.assertEqual(times, sorted(times))
        for s in steps:
            self.assertGreater(s["peak_to_peak_mps2"], 0)
            self.assertGreaterEqual(s["cadence_hz"], 0)

    def test_bad_flags_and_no_usable_trace_fail(self):
        code, lines, err = run("xins-ins-eval", "--bogus", self.trace)
        self.assertEqual(code, 2)
        self.assertIn("--bogus", err)
        self.assertIn("Run 'xins-ins-eval --help' for the usage.", err)
        self.assertEqual(lines, [])
        # Nothing to evaluate: exit 1, and the summary is still JSON (null medians).
        code, lines, _ = run("xins-ins-eval", os.path.join(self.dir.name, "missing.txt.gz"))
        self.assertEqual(code, 1)
        self.assertEqual(lines[-1]["traces"], 0)
        self.assertIsNone(lines[-1]["median_trace_step_distance_error"])

    def test_split_selects_and_a_bad_split_is_an_error(self):
        split = os.path.join(self.dir.name, "split.tsv")
        with open(split, "w") as f:
            f.write("sim\tF1\twalk\ttest\nsim\tF1\tother\tsurvey\n")
        code, lines, _ = run("xins-ins-eval", "--split", split, "--role", "test", self.trace)
        self.assertEqual(code, 0)
        self.assertEqual(lines[-1]["traces"], 1)
        # The split lists the walk only in another role: nothing to evaluate.
        code, lines, _ = run("xins-ins-eval", "--split", split, "--role", "survey", self.trace)
        self.assertEqual(code, 1)
        self.assertEqual(lines[-1]["traces"], 0)
        # No TRACE: the split's traces from beside it, as the data lays them out
        # (SPLIT_DIR/site/floor/traces/ID.txt.gz); one it lists but lacks is skipped, saying so.
        floor_dir = os.path.join(self.dir.name, "sim", "F1", "traces")
        os.makedirs(floor_dir, exist_ok=True)
        laid_out = os.path.join(floor_dir, "walk.txt.gz")
        if not os.path.exists(laid_out):
            os.link(self.trace, laid_out)
        code, lines, err = run("xins-ins-eval", "--split", split, "--role", "test")
        self.assertEqual(code, 0, err)
        self.assertEqual(lines[-1]["traces"], 1)
        self.assertEqual(lines[0]["trace"], "walk")
        code, lines, err = run("xins-ins-eval", "--split", split)
        self.assertEqual(code, 0, err)
        self.assertEqual(lines[-1]["traces"], 1)
        self.assertIn("skipped " + os.path.join(floor_dir, "other.txt.gz"), err)
        # A role the split does not have, a split that cannot be read, --role alone and no
        # trace at all are usage errors that say what is wrong, never every trace evaluated.
        for args, says in (
                (["--split", split, "--role", "tset", self.trace], "lists no trace of role 'tset'"),
                (["--split", os.path.join(self.dir.name, "nope.tsv"), self.trace], "cannot read"),
                (["--role", "test", self.trace], "needs --split"),
                ([], "no TRACE given"),
                (["--weinberg-k", "abc", self.trace], "--weinberg-k: 'abc' is not a number"),
                (["--min-segment-m", "nan", self.trace], "--min-segment-m: must be a finite"),
                (["--weinberg-cadence=inf", self.trace], "--weinberg-cadence: must be a finite"),
                # Out of the step-length model's range (InsPipelineOptions::IsValid).
                (["--weinberg-k", "-0.4", self.trace], "weinberg_k must be finite and > 0")):
            code, lines, err = run("xins-ins-eval", *args)
            self.assertEqual(code, 2, args)
            self.assertIn(says, err)
            self.assertIn("Run 'xins-ins-eval --help' for the usage.", err)
            self.assertEqual(lines, [])

    def test_flags_take_their_value_either_way(self):
        spaced = run("xins-ins-eval", "--weinberg-cadence", "-0.1", "--min-segment-m", "2",
                     self.trace)
        joined = run("xins-ins-eval", "--weinberg-cadence=-0.1", "--min-segment-m=2", self.trace)
        self.assertEqual(spaced[0], 0, spaced[2])
        self.assertEqual(spaced[:2], joined[:2])

    def test_help(self):
        p = subprocess.run([os.path.join(BIN, "xins-ins-eval"), "--help"], capture_output=True,
                           text=True, timeout=60)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("Usage: xins-ins-eval", p.stdout)
        for flag in ("--split", "--role", "--min-segment-m", "--weinberg-k",
                     "--weinberg-intercept", "--weinberg-cadence", "--steps-out", "TRACE"):
            self.assertIn(flag, p.stdout)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", required=True)
    args, rest = ap.parse_known_args()
    BIN = args.bin_dir
    unittest.main(argv=[sys.argv[0]] + rest)
