#!/usr/bin/env python3
"""The bad-input matrix (issue 7): every class of bad input the service takes, sent to a live
xinsd, each with the status it must get. After each case three things are checked:
  - the server answers GET /healthz with 200;
  - a concurrent good Track session (a phone lying still at (5, 5) on the square venue, a
    batch every 100 ms) kept getting estimates, and they are within 3 m of (5, 5);
  - the store is intact: the venue's published version, its floors, its version list and a
    Locate fix at (12, 4) are what they were before the case.
At the end the log holds neither the admin token, nor the good session's resume token, nor a
position.
CASES is the table; docs/testing.md ("Bad-input matrix") carries the same rows, and a test checks
that it does.

    bad_input_test.py --xinsd build/bin/xinsd --proto-dir proto
"""
import json
import math
import os
import socket
import sys
import threading
import time
import unittest
import urllib.parse

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from session_lifecycle_test import Stream, batch  # noqa: E402
from xins_fixture import create_surveyed_venue, http_json, wifi_scan  # noqa: E402

MATRIX_DOC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "testing.md")


class GoodSession:
    """A Track session at (5, 5) fed a batch every 100 ms from a thread until stopped."""

    def __init__(self, test):
        l = base.pb["locator_pb2"]
        self.stream = Stream(test, l.TrackRequest(start=l.TrackStart(
            venue_id="mall", device_id="good-phone", device_model="Python grpcio")),
            timeout=600)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._feed, daemon=True)
        self.thread.start()

    def _feed(self):
        seq = 1
        while not self.stop.is_set():
            self.stream.send(batch(seq))
            seq += 1
            time.sleep(0.1)
        self.stream.close()

    def estimates(self):
        with self.stream.got:
            return [r.estimate.estimate for r in self.stream.responses if r.HasField("estimate")]


# --- the cases: (name, expected status, what is sent) -----------------------------------------
# Each function sends one bad input and returns the status it got: a gRPC status code name, or
# "HTTP <code>" (with the JSON error body's status when there is one), or for a Track batch
# the warning reasons the stream answered with ("OK, warning <REASON>").

def grpc_code(call, says_what=True):
    import grpc
    try:
        call()
        return "OK"
    except grpc.RpcError as e:
        assert e.details() or not says_what, "a gRPC error says what"
        return e.code().name


def track(t, *requests, wait_s=5):
    """Runs one Track stream of `requests`; its final status, or the warnings it answered."""
    s = Stream(t, None, timeout=30)
    for r in requests:
        s.send(r)
    s.wait_for(lambda rs: any(r.HasField("warning") for r in rs), timeout=wait_s)
    s.close()
    code = s.join()
    warnings = sorted({base.pb["locator_pb2"].TrackWarning.Reason.Name(r.warning.reason)
                       for r in s.responses if r.HasField("warning")})
    if code == t.grpc.StatusCode.OK and warnings:
        return "OK, warning " + ", ".join(warnings)
    if code != t.grpc.StatusCode.OK:
        assert s.details, "a gRPC error says what"
    return code.name


def start(venue="mall", **kw):
    l = base.pb["locator_pb2"]
    return l.TrackRequest(start=l.TrackStart(venue_id=venue, device_id="bad-phone", **kw))


def http_status(t, method, path, body=None, raw=None, admin=True):
    code, parsed, _ = http_json(t.server.http, method, path, body=body, raw=raw,
                                token=t.token if admin else None)
    if code >= 400:
        assert isinstance(parsed, dict) and parsed["error"]["code"] == code, parsed
        return f"HTTP {code} {parsed['error']['status']}"
    return f"HTTP {code}"


def raw_http(t, data, read_all=True):
    """Sends raw bytes on a fresh connection: 'HTTP <code> <status>' of the answer (its JSON
    error body checked), or 'closed' when none came."""
    u = urllib.parse.urlparse(t.server.http)
    with socket.create_connection((u.hostname, u.port), timeout=40) as sock:
        try:
            sock.sendall(data)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the server answered and closed while we were still sending
        if not read_all:
            sock.shutdown(socket.SHUT_WR)
        reply = b""
        try:
            while True:
                chunk = sock.recv(65536)
                if not chunk:
                    break
                reply += chunk
        except (ConnectionResetError, socket.timeout):
            pass
    if not reply:
        return "closed"
    code = int(reply.split(b" ", 2)[1])
    body = json.loads(reply.partition(b"\r\n\r\n")[2])
    assert body["error"]["code"] == code and body["error"]["message"], body
    return f"HTTP {code} {body['error']['status']}"


