#!/usr/bin/env python3
"""Integration test of xins-survey, the MapAdmin command line, against the real xinsd: a venue
built step by step (create-venue, upload-floor, upload-survey from a JSON-lines file of
synthetic fingerprints, publish), read back (list, get, versions, list-floors, Locate on the
published map) and deleted; and the errors: unknown venue, broken GeoJSON (the published
version keeps serving), a malformed JSONL line (nothing uploaded), a missing token file, no
server, bad command lines, the help, and the flags' forms (--flag=VALUE, negative values, the
global flags after the command).

    survey_tool_test.py --xinsd build/bin/xinsd --bin-dir build/bin --proto-dir proto
"""
import json
import math
import os
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import survey_points, wifi_scan  # noqa: E402

T0 = 1_600_000_000_000_000
SCANS_PER_POINT = 6  # ~570 fingerprints: more than one 500-fingerprint chunk


class SurveyToolTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "survey_tool_test_"

    def tool(self, *args, code=0, token_file=None, server=None):
        cmd = [os.path.join(base.ARGS.bin_dir, "xins-survey"),
               "--server", server or self.server.grpc,
               "--token-file", token_file or self.server.token_file, *args]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        if code is not None:
            self.assertEqual(r.returncode, code, f"{' '.join(cmd)}\n{r.stdout}\n{r.stderr}")
        return r

    def json_lines(self, r):
        return [json.loads(line) for line in r.stdout.splitlines() if line.strip()]

    def write(self, name, text):
        path = os.path.join(self.dir, name)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
        return path

    def fingerprint_lines(self, floor="F1"):
        from google.protobuf import json_format
        a = base.pb["admin_pb2"]
        lines = []
        for i, (x, y) in enumerate(survey_points()):
            for k in range(SCANS_PER_POINT):
                fp = a.Fingerprint(floor=floor, x_m=x, y_m=y, position_sigma_m=0.5,
                                   wifi=wifi_scan(x, y, T0 + (SCANS_PER_POINT * i + k) * 10**6))
                lines.append(json.dumps(json_format.MessageToDict(fp)))
        return lines

    def build_venue(self, vid):
        """create-venue, upload-floor (flags), upload-survey, publish; returns the outputs."""
        out = {}
        out["venue"] = self.json_lines(self.tool("create-venue", vid, "The Mall", "two floors"))
        floor = self.write("square.geojson", base.SQUARE_FLOOR)
        out["floor"] = self.tool("upload-floor", "--venue", vid, "--name", "F1", "--geojson",
                                 floor, "--width", "20", "--height", "20")
        survey = self.write("survey.jsonl", "\n".join(self.fingerprint_lines()) + "\n")
        out["survey"] = self.tool("upload-survey", "--venue", vid, "--device-model",
                                  "Test Phone", survey)
        out["publish"] = self.tool("publish", vid, "first map")
        return out

    def locate(self, vid, x, y):
        l = base.pb["locator_pb2"]
        return self.locator.Locate(l.LocateRequest(venue_id=vid, wifi=wifi_scan(x, y, T0)),
                                   timeout=10)

    def test_a_venue_step_by_step_then_deleted(self):
        n = len(survey_points()) * SCANS_PER_POINT
        self.assertGreater(n, 500)
        out = self.build_venue("mall")
        [venue] = out["venue"]
        self.assertEqual((venue["id"], venue["name"], venue["description"]),
                         ("mall", "The Mall", "two floors"))
        [floor] = self.json_lines(out["floor"])
        self.assertEqual(floor["name"], "F1")
        self.assertGreater(floor["wallSegments"], 4)
        self.assertAlmostEqual(floor["walkableAreaM2"], 400 - 16, delta=5)
        self.assertEqual(floor["geojson"], "", "the GeoJSON sent is not echoed")
        self.assertIn("wall segments", out["floor"].stderr)
        [resp] = self.json_lines(out["survey"])
        self.assertEqual(int(resp["fingerprints"]), n)
        self.assertIn(f"{n} fingerprints stored", out["survey"].stderr)
        [version] = self.json_lines(out["publish"])
        self.assertEqual((int(version["version"]), version["note"], int(version["fingerprints"])),
                         (1, "first map", n))
        self.assertIn("published version 1", out["publish"].stderr)

        # A second floor from an ILC-style floor directory, with an ordinal.
        f2 = os.path.join(self.dir, "site", "F2")
        self.write("site/F2/geojson_map.json", base.SQUARE_FLOOR)
        self.write("site/F2/floor_info.json", json.dumps({"map_info": {"width": 30,
                                                                       "height": 30}}))
        [floor2] = self.json_lines(self.tool("upload-floor", "--venue", "mall", "--ordinal", "1",
                                             f2))
        self.assertEqual((floor2["name"], floor2["ordinal"]), ("F2", 1))
        self.assertEqual(floor2["extent"], {"widthM": 30, "heightM": 30})
        [v2] = self.json_lines(self.tool("publish", "mall"))
        self.assertEqual((int(v2["version"]), v2["floors"]), (2, 2))

        # The published map localises with the uploaded survey.
        for x, y in [(3.0, 3.0), (16.0, 5.0)]:
            fix = self.locate("mall", x, y)
            self.assertEqual(fix.map_version, 2)
            self.assertLess(math.hypot(fix.estimate.x_m - x, fix.estimate.y_m - y), 3.0, fix)

        self.tool("create-venue", "annex", "Annex")
        venues = self.json_lines(self.tool("list"))
        self.assertEqual([(v["id"], v["publishedVersion"]) for v in venues],
                         [("annex", "0"), ("mall", "2")])
        [got] = self.json_lines(self.tool("get", "mall"))
        self.assertEqual((got["id"], got["publishedVersion"]), ("mall", "2"))
        versions = self.json_lines(self.tool("versions", "mall"))
        self.assertEqual(sorted(int(v["version"]) for v in versions), [1, 2])
        floors = self.json_lines(self.tool("list-floors", "mall", "--version", "1"))
        self.assertEqual([(f["name"], int(f["fingerprints"])) for f in floors], [("F1", n)])
        self.assertEqual(self.tool("list-landmarks", "mall").returncode, 0)

        [deleted] = self.json_lines(self.tool("delete", "mall"))
        self.assertEqual(deleted["endedSessions"], 0)
        r = self.tool("get", "mall", code=1)
        self.assertIn("NOT_FOUND", r.stderr)
        self.assertEqual([v["id"] for v in self.json_lines(self.tool("list"))], ["annex"])

    def test_landmarks(self):
        self.tool("create-venue", "lm", "Landmarks")
        self.tool("upload-floor", "--venue", "lm", "--name", "F1", "--geojson",
                  self.write("square.geojson", base.SQUARE_FLOOR), "--width", "20",
                  "--height", "20")
        door = self.write("door.json", json.dumps({
            "id": "door-1", "floor": "F1", "kind": "KIND_DOOR", "name": "Main door",
            "geojson": json.dumps({"type": "Polygon", "coordinates": [[
                [0.00001, 0.00001], [0.00002, 0.00001], [0.00002, 0.00002],
                [0.00001, 0.00002], [0.00001, 0.00001]]]})}))
        [put] = self.json_lines(self.tool("put-landmark", "--venue", "lm", door))
        self.assertEqual((put["id"], put["kind"], put["venueId"]), ("door-1", "KIND_DOOR", "lm"))
        listed = self.json_lines(self.tool("list-landmarks", "lm", "--floor", "F1"))
        self.assertIn("door-1", [l["id"] for l in listed])
        self.tool("delete-landmark", "lm", "door-1")
        listed = self.json_lines(self.tool("list-landmarks", "lm"))
        self.assertNotIn("door-1", [l["id"] for l in listed])

    def test_unknown_venue_is_not_found(self):
        floor = self.write("square.geojson", base.SQUARE_FLOOR)
        survey = self.write("survey.jsonl", self.fingerprint_lines()[0] + "\n")
        for args in (["upload-floor", "--venue", "nowhere", "--name", "F1", "--geojson", floor],
                     ["upload-survey", "--venue", "nowhere", survey],
                     ["publish", "nowhere"], ["get", "nowhere"], ["versions", "nowhere"],
                     ["delete", "nowhere"]):
            r = self.tool(*args, code=1)
            self.assertIn("NOT_FOUND", r.stderr, args)
            self.assertIn("nowhere", r.stderr, args)
            self.assertEqual(r.stdout, "", args)

    def test_broken_geojson_is_invalid_and_the_published_version_keeps_serving(self):
        self.build_venue("mall")
        broken = self.write("broken.geojson", '{"type": "FeatureCollection", "features": [')
        r = self.tool("upload-floor", "--venue", "mall", "--name", "F1", "--geojson", broken,
                      "--width", "20", "--height", "20", code=1)
        self.assertIn("INVALID_ARGUMENT", r.stderr)
        [got] = self.json_lines(self.tool("get", "mall"))
        self.assertEqual(got["publishedVersion"], "1")
        [floor] = self.json_lines(self.tool("list-floors", "mall", "--version", "1"))
        self.assertGreater(floor["wallSegments"], 4)
        fix = self.locate("mall", 3.0, 3.0)
        self.assertEqual(fix.map_version, 1)
        self.assertLess(math.hypot(fix.estimate.x_m - 3.0, fix.estimate.y_m - 3.0), 3.0)

    def test_malformed_jsonl_line_names_the_line_and_uploads_nothing(self):
        self.tool("create-venue", "mall", "The Mall")
        self.tool("upload-floor", "--venue", "mall", "--name", "F1", "--geojson",
                  self.write("square.geojson", base.SQUARE_FLOOR))
        good = self.fingerprint_lines()
        bad = self.write("bad.jsonl", "\n".join(good[:2] + ['{"floor": "F1", "xM": '] +
                                                good[2:5]) + "\n")
        r = self.tool("upload-survey", "--venue", "mall", bad, code=2)
        self.assertIn("bad.jsonl:3:", r.stderr)
        unknown = self.write("unknown.jsonl", good[0] + "\n" + '{"floor": "F1", "rssi": -50}\n')
        r = self.tool("upload-survey", "--venue", "mall", unknown, code=2)
        self.assertIn("unknown.jsonl:2:", r.stderr)
        [floor] = self.json_lines(self.tool("list-floors", "mall"))
        self.assertEqual(floor["fingerprints"], "0", "nothing was uploaded")
        r = self.tool("upload-survey", "--venue", "mall", self.write("empty.jsonl", "\n"), code=2)
        self.assertIn("no fingerprints", r.stderr)

    def test_missing_token_file_is_a_usage_error(self):
        missing = os.path.join(self.dir, "no-such-token")
        for args in (["list"], ["create-venue", "mall", "The Mall"],
                     ["import-ilc", "--venue", "mall", self.dir]):
            r = self.tool(*args, token_file=missing, code=2)
            self.assertIn("no-such-token", r.stderr, args)
            self.assertIn("--token-file", r.stderr, args)
        self.assertEqual(self.json_lines(self.tool("list")), [], "nothing was created")

    def test_a_split_without_the_role_imports_nothing(self):
        split = self.write("split.tsv", "site2\tF1\tabc\ttest\n")
        for args, says in ((["--split", split, "--role", "surevy"], "lists no trace of role"),
                           (["--role", "survey"], "needs --split")):
            r = self.tool("import-ilc", "--venue", "mall", *args, self.dir, code=2)
            self.assertIn(says, r.stderr, args)
        self.assertEqual(self.json_lines(self.tool("list")), [], "nothing was created")

    def test_wrong_token_is_unauthenticated(self):
        wrong = self.write("wrong-token", "not-the-token-at-all\n")
        r = self.tool("list", token_file=wrong, code=1)
        self.assertIn("UNAUTHENTICATED", r.stderr)

    def test_no_server_is_unavailable(self):
        r = self.tool("list", server="127.0.0.1:1", code=1)
        self.assertIn("UNAVAILABLE (is xinsd running?)", r.stderr)

    def test_bad_command_lines_are_usage_errors(self):
        """Exit 2, nothing on stdout, the problem and the pointer to the help on stderr."""
        for args, says in (
                ([], "A subcommand is required"),
                (["frobnicate"], "unknown command 'frobnicate'"),
                (["get"], "ID is required"),
                (["get", "a", "b"], "not expected: b"),
                (["create-venue", "x"], "NAME is required"),
                (["create-venue", "x", "X", "--force"], "unknown flag --force"),
                (["list", "--bogus"], "unknown flag --bogus"),
                (["list", "--ordinal", "1"], "--ordinal"),
                (["import-ilc", "--venue", "x", "--bogus", self.dir], "--bogus"),
                (["import-ilc", "--venue", "", self.dir], "--venue: must not be empty"),
                (["upload-floor", "--venue"], "--venue"),
                (["upload-floor", "--venue", "x"], "needs FLOOR_DIR, or --name and --geojson"),
                (["upload-floor", "--venue", "x", "--geojson", "g", self.dir], "not both"),
                (["upload-survey", "f.jsonl"], "--venue is required"),
                (["upload-floor", "--venue", "x", "--name", "F1", "--geojson", "g",
                  "--width", "20"], "--width and --height go together"),
                (["upload-floor", "--venue", "x", "--name", "F1", "--geojson", "g",
                  "--width", "wide", "--height", "20"], "--width"),
                (["upload-floor", "--venue", "x", "--ordinal", "first", self.dir], "--ordinal"),
                (["import-ilc", "--venue", "x", "--interpolate", "sideways", self.dir],
                 "--interpolate: sideways not in {steps,time}"),
                (["list-floors", "x", "--version", "one"], "--version")):
            r = self.tool(*args, code=2)
            self.assertIn(says, r.stderr, args)
            self.assertRegex(r.stderr, r"^xins-survey[ a-z-]*: ", args)
            self.assertRegex(r.stderr, r"Run 'xins-survey[ a-z-]*--help' for the usage\.\n$",
                             args)
            self.assertEqual(r.stdout, "", args)
        self.assertEqual(self.json_lines(self.tool("list")), [], "nothing was created")

    def test_app_keys(self):
        """create-key prints the secret once, list-keys never, revoke-key stops the key."""
        self.tool("create-venue", "keys-mall", "Keys Mall")
        created = self.json_lines(self.tool("create-key", "keys-mall", "the app",
                                            "--session-starts-per-min", "600"))[0]
        secret, key_id = created["secret"], created["key"]["id"]
        self.assertTrue(secret.startswith(f"xk_{key_id}_"))
        self.assertEqual(created["key"]["quota"]["sessionStartsPerMin"], 600)
        listed = self.tool("list-keys", "keys-mall")
        self.assertEqual([k["id"] for k in self.json_lines(listed)], [key_id])
        self.assertNotIn(secret, listed.stdout + listed.stderr)
        revoked = self.json_lines(self.tool("revoke-key", "keys-mall", key_id))[0]
        self.assertNotEqual(revoked["revokedUnixMs"], "0")
        r = self.tool("revoke-key", "keys-mall", "0" * 16, code=1)
        self.assertIn("NOT_FOUND", r.stderr)
        r = self.tool("create-key", "keys-mall", "x", "--max-sessions", "-1", code=2)
        self.assertIn("--max-sessions", r.stderr)

    def test_help(self):
        r = self.tool("--help")
        self.assertEqual(r.stderr, "")
        self.assertIn("Usage: xins-survey [OPTIONS]", r.stdout)
        for text in ("--server HOST:PORT=127.0.0.1:50051", "--token-file FILE=var/admin-token",
                     "--tls-ca FILE", "import-ilc", "create-venue", "upload-floor",
                     "upload-survey", "publish", "list", "get", "versions", "delete",
                     "list-floors", "list-landmarks", "put-landmark", "delete-landmark"):
            self.assertIn(text, r.stdout)
        # A command's help, -h as well, with the command before or after the global flags.
        for args in (["delete", "--help"], ["delete", "-h"], ["--help", "delete"]):
            r = self.tool(*args)
            self.assertIn("Usage: xins-survey delete [OPTIONS] ID", r.stdout, args)
            self.assertIn("--force", r.stdout, args)
            self.assertEqual(r.stderr, "", args)
        r = self.tool("import-ilc", "--help")
        for text in ("--venue", "--name", "--split", "--role", "--no-publish",
                     "--interpolate", "{steps,time}=steps", "DIR"):
            self.assertIn(text, r.stdout)
        self.assertEqual(self.json_lines(self.tool("list")), [], "nothing was created")

    def test_flags_with_equals_negative_values_and_global_flags_after_the_command(self):
        cmd = [os.path.join(base.ARGS.bin_dir, "xins-survey"), "create-venue", "tower", "Tower",
               f"--server={self.server.grpc}", "--token-file", self.server.token_file]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(json.loads(r.stdout)["id"], "tower")
        floor = self.write("square.geojson", base.SQUARE_FLOOR)
        [b1] = self.json_lines(self.tool("upload-floor", "--venue=tower", "--name=B1",
                                         f"--geojson={floor}", "--width=20", "--height", "20",
                                         "--ordinal", "-1"))
        self.assertEqual((b1["name"], b1["ordinal"], b1["extent"]),
                         ("B1", -1, {"widthM": 20, "heightM": 20}))
        # A flag given twice takes the last value, as before.
        [f1] = self.json_lines(self.tool("upload-floor", "--venue", "tower", "--name", "x",
                                         "--name", "F1", "--geojson", floor, "--ordinal=0"))
        self.assertEqual(f1["name"], "F1")
        floors = self.json_lines(self.tool("list-floors", "tower", "--version=0"))
        self.assertEqual(sorted(f["name"] for f in floors), ["B1", "F1"])

if __name__ == "__main__":
    base.main(("--bin-dir",))
