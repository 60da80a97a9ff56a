#!/usr/bin/env python3
"""The command lines of the measuring tools that need no server or shared data to start:
xins-sim-experiment (the library's figures are SimExperimentTest's) writes one run's table row,
results.json and the SVG plot; in it, in xins-wifi-eval and in xins-sim, bad numbers, runs and
filter options are usage errors (exit 2) that name the flag, never a silent default; --help
prints the usage on stdout.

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
        for args, says in ((["--seed", "abc"], "--seed: 'abc'"), (["--seed", "-3"], "--seed: '-3'"),
                           (["--filter-seed", "1x"], "--filter-seed: '1x'"),
                           (["--laps", "two"], "--laps: 'two'"), (["--laps", "0"], "--laps"),
                           (["--laps=21"], "--laps"),
                           (["--filter", "vem_kappa=abc"], "vem_kappa=abc"),
                           (["--filter", "nope=1"], "--filter: unknown filter option nope"),
                           (["--filter", "vem_kappa"], "--filter: needs NAME=VALUE"),
                           (["--runs", "hand-up"], "--runs: bad run hand-up"),
                           (["--seed"], "--seed"),
                           (["--bogus", "1"], "--bogus")):
            code, out, err = run(*args)
            self.assertEqual(code, 2, args)
            self.assertIn(says, err, args)
            self.assertIn("Run 'xins-sim-experiment --help'", err, args)
            self.assertEqual(out, "", args)

    def test_help_lists_the_flags_and_the_filter_options(self):
        code, out, err = run("--help")
        self.assertEqual(code, 0, err)
        self.assertIn("Usage: xins-sim-experiment", out)
        self.assertEqual(err, "")
        for flag in ("--out", "--seed", "--laps", "--filter-seed", "--runs", "--filter"):
            self.assertIn(flag, out)
        for name in ("initial_scale_sigma", "sigma_scale", "sigma_length_frac",
                     "sigma_heading_rad", "sigma_offset_rad", "vem_kappa", "max_particles",
                     "min_particles", "mode_if_mean_unwalkable"):
            self.assertIn(name, out)


class WifiEvalFlagsTest(unittest.TestCase):
    def test_bad_values_are_usage_errors(self):
        for args, says in ((["--folds", "abc"], "--folds: 'abc'"),
                           (["--folds", "0"], "--folds"),
                           (["--bandwidth", "3x"], "--bandwidth = 3x"),
                           (["--mode", "cv", "--cell"], "--cell"),
                           (["--frobnicate", "1"], "--frobnicate"),
                           (["--mode", "train"], "--mode: train"),
                           (["--floor-score", "median"], "--floor-score: median"),
                           # Out of the model's, the likelihood's or the search's range
                           # (their IsValid), before any data is read.
                           (["--bandwidth", "60"], "bandwidth_m must be in (0, 50]"),
                           (["--prior-mean=5"], "prior_mean_dbm must be in [-128, 0]"),
                           (["--effective-aps", "0"], "effective_aps must be positive"),
                           (["--coarse", "0.1"], "coarse_step_m must be >= 0.25")):
            code, out, err = run(*args, "--data", "/nonexistent", tool="xins-wifi-eval")
            self.assertEqual(code, 2, args)
            self.assertIn(says, err, args)
            self.assertIn("Run 'xins-wifi-eval --help'", err, args)
            self.assertEqual(out, "", args)

    def test_negative_values_parse(self):
        # Past the flags, the missing data is the failure (exit 1), not the values.
        for args in (["--prior-mean", "-90"], ["--prior-mean=-90.5"]):
            code, out, err = run(*args, "--data", "/nonexistent", tool="xins-wifi-eval")
            self.assertEqual(code, 1, (args, err))
            self.assertIn("cannot read /nonexistent/split.tsv", err)

    def test_help(self):
        code, out, err = run("--help", tool="xins-wifi-eval")
        self.assertEqual(code, 0, err)
        self.assertIn("Usage: xins-wifi-eval", out)
        for flag in ("--data", "--mode", "--folds", "--bandwidth", "--prior-mean", "--timing"):
            self.assertIn(flag, out)


class SimFlagsTest(unittest.TestCase):
    def test_bad_values_are_usage_errors(self):
        with tempfile.TemporaryDirectory() as d:
            out_flag = ["--out", os.path.join(d, "walk.txt")]
            for args, says in ((["walk", "--seed", "abc"] + out_flag, "--seed: 'abc'"),
                               (["walk", "--placement", "bag"] + out_flag, "--placement: bag"),
                               (["walk", "--direction", "up"] + out_flag, "--direction: up"),
                               (["walk", "--laps", "-1"] + out_flag, "laps must be in [0, 1000]"),
                               (["walk", "--laps", "0"] + out_flag, "nothing to walk"),
                               (["walk", "--step-length=3"] + out_flag, "step_length_m"),
                               (["walk", "--static-sets", "0"] + out_flag, "--static-sets"),
                               (["walk", "--static-sets", "1", "--hold", "0"] + out_flag,
                                "--hold"),
                               (["walk", "--bogus", "1"] + out_flag, "--bogus"),
                               (["walk", "--seed", "1"], "--out is required"),
                               (["venue"], "OUTDIR is required"),
                               ([], "A subcommand is required")):
                code, out, err = run(*args, tool="xins-sim")
                self.assertEqual(code, 2, args)
                self.assertIn(says, err, args)
                self.assertIn("--help' for the usage", err, args)
                self.assertEqual(out, "", args)
                self.assertFalse(os.path.exists(os.path.join(d, "walk.txt")), args)

    def test_help(self):
        for args, says in (([], ("venue", "walk")),
                           (["walk"], ("--seed", "--placement", "--static-sets", "--out")),
                           (["venue"], ("OUTDIR",))):
            code, out, err = run(*args, "--help", tool="xins-sim")
            self.assertEqual(code, 0, err)
            self.assertIn("Usage: xins-sim", out)
            for s in says:
                self.assertIn(s, out)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin-dir", required=True)
    args, rest = ap.parse_known_args()
    BIN = args.bin_dir
    unittest.main(argv=[sys.argv[0]] + rest)