def batch_with(**streams):
    l, c = base.pb["locator_pb2"], base.pb["common_pb2"]
    b = l.SensorBatch(seq=1)
    for name, samples in streams.items():
        getattr(b, name).extend(c.Vector3Sample(t_us=t, x=x, y=y, z=z) for t, x, y, z in samples)
    return l.TrackRequest(batch=b)


T = 1_700_000_000_000_000
NAN = float("nan")


def case_grpc_malformed_bytes(t):
    # gRPC C++ (1.51) answers a request it cannot parse itself, before any xins code runs, with
    # UNIMPLEMENTED and no message (grpc/grpc#30454); xins cannot add one.
    call = t.channel.unary_unary("/xins.v1.Locator/Locate")  # raw bytes in and out
    return grpc_code(lambda: call(b"\xff\xff\xff\xff\x0f", timeout=10), says_what=False)


def case_grpc_oversized_message(t):
    l = base.pb["locator_pb2"]
    return grpc_code(lambda: t.locator.Locate(l.LocateRequest(venue_id="m" * (5 << 20)),
                                              timeout=10))


def case_locate_unknown_venue(t):
    l = base.pb["locator_pb2"]
    return grpc_code(lambda: t.locator.Locate(
        l.LocateRequest(venue_id="no-such-venue", wifi=wifi_scan(5, 5, T)), timeout=10))


def case_locate_empty_scan(t):
    l = base.pb["locator_pb2"]
    return grpc_code(lambda: t.locator.Locate(l.LocateRequest(venue_id="mall"), timeout=10))


def case_track_batch_first(t):
    return track(t, batch(1))


def case_track_unknown_venue(t):
    return track(t, start("no-such-venue"))


def case_track_unpublished_venue(t):
    return track(t, start("draft"))


def case_track_two_starts(t):
    return track(t, start(), start())


def case_track_nan_samples(t):
    return track(t, start(), batch_with(accelerometer=[(T, NAN, 0, 9.81), (T + 20_000, 0, 0, 9.81)]))


def case_track_out_of_order(t):
    # Within a batch samples are merged in time order; a later batch going back is dropped.
    later = batch_with(accelerometer=[(T + 20_000, 0, 0, 9.81)])
    later.batch.seq = 2
    return track(t, start(), batch_with(accelerometer=[(T + 40_000, 0, 0, 9.81)]), later)


def case_track_huge_batch(t):
    return track(t, start(), batch_with(accelerometer=[(T + i * 1000, 0, 0, 9.81)
                                                       for i in range(5000)]))


def case_admin_no_token(t):
    a = base.pb["admin_pb2"]
    return grpc_code(lambda: t.admin.ListVenues(a.ListVenuesRequest(), timeout=10))


def case_admin_wrong_token(t):
    a = base.pb["admin_pb2"]
    return grpc_code(lambda: t.admin.ListVenues(
        a.ListVenuesRequest(), metadata=(("authorization", "Bearer " + "x" * 32),), timeout=10))


def case_put_broken_geojson(t):
    a = base.pb["admin_pb2"]
    f = a.Floor(venue_id="mall", name="F1", geojson='{"type":"FeatureCollection","features":[',
                extent=a.FloorExtent(width_m=20, height_m=20))
    return grpc_code(lambda: t.admin.PutFloor(a.PutFloorRequest(floor=f), metadata=t.auth(),
                                              timeout=10))


def case_upload_nan_fingerprint(t):
    a = base.pb["admin_pb2"]
    good = a.Fingerprint(floor="F1", x_m=3, y_m=3, wifi=wifi_scan(3, 3, T))
    bad = a.Fingerprint(floor="F1", x_m=NAN, y_m=3, wifi=wifi_scan(3, 3, T))
    reqs = [a.UploadSurveyRequest(header=a.SurveyHeader(venue_id="mall", source="bad")),
            a.UploadSurveyRequest(chunk=a.FingerprintChunk(fingerprints=[good, bad]))]
    return grpc_code(lambda: t.admin.UploadSurvey(iter(reqs), metadata=t.auth(), timeout=10))


def case_upload_without_header(t):
    a = base.pb["admin_pb2"]
    reqs = [a.UploadSurveyRequest(chunk=a.FingerprintChunk())]
    return grpc_code(lambda: t.admin.UploadSurvey(iter(reqs), metadata=t.auth(), timeout=10))


def case_delete_pinned_venue(t):
    a = base.pb["admin_pb2"]
    return grpc_code(lambda: t.admin.DeleteVenue(a.DeleteVenueRequest(venue_id="mall"),
                                                 metadata=t.auth(), timeout=10))


