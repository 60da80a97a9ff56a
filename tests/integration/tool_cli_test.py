#!/usr/bin/env python3
"""The command lines of the measuring tools that need no server or shared data to start:
xins-sim-experiment (the library's figures are SimExperimentTest's) writes one run's table row,
results.json and the SVG plot; in it and in xins-wifi-eval, bad numbers, runs and filter options
are usage errors (exit 2) that name the flag, never a silent default.

    tool_cli_test.py --bin-dir build/bin
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import unittest
import xml.etree.ElementTree as ET

BIN = None


def run(*args, tool="xins-sim-experiment"):
    p = subprocess.run([os.path.join(BIN, tool), *args], capture_output=True, text=True,
                       timeout=120)
    return p.returncode, p.stdout, p.stderr


class SimExperimentToolTest(unittest.TestCase):
    def test_one_run_writes_its_row_results_and_plot(self):
        with tempfile.TemporaryDirectory() as d:
            code, out, err = run("--runs", "hand-cw", "--seed", "11", "--filter-seed", "11",
                                 "--out", d)
            self.assertEqual(code, 0, err)
            rows = [l for l in out.splitlines() if l.startswith("hand-cw")]
            self.assertEqual(len(rows), 1, out)
            with open(os.path.join(d, "results.json")) as f:
                results = json.load(f)
            self.assertEqual(results["seed"], 11)
            self.assertEqual(results["filter_seed"], 11)
            self.assertEqual([r["run"] for r in results["runs"]], ["hand-cw"])
            rms = results["runs"][0]["full_known_start"]["rms_m"]
            self.assertGreater(rms, 0)
            self.assertLess(rms, 2.0)
            ET.parse(os.path.join(d, "hand-cw.svg"))  # well-formed

    def test_bad_values_are_usage_errors(self):
        for args, says in ((["--seed", "abc"], "--seed"), (["--seed", "-3"], "--seed"),
                           (["--filter-seed", "1x"], "--filter-seed"),
                           (["--laps", "two"], "--laps"), (["--laps", "0"], "--laps"),
                           (["--filter", "vem_kappa=abc"], "vem_kappa=abc"),
                           (["--filter", "nope=1"], "unknown filter option nope"),
                           (["--runs", "hand-up"], "bad run hand-up"),
                           (["--seed"], "missing value for --seed"),
                           (["--bogus", "1"], "unknown flag --bogus")):
            code, out, err = run(*args)
            self.assertEqual(code, 2, args)
            self.assertIn(says, err, args)
            self.assertIn("usage: xins-sim-experiment", err, args)
            self.assertEqual(out, "", args)


class WifiEvalFlagsTest(unittest.TestCase):
    def test_bad_values_are_usage_errors(self):
        for args, says in ((["--folds", "abc"], "--folds needs a number, not 'abc'"),
                           (["--bandwidth", "3x"], "--bandwidth needs a number"),
                           (["--mode", "cv", "--cell"], "--cell has no value"),
                           (["--frobnicate", "1"], "unknown flag --frobnicate"),
                           (["--mode", "train"], "--mode must be test or cv")):
            code, out, err = run(*args, tool="xins-wifi-eval")
            self.assertEqual(code, 2, args)
            self.assertIn(says, err, args)
            self.assertEqual(out, "", args)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", required=True)
    args, rest = ap.parse_known_args()
    BIN = args.bin_dir
    unittest.main(argv=[sys.argv[0]] + rest)
