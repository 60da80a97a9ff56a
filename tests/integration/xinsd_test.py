#!/usr/bin/env python3
"""Integration test: the real xinsd binary on port 0, driven by third-party clients.

gRPC goes through Debian's python3-grpcio with stubs generated from proto/ at test time by
python3-grpc-tools; HTTP goes through curl. Run by ctest (tests/integration/CMakeLists.txt):

    xinsd_test.py --xinsd build/bin/xinsd --proto-dir proto
"""
import argparse
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

ARGS = None
# A 20 m x 20 m floor (lon/lat square mapped onto the extent) with a 4 m x 4 m shop inside.
SQUARE_FLOOR = json.dumps({"type": "FeatureCollection", "features": [
    {"type": "Feature", "properties": {"type": "floor"}, "geometry": {"type": "Polygon",
     "coordinates": [[[0, 0], [0.0002, 0], [0.0002, 0.0002], [0, 0.0002], [0, 0]]]}},
    {"type": "Feature", "properties": {"type": "shop"}, "geometry": {"type": "Polygon",
     "coordinates": [[[0.00008, 0.00008], [0.00012, 0.00008], [0.00012, 0.00012],
                      [0.00008, 0.00012], [0.00008, 0.00008]]]}}]})
pb = {}  # generated modules, filled in by generate_stubs()


def generate_stubs(proto_dir, out_dir):
    """Generates the xins.v1 stubs into out_dir and fills in pb (clients/python/xins_stubs.py,
    shared with the Python example)."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                                    "clients", "python"))
    import xins_stubs
    pb.update(xins_stubs.load(xins_stubs.generate(proto_dir, out_dir)))


class Xinsd:
    """One xinsd process on free ports, with its stderr (JSON lines) collected."""

    def __init__(self, workdir, db=None, token_file=None, extra=()):
        self.workdir = workdir
        self.db = db or os.path.join(workdir, "var", "xins.db")
        self.token_file = token_file or os.path.join(workdir, "token")
        self.extra = list(extra)
        self.proc = None
        self.lines = []
        self._events = queue.Queue()

    def start(self, expect_ready=True):
        cmd = [ARGS.xinsd, "--db", self.db, "--admin-token-file", self.token_file,
               "--grpc-listen", "127.0.0.1:0", "--http-listen", "127.0.0.1:0",
               "--shutdown-grace-s", "3"] + self.extra
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True)
        threading.Thread(target=self._drain, daemon=True).start()
        if not expect_ready:
            return self
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                line = self._events.get(timeout=0.5)
            except queue.Empty:
                if self.proc.poll() is not None:
                    raise AssertionError(f"xinsd exited early: {''.join(self.lines)}")
                continue
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if event.get("msg") == "listening":
                self.grpc = event["grpc"]
                self.http = "http://" + event["http"]
                return self
        raise AssertionError("xinsd did not report listening within 30 s")

    def _drain(self):
        for line in self.proc.stderr:
            self.lines.append(line)
            self._events.put(line)

    def stop(self, sig=signal.SIGTERM, timeout=20):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(sig)
            self.proc.wait(timeout=timeout)
        return self.proc.returncode

    def log(self):
        return "".join(self.lines)


def parse_json_line(line):
    """A log line as a dict ({} when it is not JSON)."""
    try:
        event = json.loads(line)
    except ValueError:
        return {}
    return event if isinstance(event, dict) else {}


def curl(url, token=None, method="GET"):
    """Returns (status, body) using the curl binary."""
    cmd = ["curl", "-sS", "-X", method, "-o", "-", "-w", "\n%{http_code}", url]
    if token:
        cmd[1:1] = ["-H", f"authorization: Bearer {token}"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=30, check=True).stdout
    body, _, code = out.rpartition("\n")
    return int(code), body


class XinsdFixture:
    """A real xinsd on free ports with its own token and store, and gRPC stubs to it; mixed
    into each suite's unittest.TestCase (http_api_test.py and viewer_browser_test.py too)."""
    dir_prefix = "xinsd_test_"

    def setUp(self):
        import grpc
        self.grpc = grpc
        self.dir = tempfile.mkdtemp(prefix=self.dir_prefix)
        self.token = "itest-" + os.urandom(16).hex()
        with open(os.path.join(self.dir, "token"), "w") as f:
            f.write(self.token + "\n")
        self.server = self.start_xinsd()
        self.connect()

    def start_xinsd(self):
        """The suite's xinsd; a suite overrides this to pass flags."""
        return Xinsd(self.dir).start()

    def connect(self):
        self.channel = self.grpc.insecure_channel(self.server.grpc)
        self.admin = pb["admin_pb2_grpc"].MapAdminStub(self.channel)
        self.locator = pb["locator_pb2_grpc"].LocatorStub(self.channel)

    def tearDown(self):
        self.channel.close()
        self.server.stop(signal.SIGKILL)
        shutil.rmtree(self.dir, ignore_errors=True)

    def auth(self):
        return (("authorization", f"Bearer {self.token}"),)

    def create_venue(self, vid, publish=False):
        a = pb["admin_pb2"]
        v = self.admin.CreateVenue(a.CreateVenueRequest(venue=a.Venue(id=vid, name=vid.title())),
                                   metadata=self.auth(), timeout=10)
        if publish:
            f = a.Floor(venue_id=vid, name="F1", geojson=SQUARE_FLOOR,
                        extent=a.FloorExtent(width_m=20, height_m=20))
            self.admin.PutFloor(a.PutFloorRequest(floor=f), metadata=self.auth(), timeout=10)
            self.admin.Publish(a.PublishRequest(venue_id=vid, note="test"), metadata=self.auth(),
                               timeout=10)
        return v

    def start_msg(self, venue):
        l = pb["locator_pb2"]
        return l.TrackRequest(start=l.TrackStart(venue_id=venue, device_id="py-device",
                                                 device_model="Python grpcio"))


