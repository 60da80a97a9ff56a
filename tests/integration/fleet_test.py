#!/usr/bin/env python3
"""A fleet on loopback (scripts/fleet.sh: Redis, the admin xinsd, 3 replicas, HAProxy), as a
user starts it: its JSON-lines contract; map versions that reach every replica within 5 s
while sessions keep the version they pinned; replicas that refuse map writes; sessions
spread over the replicas by the balancer; sessions that survive a replica killed and a
rolling restart (checkpoints in Redis); Redis stopped and back; tampered checkpoints.

    fleet_test.py --xinsd build/bin/xinsd --proto-dir proto --scripts-dir scripts
"""
import gzip
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest
import uuid

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import (create_sim_venue, create_surveyed_venue, metric_total,  # noqa: E402
                          wifi_scan)

REPLICAS = 3
# One test client replays every session: the per-address quotas out of the way (as
# scripts/lib/xinsd.sh does for measurements).
LOAD_FLAGS = ["--max-sessions-per-peer", "100000", "--session-starts-per-peer-per-min",
              "1000000", "--requests-per-peer-per-s", "1000000", "--bytes-per-peer-per-s",
              "1e10", "--map-poll-s", "30"]
LB_ENV = {"XINS_LB_REQUESTS_PER_10S": "1000000", "XINS_LB_STARTS_PER_MIN": "1000000",
          "XINS_LB_CONNS": "100000"}


class Fleet:
    """scripts/fleet.sh up/down, and the parts it printed."""

    def __init__(self, workdir, replicas=REPLICAS):
        self.dir = os.path.join(workdir, "fleet")
        self.env = dict(os.environ, XINS_BIN=os.path.dirname(base.ARGS.xinsd), **LB_ENV)
        script = os.path.join(base.ARGS.scripts_dir, "fleet.sh")
        r = subprocess.run([script, "up", str(replicas), self.dir, "--"] + LOAD_FLAGS,
                           capture_output=True, text=True, timeout=300, env=self.env)
        if r.returncode != 0:
            raise AssertionError(f"fleet.sh up failed ({r.returncode}):\n{r.stderr}")
        self.lines = [json.loads(line) for line in r.stdout.splitlines()]
        self.parts = {}
        for p in self.lines:
            self.parts.setdefault(p["part"], []).append(p)
        self.admin = self.parts["admin"][0]
        self.balancer = self.parts["balancer"][0]
        self.replicas = sorted(self.parts["replica"], key=lambda p: p["index"])
        with open(self.admin["token_file"]) as f:
            self.token = f.read().strip()

    def down(self):
        script = os.path.join(base.ARGS.scripts_dir, "fleet.sh")
        subprocess.run([script, "down", self.dir], capture_output=True, timeout=60,
                       env=self.env, check=True)

    def restart(self, part):
        script = os.path.join(base.ARGS.scripts_dir, "fleet.sh")
        r = subprocess.run([script, "restart", self.dir, part], capture_output=True, text=True,
                           timeout=120, env=self.env)
        if r.returncode != 0:
            raise AssertionError(f"fleet.sh restart {part} failed:\n{r.stderr}")
        with open(os.path.join(self.dir, "fleet.jsonl")) as f:
            self.lines = [json.loads(line) for line in f]
        self.replicas = sorted((p for p in self.lines if p["part"] == "replica"),
                               key=lambda p: p["index"])
        self.parts["redis"] = [p for p in self.lines if p["part"] == "redis"]

    def redis(self, *args, value=None):
        """redis-cli's answer to one command, with the fleet's password; `value` (bytes) is
        the command's last argument (redis-cli -x)."""
        redis = self.parts["redis"][0]
        with open(redis["password_file"]) as f:
            env = dict(os.environ, REDISCLI_AUTH=f.read().strip())
        r = subprocess.run(["redis-cli", "-h", "127.0.0.1", "-p", str(redis["port"])] +
                           (["-x"] if value is not None else []) + list(args), input=value,
                           capture_output=True, timeout=10, env=env, check=True)
        return r.stdout

    def log(self, name):
        with open(os.path.join(self.dir, name + ".log")) as f:
            return f.read()