def case_publish_without_floors(t):
    a = base.pb["admin_pb2"]
    return grpc_code(lambda: t.admin.Publish(a.PublishRequest(venue_id="draft"),
                                             metadata=t.auth(), timeout=10))


def case_http_malformed_json(t):
    return http_status(t, "POST", "/v1/sessions", raw='{"venueId": "mall",', admin=False)


def case_http_unknown_field(t):
    return http_status(t, "POST", "/v1/sessions", body={"venueId": "mall", "noSuchField": 1},
                       admin=False)


def case_http_invalid_utf8(t):
    return http_status(t, "POST", "/v1/venues/mall/survey",
                       raw=b'{"floor":"F1","xM":1,"yM":1,"\xff\xfe":1}\n')


def case_http_bad_survey_line(t):
    line = '{"floor":"F1","xM":3,"yM":3,"wifi":{"tUs":"1","aps":[{"bssid":"02:00:00:00:00:01","rssiDbm":-50}]}}'
    return http_status(t, "POST", "/v1/venues/mall/survey", raw=line + "\n{not json}\n")


def case_http_broken_geojson(t):
    return http_status(t, "PUT", "/v1/venues/mall/floors/F1.geojson?width_m=20&height_m=20",
                       raw='{"type":"Feature"}')


def case_http_unknown_venue(t):
    return http_status(t, "GET", "/v1/venues/no-such-venue")


def case_http_unknown_route(t):
    return http_status(t, "GET", "/v1/no-such-thing")


def case_http_wrong_method(t):
    return http_status(t, "DELETE", "/healthz")


def case_http_no_token(t):
    return http_status(t, "GET", "/v1/venues", admin=False)