class XinsdTest(XinsdFixture, unittest.TestCase):
    # --- HTTP ---------------------------------------------------------------------------
    def test_healthz_and_metrics_over_http(self):
        code, body = curl(self.server.http + "/healthz")
        self.assertEqual(code, 200)
        self.assertEqual(json.loads(body)["status"], "ok")
        with self.assertRaises(self.grpc.RpcError):
            self.admin.ListVenues(pb["admin_pb2"].ListVenuesRequest(), timeout=10)
        code, text = curl(self.server.http + "/metrics")
        self.assertEqual(code, 200)
        self.assertIn('xins_build_info{version="', text)
        self.assertIn("# TYPE xins_sessions gauge", text)
        self.assertIn('xins_rpcs_total{method="xins.v1.MapAdmin/ListVenues",code="UNAUTHENTICATED"} 1',
                      text)
        self.assertIn('xins_auth_failures_total{method="ListVenues"} 1', text)

    def test_http_venue_json_needs_the_token(self):
        self.create_venue("http-mall")
        code, body = curl(self.server.http + "/v1/venues")
        self.assertEqual(code, 401)
        self.assertEqual(json.loads(body)["error"]["status"], "UNAUTHENTICATED")
        code, body = curl(self.server.http + "/v1/venues", token=self.token)
        self.assertEqual(code, 200)
        self.assertEqual([v["id"] for v in json.loads(body)["venues"]], ["http-mall"])
        code, body = curl(self.server.http + "/v1/venues/http-mall", token=self.token)
        self.assertEqual(code, 200)
        self.assertEqual(json.loads(body)["name"], "Http-Mall")
        code, body = curl(self.server.http + "/v1/venues/nowhere", token=self.token)
        self.assertEqual(code, 404)
        self.assertIn("nowhere", json.loads(body)["error"]["message"])
        code, body = curl(self.server.http + "/no/such/route")
        self.assertEqual(code, 404)
        self.assertIn("error", json.loads(body))

    def test_malformed_http_gets_a_json_400_and_the_server_lives_on(self):
        import socket
        host, port = self.server.http[len("http://"):].rsplit(":", 1)
        with socket.create_connection((host, int(port)), timeout=10) as s:
            s.sendall(b"THIS IS NOT HTTP\r\n\r\n")
            reply = s.recv(4096).decode(errors="replace")
        self.assertTrue(reply.startswith("HTTP/1.1 400"), reply)
        self.assertIn('"INVALID_ARGUMENT"', reply)
        self.assertEqual(curl(self.server.http + "/healthz")[0], 200)

    # --- gRPC admin ----------------------------------------------------------------------
    def test_list_venues_with_and_without_the_token(self):
        a = pb["admin_pb2"]
        for md in (None, (("authorization", "Bearer wrong-token-000000000000"),),
                   (("authorization", self.token),)):
            with self.assertRaises(self.grpc.RpcError) as err:
                self.admin.ListVenues(a.ListVenuesRequest(), metadata=md, timeout=10)
            self.assertEqual(err.exception.code(), self.grpc.StatusCode.UNAUTHENTICATED)
            self.assertTrue(err.exception.details())
        self.create_venue("mall-a")
        self.create_venue("mall-b")
        resp = self.admin.ListVenues(a.ListVenuesRequest(page_size=1), metadata=self.auth(),
                                     timeout=10)
        self.assertEqual([v.id for v in resp.venues], ["mall-a"])
        resp = self.admin.ListVenues(a.ListVenuesRequest(page_token=resp.next_page_token),
                                     metadata=self.auth(), timeout=10)
        self.assertEqual([v.id for v in resp.venues], ["mall-b"])
        self.assertEqual(resp.next_page_token, "")

    def test_bad_venue_ids_are_invalid_argument(self):
        for bad in ("", "UPPER", "has/slash", "..", "x" * 200):
            with self.assertRaises(self.grpc.RpcError) as err:
                self.create_venue(bad)
            self.assertEqual(err.exception.code(), self.grpc.StatusCode.INVALID_ARGUMENT, bad)

    def test_broken_geojson_is_invalid_argument_and_the_last_version_keeps_serving(self):
        a = pb["admin_pb2"]
        self.create_venue("mall", publish=True)
        for broken in ("{", "[]", json.dumps({"type": "FeatureCollection", "features": [
                {"type": "Feature", "geometry": {"type": "Polygon",
                                                 "coordinates": [[[0, 0], [1, 1]]]}}]})):
            f = a.Floor(venue_id="mall", name="F1", geojson=broken)
            with self.assertRaises(self.grpc.RpcError) as err:
                self.admin.PutFloor(a.PutFloorRequest(floor=f), metadata=self.auth(), timeout=10)
            self.assertEqual(err.exception.code(), self.grpc.StatusCode.INVALID_ARGUMENT)
            self.assertTrue(err.exception.details())
        v = self.admin.GetVenue(a.GetVenueRequest(venue_id="mall"), metadata=self.auth(),
                                timeout=10)
        self.assertEqual(v.published_version, 1)
        floor = self.admin.GetFloor(a.GetFloorRequest(venue_id="mall", floor="F1", version=1),
                                    metadata=self.auth(), timeout=10)
        self.assertEqual(floor.wall_segments, 8)
        responses, code, _ = self.track([self.start_msg("mall")])
        self.assertEqual(code, self.grpc.StatusCode.OK)
        self.assertTrue(responses[0].HasField("started"))

    def test_reflection_lists_the_services(self):
        # grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo with
        # ServerReflectionRequest{list_services: "*"} (field 7), sent as raw wire bytes.
        call = self.channel.stream_stream(
            "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo",
            request_serializer=lambda b: b, response_deserializer=lambda b: b)
        replies = list(call(iter([b"\x3a\x01*"]), timeout=10))
        self.assertEqual(len(replies), 1)
        self.assertIn(b"xins.v1.Locator", replies[0])
        self.assertIn(b"xins.v1.MapAdmin", replies[0])

    # --- gRPC Track --------------------------------------------------------------------
    def track(self, requests):
        """Sends requests, returns (responses, code, details)."""
        responses = []
        try:
            for r in self.locator.Track(iter(requests), timeout=15):
                responses.append(r)
            return responses, self.grpc.StatusCode.OK, ""
        except self.grpc.RpcError as e:
            return responses, e.code(), e.details()

    def test_a_client_pinging_too_often_is_sent_away(self):
        # xinsd allows a client ping every 10 s (server/include/xins/server/options.h); one
        # pinging every second gets GOAWAY (too_many_pings) and its open stream ends.
        opts = [("grpc.keepalive_time_ms", 1000), ("grpc.keepalive_permit_without_calls", 1),
                ("grpc.http2.max_pings_without_data", 0),
                ("grpc.http2.min_time_between_pings_ms", 1000)]
        channel = self.grpc.insecure_channel(self.server.grpc, options=opts)
        requests = queue.Queue()
        call = pb["locator_pb2_grpc"].LocatorStub(channel).Track(iter(requests.get, None),
                                                                 timeout=30)
        with self.assertRaises(self.grpc.RpcError) as e:
            for _ in call:
                pass
        self.assertEqual(e.exception.code(), self.grpc.StatusCode.UNAVAILABLE)
        self.assertIn("pings", e.exception.details())
        channel.close()
        self.assertEqual(curl(self.server.http + "/healthz")[0], 200)

    def test_track_errors_are_statuses_with_messages(self):
        l = pb["locator_pb2"]
        self.create_venue("draft")
        cases = [
            ("batch before start", [l.TrackRequest(batch=l.SensorBatch(seq=1))],
             self.grpc.StatusCode.FAILED_PRECONDITION),
            ("unknown venue", [self.start_msg("nowhere")], self.grpc.StatusCode.NOT_FOUND),
            ("unpublished venue", [self.start_msg("draft")],
             self.grpc.StatusCode.FAILED_PRECONDITION),
        ]
        for name, reqs, want in cases:
            _, code, details = self.track(reqs)
            self.assertEqual(code, want, name)
            self.assertTrue(details, name)

    def test_track_without_a_survey_never_fakes_estimates(self):
        l = pb["locator_pb2"]
        self.create_venue("mall", publish=True)  # a floor, but no survey to localise with
        c = pb["common_pb2"]
        batch = l.SensorBatch(seq=1, accelerometer=[
            c.Vector3Sample(t_us=i * 20000, z=9.81) for i in range(10)])
        responses, code, details = self.track([self.start_msg("mall"),
                                               l.TrackRequest(batch=batch)])
        self.assertEqual(code, self.grpc.StatusCode.OK, details)
        self.assertTrue(responses and responses[0].HasField("started"))
        self.assertEqual(responses[0].started.map_version, 1)
        self.assertFalse(any(r.HasField("estimate") for r in responses))

    def test_oversized_batch_is_resource_exhausted(self):
        l = pb["locator_pb2"]
        c = pb["common_pb2"]
        self.create_venue("mall", publish=True)
        big = l.SensorBatch(seq=1, gyroscope=[c.Vector3Sample(t_us=i) for i in range(5000)])
        _, code, details = self.track([self.start_msg("mall"), l.TrackRequest(batch=big)])
        self.assertEqual(code, self.grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("gyroscope", details)

    # --- lifecycle ---------------------------------------------------------------------
    def test_sigterm_ends_streams_exits_zero_and_venues_survive_restart(self):
        self.create_venue("persist", publish=True)
        requests = queue.Queue()
        requests.put(self.start_msg("persist"))
        stream = self.locator.Track(iter(requests.get, None), timeout=30)
        self.assertTrue(next(stream).HasField("started"))
        code, text = curl(self.server.http + "/metrics")
        self.assertIn("xins_sessions 1", text)

        self.assertEqual(self.server.stop(signal.SIGTERM), 0, self.server.log())
        with self.assertRaises(self.grpc.RpcError) as err:
            next(stream)
        self.assertEqual(err.exception.code(), self.grpc.StatusCode.UNAVAILABLE)
        requests.put(None)
        self.assertNotIn(self.token, self.server.log())

        self.channel.close()
        self.server = Xinsd(self.dir).start()
        self.connect()
        resp = self.admin.ListVenues(pb["admin_pb2"].ListVenuesRequest(), metadata=self.auth(),
                                     timeout=10)
        self.assertEqual([(v.id, v.published_version) for v in resp.venues], [("persist", 1)])

    def test_published_venues_are_loaded_at_start_not_by_their_first_session(self):
        self.create_venue("warm", publish=True)
        self.create_venue("draft-only")
        self.assertEqual(self.server.stop(signal.SIGTERM), 0, self.server.log())
        self.channel.close()
        self.server = Xinsd(self.dir).start()
        self.connect()
        loaded, deadline = [], time.time() + 20
        while not loaded and time.time() < deadline:
            loaded = [e for e in map(parse_json_line, self.server.lines[:])
                      if e.get("msg") == "venue loaded"]
            time.sleep(0.05)
        self.assertEqual([(e["venue"], e["version"]) for e in loaded], [("warm", "1")],
                         self.server.log())
        self.assertGreaterEqual(int(loaded[0]["ms"]), 0)
        # A session then starts on the loaded snapshot.
        stream = self.locator.Track(iter([self.start_msg("warm")]), timeout=10)
        self.assertTrue(next(stream).HasField("started"))

    def test_sighup_rereads_the_token(self):
        a = pb["admin_pb2"]
        new_token = "rotated-" + os.urandom(16).hex()
        with open(self.server.token_file, "w") as f:
            f.write(new_token)
        self.server.proc.send_signal(signal.SIGHUP)
        deadline = time.time() + 10
        while "admin token reload" not in self.server.log() and time.time() < deadline:
            time.sleep(0.05)
        with self.assertRaises(self.grpc.RpcError) as err:
            self.admin.ListVenues(a.ListVenuesRequest(), metadata=self.auth(), timeout=10)
        self.assertEqual(err.exception.code(), self.grpc.StatusCode.UNAUTHENTICATED)
        self.admin.ListVenues(a.ListVenuesRequest(),
                              metadata=(("authorization", f"Bearer {new_token}"),), timeout=10)


class XinsdStartupTest(unittest.TestCase):
    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="xinsd_startup_")

    def tearDown(self):
        shutil.rmtree(self.dir, ignore_errors=True)

    def run_xinsd(self, **kw):
        s = Xinsd(self.dir, **kw).start(expect_ready=False)
        s.proc.wait(timeout=30)
        time.sleep(0.1)
        return s.proc.returncode, s.log()

    def test_missing_token_file_is_a_clear_error(self):
        code, log = self.run_xinsd(token_file=os.path.join(self.dir, "absent-token"))
        self.assertNotEqual(code, 0)
        self.assertIn("absent-token", log)

    def test_corrupt_database_is_refused(self):
        with open(os.path.join(self.dir, "token"), "w") as f:
            f.write("startup-token-0123456789")
        db = os.path.join(self.dir, "garbage.db")
        with open(db, "wb") as f:
            f.write(os.urandom(8192))
        code, log = self.run_xinsd(db=db)
        self.assertNotEqual(code, 0)
        self.assertIn("garbage.db", log)

    def test_bad_flag_exits_2_with_usage(self):
        s = Xinsd(self.dir, extra=["--no-such-flag"]).start(expect_ready=False)
        s.proc.wait(timeout=30)
        time.sleep(0.1)
        self.assertEqual(s.proc.returncode, 2)
        self.assertIn("--no-such-flag", s.log())
        self.assertIn("Run 'xinsd --help' for the usage.", s.log())


def main(extra_flags=(), exit=True):
    """Runs the unittest suites of the __main__ script (this one, or a suite importing it) with
    the stubs generated into a temporary directory. extra_flags: more required flags of that
    suite (e.g. "--bin-dir"), read from ARGS. Exits with the result unless exit=False, then
    returns the unittest program."""
    global ARGS
    parser = argparse.ArgumentParser()
    for flag in ("--xinsd", "--proto-dir") + tuple(extra_flags):
        parser.add_argument(flag, required=True)
    ARGS, rest = parser.parse_known_args()
    out = tempfile.mkdtemp(prefix="xins_stubs_")
    try:
        generate_stubs(ARGS.proto_dir, out)
        program = unittest.main(argv=[sys.argv[0]] + rest, verbosity=2, exit=False)
    finally:
        shutil.rmtree(out, ignore_errors=True)
    if exit:
        sys.exit(0 if program.result.wasSuccessful() else 1)
    return program


if __name__ == "__main__":
    main()
