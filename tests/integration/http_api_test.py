#!/usr/bin/env python3
"""Integration test of the HTTP JSON API and Locator.Locate against the real xinsd.

xinsd runs on port 0; gRPC goes through Debian's python3-grpcio (stubs generated at test time),
HTTP through the standard library. Run by ctest (tests/integration/CMakeLists.txt):

    http_api_test.py --xinsd build/bin/xinsd --proto-dir proto
"""
import json
import math
import os
import queue
import re
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import (box, create_surveyed_venue, http_json, survey_points,  # noqa: E402
                          wifi_scan)

T0 = 1_700_000_000_000_000


class HttpApiTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "http_api_test_"

    def http(self, method, path, body=None, token=None, raw=None):
        return http_json(self.server.http, method, path, body=body, token=token, raw=raw)

    def scan_json(self, x, y, t_us):
        from google.protobuf import json_format
        return json_format.MessageToDict(wifi_scan(x, y, t_us))

    def start_session(self, venue="mall", mode="TRACK_MODE_WIFI_ONLY", device_id="http-device",
                      device_model="HTTP Phone"):
        code, body, _ = self.http("POST", "/v1/sessions", {
            "venueId": venue, "deviceId": device_id, "deviceModel": device_model,
            "options": {"mode": mode, "seed": "7"}})
        self.assertEqual(code, 200, body)
        return body

    def post_scans(self, started, points, rssi_shift_db=0):
        """One batch per point, each a scan there 1 s after the last (RSSI shifted)."""
        sid, token = started["sessionId"], started["resumeToken"]
        for seq, (x, y) in enumerate(points, start=1):
            scan = self.scan_json(x, y, T0 + seq * 1_000_000)
            for ap in scan["aps"]:
                ap["rssiDbm"] += rssi_shift_db
            code, body, _ = self.http("POST", f"/v1/sessions/{sid}/batches",
                                      {"seq": str(seq), "wifi": [scan]}, token=token)
            self.assertEqual(code, 200, body)

    def assertError(self, result, http_code, status, contains=None):
        code, body, _ = result
        self.assertEqual(code, http_code, body)
        self.assertEqual(body["error"]["status"], status, body)
        self.assertEqual(body["error"]["code"], http_code)
        self.assertTrue(body["error"]["message"])
        if contains:
            self.assertIn(contains, body["error"]["message"])

    # --- session API ----------------------------------------------------------------------
    def test_session_start_batches_estimates_and_delete(self):
        create_surveyed_venue(self, "mall")
        started = self.start_session()
        sid, token = started["sessionId"], started["resumeToken"]
        self.assertRegex(sid, r"^[0-9a-f]{32}$")
        self.assertRegex(token, r"^[0-9a-f]{32}$")
        self.assertNotEqual(sid, token)
        self.assertEqual(started["venueId"], "mall")
        self.assertEqual(started["mapVersion"], "1")
        self.assertEqual(started["mode"], "TRACK_MODE_WIFI_ONLY")
        self.assertEqual(started["seed"], "7")

        path = f"/v1/sessions/{sid}/batches"
        fixes = []
        for seq, (x, y) in enumerate([(4.0, 4.0), (16.0, 15.0)], start=1):
            code, body, _ = self.http("POST", path, {
                "seq": str(seq), "wifi": [self.scan_json(x, y, T0 + seq * 1_000_000)]},
                token=token)
            self.assertEqual(code, 200, body)
            self.assertEqual(sorted(body), ["estimates", "warnings"])
            self.assertTrue(body["estimates"], body)
            last = body["estimates"][-1]
            self.assertEqual(last["batchSeq"], str(seq))
            e = last["estimate"]
            self.assertEqual(e["floor"], "F1")
            self.assertLess(math.hypot(e["xM"] - x, e["yM"] - y), 3.0, e)
            self.assertGreater(e["uncertaintyM"], 0)
            fixes.append(e)
        self.assertGreater(math.hypot(fixes[1]["xM"] - fixes[0]["xM"],
                                      fixes[1]["yM"] - fixes[0]["yM"]), 5)

        # Per-entry problems are warnings in the same JSON; the session carries on.
        bad = self.scan_json(5, 5, T0 + 5_000_000)
        bad["aps"].append({"bssid": "not-a-mac", "rssiDbm": -60})
        code, body, _ = self.http("POST", path, {"seq": "3", "wifi": [bad]}, token=token)
        self.assertEqual(code, 200, body)
        self.assertEqual([(w["reason"], w["stream"], w["batchSeq"]) for w in body["warnings"]],
                         [("REASON_OUT_OF_RANGE", "wifi", "3")])
        self.assertTrue(body["estimates"])

        # The operators' listing shows it with its last estimate.
        self.assertError(self.http("GET", "/v1/sessions"), 401, "UNAUTHENTICATED")
        code, body, _ = self.http("GET", "/v1/sessions", token=self.token)
        self.assertEqual(code, 200, body)
        [listed] = body["sessions"]
        self.assertEqual((listed["sessionId"], listed["transport"], listed["venueId"],
                          listed["deviceModel"]), (sid, "http", "mall", "HTTP Phone"))
        self.assertEqual(listed["lastEstimate"]["tUs"], str(T0 + 5_000_000))
        self.assertNotIn(token, json.dumps(body))
        # The same as server-sent events, with the same auth.
        self.assertError(self.http("GET", "/v1/sessions/stream"), 401, "UNAUTHENTICATED")
        self.assertError(self.http("GET", "/v1/sessions/stream?interval_ms=5", token=self.token),
                         400, "INVALID_ARGUMENT", "interval_ms")
        events = self.read_events("/v1/sessions/stream?venue_id=mall&interval_ms=200", 2)
        self.assertEqual(len(events), 2)
        for e in events:
            self.assertEqual([s["sessionId"] for s in e["sessions"]], [sid])
            self.assertEqual(e["sessions"][0]["lastEstimate"]["tUs"], str(T0 + 5_000_000))
        self.assertEqual(self.read_events("/v1/sessions/stream?venue_id=elsewhere", 1),
                         [{"sessions": []}])

        # Wrong or missing resume token: 401, and the session is untouched.
        self.assertError(self.http("POST", path, {"seq": "4"}, token="0" * 32), 401,
                         "UNAUTHENTICATED")
        self.assertError(self.http("POST", path, {"seq": "4"}), 401, "UNAUTHENTICATED")
        self.assertError(self.http("POST", path, {"seq": "4"}, token=self.token), 401,
                         "UNAUTHENTICATED")
        self.assertError(self.http("DELETE", f"/v1/sessions/{sid}", token="0" * 32), 401,
                         "UNAUTHENTICATED")

        # Malformed and unknown-field bodies: 400 saying where; the session lives on.
        self.assertError(self.http("POST", path, raw='{"seq": "5", "wifi": [', token=token),
                         400, "INVALID_ARGUMENT", "line 1")
        self.assertError(self.http("POST", path, raw='{"seq": "5", "wify": []}', token=token),
                         400, "INVALID_ARGUMENT", "wify")
        self.assertError(self.http("POST", path, raw="", token=token), 400, "INVALID_ARGUMENT")
        # Over Track's limits: RESOURCE_EXHAUSTED (429), naming the stream.
        big = {"seq": "6", "gyroscope": [{"tUs": str(T0 + i)} for i in range(5000)]}
        self.assertError(self.http("POST", path, big, token=token), 429, "RESOURCE_EXHAUSTED",
                         "gyroscope")
        code, body, _ = self.http("POST", path, {"seq": "7"}, token=token)
        self.assertEqual(code, 200, body)

        # A wifi_only session has no filter, so no smoothed trajectory; the token is needed.
        self.assertError(self.http("GET", f"/v1/sessions/{sid}/track", token="0" * 32), 401,
                         "UNAUTHENTICATED")
        code, track, _ = self.http("GET", f"/v1/sessions/{sid}/track", token=token)
        self.assertEqual((code, track), (200, {"estimates": []}))

        # Delete (answered with the smoothed trajectory, here none); then the id is unknown.
        code, body, _ = self.http("DELETE", f"/v1/sessions/{sid}", token=token)
        self.assertEqual((code, body), (200, {"estimates": []}))
        self.assertError(self.http("POST", path, {"seq": "8"}, token=token), 404, "NOT_FOUND")
        self.assertError(self.http("DELETE", f"/v1/sessions/{sid}", token=token), 404,
                         "NOT_FOUND")
        code, body, _ = self.http("GET", "/v1/sessions", token=self.token)
        self.assertEqual(body["sessions"], [])

        code, metrics, _ = self.http("GET", "/metrics")
        self.assertIn('xins_http_requests_total{route="/v1/sessions/{id}/batches",code="200"} 4',
                      metrics)
        self.assertIn('xins_http_requests_total{route="/v1/sessions/{id}/batches",code="401"} 3',
                      metrics)
        self.assertIn("xins_sessions 0", metrics)
        self.assertNotIn(token, self.server.log())

    def test_a_device_models_rssi_offset_is_learnt_and_kept_across_sessions(self):
        import sqlite3
        create_surveyed_venue(self, "mall")
        started = self.start_session(device_id="loud-1", device_model="Loud Phone")
        sid, token = started["sessionId"], started["resumeToken"]
        points = [(4, 4), (8, 14), (15, 5), (16, 15), (5, 12), (12, 3), (3, 17), (17, 10)]
        self.post_scans(started, points, rssi_shift_db=6)  # this phone reads 6 dB hot
        self.assertEqual(self.http("DELETE", f"/v1/sessions/{sid}", token=token)[0], 200)
        # The DELETE answers once the session's end has written the model's offset back: read
        # at once, no waiting (a session started now starts from it).
        with sqlite3.connect(f"file:{self.server.db}?mode=ro", uri=True) as db:
            row = db.execute("SELECT rssi_offset_db, weight FROM device_models "
                             "WHERE model = 'Loud Phone'").fetchone()
        self.assertIsNotNone(row, "no device model state was stored")
        self.assertGreater(row[0], 3.0)
        self.assertLess(row[0], 9.0)
        self.assertGreater(row[1], 0)

    def test_a_device_state_write_that_fails_is_logged_and_counted(self):
        import sqlite3
        create_surveyed_venue(self, "mall")
        started = self.start_session(device_id="loud-2", device_model="Lost Phone")
        sid, token = started["sessionId"], started["resumeToken"]
        self.post_scans(started, [(4, 4), (8, 14), (15, 5), (16, 15)])
        # The store loses the table the session's end writes its model's offset to.
        with sqlite3.connect(self.server.db) as db:
            db.execute("DROP TABLE device_models")
        self.assertEqual(self.http("DELETE", f"/v1/sessions/{sid}", token=token)[0], 200)
        code, metrics, _ = self.http("GET", "/metrics")
        self.assertIn('xins_device_state_write_failures_total{state="rssi_offset"} 1', metrics)
        # The log line is written by the same worker, just before the counter; the log file
        # may take a moment to show it.
        deadline = time.monotonic() + 10
        while '"device state not saved"' not in self.server.log() and time.monotonic() < deadline:
            time.sleep(0.05)
        self.assertIn('"device state not saved"', self.server.log())
        self.assertNotIn("loud-2", self.server.log())
        self.assertEqual(self.http("GET", "/healthz")[0], 200)

    def test_a_venue_built_and_published_with_curl_calls_only(self):
        tok = self.token
        self.assertError(self.http("POST", "/v1/venues", {"id": "plaza", "name": "Plaza"}),
                         401, "UNAUTHENTICATED")
        code, venue, _ = self.http("POST", "/v1/venues", {"id": "plaza", "name": "Plaza"},
                                   token=tok)
        self.assertEqual(code, 201, venue)
        self.assertEqual(venue["id"], "plaza")
        self.assertError(self.http("POST", "/v1/venues", {"id": "plaza", "name": "Again"},
                                   token=tok), 409, "ALREADY_EXISTS")
        code, patched, _ = self.http("PATCH", "/v1/venues/plaza",
                                     {"name": "Plaza Mall", "description": "two wings"},
                                     token=tok)
        self.assertEqual((code, patched["name"]), (200, "Plaza Mall"), patched)

        self.assertError(self.http("PUT", "/v1/venues/plaza/floors/F1.geojson",
                                   raw=base.SQUARE_FLOOR, token=tok),
                         400, "INVALID_ARGUMENT", "width_m")
        code, floor, _ = self.http("PUT", "/v1/venues/plaza/floors/F1.geojson?width_m=20"
                                   "&height_m=20&ordinal=0", raw=base.SQUARE_FLOOR, token=tok)
        self.assertEqual(code, 200, floor)
        self.assertGreater(floor["wallSegments"], 4)

        from google.protobuf import json_format
        a = base.pb["admin_pb2"]
        lines = []
        for i, (x, y) in enumerate(survey_points()):
            fp = a.Fingerprint(floor="F1", x_m=x, y_m=y, position_sigma_m=0.5,
                               wifi=wifi_scan(x, y, T0 + i * 1_000_000))
            lines.append(json.dumps(json_format.MessageToDict(fp)))
        bad = lines[:3] + ['{"floor": "F1", "xM": "not a number"}'] + lines[3:]
        self.assertError(self.http("POST", "/v1/venues/plaza/survey", raw="\n".join(bad),
                                   token=tok), 400, "INVALID_ARGUMENT", "line 4")
        code, up, _ = self.http("POST", "/v1/venues/plaza/survey?source=curl&device_model=P1",
                                raw="\n".join(lines) + "\n", token=tok)
        self.assertEqual(code, 201, up)
        self.assertEqual(int(up["fingerprints"]), len(lines))

        code, lm, _ = self.http("POST", "/v1/venues/plaza/landmarks", {
            "id": "door-1", "floor": "F1", "kind": "KIND_DOOR", "name": "North door",
            "geojson": json.dumps({"type": "Polygon", "coordinates": [[
                [0.00009, 0.00019], [0.00011, 0.00019], [0.00011, 0.0002], [0.00009, 0.0002],
                [0.00009, 0.00019]]]})},
            token=tok)
        self.assertEqual(code, 200, lm)
        code, lms, _ = self.http("GET", "/v1/venues/plaza/landmarks?version=0", token=tok)
        self.assertEqual(code, 200, lms)
        self.assertIn("door-1", [x["id"] for x in lms["landmarks"]])

        code, v1, _ = self.http("POST", "/v1/venues/plaza/publish", {"note": "by curl"},
                                token=tok)
        self.assertEqual(code, 201, v1)
        self.assertEqual(int(v1["version"]), 1)
        code, floors, _ = self.http("GET", "/v1/venues/plaza/floors", token=tok)
        self.assertEqual([f["name"] for f in floors["floors"]], ["F1"])

        # A broken floor plan is refused; the published version keeps serving.
        self.assertError(self.http("PUT", "/v1/venues/plaza/floors/F1.geojson?width_m=20"
                                   "&height_m=20", raw='{"type": "FeatureCollection", "feat',
                                   token=tok), 400, "INVALID_ARGUMENT")
        code, geo, headers = self.http("GET", "/v1/venues/plaza/floors/F1.geojson", token=tok)
        self.assertEqual(code, 200)
        self.assertEqual(headers["x-xins-map-version"], "1")
        self.assertEqual(geo, json.loads(base.SQUARE_FLOOR))

        # The curl-built venue positions: Locate near a surveyed point.
        code, fix, _ = self.http("POST", "/v1/locate", {
            "venueId": "plaza", "wifi": self.scan_json(15, 5, T0)})
        self.assertEqual(code, 200, fix)
        self.assertLess(math.hypot(fix["estimate"]["xM"] - 15, fix["estimate"]["yM"] - 5), 4)

        code, versions, _ = self.http("GET", "/v1/venues/plaza/versions", token=tok)
        self.assertEqual([int(v["version"]) for v in versions["versions"]], [1])
        code, _, _ = self.http("DELETE", "/v1/venues/plaza/landmarks/door-1", token=tok)
        self.assertEqual(code, 200)
        code, _, _ = self.http("DELETE", "/v1/venues/plaza/survey", token=tok)
        self.assertEqual(code, 200)
        self.assertError(self.http("DELETE", "/v1/venues/plaza?force=maybe", token=tok),
                         400, "INVALID_ARGUMENT", "force")
        code, _, _ = self.http("DELETE", "/v1/venues/plaza", token=tok)
        self.assertEqual(code, 200)
        self.assertError(self.http("GET", "/v1/venues/plaza", token=tok), 404, "NOT_FOUND")
        code, text = base.curl(self.server.http + "/metrics")
        self.assertIn('route="/v1/venues/{id}/survey"', text)

    def test_a_filter_session_answers_its_smoothed_track(self):
        # GET .../track: the trajectory so far, one smoothed estimate per filter event in time
        # order; DELETE answers the same whole trajectory as it ends the session.
        create_surveyed_venue(self, "mall")
        started = self.start_session(mode="TRACK_MODE_PDR_WIFI")
        sid, token = started["sessionId"], started["resumeToken"]
        for seq, (x, y) in enumerate([(4.0, 4.0), (5.0, 4.0), (6.0, 4.5)], start=1):
            code, body, _ = self.http("POST", f"/v1/sessions/{sid}/batches", {
                "seq": str(seq), "wifi": [self.scan_json(x, y, T0 + seq * 1_000_000)]},
                token=token)
            self.assertEqual(code, 200, body)
        code, track, _ = self.http("GET", f"/v1/sessions/{sid}/track", token=token)
        self.assertEqual(code, 200, track)
        self.assertEqual(len(track["estimates"]), 3, track)
        times = [int(e["tUs"]) for e in track["estimates"]]
        self.assertEqual(times, [T0 + k * 1_000_000 for k in (1, 2, 3)])
        for e in track["estimates"]:
            self.assertEqual(e["floor"], "F1")
            self.assertGreater(e["uncertaintyM"], 0)
            self.assertLess(math.hypot(e["xM"] - 5.0, e["yM"] - 4.0), 6.0, e)
        code, body, _ = self.http("DELETE", f"/v1/sessions/{sid}", token=token)
        self.assertEqual((code, body), (200, track))

    def test_session_start_errors_are_tracks(self):
        create_surveyed_venue(self, "mall")
        self.create_venue("draft")
        self.assertError(self.http("POST", "/v1/sessions", {"venueId": "nowhere",
                                                            "deviceId": "d"}),
                         404, "NOT_FOUND", "nowhere")
        self.assertError(self.http("POST", "/v1/sessions", {"venueId": "draft",
                                                            "deviceId": "d"}),
                         400, "FAILED_PRECONDITION", "publish")
        self.assertError(self.http("POST", "/v1/sessions", {"venueId": "mall"}),
                         400, "INVALID_ARGUMENT", "device_id")
        self.assertError(self.http("POST", "/v1/sessions", {"venueId": "mall", "deviceId": "d",
                                                            "options": {"mode": "NO_SUCH"}}),
                         400, "INVALID_ARGUMENT")
        self.assertError(self.http("POST", "/v1/sessions", raw="[1, 2"), 400, "INVALID_ARGUMENT",
                         "line 1")
        self.assertError(self.http("POST", "/v1/sessions/0123/batches", {"seq": "1"},
                                   token="x" * 32), 404, "NOT_FOUND")
        result = self.http("PUT", "/v1/sessions")
        self.assertError(result, 405, "UNIMPLEMENTED", "allowed: GET, POST")  # body code 405 too
        self.assertEqual(result[2].get("allow"), "GET, POST")

    def test_grpc_track_sessions_are_listed_with_their_last_estimate(self):
        l = base.pb["locator_pb2"]
        create_surveyed_venue(self, "mall")
        requests = queue.Queue()
        requests.put(l.TrackRequest(start=l.TrackStart(
            venue_id="mall", device_id="grpc-device", device_model="gRPC Phone",
            options=l.TrackOptions(mode=l.TRACK_MODE_WIFI_ONLY))))
        stream = self.locator.Track(iter(requests.get, None), timeout=30)
        started = next(stream).started
        requests.put(l.TrackRequest(batch=l.SensorBatch(seq=1, wifi=[wifi_scan(15, 4, T0)])))
        estimate = None
        for r in stream:
            if r.HasField("estimate"):
                estimate = r.estimate.estimate
                break
        self.assertIsNotNone(estimate)
        code, body, _ = self.http("GET", "/v1/sessions?venue_id=mall", token=self.token)
        self.assertEqual(code, 200, body)
        [listed] = body["sessions"]
        self.assertEqual((listed["sessionId"], listed["transport"], listed["deviceModel"]),
                         (started.session_id, "grpc", "gRPC Phone"))
        self.assertAlmostEqual(listed["lastEstimate"]["xM"], estimate.x_m, places=6)
        self.assertAlmostEqual(listed["lastEstimate"]["yM"], estimate.y_m, places=6)
        code, body, _ = self.http("GET", "/v1/sessions?venue_id=other", token=self.token)
        self.assertEqual(body["sessions"], [])
        requests.put(None)
        list(stream)

    # --- Locate -----------------------------------------------------------------------------
    def test_locate_over_grpc_and_http(self):
        l = base.pb["locator_pb2"]
        create_surveyed_venue(self, "mall")
        create_surveyed_venue(self, "bare", surveyed=False)
        for x, y in [(3.0, 3.0), (16.0, 5.0), (5.0, 16.0)]:
            resp = self.locator.Locate(l.LocateRequest(venue_id="mall",
                                                       wifi=wifi_scan(x, y, T0)), timeout=10)
            self.assertEqual(resp.map_version, 1)
            self.assertEqual(resp.estimate.floor, "F1")
            self.assertLess(math.hypot(resp.estimate.x_m - x, resp.estimate.y_m - y), 3.0,
                            (x, y, resp))
            self.assertGreater(resp.estimate.uncertainty_m, 0)
            code, body, _ = self.http("POST", "/v1/locate", {
                "venueId": "mall", "wifi": self.scan_json(x, y, T0)})
            self.assertEqual(code, 200, body)
            self.assertEqual(body["mapVersion"], "1")
            self.assertAlmostEqual(body["estimate"]["xM"], resp.estimate.x_m, places=6)
            self.assertAlmostEqual(body["estimate"]["yM"], resp.estimate.y_m, places=6)

        c = base.pb["common_pb2"]
        unknown_aps = c.WifiScan(t_us=T0, aps=[c.WifiAp(bssid="0a:00:00:00:00:99",
                                                        rssi_dbm=-50)])
        cases = [
            (l.LocateRequest(venue_id="nowhere", wifi=wifi_scan(3, 3, T0)),
             self.grpc.StatusCode.NOT_FOUND),
            (l.LocateRequest(venue_id="bare", wifi=wifi_scan(3, 3, T0)),
             self.grpc.StatusCode.FAILED_PRECONDITION),
            (l.LocateRequest(venue_id="mall"), self.grpc.StatusCode.INVALID_ARGUMENT),
            (l.LocateRequest(venue_id="mall", wifi=unknown_aps), self.grpc.StatusCode.NOT_FOUND),
        ]
        for req, want in cases:
            with self.assertRaises(self.grpc.RpcError) as err:
                self.locator.Locate(req, timeout=10)
            self.assertEqual(err.exception.code(), want, req)
            self.assertTrue(err.exception.details())
        self.assertError(self.http("POST", "/v1/locate", {"venueId": "nowhere",
                                                          "wifi": self.scan_json(3, 3, T0)}),
                         404, "NOT_FOUND")
        self.assertError(self.http("POST", "/v1/locate", {"venueId": "bare",
                                                          "wifi": self.scan_json(3, 3, T0)}),
                         400, "FAILED_PRECONDITION", "survey")
        self.assertError(self.http("POST", "/v1/locate", raw="{not json}"), 400,
                         "INVALID_ARGUMENT", "line 1")
        code, metrics, _ = self.http("GET", "/metrics")
        self.assertIn('xins_rpcs_total{method="xins.v1.Locator/Locate",code="OK"} 3', metrics)
        self.assertIn('xins_http_requests_total{route="/v1/locate",code="200"} 3', metrics)

    def test_routes_over_grpc_and_http(self):
        """Locator.Route and POST /v1/venues/{id}/route: three square floors (a shop in the
        middle of each), stairs joining F1 and F2 in their south-west corner, nothing on F3."""
        a, l = base.pb["admin_pb2"], base.pb["locator_pb2"]
        from google.protobuf import json_format, wrappers_pb2
        self.create_venue("tower")
        for ordinal, name in enumerate(["F1", "F2", "F3"]):
            self.admin.PutFloor(a.PutFloorRequest(floor=a.Floor(
                venue_id="tower", name=name, geojson=base.SQUARE_FLOOR,
                ordinal=wrappers_pb2.Int32Value(value=ordinal),
                extent=a.FloorExtent(width_m=20, height_m=20))), metadata=self.auth(), timeout=10)
        corner = json.dumps({"type": "Polygon", "coordinates": [[
            [0.00001, 0.00001], [0.00003, 0.00001], [0.00003, 0.00003], [0.00001, 0.00003],
            [0.00001, 0.00001]]]})
        for name, other in [("F1", "F2"), ("F2", "F1")]:
            self.admin.PutLandmark(a.PutLandmarkRequest(landmark=a.Landmark(
                venue_id="tower", id="stairs-" + name, floor=name, kind=a.Landmark.KIND_STAIRS,
                geojson=corner, connects_floors=[other])), metadata=self.auth(), timeout=10)
        self.admin.Publish(a.PublishRequest(venue_id="tower"), metadata=self.auth(), timeout=30)

        def point(floor, x, y):
            return l.RouteEndpoint(point=l.FloorPoint(floor=floor, x_m=x, y_m=y))

        # Across F1, round the shop (x, y 8..12): longer than the straight 14 m, not by much.
        req = l.RouteRequest(venue_id="tower", **{"from": point("F1", 3, 10)},
                             to=point("F1", 17, 10))
        r = self.locator.Route(req, timeout=10)
        self.assertEqual(r.map_version, 1)
        self.assertEqual([leg.floor for leg in r.legs], ["F1"])
        pts = [(p.x_m, p.y_m) for p in r.legs[0].points]
        self.assertEqual((pts[0], pts[-1]), ((3, 10), (17, 10)))
        self.assertGreater(r.length_m, 14.5)
        self.assertLess(r.length_m, 14 * 1.3)
        self.assertTrue(any(not (7.7 < y < 12.3) for _, y in pts), pts)  # it went round
        self.assertAlmostEqual(r.eta_s, r.length_m / 1.2, delta=1.0)
        # The HTTP mirror: the contract's JSON, the same route.
        code, body, _ = self.http("POST", "/v1/venues/tower/route", {
            "from": {"point": {"floor": "F1", "xM": 3, "yM": 10}},
            "to": {"point": {"floor": "F1", "xM": 17, "yM": 10}}})
        self.assertEqual(code, 200, body)
        self.assertEqual(json_format.ParseDict(body, l.RouteResponse()), r)
        self.assertEqual(body["legs"][0]["points"][0], {"xM": 3, "yM": 10})
        self.assertAlmostEqual(body["lengthM"], r.length_m)

        # F1 to F2: by the stairs, two legs in walking order.
        r = self.locator.Route(l.RouteRequest(venue_id="tower", **{"from": point("F1", 17, 17)},
                                              to=point("F2", 17, 3)), timeout=10)
        self.assertEqual([leg.floor for leg in r.legs], ["F1", "F2"])
        self.assertEqual((r.legs[0].via_kind, r.legs[0].via_landmark_id), ("stairs", "stairs-F1"))
        self.assertEqual((r.legs[1].points[-1].x_m, r.legs[1].points[-1].y_m), (17, 3))
        self.assertGreater(r.length_m, 2 * 14)
        kinds = [i.kind for i in r.instructions]
        self.assertEqual((kinds[0], kinds[-1]), ("depart", "arrive"))
        self.assertIn("stairs", kinds)
        self.assertTrue(any(i.text.endswith("ake the stairs up to F2") for i in r.instructions),
                        [i.text for i in r.instructions])
        self.assertAlmostEqual(r.instructions[-1].at_m, r.length_m, places=6)

        cases = [
            ("tower", point("F1", 3, 10), point("F2", 17, 3), True,
             self.grpc.StatusCode.NOT_FOUND, "by elevator"),
            ("tower", point("F1", 3, 10), point("F3", 17, 3), False,
             self.grpc.StatusCode.FAILED_PRECONDITION, "F3 has no stairs"),
            ("tower", point("F1", 50, 50), point("F1", 17, 3), False,
             self.grpc.StatusCode.INVALID_ARGUMENT, "start is off the walkable area"),
            ("tower", point("F1", 3, 10), point("F1", 10, 10), False,  # inside the shop
             self.grpc.StatusCode.INVALID_ARGUMENT, "goal is off the walkable area"),
            ("tower", point("F9", 3, 10), point("F1", 17, 3), False,
             self.grpc.StatusCode.INVALID_ARGUMENT, "no floor 'F9'"),
            ("tower", l.RouteEndpoint(), point("F1", 17, 3), False,
             self.grpc.StatusCode.INVALID_ARGUMENT, "from.point"),
            ("nowhere", point("F1", 3, 10), point("F1", 17, 3), False,
             self.grpc.StatusCode.NOT_FOUND, "nowhere"),
        ]
        for vid, frm, to, accessible, want, says in cases:
            with self.assertRaises(self.grpc.RpcError) as err:
                self.locator.Route(l.RouteRequest(venue_id=vid, **{"from": frm}, to=to,
                                                  accessible=accessible), timeout=10)
            self.assertEqual(err.exception.code(), want, (frm, to))
            self.assertIn(says, err.exception.details())
        self.assertError(self.http("POST", "/v1/venues/tower/route", {
            "from": {"point": {"floor": "F1", "xM": 50, "yM": 50}},
            "to": {"point": {"floor": "F1", "xM": 17, "yM": 3}}}), 400, "INVALID_ARGUMENT",
            "start is off")
        self.assertError(self.http("POST", "/v1/venues/nowhere/route", {
            "from": {"point": {"floor": "F1", "xM": 3, "yM": 10}},
            "to": {"point": {"floor": "F1", "xM": 17, "yM": 3}}}), 404, "NOT_FOUND")
        self.assertError(self.http("POST", "/v1/venues/tower/route", raw="{not json"), 400,
                         "INVALID_ARGUMENT")
        code, metrics, _ = self.http("GET", "/metrics")
        self.assertIn('xins_http_requests_total{route="/v1/venues/{id}/route",code="200"} 1',
                      metrics)
        self.assertIn('xins_rpcs_total{method="xins.v1.Locator/Route",code="OK"} 2', metrics)

    def read_events(self, path, n):
        """The first n server-sent events of GET path (admin token), parsed as JSON; checks the
        stream's headers."""
        import http.client
        import urllib.parse
        u = urllib.parse.urlparse(self.server.http)
        conn = http.client.HTTPConnection(u.hostname, u.port, timeout=10)
        conn.request("GET", path, headers={"authorization": f"Bearer {self.token}"})
        resp = conn.getresponse()
        self.assertEqual(resp.status, 200)
        self.assertEqual(resp.getheader("content-type"), "text/event-stream")
        self.assertEqual(resp.getheader("cache-control"), "no-cache")
        events, data = [], []
        while len(events) < n:
            line = resp.readline().decode()
            self.assertTrue(line, "the stream ended early")
            line = line.rstrip("\n")
            if line.startswith("data: "):
                data.append(line[6:])
            elif not line and data:
                events.append(json.loads("\n".join(data)))
                data = []
        conn.close()
        return events

    def test_places_search_and_routes_to_them(self):
        """Locator.FindPlaces, GET /v1/venues/{id}/places, and routes to a place and to the
        nearest of a category: one 20 x 20 m floor with a tea house in the middle and two
        toilets in the north corners, categorised in the GeoJSON."""
        a, l = base.pb["admin_pb2"], base.pb["locator_pb2"]
        from google.protobuf import json_format, wrappers_pb2

        features = [
            {"type": "Feature", "properties": {"type": "floor"}, "geometry": box(0, 0, 20, 20)},
            {"type": "Feature", "id": "tea", "properties": {"name": "Tea House",
             "xins:category": "Cafe"}, "geometry": box(8, 8, 12, 12)},
            {"type": "Feature", "properties": {"xins:id": "wc-east", "xins:category": "toilet"},
             "geometry": box(16, 16, 20, 20)},
            {"type": "Feature", "properties": {"xins:id": "wc-west", "xins:category": "toilet"},
             "geometry": box(0, 16, 4, 20)}]
        self.create_venue("arcade")
        self.admin.PutFloor(a.PutFloorRequest(floor=a.Floor(
            venue_id="arcade", name="F1", ordinal=wrappers_pb2.Int32Value(value=0),
            geojson=json.dumps({"type": "FeatureCollection", "features": features}),
            extent=a.FloorExtent(width_m=20, height_m=20))), metadata=self.auth(), timeout=10)
        # A category set through MapAdmin, on a landmark; a bad one is refused.
        self.admin.PutLandmark(a.PutLandmarkRequest(landmark=a.Landmark(
            venue_id="arcade", id="atm", floor="F1", kind=a.Landmark.KIND_OTHER,
            geojson=json.dumps(box(1, 1, 2, 2)), category="atm")), metadata=self.auth(),
            timeout=10)
        with self.assertRaises(self.grpc.RpcError) as err:
            self.admin.PutLandmark(a.PutLandmarkRequest(landmark=a.Landmark(
                venue_id="arcade", id="bad", floor="F1", kind=a.Landmark.KIND_OTHER,
                geojson=json.dumps(box(1, 1, 2, 2)), category="Cash Point")),
                metadata=self.auth(), timeout=10)
        self.assertEqual(err.exception.code(), self.grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("category", err.exception.details())
        self.admin.Publish(a.PublishRequest(venue_id="arcade"), metadata=self.auth(), timeout=30)

        found = self.locator.FindPlaces(l.FindPlacesRequest(venue_id="arcade"), timeout=10)
        self.assertEqual(sorted(p.id for p in found.places), ["atm", "tea", "wc-east", "wc-west"])
        self.assertEqual([(c.category, c.places) for c in found.categories],
                         [("atm", 1), ("cafe", 1), ("toilet", 2)])
        tea = self.locator.FindPlaces(l.FindPlacesRequest(venue_id="arcade", name_prefix="TEA"),
                                      timeout=10).places
        self.assertEqual([(p.id, p.name, p.category, p.floor, p.kind) for p in tea],
                         [("tea", "Tea House", "cafe", "F1", "feature")])
        entrance = (tea[0].entrance.x_m, tea[0].entrance.y_m)
        # The entrance is on the walkable floor just outside the shop (x, y 8..12).
        self.assertFalse(8 < entrance[0] < 12 and 8 < entrance[1] < 12, entrance)
        self.assertLess(max(abs(entrance[0] - 10), abs(entrance[1] - 10)), 2 + 3.1, entrance)

        # Nearest toilet by walking, from the west side: wc-west first.
        near = self.locator.FindPlaces(l.FindPlacesRequest(
            venue_id="arcade", category="toilet",
            near=l.RouteEndpoint(point=l.FloorPoint(floor="F1", x_m=2, y_m=8))), timeout=10)
        self.assertEqual([p.id for p in near.places], ["wc-west", "wc-east"])
        self.assertLess(near.places[0].walk_m, near.places[1].walk_m)
        code, body, _ = self.http(
            "GET", "/v1/venues/arcade/places?category=toilet&floor=F1&x_m=18&y_m=8")
        self.assertEqual(code, 200, body)
        self.assertEqual([p["id"] for p in body["places"]], ["wc-east", "wc-west"])
        self.assertIn("walkM", body["places"][0])

        # A route to a place ends at its entrance, and says which place.
        start = l.RouteEndpoint(point=l.FloorPoint(floor="F1", x_m=2, y_m=2))
        r = self.locator.Route(l.RouteRequest(venue_id="arcade", **{"from": start},
                                              to=l.RouteEndpoint(place="tea")), timeout=10)
        last = r.legs[-1].points[-1]
        self.assertEqual((last.x_m, last.y_m), entrance)
        self.assertEqual(r.to_place.id, "tea")
        self.assertAlmostEqual(r.walking_speed_mps, 1.2)
        # To the nearest of a category, over HTTP too.
        code, body, _ = self.http("POST", "/v1/venues/arcade/route", {
            "from": {"point": {"floor": "F1", "xM": 18, "yM": 2}}, "to": {"category": "toilet"}})
        self.assertEqual(code, 200, body)
        self.assertEqual(body["toPlace"]["id"], "wc-east")
        # From a place.
        r = self.locator.Route(l.RouteRequest(venue_id="arcade",
                                              **{"from": l.RouteEndpoint(place="wc-west")},
                                              to=l.RouteEndpoint(place="wc-east")), timeout=10)
        self.assertEqual((r.from_place.id, r.to_place.id), ("wc-west", "wc-east"))

        # From a live session: its estimate, with its resume token only.
        code, started, _ = self.http("POST", "/v1/sessions", {
            "venueId": "arcade", "deviceId": "router", "options": {
                "mode": "TRACK_MODE_PDR_ONLY",
                "initialPosition": {"floor": "F1", "xM": 3, "yM": 16, "uncertaintyM": 1}}})
        self.assertEqual(code, 200, started)
        sid, token = started["sessionId"], started["resumeToken"]
        t0 = 1_700_000_000_000_000
        acc = [{"tUs": str(t0 + k * 20_000), "x": 0, "y": 0, "z": 9.81} for k in range(25)]
        code, body, _ = self.http("POST", f"/v1/sessions/{sid}/batches",
                                  {"seq": "1", "accelerometer": acc, "gyroscope": [
                                      dict(a, z=0) for a in acc]}, token=token)
        self.assertEqual(code, 200, body)
        self.assertTrue(body["estimates"], body)
        r = self.locator.Route(l.RouteRequest(
            venue_id="arcade", **{"from": l.RouteEndpoint(session_id=sid, resume_token=token)},
            to=l.RouteEndpoint(category="toilet")), timeout=10)
        first = r.legs[0].points[0]
        self.assertLess(math.hypot(first.x_m - 3, first.y_m - 16), 2.0, r)
        self.assertEqual(r.to_place.id, "wc-west")
        with self.assertRaises(self.grpc.RpcError) as err:
            self.locator.Route(l.RouteRequest(
                venue_id="arcade", **{"from": l.RouteEndpoint(session_id=sid, resume_token="x")},
                to=l.RouteEndpoint(category="toilet")), timeout=10)
        self.assertEqual(err.exception.code(), self.grpc.StatusCode.UNAUTHENTICATED)
        self.assertIn("resume_token", err.exception.details())

        code_of = self.grpc.StatusCode
        cases = [
            (start, l.RouteEndpoint(place="nope"), code_of.NOT_FOUND, "no place 'nope'"),
            (start, l.RouteEndpoint(category="bank"), code_of.NOT_FOUND,
             "no place of category 'bank' (its categories: atm, cafe, toilet)"),
            (start, l.RouteEndpoint(category="two words"), code_of.INVALID_ARGUMENT, "a word"),
            (l.RouteEndpoint(category="toilet"), start, code_of.INVALID_ARGUMENT, "goal only"),
            (start, l.RouteEndpoint(session_id="abc"), code_of.INVALID_ARGUMENT, "start only"),
            (l.RouteEndpoint(session_id="0" * 32), start, code_of.NOT_FOUND, "no live session"),
        ]
        for frm, to, want, says in cases:
            with self.assertRaises(self.grpc.RpcError) as err:
                self.locator.Route(l.RouteRequest(venue_id="arcade", **{"from": frm}, to=to),
                                   timeout=10)
            self.assertEqual(err.exception.code(), want, (frm, to))
            self.assertIn(says, err.exception.details())
        for query, want, says in [
                (l.FindPlacesRequest(venue_id="arcade", id="tea", category="cafe"),
                 code_of.INVALID_ARGUMENT, "at most one"),
                (l.FindPlacesRequest(venue_id="arcade", id="nope"), code_of.NOT_FOUND, "nope"),
                (l.FindPlacesRequest(venue_id="arcade", limit=5000), code_of.INVALID_ARGUMENT,
                 "limit"),
                (l.FindPlacesRequest(venue_id="arcade", near=start), code_of.INVALID_ARGUMENT,
                 "give category"),
                (l.FindPlacesRequest(venue_id="nowhere"), code_of.NOT_FOUND, "nowhere")]:
            with self.assertRaises(self.grpc.RpcError) as err:
                self.locator.FindPlaces(query, timeout=10)
            self.assertEqual(err.exception.code(), want, query)
            self.assertIn(says, err.exception.details())
        self.assertError(self.http("GET", "/v1/venues/arcade/places?category=bank"), 404,
                         "NOT_FOUND", "category 'bank'")
        self.assertError(self.http("GET", "/v1/venues/arcade/places?limit=x"), 400,
                         "INVALID_ARGUMENT", "limit")
        self.assertError(self.http("GET", "/v1/venues/arcade/places?category=toilet&floor=F1"),
                         400, "INVALID_ARGUMENT", "x_m")

    # --- venues, floors, page -------------------------------------------------------------
    def test_venue_floors_and_their_geojson(self):
        a = base.pb["admin_pb2"]
        create_surveyed_venue(self, "mall")
        code, venue, _ = self.http("GET", "/v1/venues/mall", token=self.token)
        self.assertEqual(code, 200, venue)
        self.assertEqual((venue["id"], venue["publishedVersion"], venue["floorsVersion"]),
                         ("mall", "1", "1"))
        [floor] = venue["floors"]
        self.assertEqual((floor["name"], floor["ordinal"], floor["extent"]),
                         ("F1", 0, {"widthM": 20, "heightM": 20}))
        self.assertEqual(floor.get("geojson", ""), "")  # listings leave the GeoJSON out
        code, text, headers = self.http("GET", "/v1/venues/mall/floors/F1.geojson",
                                        token=self.token)
        self.assertEqual(code, 200)
        self.assertEqual(headers["content-type"], "application/geo+json")
        self.assertEqual(text, json.loads(base.SQUARE_FLOOR))
        self.assertEqual(headers["x-xins-map-version"], "1")
        code, f, _ = self.http("GET", "/v1/venues/mall/floors/F1?version=1", token=self.token)
        self.assertEqual((code, f["name"], f["wallSegments"]), (200, "F1", 8))
        self.assertError(self.http("GET", "/v1/venues/mall/floors/F9.geojson", token=self.token),
                         404, "NOT_FOUND")
        self.assertError(self.http("GET", "/v1/venues/mall/floors/F1.geojson"), 401,
                         "UNAUTHENTICATED")
        # A draft-only venue: its draft floors are listed, the published GeoJSON is absent.
        self.create_venue("draft")
        self.admin.PutFloor(a.PutFloorRequest(floor=a.Floor(
            venue_id="draft", name="B1", geojson=base.SQUARE_FLOOR)), metadata=self.auth(),
            timeout=10)
        code, venue, _ = self.http("GET", "/v1/venues/draft", token=self.token)
        self.assertEqual((venue["floorsVersion"], [(f["name"], f["ordinal"])
                                                    for f in venue["floors"]]), ("0", [("B1", -1)]))
        self.assertError(self.http("GET", "/v1/venues/draft/floors/B1.geojson", token=self.token),
                         400, "FAILED_PRECONDITION")
        code, text, _ = self.http("GET", "/v1/venues/draft/floors/B1.geojson?version=0",
                                  token=self.token)
        self.assertEqual((code, text), (200, json.loads(base.SQUARE_FLOOR)))

    def test_viewer_page_is_served_self_contained(self):
        code, html, headers = self.http("GET", "/")
        self.assertEqual(code, 200)
        self.assertTrue(headers["content-type"].startswith("text/html"))
        self.assertIn("default-src 'self'", headers["content-security-policy"])
        self.assertIn('<svg id="plan"', html)
        self.assertIn('src="viewer.js"', html)
        self.assertNotRegex(html, r"(src|href)=\"(https?:)?//")
        code, js, headers = self.http("GET", "/viewer.js")
        self.assertEqual(code, 200)
        self.assertTrue(headers["content-type"].startswith("text/javascript"))
        self.assertIn("/v1/sessions", js)
        self.assertEqual(set(re.findall(r"https?://[^\"' ]*", js)), {"http://www.w3.org/2000/svg"})
        code, css, headers = self.http("GET", "/viewer.css")
        self.assertEqual(code, 200)
        self.assertTrue(headers["content-type"].startswith("text/css"))


if __name__ == "__main__":
    base.main()