class FleetFixture:
    """A fleet for the class (fleet.sh up in setUpClass, down in tearDownClass), and ways to
    reach its parts."""
    @classmethod
    def setUpClass(cls):
        import grpc
        cls.grpc = grpc
        cls.workdir = tempfile.mkdtemp(prefix="fleet_test_")
        cls.fleet = Fleet(cls.workdir)
        cls.channels = []

    @classmethod
    def tearDownClass(cls):
        for c in cls.channels:
            c.close()
        cls.fleet.down()
        shutil.rmtree(cls.workdir, ignore_errors=True)

    def auth(self):
        return (("authorization", f"Bearer {self.fleet.token}"),)

    def stub(self, address, service="MapAdmin"):
        channel = self.grpc.insecure_channel(address)
        self.channels.append(channel)
        if service == "MapAdmin":
            return base.pb["admin_pb2_grpc"].MapAdminStub(channel)
        return base.pb["locator_pb2_grpc"].LocatorStub(channel)

    # create_surveyed_venue's test interface, on the admin instance.
    @property
    def admin(self):
        return self.stub(self.fleet.admin["grpc"])

    @property
    def server(self):  # create_sim_venue's: the admin's address and token file
        class Admin:
            grpc = self.fleet.admin["grpc"]
            token_file = self.fleet.admin["token_file"]
        return Admin

    def create_venue(self, vid):
        a = base.pb["admin_pb2"]
        self.admin.CreateVenue(a.CreateVenueRequest(venue=a.Venue(id=vid, name=vid)),
                               metadata=self.auth(), timeout=10)

    def published_versions(self, vid):
        a = base.pb["admin_pb2"]
        out = []
        for r in self.fleet.replicas:
            try:
                v = self.stub(r["grpc"]).GetVenue(a.GetVenueRequest(venue_id=vid),
                                                  metadata=self.auth(), timeout=5)
                out.append(v.published_version)
            except self.grpc.RpcError:
                out.append(0)
        return out

    def wait_for_version(self, vid, version, limit_s=5.0):
        """Seconds until every replica publishes `version` of vid (fails past limit_s)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < limit_s:
            if self.published_versions(vid) == [version] * REPLICAS:
                return time.monotonic() - t0
            time.sleep(0.05)
        self.fail(f"version {version} of {vid} not on every replica within {limit_s} s: "
                  f"{self.published_versions(vid)}")

    def start_session(self, address, vid):
        """A Track stream on `address`; returns (its TrackStarted, the stream's request
        queue closer)."""
        import queue
        loc = base.pb["locator_pb2"]
        requests = queue.Queue()
        requests.put(loc.TrackRequest(start=loc.TrackStart(
            venue_id=vid, device_id="d-" + uuid.uuid4().hex,
            options=loc.TrackOptions(mode=loc.TRACK_MODE_WIFI_ONLY))))

        def gen():
            while True:
                item = requests.get()
                if item is None:
                    return
                yield item
        responses = self.stub(address, "Locator").Track(gen(), timeout=600)
        started = next(responses)
        self.assertEqual(started.WhichOneof("kind"), "started")
        return started.started, lambda: (requests.put(None), list(responses))


class FleetTest(FleetFixture, unittest.TestCase):
    """Its contract, the maps, the balancer's spread."""

    def test_the_contract_lines(self):
        parts = [p["part"] for p in self.fleet.lines]
        self.assertEqual(sorted(parts), sorted(["redis", "admin", "balancer"] +
                                               ["replica"] * REPLICAS))
        self.assertEqual([r["index"] for r in self.fleet.replicas], list(range(REPLICAS)))
        for p in self.fleet.lines:
            if "pid" in p:
                os.kill(p["pid"], 0)  # alive
            for key in ("grpc", "http"):
                if key in p:
                    self.assertRegex(p[key], r"^127\.0\.0\.1:\d+$")
        self.assertTrue(os.path.exists(self.fleet.admin["token_file"]))
        # Every replica, and the balancer, answers /healthz.
        for p in self.fleet.replicas + [self.fleet.balancer]:
            self.assertEqual(base.curl(f"http://{p['http']}/healthz")[0], 200)
        # Redis needs its password: without it, nothing.
        redis = self.fleet.parts["redis"][0]
        r = subprocess.run(["redis-cli", "-h", "127.0.0.1", "-p", str(redis["port"]), "get",
                            "x"], capture_output=True, text=True, timeout=10)
        self.assertIn("NOAUTH", r.stdout + r.stderr)

    def test_replicas_refuse_map_writes_and_name_the_admin(self):
        a = base.pb["admin_pb2"]
        with self.assertRaises(self.grpc.RpcError) as e:
            self.stub(self.fleet.replicas[0]["grpc"]).CreateVenue(
                a.CreateVenueRequest(venue=a.Venue(id="nope", name="Nope")),
                metadata=self.auth(), timeout=10)
        self.assertEqual(e.exception.code(), self.grpc.StatusCode.FAILED_PRECONDITION)
        self.assertIn(self.fleet.admin["grpc"], e.exception.details())

    def test_a_publish_reaches_every_replica_and_sessions_keep_their_version(self):
        a = base.pb["admin_pb2"]
        create_surveyed_venue(self, "maps")
        first = self.wait_for_version("maps", 1)
        # The replicas' copy is the admin's venue, its creation time too.
        created = self.admin.GetVenue(a.GetVenueRequest(venue_id="maps"), metadata=self.auth(),
                                      timeout=5).created_unix_ms
        for r in self.fleet.replicas:
            self.assertEqual(self.stub(r["grpc"]).GetVenue(
                a.GetVenueRequest(venue_id="maps"), metadata=self.auth(),
                timeout=5).created_unix_ms, created)
        # A session that pinned version 1, on every replica (through the balancer: round
        # robin puts one on each).
        before = [self.start_session(self.fleet.balancer["grpc"], "maps")
                  for _ in range(REPLICAS)]
        self.assertEqual([s.map_version for s, _ in before], [1] * REPLICAS)
        self.admin.Publish(a.PublishRequest(venue_id="maps", note="second"),
                           metadata=self.auth(), timeout=30)
        second = self.wait_for_version("maps", 2)
        print(f"publish propagation: first {first:.2f} s, second {second:.2f} s",
              file=sys.stderr)
        # Each replica still holds version 1 for its session, and starts new ones on 2.
        for r in self.fleet.replicas:
            versions = self.stub(r["grpc"]).ListVersions(
                a.ListVersionsRequest(venue_id="maps"), metadata=self.auth(), timeout=5)
            self.assertEqual([v.version for v in versions.versions], [1, 2])
            after, close = self.start_session(r["grpc"], "maps")
            self.assertEqual(after.map_version, 2)
            close()
        self.assertEqual(sum(v.active_sessions for r in self.fleet.replicas
                             for v in self.stub(r["grpc"]).ListVersions(
                                 a.ListVersionsRequest(venue_id="maps"),
                                 metadata=self.auth(), timeout=5).versions
                             if v.version == 1), REPLICAS)
        for _, close in before:
            close()
        # The replicas copied through the notifications, not their 30 s poll.
        for i in range(REPLICAS):
            self.assertIn('"msg":"map version copied"', self.fleet.log(f"replica-{i}"))

    def test_app_keys_and_their_revocation_reach_every_replica(self):
        a, loc = base.pb["admin_pb2"], base.pb["locator_pb2"]
        create_surveyed_venue(self, "keyed")
        self.wait_for_version("keyed", 1)
        secret = self.admin.CreateApiKey(a.CreateApiKeyRequest(venue_id="keyed", name="app"),
                                         metadata=self.auth(), timeout=10).secret

        def codes():
            out = []
            for r in self.fleet.replicas:
                try:
                    self.stub(r["grpc"], "Locator").Locate(
                        loc.LocateRequest(venue_id="keyed", wifi=wifi_scan(5, 5, 1)),
                        metadata=(("x-api-key", secret),), timeout=10)
                    out.append("OK")
                except self.grpc.RpcError as e:
                    out.append(e.code().name)
            return out

        def wait_for(want):
            t0 = time.monotonic()
            while time.monotonic() - t0 < 5 and codes() != [want] * REPLICAS:
                time.sleep(0.05)
            self.assertEqual(codes(), [want] * REPLICAS)
            return time.monotonic() - t0
        created = wait_for("OK")
        key_id = secret.split("_")[1]
        self.admin.RevokeApiKey(a.RevokeApiKeyRequest(venue_id="keyed", key_id=key_id),
                                metadata=self.auth(), timeout=10)
        revoked = wait_for("UNAUTHENTICATED")
        print(f"app keys: on every replica in {created:.2f} s, revoked in {revoked:.2f} s",
              file=sys.stderr)

    def test_a_deleted_venue_leaves_every_replica(self):
        a = base.pb["admin_pb2"]
        create_surveyed_venue(self, "gone", surveyed=False)
        self.wait_for_version("gone", 1)
        self.admin.DeleteVenue(a.DeleteVenueRequest(venue_id="gone"), metadata=self.auth(),
                               timeout=10)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 5 and any(self.published_versions("gone")):
            time.sleep(0.05)
        self.assertEqual(self.published_versions("gone"), [0] * REPLICAS)

    def test_the_balancer_spreads_real_time_sessions_over_the_replicas(self):
        walk = create_sim_venue(self, "spread", os.path.dirname(base.ARGS.xinsd),
                                os.path.join(self.workdir, "sim"))
        self.wait_for_version("spread", 1, limit_s=10)
        track = 'method="xins.v1.Locator/Track"'
        before = [metric_total(f"http://{r['http']}", "xins_rpcs_total", track)
                  for r in self.fleet.replicas]
        replay = os.path.join(os.path.dirname(base.ARGS.xinsd), "xins-replay")
        r = subprocess.run([replay, "--server", self.fleet.balancer["grpc"], "--venue", "spread",
                            "--concurrency", "300", "--ramp", "10", "--duration", "60",
                            "--speed", "realtime", walk],
                           capture_output=True, text=True, timeout=240)
        self.assertEqual(r.returncode, 0, r.stderr[-3000:])
        summary = json.loads(r.stdout.strip().splitlines()[-1])
        self.assertEqual(summary["failed"], 0, summary)
        served = [metric_total(f"http://{x['http']}", "xins_rpcs_total", track) - b
                  for x, b in zip(self.fleet.replicas, before)]
        total = sum(served)
        self.assertGreaterEqual(total, summary["sessions"])
        shares = [s / total for s in served]
        print(f"spread: {summary['sessions']} sessions, per replica {served}, "
              f"p99 {summary.get('latency_ms', {})}", file=sys.stderr)
        for share in shares:
            self.assertGreaterEqual(share, 0.20, shares)
            self.assertLessEqual(share, 0.45, shares)

