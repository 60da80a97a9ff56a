#!/usr/bin/env python3
"""The balancer's per-address limits (scripts/balancer-config.sh: Debian's HAProxy 2.6 in front
of a real xinsd): a flood of session starts from one address stops at the balancer, before it
reaches xinsd, while another address goes on; gRPC and HTTP pass through; xinsd, trusting the
balancer (--trusted-proxy 127.0.0.1), keys its own quotas on the client address the balancer
forwards (X-Forwarded-For), not on the balancer's.

    balancer_test.py --xinsd build/bin/xinsd --proto-dir proto --scripts-dir scripts
"""
import os
import shutil
import socket
import subprocess
import sys
import time
import unittest
import uuid

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import create_surveyed_venue, http_json, metric_total  # noqa: E402

BALANCER_STARTS_PER_MIN = 20  # below xinsd's 60: the balancer refuses first
FLOOD, VISITOR = "127.0.0.3", "127.0.0.2"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class BalancerTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "balancer_test_"

    def start_xinsd(self):
        # The balancer connects from 127.0.0.1; a low Locate quota shows whose it is.
        return base.Xinsd(self.dir, extra=["--trusted-proxy", "127.0.0.1",
                                           "--requests-per-peer-per-s", "2"]).start()

    def setUp(self):
        super().setUp()
        haproxy = shutil.which("haproxy") or "/usr/sbin/haproxy"
        self.assertTrue(os.path.exists(haproxy),
                        "no haproxy: run scripts/install-deps.sh (Debian's haproxy)")
        create_surveyed_venue(self, "mall")
        grpc_port, http_port = free_port(), free_port()
        replica = f"{self.server.grpc},{self.server.http[len('http://'):]}"
        config = subprocess.run(
            [os.path.join(base.ARGS.scripts_dir, "balancer-config.sh"),
             f"127.0.0.1:{grpc_port}", f"127.0.0.1:{http_port}", replica],
            capture_output=True, text=True, check=True,
            env={**os.environ, "XINS_LB_STARTS_PER_MIN": str(BALANCER_STARTS_PER_MIN)}).stdout
        path = os.path.join(self.dir, "haproxy.cfg")
        with open(path, "w") as f:
            f.write(config)
        self.haproxy_log = open(os.path.join(self.dir, "haproxy.log"), "w")
        self.haproxy = subprocess.Popen([haproxy, "-db", "-f", path], stdout=self.haproxy_log,
                                        stderr=subprocess.STDOUT)
        self.lb_grpc, self.lb_http = f"127.0.0.1:{grpc_port}", f"http://127.0.0.1:{http_port}"
        # Ready once it answers /healthz through to xinsd (its health check is up too).
        deadline = time.time() + 20
        while True:
            try:
                if http_json(self.lb_http, "GET", "/healthz")[0] == 200:
                    break
            except OSError:
                pass
            self.assertLess(time.time(), deadline, "the balancer did not come up")
            time.sleep(0.1)

    def tearDown(self):
        self.haproxy.terminate()
        self.haproxy.wait(timeout=10)
        self.haproxy_log.close()
        super().tearDown()

    def via_balancer(self, method, path, body=None, source=None):
        return http_json(self.lb_http, method, path, body=body, source=source)

    def start(self, source):
        return self.via_balancer("POST", "/v1/sessions",
                                 {"venueId": "mall", "deviceId": "d-" + uuid.uuid4().hex,
                                  "options": {"mode": "TRACK_MODE_WIFI_ONLY"}}, source=source)

    def metric(self, name, labels=""):
        return metric_total(self.server.http, name, labels)

    def test_a_flood_stops_at_the_balancer(self):
        codes = [self.start(FLOOD) for _ in range(BALANCER_STARTS_PER_MIN + 10)]
        self.assertEqual([c for c, _, _ in codes[:BALANCER_STARTS_PER_MIN]],
                         [200] * BALANCER_STARTS_PER_MIN)
        code, body, headers = codes[BALANCER_STARTS_PER_MIN]
        self.assertEqual(code, 429, body)
        self.assertEqual(body["error"]["status"], "RESOURCE_EXHAUSTED")
        self.assertIn("balancer", body["error"]["message"])
        self.assertEqual(headers.get("retry-after"), "10")
        self.assertTrue(all(c == 429 for c, _, _ in codes[BALANCER_STARTS_PER_MIN:]))
        # xinsd saw only what the balancer let through, and refused none of it.
        self.assertEqual(self.metric("xins_http_requests_total",
                                     'route="/v1/sessions",code="200"'),
                         BALANCER_STARTS_PER_MIN)
        self.assertEqual(self.metric("xins_limit_refusals_total"), 0)
        # Another address starts a session through the balancer meanwhile.
        self.assertEqual(self.start(VISITOR)[0], 200)

    def test_xinsd_keys_its_quotas_on_the_forwarded_client(self):
        # xinsd's Locate quota (2 a second, bursts of 4) per client, through the balancer.
        def locate(source):
            return self.via_balancer("POST", "/v1/locate", {"venueId": "mall"}, source=source)
        results = [locate(FLOOD) for _ in range(8)]
        refused = [r for r in results if r[0] == 429]
        self.assertTrue(refused, [r[0] for r in results])
        message = refused[0][1]["error"]["message"]
        self.assertIn(f"addr:{FLOOD}", message)
        self.assertNotIn("balancer", message)  # xinsd's refusal, with its reason
        self.assertNotEqual(locate(VISITOR)[0], 429)

    def test_grpc_goes_through_and_its_flood_stops_at_the_balancer(self):
        import grpc
        loc = base.pb["locator_pb2"]
        stub = base.pb["locator_pb2_grpc"].LocatorStub(grpc.insecure_channel(self.lb_grpc))
        outcomes = []
        for _ in range(BALANCER_STARTS_PER_MIN + 5):
            start = loc.TrackRequest(start=loc.TrackStart(
                venue_id="mall", device_id="d-" + uuid.uuid4().hex,
                options=loc.TrackOptions(mode=loc.TRACK_MODE_WIFI_ONLY)))
            try:
                responses = list(stub.Track(iter([start]), timeout=10))
                outcomes.append(("ok", responses[0].WhichOneof("kind")))
            except grpc.RpcError as e:
                outcomes.append((e.code(), e.details()))
        self.assertEqual(outcomes[:BALANCER_STARTS_PER_MIN],
                         [("ok", "started")] * BALANCER_STARTS_PER_MIN)
        refused = outcomes[BALANCER_STARTS_PER_MIN:]
        # HAProxy resets a stream it answered early (RST_STREAM CANCEL), and a client may
        # report that instead of the RESOURCE_EXHAUSTED it was sent (scripts/balancer-config.sh).
        self.assertTrue(all(code in (grpc.StatusCode.RESOURCE_EXHAUSTED,
                                     grpc.StatusCode.CANCELLED) for code, _ in refused), refused)
        # xinsd saw the streams the balancer let through, and refused none.
        self.assertEqual(self.metric("xins_rpcs_total", 'method="xins.v1.Locator/Track"'),
                         BALANCER_STARTS_PER_MIN)
        self.assertEqual(self.metric("xins_limit_refusals_total"), 0)


if __name__ == "__main__":
    base.main(extra_flags=("--scripts-dir",))
