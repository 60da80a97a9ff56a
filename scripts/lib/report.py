#!/usr/bin/env python3
"""Writes docs/results.md from fresh runs: `scripts/eval.sh report [OUT]` (run from eval.sh).

Every figure in the file comes from a run this script makes, one after another (each eval.sh
run starts its own xinsd): the fusion on both test roles (wifi_only; full, seeds 1-5; full from
the first waypoint, seeds 1-5), the INS alone (xins-ins-eval), the filter kernel (map_bench) and
the load (eval.sh load 1000 --ramp 10). Progress goes to stderr; OUT is written only once every
step has run, and a failed step ends the report with its name and the end of its output.
Run from the checkout's top directory (eval.sh does that); OUT is relative to it.
"""

import datetime
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

SEEDS = [1, 2, 3, 4, 5]
T0 = time.monotonic()


def log(msg):
    print(f"report: {msg}", file=sys.stderr, flush=True)


def fail(step, msg):
    print(f"report: step '{step}' failed: {msg}", file=sys.stderr, flush=True)
    sys.exit(1)


def run(step, argv):
    """Runs argv (stdout captured, stderr passed through); its stdout, or fails the report."""
    log(f"{step} ... ({time.monotonic() - T0:.0f} s in): {shlex.join(argv)}")
    t = time.monotonic()
    try:
        p = subprocess.run(argv, stdout=subprocess.PIPE, text=True)
    except OSError as e:
        fail(step, str(e))
    if p.returncode != 0:
        tail = "\n".join(p.stdout.splitlines()[-10:])
        fail(step, f"exit {p.returncode} from `{shlex.join(argv)}`; the end of its output:\n{tail}")
    log(f"{step} done in {time.monotonic() - t:.0f} s")
    return p.stdout


BINARIES = ["xinsd", "xins-survey", "xins-replay", "xins-ins-eval"]
BIN = {}  # name -> the copy to run
BIN_SHOWN = {}  # name -> its path in the checkout, for the commands in the file


def stat_all(paths):
    return [(os.stat(p).st_mtime, os.stat(p).st_size) for p in paths]


def snapshot_binaries():
    """Copies the binaries the report runs into a private directory, once none of them has
    changed for 30 s, so that a rebuild in the checkout during the report cannot mix two builds
    (eval.sh runs them through $XINS_BIN). Returns the directory and the newest build time."""
    deadline = time.monotonic() + 900
    while True:
        srcs = {b: os.path.join("build/bin", b) for b in BINARIES}
        mb = find_map_bench()
        if mb:
            srcs["map_bench"] = mb
        missing = [p for p in srcs.values() if not os.access(p, os.X_OK)]
        if not missing:
            before = stat_all(srcs.values())
            newest = max(m for m, _ in before)
            if time.time() - newest >= 30:
                d = tempfile.mkdtemp(prefix="report-bin-", dir=os.environ.get("EVAL_DIR",
                                                                              "/tmp/xins-eval"))
                for b, p in srcs.items():
                    shutil.copy2(p, os.path.join(d, b))
                if stat_all(srcs.values()) == before:
                    for b, p in srcs.items():
                        BIN[b], BIN_SHOWN[b] = os.path.join(d, b), p
                    return d, newest
                shutil.rmtree(d)
        if time.monotonic() > deadline:
            fail("binaries", f"build/ did not hold a settled build for 15 minutes (missing: "
                 f"{' '.join(missing) or 'none'}); run make build")
        log("waiting for the build in build/ to settle ...")
        time.sleep(10)


def sh(argv):
    return subprocess.run(argv, stdout=subprocess.PIPE, text=True, check=True).stdout.strip()


def kv(line):
    return dict(re.findall(r"(\w+)=(\S+)", line))


def parse_accuracy(step, out):
    """eval.sh accuracy's output: {'live': {...}, 'smoothed': {...}, 'cpu_s': ...}; each part
    holds the score-estimates summary fields and 'bands' (a list of (band, value) or None)."""
    parts, cur = {}, None
    head = None
    for line in out.splitlines():
        if line.startswith("xinsd_cpu_s="):
            head = kv(line)
        elif line == "live:":
            cur = parts.setdefault("live", {"bands": None})
        elif line.startswith("smoothed"):
            cur = parts.setdefault("smoothed", {"bands": None})
        elif cur is not None and line.startswith("metric by time since the first waypoint:"):
            cur["bands"] = re.findall(r"(\S+)=(\S+)", line.split(":", 1)[1])
        elif cur is not None and line.startswith("traces=") and "metric=" in line:
            cur.update(kv(line))
    if head is None or "live" not in parts or "metric" not in parts["live"]:
        fail(step, "no score lines in eval.sh's output:\n" + out)
    for name, p in parts.items():
        for k in ("metric", "mean_error_m", "median_m", "p75_m", "floor_accuracy"):
            if k not in p:
                fail(step, f"no {k} in the {name} score line:\n" + out)
    parts["cpu_s"] = head.get("xinsd_cpu_s")
    return parts