def waypoints(trace):
    out = []
    with gzip.open(trace, "rt") as f:
        for line in f:
            p = line.split("\t")
            if len(p) >= 4 and p[1] == "TYPE_WAYPOINT":
                out.append((int(p[0]), float(p[2]), float(p[3])))
    return out


def errors_by_trace(out_jsonl, points):
    """Each trace's mean error (m) at the waypoints, its estimates interpolated in time."""
    by_trace = {}
    with open(out_jsonl) as f:
        for line in f:
            e = json.loads(line)
            by_trace.setdefault(e["trace"], []).append((e["t"], e["x"], e["y"]))
    out = {}
    for trace, est in by_trace.items():
        est.sort()
        total = 0.0
        for t, x, y in points:
            after = next((i for i, e in enumerate(est) if e[0] >= t), len(est) - 1)
            a, b = est[max(0, after - 1)], est[after]
            w = 0.0 if b[0] == a[0] else min(1.0, max(0.0, (t - a[0]) / (b[0] - a[0])))
            ex, ey = a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])
            total += ((ex - x) ** 2 + (ey - y) ** 2) ** 0.5
        out[trace] = total / len(points)
    return out


class FleetResilienceTest(FleetFixture, unittest.TestCase):
    """Sessions that outlive their replica: checkpoints in Redis, resumed elsewhere."""
    SESSIONS = 60

    @classmethod
    def setUpClass(cls):
        super().setUpClass()
        self = cls("test_a_killed_replicas_sessions_resume_elsewhere")
        bin_dir = os.path.dirname(base.ARGS.xinsd)
        create_sim_venue(self, "walks", bin_dir, os.path.join(cls.workdir, "sim"))
        # One lap (about 35 s) keeps each run short.
        cls.walk = os.path.join(cls.workdir, "lap.txt.gz")
        subprocess.run([os.path.join(bin_dir, "xins-sim"), "walk", "--seed", "7", "--laps", "1",
                        "--out", cls.walk], capture_output=True, timeout=60, check=True)
        cls.points = waypoints(cls.walk)

    def traces(self, run):
        """SESSIONS copies of the walk, each its own trace (and device); the phone model is
        the run's, so no run starts from what another one's sessions learnt."""
        d = os.path.join(self.workdir, run)
        os.makedirs(d, exist_ok=True)
        with gzip.open(self.walk, "rt") as f:
            text = f.read().replace("Model:SimPhone", f"Model:{run}")
        paths = []
        for i in range(self.SESSIONS):
            path = os.path.join(d, f"{run}-{i:03d}.txt.gz")
            with gzip.open(path, "wt") as f:
                f.write(text)
            paths.append(path)
        return paths

    def replay(self, run, during=None, at_s=6):
        """The run's sessions through the balancer at twice real time (a lap in about 17 s);
        `during` is called at_s seconds in. Returns (summary, each trace's mean error)."""
        import threading
        out = os.path.join(self.workdir, run + ".jsonl")
        replay = os.path.join(os.path.dirname(base.ARGS.xinsd), "xins-replay")
        proc = subprocess.Popen([replay, "--server", self.fleet.balancer["grpc"], "--venue",
                                 "walks", "--concurrency", str(self.SESSIONS), "--ramp", "2",
                                 "--speed", "2", "--out", out] + self.traces(run),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        timer = threading.Timer(at_s, during) if during else None
        if timer:
            timer.start()
        stdout, stderr = proc.communicate(timeout=300)
        if timer:
            timer.join()
        self.assertEqual(proc.returncode, 0, stderr[-3000:])
        summary = json.loads(stdout.strip().splitlines()[-1])
        return summary, errors_by_trace(out, self.points)

    def refused_resume(self, replica, started):
        """The error a resume of `started`'s session on `replica` fails with."""
        loc = base.pb["locator_pb2"]
        with self.assertRaises(self.grpc.RpcError) as e:
            list(self.stub(replica["grpc"], "Locator").Track(iter([loc.TrackRequest(
                start=loc.TrackStart(resume_session_id=started.session_id,
                                     resume_token=started.resume_token))]), timeout=20))
        return e.exception

    def replica_metric(self, name, labels="", but=None):
        """The metric summed over the replicas (but the one `but`)."""
        return sum(metric_total(f"http://{r['http']}", name, labels)
                   for r in self.fleet.replicas if r is not but)

    def test_a_killed_replicas_sessions_resume_elsewhere(self):
        _, calm = self.replay("calm")
        killed = self.fleet.replicas[1]
        restores = self.replica_metric("xins_session_restores_total", 'result="ok"', killed)
        summary, errors = self.replay("killed", lambda: os.kill(killed["pid"], signal.SIGKILL))
        try:
            self.assertEqual(summary["failed"], 0, summary)
            self.assertGreater(summary["reconnects"], 0, summary)
            restored = (self.replica_metric("xins_session_restores_total", 'result="ok"',
                                            killed) - restores)
            # The killed replica held about a third of the sessions; each resumed elsewhere.
            self.assertGreaterEqual(restored, self.SESSIONS // 5, summary)
            self.assertEqual(restored, summary["reconnects"], summary)
            # The affected walks: those whose estimates differ from the undisturbed run's
            # (the engine is deterministic: the others are the same to the millimetre).
            calm_by_index = {t.split("-")[1]: e for t, e in calm.items()}
            affected = [(calm_by_index[t.split("-")[1]], e) for t, e in errors.items()
                        if abs(calm_by_index[t.split("-")[1]] - e) > 1e-3]
            self.assertTrue(affected, "no walk was affected by the kill")
            before = sum(a for a, _ in affected) / len(affected)
            after = sum(b for _, b in affected) / len(affected)
            checkpoints = self.replica_metric("xins_checkpoint_bytes_count", "", killed)
            print(f"kill: {len(affected)} walks affected, restored {restored:.0f}, mean error "
                  f"{before:.2f} m undisturbed vs {after:.2f} m resumed, resume_ms "
                  f"{summary.get('resume_ms')}; checkpoints: {checkpoints:.0f}, mean "
                  f"{self.replica_metric('xins_checkpoint_bytes_sum', '', killed) / checkpoints:.0f}"
                  f" bytes, "
                  f"{1e6 * self.replica_metric('xins_checkpoint_seconds_sum', '', killed) / checkpoints:.0f}"
                  f" us each", file=sys.stderr)
            self.assertLessEqual(abs(after - before), 0.10 * before + 0.05,
                                 (before, after, len(affected)))
        finally:
            self.fleet.restart("replica-1")

    def test_a_rolling_restart_fails_no_session(self):
        def roll():
            for i in range(REPLICAS):
                self.fleet.restart(f"replica-{i}")
        summary, _ = self.replay("rolling", roll, at_s=3)
        self.assertEqual(summary["failed"], 0, summary)
        self.assertGreater(summary["reconnects"], 0, summary)
        print(f"rolling restart: {summary['reconnects']} resumes, resume_ms "
              f"{summary.get('resume_ms')}", file=sys.stderr)
        for i in range(REPLICAS):
            self.assertIn('"msg":"shutting down"', self.fleet.log(f"replica-{i}"))

    def test_redis_down_sessions_go_on_and_resumes_say_unavailable(self):
        r0, r1 = self.fleet.replicas[0], self.fleet.replicas[1]
        started, close = self.start_session(r0["grpc"], "walks")
        os.kill(self.fleet.parts["redis"][0]["pid"], signal.SIGKILL)
        try:
            errors_before = self.replica_metric("xins_checkpoints_total", 'result="error"')
            summary, _ = self.replay("redisdown")
            self.assertEqual(summary["failed"], 0, summary)
            self.assertGreater(self.replica_metric("xins_checkpoints_total", 'result="error"'),
                               errors_before)
            self.assertEqual(metric_total(f"http://{r0['http']}", "xins_redis_up"), 0)
            self.assertIn("redis unavailable", self.fleet.log("replica-0"))
            # A resume on a replica that does not hold the session needs Redis.
            e = self.refused_resume(r1, started)
            self.assertEqual(e.code(), self.grpc.StatusCode.UNAVAILABLE)
            self.assertIn("Redis", e.details())
        finally:
            close()
            self.fleet.restart("redis")
        ok_before = self.replica_metric("xins_checkpoints_total", 'result="ok"')
        summary, _ = self.replay("redisback")
        self.assertEqual(summary["failed"], 0, summary)
        self.assertGreater(self.replica_metric("xins_checkpoints_total", 'result="ok"'),
                           ok_before)
        self.assertEqual(metric_total(f"http://{r0['http']}", "xins_redis_up"), 1)

    def test_a_tampered_or_foreign_checkpoint_is_refused(self):
        import queue
        loc = base.pb["locator_pb2"]
        r0, r1 = self.fleet.replicas[0], self.fleet.replicas[1]
        sessions = []
        for _ in range(2):
            requests = queue.Queue()
            requests.put(loc.TrackRequest(start=loc.TrackStart(
                venue_id="walks", device_id="d-" + uuid.uuid4().hex,
                options=loc.TrackOptions(mode=loc.TRACK_MODE_WIFI_ONLY))))
            requests.put(loc.TrackRequest(batch=loc.SensorBatch(seq=1)))
            responses = self.stub(r0["grpc"], "Locator").Track(iter(requests.get, None),
                                                              timeout=60)
            started = next(responses).started
            for r in responses:  # the first checkpoint follows the first batch
                if r.WhichOneof("kind") == "checkpoint":
                    break
            sessions.append((started, requests, responses))
        a, b = sessions[0][0], sessions[1][0]
        key_a, key_b = f"xins:session:{a.session_id}", f"xins:session:{b.session_id}"
        sealed = self.fleet.redis("GET", key_a).rstrip(b"\n")
        self.assertTrue(sealed.startswith(b"XCP1"))

        # b's checkpoint replaced by a's (a foreign one: sealed for another session).
        self.fleet.redis("SET", key_b, value=sealed)
        e = self.refused_resume(r1, b)
        self.assertEqual(e.code(), self.grpc.StatusCode.PERMISSION_DENIED, e.details())
        self.assertIn("HMAC", e.details())
        # a's checkpoint with one byte changed.
        tampered = bytearray(sealed)
        tampered[-1] ^= 0x01
        self.fleet.redis("SET", key_a, value=bytes(tampered))
        e = self.refused_resume(r1, a)
        self.assertEqual(e.code(), self.grpc.StatusCode.PERMISSION_DENIED, e.details())
        self.assertGreaterEqual(metric_total(f"http://{r1['http']}",
                                             "xins_session_restores_total", 'result="refused"'), 2)
        for _, requests, responses in sessions:
            requests.put(None)
            list(responses)


if __name__ == "__main__":
    base.main(extra_flags=("--scripts-dir",))
