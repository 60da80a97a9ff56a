#!/usr/bin/env python3
"""Integration test of Track session lifecycles against the real xinsd (session_registry.h):

resume after a killed client, many concurrent sessions, a graceful-shutdown drain that loses no
estimate of an accepted batch, the session flags (--start-timeout-s, --session-idle-timeout-s,
--max-sessions, --record-dir), and misbehaving clients (a flood of tiny batches, a client that
never reads, one that disconnects mid-stream) while other sessions go on.

    session_lifecycle_test.py --xinsd build/bin/xinsd --proto-dir proto
"""
import gzip
import json
import os
import queue
import signal
import stat
import subprocess
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import create_surveyed_venue, wifi_scan  # noqa: E402

T0 = 1_700_000_000_000_000
BATCH_US = 200_000


def batch(seq, x=5.0, y=5.0, wifi=True, imu=True):
    """Batch `seq` (1, 2, ...): 200 ms of a phone lying flat, and a scan heard at (x, y)."""
    l, c = base.pb["locator_pb2"], base.pb["common_pb2"]
    t = T0 + (seq - 1) * BATCH_US
    b = l.SensorBatch(seq=seq)
    if imu:
        for i in range(10):
            ts = t + i * 20_000
            b.accelerometer.append(c.Vector3Sample(t_us=ts, z=9.81))
            b.gyroscope.append(c.Vector3Sample(t_us=ts))
            b.magnetometer.append(c.Vector3Sample(t_us=ts, y=20.0, z=-40.0))
    if wifi:
        b.wifi.append(wifi_scan(x, y, t + BATCH_US - 1000))
    return l.TrackRequest(batch=b)


class Stream:
    """One Track stream fed from a queue, with its responses collected on a thread."""

    def __init__(self, test, start, timeout=60):
        self.requests = queue.Queue()
        self.responses = []
        self.code = None
        self.details = ""
        self.got = threading.Condition()
        if start is not None:
            self.requests.put(start)
        self.call = test.locator.Track(iter(self.requests.get, None), timeout=timeout)
        self.grpc = test.grpc
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self):
        try:
            for r in self.call:
                with self.got:
                    self.responses.append(r)
                    self.got.notify_all()
            self.code = self.grpc.StatusCode.OK
        except self.grpc.RpcError as e:
            self.code, self.details = e.code(), e.details()
        with self.got:
            self.got.notify_all()

    def send(self, req):
        self.requests.put(req)

    def close(self):
        self.requests.put(None)

    def wait_for(self, pred, timeout=30):
        deadline = time.time() + timeout
        with self.got:
            while not pred(self.responses) and self.code is None:
                left = deadline - time.time()
                if left <= 0:
                    break
                self.got.wait(left)
            return pred(self.responses)

    def join(self, timeout=60):
        self.thread.join(timeout)
        return self.code

    def started(self):
        return next(r.started for r in self.responses if r.HasField("started"))

    def estimate_seqs(self):
        return [r.estimate.batch_seq for r in self.responses if r.HasField("estimate")]


def has_started(rs):
    return any(r.HasField("started") for r in rs)


def n_estimates(n):
    return lambda rs: sum(r.HasField("estimate") for r in rs) >= n


# A client in its own process, killed with SIGKILL once it has estimates: a phone whose app
# died or whose network vanished mid-session.
KILLED_CLIENT = r'''
import json, queue, sys, time, grpc
sys.path.insert(0, sys.argv[2])
from xins.v1 import locator_pb2 as l, locator_pb2_grpc as lg
reqs = queue.Queue()
reqs.put(l.TrackRequest.FromString(bytes.fromhex(sys.argv[3])))
for h in sys.argv[4:]:
    reqs.put(l.TrackRequest.FromString(bytes.fromhex(h)))
stub = lg.LocatorStub(grpc.insecure_channel(sys.argv[1]))
started, seqs = None, []
for r in stub.Track(iter(reqs.get, None), timeout=120):
    if r.HasField("started"):
        started = r.started
    if r.HasField("estimate"):
        seqs.append(r.estimate.batch_seq)
        if len(seqs) >= 3:
            print(json.dumps({"id": started.session_id, "token": started.resume_token,
                              "seqs": seqs}), flush=True)
            time.sleep(3600)
'''


class SessionLifecycleTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "session_lifecycle_test_"
    flags = ("--start-timeout-s", "2", "--session-idle-timeout-s", "4", "--max-sessions", "60",
             "--max-sessions-per-client", "4", "--record-dir", "RECORD_DIR")

    def setUp(self):
        super().setUp()
        create_surveyed_venue(self, "mall")

    def start_xinsd(self):
        self.record_dir = os.path.join(self.dir, "recordings")
        flags = [f.replace("RECORD_DIR", self.record_dir) for f in self.flags]
        return base.Xinsd(self.dir, extra=flags).start()

    def start_request(self, device="lifecycle-phone"):
        l = base.pb["locator_pb2"]
        return l.TrackRequest(start=l.TrackStart(venue_id="mall", device_id=device,
                                                 device_model="Python grpcio"))

    def resume_request(self, session_id, token):
        l = base.pb["locator_pb2"]
        return l.TrackRequest(start=l.TrackStart(resume_session_id=session_id,
                                                 resume_token=token))

    def metrics(self):
        return base.curl(self.server.http + "/metrics")[1]

    def metrics_soon(self, line, timeout=5):
        """The metrics once they hold `line` (or after `timeout` s): a session leaves the
        gauges when its stream's reactor is done, which gRPC runs after the client has the
        status, so a scrape right after can still count it."""
        deadline = time.time() + timeout
        text = self.metrics()
        while line not in text and time.time() < deadline:
            time.sleep(0.05)
            text = self.metrics()
        return text

    def test_resume_after_a_killed_client_keeps_the_session_state(self):
        stub_dir = os.path.dirname(os.path.dirname(os.path.dirname(
            base.pb["locator_pb2"].__file__)))
        reqs = [self.start_request()] + [batch(i, 4.0, 4.0) for i in range(1, 6)]
        client = subprocess.Popen(
            [sys.executable, "-c", KILLED_CLIENT, self.server.grpc, stub_dir] +
            [r.SerializeToString().hex() for r in reqs], stdout=subprocess.PIPE, text=True)
        line = client.stdout.readline()
        client.kill()
        client.wait()
        client.stdout.close()
        first = json.loads(line)
        self.assertGreaterEqual(len(first["seqs"]), 3)

        bad = Stream(self, self.resume_request(first["id"], "0" * 32))
        self.assertEqual(bad.join(), self.grpc.StatusCode.UNAUTHENTICATED, bad.details)
        unknown = Stream(self, self.resume_request("f" * 32, first["token"]))
        self.assertEqual(unknown.join(), self.grpc.StatusCode.NOT_FOUND, unknown.details)
        self.assertIn("start a new session", unknown.details)

        s = Stream(self, self.resume_request(first["id"], first["token"]))
        self.assertTrue(s.wait_for(has_started), s.details)
        started = s.started()
        self.assertTrue(started.resumed)
        self.assertEqual(started.session_id, first["id"])
        self.assertEqual(started.map_version, 1)
        # No WiFi after the resume: a new session could not place itself without a scan, so an
        # estimate here comes from the filter state the killed client built.
        for seq in range(6, 9):
            s.send(batch(seq, wifi=False))
        self.assertTrue(s.wait_for(lambda rs: 8 in [r.estimate.batch_seq for r in rs
                                                    if r.HasField("estimate")]),
                        (s.code, s.details))
        est = [r.estimate.estimate for r in s.responses if r.HasField("estimate")][-1]
        self.assertLess(abs(est.x_m - 4.0) + abs(est.y_m - 4.0), 8.0)
        s.close()
        self.assertEqual(s.join(), self.grpc.StatusCode.OK, s.details)
        self.assertIn("xins_session_resumes_total 1", self.metrics())
        # The client half-closed: the session ended, and cannot be resumed again.
        again = Stream(self, self.resume_request(first["id"], first["token"]))
        self.assertEqual(again.join(), self.grpc.StatusCode.NOT_FOUND)

    def test_a_resume_takes_over_a_stream_still_attached(self):
        a = Stream(self, self.start_request())
        a.send(batch(1))
        self.assertTrue(a.wait_for(n_estimates(1)), a.details)
        st = a.started()
        b = Stream(self, self.resume_request(st.session_id, st.resume_token))
        self.assertTrue(b.wait_for(has_started), b.details)
        self.assertEqual(a.join(), self.grpc.StatusCode.ABORTED)
        b.send(batch(2))
        self.assertTrue(b.wait_for(n_estimates(1)), b.details)
        b.close()
        self.assertEqual(b.join(), self.grpc.StatusCode.OK)

    def test_a_detached_session_expires_after_the_idle_timeout(self):
        a = Stream(self, self.start_request())
        a.send(batch(1))
        self.assertTrue(a.wait_for(n_estimates(1)), a.details)
        st = a.started()
        a.call.cancel()
        a.join()
        self.assertIn("xins_sessions_detached 1", self.metrics_soon("xins_sessions_detached 1"))
        time.sleep(4 + 1 + 1.5)  # idle timeout, one sweep period, slack
        late = Stream(self, self.resume_request(st.session_id, st.resume_token))
        self.assertEqual(late.join(), self.grpc.StatusCode.NOT_FOUND, late.details)
        self.assertIn("xins_sessions 0", self.metrics_soon("xins_sessions 0"))

    def test_a_stream_that_never_starts_gets_deadline_exceeded(self):
        t = time.time()
        s = Stream(self, None)  # opens the stream, sends nothing
        self.assertEqual(s.join(timeout=20), self.grpc.StatusCode.DEADLINE_EXCEEDED)
        self.assertIn("no start message", s.details)
        self.assertLess(time.time() - t, 15)

    def test_many_concurrent_sessions(self):
        n = 40
        streams = [Stream(self, self.start_request(f"phone-{i}")) for i in range(n)]
        for k, s in enumerate(streams):
            for seq in range(1, 6):
                s.send(batch(seq, 2.0 + (k % 8) * 2, 3.0))
            s.close()
        for s in streams:
            self.assertEqual(s.join(), self.grpc.StatusCode.OK, s.details)
            self.assertEqual(sorted(set(s.estimate_seqs())), [1, 2, 3, 4, 5])
        ids = {s.started().session_id for s in streams}
        self.assertEqual(len(ids), n)
        self.assertIn("xins_sessions 0", self.metrics_soon("xins_sessions 0"))

    def test_a_device_calibration_is_refined_by_its_later_sessions(self):
        """XINS's non-intrusive calibration across sessions: the phone lies still now and then
        (7 s in a random orientation, 2 s of handling between); its accelerometer has a bias and
        scale error the test knows. Session 1 finds 4 quasi-static sets, too few for eq. (3)'s
        six unknowns, and the store keeps them; session 2 starts from them, fits once there are
        7, and stores the fit; session 3 starts calibrated."""
        import math
        import random
        import sqlite3
        l, c = base.pb["locator_pb2"], base.pb["common_pb2"]
        bias, scale, g = (0.21, -0.14, 0.27), (1.02, 0.985, 1.01), 9.80665
        rng = random.Random(5)

        def unit():
            while True:
                v = [rng.gauss(0, 1) for _ in range(3)]
                n = math.sqrt(sum(x * x for x in v))
                if n > 1e-3:
                    return [x / n for x in v]

        def day(periods):
            out, t = [], T0
            for _ in range(periods):
                axis, up = unit(), unit()
                for i in range(100):  # handling: 2 m/s^2 at 2 Hz
                    s = 2.0 * math.sin(2 * math.pi * 2.0 * i / 50.0)
                    out.append((t, [g * u + s * a for u, a in zip(up, axis)]))
                    t += 20_000
                for i in range(350):
                    out.append((t, [g * u for u in up]))
                    t += 20_000
            for i in range(100):
                out.append((t, [0.0, 2.0 * math.sin(2 * math.pi * i / 25.0), g]))
                t += 20_000
            # What the sensor reports: a_raw = S^-1 a + b + noise (eq. 1 inverted).
            return [(t, [a / k + b + rng.gauss(0, 0.02) for a, k, b in zip(v, scale, bias)])
                    for t, v in out]

        def session(periods):
            start = l.TrackRequest(start=l.TrackStart(
                venue_id="mall", device_id="calib-phone", device_model="Python grpcio",
                options=l.TrackOptions(mode=l.TRACK_MODE_PDR_ONLY, initial_position=c.Estimate(
                    floor="F1", x_m=5, y_m=5, uncertainty_m=1))))
            st = Stream(self, start, timeout=120)
            samples = day(periods)
            for seq, k in enumerate(range(0, len(samples), 10), start=1):
                b = l.SensorBatch(seq=seq)
                for t, v in samples[k:k + 10]:
                    b.accelerometer.append(c.Vector3Sample(t_us=t, x=v[0], y=v[1], z=v[2]))
                st.send(l.TrackRequest(batch=b))
            st.close()
            self.assertEqual(st.join(120), self.grpc.StatusCode.OK, st.details)
            return [r.estimate.estimate.calibration for r in st.responses
                    if r.HasField("estimate")]

        def stored():
            # A stream the client closes has its device state written before its final status:
            # read at once, no waiting (and the next session, started now, starts from it).
            with sqlite3.connect(f"file:{self.server.db}?mode=ro", uri=True) as db:
                n = db.execute("SELECT count(*) FROM device_calibration_sets "
                               "WHERE device_id = 'calib-phone'").fetchone()[0]
                fit = db.execute("SELECT bias_x, bias_y, bias_z, scale_x, scale_y, scale_z, "
                                 "static_sets FROM device_calibrations "
                                 "WHERE device_id = 'calib-phone'").fetchone()
            return n, fit

        C = c.CalibrationState
        first = session(4)
        self.assertEqual(first[0].state, C.STATE_UNCALIBRATED)
        self.assertEqual(first[-1].state, C.STATE_COLLECTING)
        self.assertEqual(first[-1].static_sets, 4)
        self.assertEqual(stored(), (4, None))

        second = session(4)
        self.assertEqual(second[0].state, C.STATE_COLLECTING, "starts from the stored sets")
        self.assertEqual(second[0].static_sets, 4)
        self.assertEqual(second[-1].state, C.STATE_CALIBRATED)
        self.assertEqual(second[-1].static_sets, 8)
        n, fit = stored()
        self.assertEqual(n, 8)
        self.assertIsNotNone(fit, "the fit is stored")
        for i in range(3):
            self.assertAlmostEqual(fit[i], bias[i], delta=0.03, msg=f"bias axis {i}")
            self.assertAlmostEqual(fit[3 + i], scale[i], delta=0.005, msg=f"scale axis {i}")
            self.assertAlmostEqual(second[-1].bias[i], fit[i], places=9)
        self.assertEqual(fit[6], 8)

        third = session(0)
        self.assertEqual(third[0].state, C.STATE_CALIBRATED, "a later session starts calibrated")
        self.assertEqual(list(third[0].scale), list(second[-1].scale))

    def test_max_sessions_is_resource_exhausted(self):
        streams = [Stream(self, self.start_request(f"p{i}")) for i in range(60)]
        for s in streams:
            self.assertTrue(s.wait_for(has_started), s.details)
        extra = Stream(self, self.start_request("one-too-many"))
        self.assertEqual(extra.join(), self.grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("--max-sessions", extra.details)
        for s in streams:
            s.close()
            self.assertEqual(s.join(), self.grpc.StatusCode.OK)

    def test_one_device_gets_at_most_its_share_of_sessions(self):
        streams = [Stream(self, self.start_request("greedy")) for _ in range(4)]
        for s in streams:
            self.assertTrue(s.wait_for(has_started), s.details)
        extra = Stream(self, self.start_request("greedy"))
        self.assertEqual(extra.join(), self.grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("--max-sessions-per-client", extra.details)
        other = Stream(self, self.start_request("modest"))
        self.assertTrue(other.wait_for(has_started), other.details)
        for s in streams + [other]:
            s.close()
            self.assertEqual(s.join(), self.grpc.StatusCode.OK)

    def test_sigterm_drains_accepted_batches_without_losing_an_estimate(self):
        s = Stream(self, self.start_request())
        for seq in range(1, 41):
            s.send(batch(seq, 6.0, 3.0))
        self.assertTrue(s.wait_for(n_estimates(1)), s.details)
        self.assertEqual(self.server.stop(signal.SIGTERM), 0, self.server.log())
        self.assertEqual(s.join(), self.grpc.StatusCode.UNAVAILABLE, s.details)
        seqs = sorted(set(s.estimate_seqs()))
        print(f"drain: {len(seqs)} of 40 batches answered", file=sys.stderr)
        # Every batch the server read was answered: the answered ones are 1..k with no gap.
        self.assertEqual(seqs, list(range(1, len(seqs) + 1)))
        self.assertGreaterEqual(len(seqs), 1)

    def test_records_each_session_for_replay(self):
        s = Stream(self, self.start_request("recorded-phone"))
        for seq in range(1, 4):
            s.send(batch(seq))
        s.close()
        self.assertEqual(s.join(), self.grpc.StatusCode.OK, s.details)
        from google.protobuf.internal.decoder import _DecodeVarint32
        l = base.pb["locator_pb2"]

        def read(path):
            data = gzip.open(path).read()  # EOFError until xinsd has closed the file
            pos, out = 0, []
            while pos < len(data):
                size, pos = _DecodeVarint32(data, pos)
                out.append(l.TrackRequest.FromString(data[pos:pos + size]))
                pos += size
            return out

        # The file is closed when the session is destroyed, just after the stream ends.
        deadline = time.time() + 10
        files, got = [], []
        while time.time() < deadline and len(got) < 4:
            files = [f for f in os.listdir(self.record_dir) if f.endswith(".xrec.gz")]
            if files:
                try:
                    got = read(os.path.join(self.record_dir, files[0]))
                except (EOFError, OSError):
                    pass
            time.sleep(0.1)
        self.assertEqual(len(files), 1)
        mode = os.stat(os.path.join(self.record_dir, files[0])).st_mode
        self.assertEqual(stat.S_IMODE(mode), 0o600)
        self.assertEqual(got[0].start.device_id, "recorded-phone")
        self.assertEqual([r.batch.seq for r in got[1:]], [1, 2, 3])

        # The recording is a load test: xins-replay takes it without --venue.
        replay = os.path.join(os.path.dirname(base.ARGS.xinsd), "xins-replay")
        out = subprocess.run([replay, "--server", self.server.grpc,
                              os.path.join(self.record_dir, files[0])],
                             capture_output=True, text=True, timeout=60)
        self.assertEqual(out.returncode, 0, out.stderr)
        summary = json.loads(out.stdout.strip().splitlines()[-1])
        self.assertEqual((summary["sessions"], summary["failed"], summary["batches"]), (1, 0, 3))
        self.assertGreaterEqual(summary["estimates"], 3)
        # A cut-short recording is refused with a clear error.
        cut = os.path.join(self.dir, "cut.xrec.gz")
        raw = open(os.path.join(self.record_dir, files[0]), "rb").read()
        with open(cut, "wb") as f:
            f.write(raw[:len(raw) // 2])
        out = subprocess.run([replay, "--server", self.server.grpc, cut],
                             capture_output=True, text=True, timeout=60)
        self.assertEqual(out.returncode, 1)
        self.assertIn("cut short", out.stderr)

    def test_misbehaving_clients_leave_other_sessions_alone(self):
        l, c = base.pb["locator_pb2"], base.pb["common_pb2"]
        good = Stream(self, self.start_request("good"))
        # A flood of tiny batches (one sample each).
        flood = Stream(self, self.start_request("flood"))
        for seq in range(1, 3001):
            flood.send(l.TrackRequest(batch=l.SensorBatch(seq=seq, accelerometer=[
                c.Vector3Sample(t_us=T0 + seq * 1000, z=9.81)])))
        flood.close()
        # A client that never reads: its stream's responses pile up until xinsd stops reading.
        lazy_requests = queue.Queue()
        lazy_requests.put(self.start_request("lazy"))
        for seq in range(1, 400):
            lazy_requests.put(batch(seq))
        lazy = self.locator.Track(iter(lazy_requests.get, None), timeout=60)
        # One that disconnects mid-stream.
        quitter = Stream(self, self.start_request("quitter"))
        for seq in range(1, 20):
            quitter.send(batch(seq))
        quitter.call.cancel()

        for seq in range(1, 11):
            good.send(batch(seq, 12.0, 4.0))
        self.assertTrue(good.wait_for(lambda rs: 10 in [r.estimate.batch_seq for r in rs
                                                        if r.HasField("estimate")]),
                        (good.code, good.details))
        good.close()
        self.assertEqual(good.join(), self.grpc.StatusCode.OK, good.details)
        self.assertEqual(flood.join(timeout=120), self.grpc.StatusCode.OK, flood.details)
        lazy.cancel()
        code, _ = base.curl(self.server.http + "/healthz")
        self.assertEqual(code, 200)


if __name__ == "__main__":
    base.main()