def mean(vals):
    return sum(vals) / len(vals)


def fmt_mean(runs, part, key, digits):
    vals = [float(r[part][key]) for r in runs if part in r and key in r[part]]
    if not vals:
        return "-"
    return f"{mean(vals):.{digits}f}"


def fusion_section(role_cmd, role_title):
    """Runs one role's 11 runs; returns its Markdown lines and the headline figures."""
    configs = [("wifi_only", "`wifi_only`", [["--mode", "wifi_only"]])]
    configs.append(("full", "`full`", [["--mode", "full", "--seed", str(s)] for s in SEEDS]))
    configs.append(("start", "`full` from the first waypoint",
                    [["--mode", "full", "--seed", str(s), "--start-at-first-waypoint"]
                     for s in SEEDS]))
    results = {}
    for key, _, arglists in configs:
        runs = []
        for args in arglists:
            label = key if key == "wifi_only" else f"{key} seed {args[3]}"
            step = f"{role_cmd} {label}"
            out = run(step, ["scripts/eval.sh", role_cmd] + args)
            runs.append(parse_accuracy(step, out))
        results[key] = runs

    traces = results["full"][0]["live"].get("traces", "?")
    waypoints = results["full"][0]["live"].get("waypoints", "?")
    lines = [f"### {role_title}", ""]
    lines.append(f"{traces} test walks, {waypoints} waypoints scored. Commands:")
    lines.append("")
    lines.append("```")
    lines.append(f"scripts/eval.sh {role_cmd} --mode wifi_only")
    lines.append(f"scripts/eval.sh {role_cmd} --mode full --seed S                            # S = 1..5")
    lines.append(f"scripts/eval.sh {role_cmd} --mode full --seed S --start-at-first-waypoint  # S = 1..5")
    lines.append("```")
    lines.append("")
    lines.append("| run | metric [per seed] | mean error m | median m | p75 m | floor accuracy "
                 "| uncertainty_cover | xinsd CPU s |")
    lines.append("|---|---|---|---|---|---|---|---|")
    headline = {}
    for key, title, _ in configs:
        runs = results[key]
        for part in ("live", "smoothed"):
            if not all(part in r for r in runs):
                continue
            metrics = [r[part]["metric"] for r in runs]
            m = fmt_mean(runs, part, "metric", 2)
            cell = m if len(runs) == 1 else f"{m} [{' '.join(metrics)}]"
            cpu = ("%.2f" % mean([float(r["cpu_s"]) for r in runs])) if part == "live" else ""
            lines.append(f"| {title}, {part} | {cell} | {fmt_mean(runs, part, 'mean_error_m', 2)} "
                         f"| {fmt_mean(runs, part, 'median_m', 2)} "
                         f"| {fmt_mean(runs, part, 'p75_m', 2)} "
                         f"| {fmt_mean(runs, part, 'floor_accuracy', 3)} "
                         f"| {fmt_mean(runs, part, 'uncertainty_cover', 3)} | {cpu} |")
            headline[f"{key} {part}"] = cell
    lines.append("")
    lines.append("Each figure is the mean over the runs of the figures `score-estimates` printed "
                 "(`wifi_only` has no seed: one run); the metric's per-seed values, seeds 1-5, are "
                 "in brackets. Live: the estimates as streamed; smoothed: each session's final "
                 "trajectory (`--smoothed-out`). xinsd CPU s: the mean per run, for the whole "
                 "role at full speed, one session at a time.")
    lines.append("")

    # Time bands of seed 1 (and of the one wifi_only run).
    rows, labels = [], []
    for key, title, _ in configs:
        r = results[key][0]
        for part in ("live", "smoothed"):
            if part not in r:
                continue
            bands = r[part]["bands"]
            if bands is None:
                rows.append((f"{title}, {part}", None))
                continue
            for b, _ in bands:
                if b not in labels:
                    labels.append(b)
            rows.append((f"{title}, {part}", dict(bands)))
    lines.append(f"Metric by time since the first waypoint (band = metric (waypoints)), seed 1: "
                 f"the runs `scripts/eval.sh {role_cmd} --mode wifi_only`, `scripts/eval.sh "
                 f"{role_cmd} --mode full --seed 1` and `scripts/eval.sh {role_cmd} --mode full "
                 f"--seed 1 --start-at-first-waypoint` of the table above:")
    lines.append("")
    lines.append("| run | " + " | ".join(labels) + " |")
    lines.append("|---|" + "---|" * len(labels))
    for title, bands in rows:
        if bands is None:
            lines.append(f"| {title} | " + " | ".join(["(not printed)"] * len(labels)) + " |")
        else:
            lines.append(f"| {title} | " + " | ".join(bands.get(b, "") for b in labels) + " |")
    lines.append("")
    return lines, headline