def case_http_not_http(t):
    return raw_http(t, b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03 hello\r\n\r\n")


def case_http_huge_header(t):
    return raw_http(t, b"GET /healthz HTTP/1.1\r\nX-Big: " + b"a" * (20 << 10) + b"\r\n\r\n")


def case_http_huge_body(t):
    body = b"x" * (9 << 20)
    return raw_http(t, b"POST /v1/locate HTTP/1.1\r\nContent-Length: %d\r\n\r\n" % len(body)
                    + body)


def case_http_truncated_body(t):
    return raw_http(t, b"POST /v1/locate HTTP/1.1\r\nContent-Length: 100\r\n\r\n{\"venueId\"",
                    read_all=False)


CASES = [
    # gRPC
    ("gRPC: bytes that are not a protobuf message (gRPC's own answer, no message)",
     "UNIMPLEMENTED", case_grpc_malformed_bytes),
    ("gRPC: a message over the 4 MiB receive limit", "RESOURCE_EXHAUSTED",
     case_grpc_oversized_message),
    ("Locate: unknown venue", "NOT_FOUND", case_locate_unknown_venue),
    ("Locate: no scan", "INVALID_ARGUMENT", case_locate_empty_scan),
    ("Track: a batch before the start", "FAILED_PRECONDITION", case_track_batch_first),
    ("Track: unknown venue", "NOT_FOUND", case_track_unknown_venue),
    ("Track: venue without a published version", "FAILED_PRECONDITION",
     case_track_unpublished_venue),
    ("Track: a second start", "FAILED_PRECONDITION", case_track_two_starts),
    ("Track: NaN samples", "OK, warning REASON_NOT_FINITE", case_track_nan_samples),
    ("Track: a batch going back in time", "OK, warning REASON_OUT_OF_ORDER",
     case_track_out_of_order),
    ("Track: 5000 samples in one batch (limit 2000)", "RESOURCE_EXHAUSTED", case_track_huge_batch),
    ("Admin: no token", "UNAUTHENTICATED", case_admin_no_token),
    ("Admin: wrong token", "UNAUTHENTICATED", case_admin_wrong_token),
    ("PutFloor: broken GeoJSON", "INVALID_ARGUMENT", case_put_broken_geojson),
    ("UploadSurvey: a NaN position among good fingerprints", "INVALID_ARGUMENT",
     case_upload_nan_fingerprint),
    ("UploadSurvey: no header", "INVALID_ARGUMENT", case_upload_without_header),
    ("DeleteVenue: a venue live sessions pin, without force", "FAILED_PRECONDITION",
     case_delete_pinned_venue),
    ("Publish: a venue without floors", "FAILED_PRECONDITION", case_publish_without_floors),
    # HTTP
    ("HTTP: malformed JSON body", "HTTP 400 INVALID_ARGUMENT", case_http_malformed_json),
    ("HTTP: unknown field in a body", "HTTP 400 INVALID_ARGUMENT", case_http_unknown_field),
    ("HTTP: invalid UTF-8 in a survey line", "HTTP 400 INVALID_ARGUMENT", case_http_invalid_utf8),
    ("HTTP: survey JSON lines with one bad line", "HTTP 400 INVALID_ARGUMENT",
     case_http_bad_survey_line),
    ("HTTP: broken GeoJSON floor", "HTTP 400 INVALID_ARGUMENT", case_http_broken_geojson),
    ("HTTP: unknown venue", "HTTP 404 NOT_FOUND", case_http_unknown_venue),
    ("HTTP: unknown route", "HTTP 404 NOT_FOUND", case_http_unknown_route),
    ("HTTP: method not allowed", "HTTP 405 UNIMPLEMENTED", case_http_wrong_method),
    ("HTTP: admin route without a token", "HTTP 401 UNAUTHENTICATED", case_http_no_token),
    ("HTTP: bytes that are not HTTP (a TLS hello)", "HTTP 400 INVALID_ARGUMENT", case_http_not_http),
    ("HTTP: a 20 KiB header (limit 16 KiB)", "HTTP 413 RESOURCE_EXHAUSTED", case_http_huge_header),
    ("HTTP: a 9 MiB body (limit 8 MiB)", "HTTP 413 RESOURCE_EXHAUSTED", case_http_huge_body),
    ("HTTP: a body cut short, then the client closes", "HTTP 400 INVALID_ARGUMENT", case_http_truncated_body),
]


def matrix_rows():
    return ["| %s | %s |" % (name, expected) for name, expected, _ in CASES]


class BadInputMatrixTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "bad_input_test_"

    def setUp(self):
        super().setUp()
        create_surveyed_venue(self, "mall")
        self.create_venue("draft")  # no floor, never published

    def store_state(self):
        a, l = base.pb["admin_pb2"], base.pb["locator_pb2"]
        venue = self.admin.GetVenue(a.GetVenueRequest(venue_id="mall"), metadata=self.auth(),
                                    timeout=10)
        floors = self.admin.ListFloors(a.ListFloorsRequest(venue_id="mall"), metadata=self.auth(),
                                       timeout=10)
        versions = self.admin.ListVersions(a.ListVersionsRequest(venue_id="mall"),
                                           metadata=self.auth(), timeout=10)
        fix = self.locator.Locate(l.LocateRequest(venue_id="mall", wifi=wifi_scan(12, 4, T)),
                                  timeout=10).estimate
        return (venue.published_version, [(f.name, f.geojson) for f in floors.floors],
                [v.version for v in versions.versions],
                (fix.floor, round(fix.x_m, 6), round(fix.y_m, 6)))

    def test_every_bad_input_gets_its_status_and_harms_nothing(self):
        before = self.store_state()
        self.assertLess(math.hypot(before[3][1] - 12, before[3][2] - 4), 3.0, before)
        good = GoodSession(self)
        self.assertTrue(good.stream.wait_for(lambda rs: len(good.estimates()) >= 3),
                        (good.stream.code, good.stream.details))
        for name, expected, send in CASES:
            with self.subTest(name):
                n = len(good.estimates())
                self.assertEqual(send(self), expected)
                self.assertEqual(base.curl(self.server.http + "/healthz")[0], 200)
                self.assertTrue(good.stream.wait_for(lambda rs: len(good.estimates()) >= n + 2,
                                                     timeout=20),
                                f"the good session stalled: {good.stream.code} "
                                f"{good.stream.details}")
                last = good.estimates()[-1]
                self.assertLess(math.hypot(last.x_m - 5, last.y_m - 5), 3.0, last)
                self.assertEqual(self.store_state(), before)
        good.stop.set()
        self.assertEqual(good.stream.join(), self.grpc.StatusCode.OK, good.stream.details)
        # Nothing secret or personal reached the log at the default level: no admin token, no
        # resume token, no position.
        log = self.server.log()
        self.assertNotIn(self.token, log)
        self.assertNotIn(good.stream.started().resume_token, log)
        for key in ('"x_m"', '"xM"', '"y_m"', '"yM"', '"estimate"'):
            self.assertNotIn(key, log)

    def test_the_docs_list_every_case(self):
        with open(MATRIX_DOC) as f:
            doc = f.read()
        missing = [row for row in matrix_rows() if row not in doc]
        self.assertEqual(missing, [], "docs/testing.md's bad-input matrix is out of date")


if __name__ == "__main__":
    if "--print-table" in sys.argv:
        print("| Input | Status |\n|---|---|")
        print("\n".join(matrix_rows()))
        sys.exit(0)
    base.main()
