#!/usr/bin/env python3
"""Abuse resistance against the real xinsd at its default quotas (server/.../peer_limits.h):
one address floods POST /v1/sessions, another floods Locator.Track starts, each with a new
device id every time; both are refused after their quota (429 / RESOURCE_EXHAUSTED with a
retry delay), far below --max-sessions, while a visitor from another loopback address starts
a session and gets estimates. X-Forwarded-For counts only from a --trusted-proxy. App keys:
created, used (HTTP and gRPC) with their own quotas, refused when unknown, malformed, of
another venue or revoked, required by --require-api-key, and never in the log or /metrics.

    quota_test.py --xinsd build/bin/xinsd --proto-dir proto
"""
import hashlib
import os
import sys
import unittest
import uuid

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import create_surveyed_venue, http_json, metric_total, wifi_scan  # noqa: E402

T0 = 1_700_000_000_000_000
FLOOD = "127.0.0.3"     # the HTTP flood's address
VISITOR = "127.0.0.2"   # an innocent visitor's
PROXY = "127.0.0.4"     # a trusted balancer (--trusted-proxy)
# Default quotas (docs/api.md): 60 session starts a minute, 64 live sessions per address.
STARTS_PER_MIN = 60
LIVE_PER_PEER = 64
# The flood's refusal: its starts (the bucket refills one a second while the flood runs), or,
# on a slow machine (the sanitizer runs), its live sessions.
PER_PEER_FLAGS = ("--session-starts-per-peer-per-min", "--max-sessions-per-peer")


class QuotaTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "quota_test_"

    def start_xinsd(self):
        # Every quota at its default; the only flag says which peer is a balancer.
        return base.Xinsd(self.dir, extra=["--trusted-proxy", PROXY]).start()

    def setUp(self):
        super().setUp()
        create_surveyed_venue(self, "mall")

    def http(self, method, path, body=None, token=None, source=None, headers=None):
        return http_json(self.server.http, method, path, body=body, token=token,
                         source=source, headers=headers)

    def new_session(self, source, headers=None):
        return self.http("POST", "/v1/sessions",
                         {"venueId": "mall", "deviceId": "d-" + uuid.uuid4().hex,
                          "options": {"mode": "TRACK_MODE_WIFI_ONLY"}},
                         source=source, headers=headers)

    def refusals(self, limit):
        return metric_total(self.server.http, "xins_limit_refusals_total", f'limit="{limit}"')

    def flood_http(self, source, headers=None, attempts=200):
        """Starts sessions until one is refused: (how many started, the refusal)."""
        for i in range(attempts):
            code, body, hdrs = self.new_session(source, headers)
            if code != 200:
                return i, (code, body, hdrs)
        self.fail(f"{attempts} sessions from one address, none refused")

    def test_an_http_flood_is_refused_and_a_visitor_is_not(self):
        started, (code, body, headers) = self.flood_http(FLOOD)
        self.assertGreaterEqual(started, STARTS_PER_MIN)
        self.assertLessEqual(started, LIVE_PER_PEER)
        self.assertEqual(code, 429, body)
        self.assertEqual(body["error"]["status"], "RESOURCE_EXHAUSTED")
        message = body["error"]["message"]
        self.assertTrue(any(flag in message for flag in PER_PEER_FLAGS), message)
        self.assertIn(FLOOD, message)
        self.assertGreaterEqual(int(headers["retry-after"]), 1)
        self.assertGreaterEqual(self.refusals("session_starts_per_peer") +
                                self.refusals("sessions_per_peer"), 1)

        # Another address: a session, and estimates from its scans.
        code, visitor, _ = self.new_session(VISITOR)
        self.assertEqual(code, 200, visitor)
        from google.protobuf import json_format
        estimates = 0
        for seq in range(1, 6):
            scan = json_format.MessageToDict(wifi_scan(5 + seq, 10, T0 + seq * 1_000_000))
            code, answer, _ = self.http(
                "POST", f"/v1/sessions/{visitor['sessionId']}/batches",
                {"seq": str(seq), "wifi": [scan]}, token=visitor["resumeToken"], source=VISITOR)
            self.assertEqual(code, 200, answer)
            estimates += len(answer["estimates"])
        self.assertGreater(estimates, 0)

    def test_a_track_flood_is_refused_with_a_pushback(self):
        grpc = self.grpc
        loc = base.pb["locator_pb2"]
        refused = None
        for i in range(200):
            start = loc.TrackRequest(start=loc.TrackStart(
                venue_id="mall", device_id="d-" + uuid.uuid4().hex,
                options=loc.TrackOptions(mode=loc.TRACK_MODE_WIFI_ONLY)))
            call = self.locator.Track(iter([start]), timeout=10)
            try:
                for _ in call:
                    pass
            except grpc.RpcError as e:
                refused = (i, e)
                break
        self.assertIsNotNone(refused, "200 Track starts from one address, none refused")
        started, error = refused
        # Each stream ends its session, so only the starts bucket (refilling one a second)
        # holds the flood.
        self.assertGreaterEqual(started, STARTS_PER_MIN)
        self.assertLess(started, STARTS_PER_MIN + 30)
        self.assertEqual(error.code(), grpc.StatusCode.RESOURCE_EXHAUSTED, error.details())
        self.assertIn("--session-starts-per-peer-per-min", error.details())
        self.assertGreaterEqual(self.refusals("session_starts_per_peer"), 1)
        trailers = dict(error.trailing_metadata() or ())
        self.assertGreater(int(trailers["grpc-retry-pushback-ms"]), 0)
        # HTTP from another address is not held up by the gRPC flood (from 127.0.0.1).
        self.assertEqual(self.new_session(VISITOR)[0], 200)

    def test_forwarded_for_counts_only_from_a_trusted_proxy(self):
        # Untrusted: a new X-Forwarded-For each time does not make a new caller.
        started, (code, body, _) = self.flood_http(
            FLOOD, headers={"x-forwarded-for": "198.51.100.1"})
        self.assertEqual(code, 429, body)
        self.assertIn(FLOOD, body["error"]["message"])
        self.assertNotIn("198.51.100.1", body["error"]["message"])
        # Trusted: its last hop is the caller, so the balancer's clients each get their quota.
        started, (code, body, _) = self.flood_http(
            PROXY, headers={"x-forwarded-for": "203.0.113.9, 198.51.100.7"})
        self.assertGreaterEqual(started, STARTS_PER_MIN)
        self.assertLessEqual(started, LIVE_PER_PEER)
        self.assertEqual(code, 429, body)
        self.assertIn("198.51.100.7", body["error"]["message"])
        code, body, _ = self.new_session(PROXY, headers={"x-forwarded-for": "198.51.100.8"})
        self.assertEqual(code, 200, body)


class AppKeyTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "quota_keys_test_"

    def setUp(self):
        super().setUp()
        create_surveyed_venue(self, "mall")
        create_surveyed_venue(self, "other")

    def http(self, method, path, body=None, token=None, key=None, server=None):
        return http_json((server or self.server).http, method, path, body=body, token=token,
                         headers={"x-api-key": key} if key else None)

    def create_key(self, venue="mall", quota=None):
        code, body, _ = self.http("POST", f"/v1/venues/{venue}/keys",
                                  {"name": "the app", "quota": quota or {}}, token=self.token)
        self.assertEqual(code, 201, body)
        self.assertRegex(body["secret"], r"^xk_[0-9a-f]{16}_[0-9a-f]{32}$")
        return body["key"]["id"], body["secret"]

    def start(self, key=None, venue="mall", server=None):
        return self.http("POST", "/v1/sessions",
                         {"venueId": venue, "deviceId": "d-" + uuid.uuid4().hex,
                          "options": {"mode": "TRACK_MODE_WIFI_ONLY"}}, key=key, server=server)

    def test_create_use_quota_revoke(self):
        key_id, secret = self.create_key(quota={"sessionStartsPerMin": 5})
        for i in range(5):
            code, body, _ = self.start(secret)
            self.assertEqual(code, 200, (i, body))
        # The key's own quota, not the address's 60 a minute.
        code, body, headers = self.start(secret)
        self.assertEqual(code, 429, body)
        self.assertIn(f"key:{key_id}", body["error"]["message"])
        self.assertIn("retry-after", headers)
        # The same address without the key is another caller.
        self.assertEqual(self.start()[0], 200)

        # Over gRPC, in metadata: the key's bucket is empty there too.
        loc = base.pb["locator_pb2"]
        start = loc.TrackRequest(start=loc.TrackStart(venue_id="mall", device_id="grpc-d"))
        with self.assertRaises(self.grpc.RpcError) as refused:
            for _ in self.locator.Track(iter([start]), metadata=(("x-api-key", secret),),
                                        timeout=10):
                pass
        self.assertEqual(refused.exception.code(), self.grpc.StatusCode.RESOURCE_EXHAUSTED)

        # Listed without its secret; revoked, it stops at once.
        code, listed, _ = self.http("GET", "/v1/venues/mall/keys", token=self.token)
        self.assertEqual(code, 200, listed)
        self.assertEqual([k["id"] for k in listed["keys"]], [key_id])
        self.assertNotIn(secret, str(listed))
        self.assertEqual(listed["keys"][0]["quota"]["sessionStartsPerMin"], 5)
        code, revoked, _ = self.http("DELETE", f"/v1/venues/mall/keys/{key_id}", token=self.token)
        self.assertEqual(code, 200, revoked)
        self.assertNotEqual(revoked["revokedUnixMs"], "0")
        code, body, _ = self.start(secret)
        self.assertEqual(code, 401, body)
        self.assertIn("revoked", body["error"]["message"])

    def test_unknown_malformed_and_foreign_keys_are_refused(self):
        _, secret = self.create_key()
        unknown = "xk_" + "0" * 16 + "_" + "1" * 32
        for key, status in ((unknown, 401), ("not-a-key", 401), (secret[:-1] + "x", 401)):
            code, body, headers = self.start(key)
            self.assertEqual(code, status, (key, body))
            self.assertEqual(body["error"]["status"], "UNAUTHENTICATED")
            self.assertNotIn(key[20:] if len(key) > 20 else key, body["error"]["message"])
        code, body, _ = self.start(secret, venue="other")
        self.assertEqual(code, 403, body)
        self.assertEqual(body["error"]["status"], "PERMISSION_DENIED")
        code, body, _ = self.http("POST", "/v1/locate", {"venueId": "other"}, key=secret)
        self.assertEqual(code, 403, body)
        # Admin calls need the admin token, not an app key.
        self.assertEqual(self.http("GET", "/v1/venues/mall/keys", key=secret)[0], 401)

    def test_require_api_key(self):
        _, secret = self.create_key()
        strict = base.Xinsd(self.dir, db=self.server.db, extra=["--require-api-key"])
        self.server.stop()
        strict.start()
        try:
            code, body, _ = self.start(server=strict)
            self.assertEqual(code, 401, body)
            self.assertIn("x-api-key", body["error"]["message"])
            self.assertEqual(self.start(secret, server=strict)[0], 200)  # loaded from the store
        finally:
            strict.stop()

    def test_keys_never_reach_the_log_or_the_metrics(self):
        key_id, secret = self.create_key(quota={"sessionStartsPerMin": 1})
        self.assertEqual(self.start(secret)[0], 200)
        self.assertEqual(self.start(secret)[0], 429)
        self.assertEqual(self.start("xk_" + "0" * 16 + "_" + "1" * 32)[0], 401)
        _, metrics, _ = self.http("GET", "/metrics")
        digest = hashlib.sha256(secret.encode()).hexdigest()
        for text in (metrics, self.server.log()):
            self.assertNotIn(secret, text)
            self.assertNotIn(secret[20:], text)
            self.assertNotIn(digest, text)


if __name__ == "__main__":
    base.main()