def ins_section():
    args = ["--split", "../shared/data/ilc20/split.tsv", "--role", "test"]
    cmd = [BIN_SHOWN["xins-ins-eval"]] + args
    out = run("ins-eval", [BIN["xins-ins-eval"]] + args)
    last = [l for l in out.splitlines() if l.strip()][-1]
    try:
        s = json.loads(last)
    except ValueError:
        fail("ins-eval", "its last line is not JSON: " + last)
    lines = ["## The INS alone", "", "```", shlex.join(cmd), "```", ""]
    lines.append("Its summary line (medians over traces for the trace figures, over straight "
                 "segments for the others):")
    lines.append("")
    lines.append("| figure | value |")
    lines.append("|---|---|")
    for k, v in s.items():
        lines.append(f"| `{k}` | {'null' if v is None else v} |")
    lines.append("")
    return lines


def find_map_bench():
    if os.access("build/bin/map_bench", os.X_OK):
        return "build/bin/map_bench"
    for d, _, files in sorted(os.walk("build")):
        if "map_bench" in files and os.access(os.path.join(d, "map_bench"), os.X_OK):
            return os.path.join(d, "map_bench")
    return None


def kernel_section():
    lines = ["## The filter kernel", ""]
    if "map_bench" not in BIN:
        lines.append("No `map_bench` binary under `build/` (it is built by `make build` with the "
                     "benchmarks), so the filter kernel was not measured.")
        lines.append("")
        return lines
    args = ["--benchmark_filter=FilterKernelScanEvery4F1/2000", "--benchmark_repetitions=3"]
    cmd = [BIN_SHOWN["map_bench"]] + args
    out = run("map_bench", [BIN["map_bench"]] + args)
    scale = {"": 1e-6, "k": 1e-3, "M": 1.0, "G": 1e3}
    reps, med = [], None
    for line in out.splitlines():
        m = re.search(r"items_per_second=([\d.]+)([kMG]?)/s", line)
        if not m or "FilterKernelScanEvery4F1/2000" not in line:
            continue
        v = float(m.group(1)) * scale[m.group(2)]
        name = line.split()[0]
        if name.endswith("_median"):
            med = v
        elif not re.search(r"_(mean|stddev|cv)$", name):
            reps.append(v)
    if med is None:
        fail("map_bench", "no _median row with items_per_second in its output:\n" + out)
    lines += ["```", shlex.join(cmd), "```", ""]
    lines.append("| benchmark | median M particle-steps/s | repetitions |")
    lines.append("|---|---|---|")
    lines.append(f"| `FilterKernelScanEvery4F1/2000` (2000 particles on F1, walls, a WiFi scan "
                 f"every 4th step) | {med:.1f} | {' '.join(f'{v:.1f}' for v in reps)} |")
    lines.append("")
    return lines


def load_section():
    cmd = ["scripts/eval.sh", "load", "1000", "--ramp", "10"]
    out = run("load 1000", cmd)
    summary, tail = None, None
    for line in out.splitlines():
        if line.startswith("{"):
            try:
                summary = json.loads(line)
            except ValueError:
                pass
        elif line.startswith("xinsd_cpu_s="):
            tail = kv(line)
    if summary is None or tail is None:
        fail("load 1000", "no summary line or no xinsd_cpu_s line in its output:\n" + out)
    lat = summary.get("latency_ms", {})
    lines = ["## Load", "", "```", shlex.join(cmd), "```", ""]
    lines.append("1000 real-time `full` sessions started over the first 10 s, 60 s in all, on the "
                 "test traces, each session on the one `xinsd`; one run.")
    lines.append("")
    lines.append("| sessions | failed | batches | batch latency p50 ms | p99 ms | max ms "
                 "| xinsd CPU s | xinsd peak RSS MiB | client CPU s (user+sys) |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    lines.append(f"| {summary.get('sessions')} | {summary.get('failed')} | {summary.get('batches')} "
                 f"| {lat.get('p50')} | {lat.get('p99')} | {lat.get('max')} "
                 f"| {tail.get('xinsd_cpu_s')} | {tail.get('peak_rss_mib')} "
                 f"| {tail.get('client_cpu_s', '-')} |")
    lines.append("")
    return lines


def main():
    out_path = sys.argv[1] if len(sys.argv) > 1 else "docs/results.md"
    started = datetime.datetime.now(datetime.timezone.utc)
    commit = sh(["git", "rev-parse", "--short", "HEAD"])
    if sh(["git", "status", "--porcelain"]):
        commit += " + uncommitted changes"
    cpus = sh(["nproc"])
    model = "unknown"
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    bindir, built = snapshot_binaries()
    os.environ["XINS_BIN"] = bindir
    try:
        sections = measure()
    finally:
        shutil.rmtree(bindir, ignore_errors=True)
    write(out_path, started, commit, cpus, model, built, *sections)


def measure():
    log("running every step, one after another (about 25-35 minutes)")

    covered, head_cov = fusion_section("covered", "split-covered.tsv's test role (walks over "
                                       "surveyed ground)")
    split, head_split = fusion_section("accuracy", "split.tsv's test role")
    ins = ins_section()
    kernel = kernel_section()
    load = load_section()
    return covered, head_cov, split, head_split, ins, kernel, load


def write(out_path, started, commit, cpus, model, built, covered, head_cov, split, head_split,
          ins, kernel, load):
    took = time.monotonic() - T0
    built_s = datetime.datetime.fromtimestamp(built, datetime.timezone.utc)
    lines = ["# Results", ""]
    lines.append("Written by `scripts/eval.sh report` (`scripts/lib/report.py`); do not edit by "
                 "hand: every figure below comes from the runs that script made, and running it "
                 "again replaces the whole file. How the fusion is measured and what the data "
                 "allows: [docs/evaluation.md](evaluation.md); how the parameters were chosen "
                 "(on survey walks only): [docs/tuning.md](tuning.md).")
    lines.append("")
    lines.append(f"- Date: {started.strftime('%Y-%m-%d %H:%M UTC')} (the report took "
                 f"{took / 60:.0f} min)")
    lines.append(f"- Commit: {commit}; the binaries of `build/` as built at "
                 f"{built_s.strftime('%Y-%m-%d %H:%M UTC')}, copied at the start so that every "
                 f"step ran the same build")
    lines.append(f"- Machine: {cpus} cores (`nproc`), {model}. The cores are shared and noisy, so "
                 f"the timings (CPU seconds, latencies, the kernel) are single runs and move from "
                 f"run to run; the accuracy figures are deterministic for a fixed seed.")
    lines.append("")
    lines.append("## Fusion accuracy")
    lines.append("")
    lines.append("ILC 2.0 site2, heat maps from the split's survey role, each run on a fresh copy "
                 "of the store with its own `xinsd`, the test walks one session at a time at full "
                 "speed, scored by `../shared/tools/score-estimates --bands` (the ILC 2.0 metric: "
                 "mean error plus 15 m per floor mistake). `uncertainty_cover`: the share of "
                 "waypoints whose error is within the reported 68% radius.")
    lines.append("")
    lines.append("Headline: the metric, mean over filter seeds 1-5 with each seed's in brackets "
                 "(`wifi_only` has no seed), from the runs of the two tables below.")
    lines.append("")
    lines.append("| run | covered metric | split.tsv metric |")
    lines.append("|---|---|---|")
    names = [("wifi_only live", "`wifi_only`"), ("full live", "`full`, live"),
             ("full smoothed", "`full`, smoothed"),
             ("start live", "`full` from the first waypoint, live"),
             ("start smoothed", "`full` from the first waypoint, smoothed")]
    for k, title in names:
        if k in head_cov or k in head_split:
            lines.append(f"| {title} | {head_cov.get(k, '-')} | {head_split.get(k, '-')} |")
    lines.append("")
    lines += covered + split + ins + kernel + load

    tmp = out_path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(lines).rstrip("\n") + "\n")
    os.replace(tmp, out_path)
    log(f"wrote {out_path} in {took / 60:.1f} min")
    for k, title in names:
        if k in head_cov:
            log(f"{title}: covered {head_cov[k]}, split.tsv {head_split.get(k, '-')}")


if __name__ == "__main__":
    main()
