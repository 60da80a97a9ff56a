#!/usr/bin/env python3
"""Faults (issue 7): the store's disk fills during an upload, xinsd starts on a read-only store,
and xinsd is killed with SIGKILL while it publishes. Each must give a clear error or a clean
recovery, and lose nothing: the published version keeps serving, the draft is what it was
before a failed call, and the SQLite file passes its integrity check.

The disk-full and read-only cases mount a small tmpfs / a read-only bind mount, so they need
root with CAP_SYS_ADMIN (CI's machine has it); elsewhere they are skipped, saying why.

    faults_test.py --xinsd build/bin/xinsd --proto-dir proto
"""
import os
import random
import sqlite3
import subprocess
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import create_surveyed_venue, wifi_scan  # noqa: E402

T = 1_650_000_000_000_000


def heavy_survey(n, aps, seed=7):
    """n fingerprints on the square floor hearing `aps` access points each (a survey whose
    publish takes a while), as UploadSurvey requests in chunks under the 4 MiB limit."""
    a, c = base.pb["admin_pb2"], base.pb["common_pb2"]
    rng = random.Random(seed)
    bssids = ["06:00:00:00:%02x:%02x" % (k // 256, k % 256) for k in range(aps)]
    fps = []
    for i in range(n):
        x, y = rng.uniform(1, 19), rng.uniform(1, 19)
        if 7.5 <= x <= 12.5 and 7.5 <= y <= 12.5:
            x = 3.0
        scan = c.WifiScan(t_us=T + i * 1000, aps=[
            c.WifiAp(bssid=b, rssi_dbm=-40 - rng.randint(0, 50), frequency_mhz=2437)
            for b in bssids])
        fps.append(a.Fingerprint(floor="F1", x_m=x, y_m=y, position_sigma_m=0.5, wifi=scan))
    reqs = [a.UploadSurveyRequest(header=a.SurveyHeader(venue_id="mall", source="heavy"))]
    for i in range(0, n, 500):
        reqs.append(a.UploadSurveyRequest(chunk=a.FingerprintChunk(fingerprints=fps[i:i + 500])))
    return reqs


def mount(*args):
    r = subprocess.run(["mount"] + list(args), capture_output=True, text=True)
    return r.returncode == 0, r.stderr.strip()


class FaultsTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "faults_test_"
    db_dir = "var"

    def setUp(self):
        self.mounts = []
        super().setUp()
        create_surveyed_venue(self, "mall")

    def tearDown(self):
        # Unmount first (lazily: xinsd may still hold its files open), so that the fixture's
        # removal of the directory does not stop at a mount point and leave it behind.
        for m in reversed(self.mounts):
            subprocess.run(["umount", "-l", m], capture_output=True)
        super().tearDown()

    def start_xinsd(self):
        return base.Xinsd(self.dir, db=os.path.join(self.dir, self.db_dir, "xins.db")).start()

    def restart(self):
        self.channel.close()
        self.server = self.start_xinsd()
        self.connect()

    def db_file(self):
        return os.path.join(self.dir, self.db_dir, "xins.db")

    def draft_fingerprints(self):
        with sqlite3.connect(self.db_file(), timeout=10) as db:
            return db.execute("SELECT count(*) FROM fingerprints WHERE venue_id='mall'").fetchone()[0]

    def integrity(self):
        with sqlite3.connect(self.db_file(), timeout=10) as db:
            return db.execute("PRAGMA integrity_check").fetchone()[0]

    def published(self):
        a = base.pb["admin_pb2"]
        venue = self.admin.GetVenue(a.GetVenueRequest(venue_id="mall"), metadata=self.auth(),
                                    timeout=10)
        versions = self.admin.ListVersions(a.ListVersionsRequest(venue_id="mall"),
                                           metadata=self.auth(), timeout=10)
        return venue.published_version, sorted(v.version for v in versions.versions)

    def locate(self):
        l = base.pb["locator_pb2"]
        fix = self.locator.Locate(l.LocateRequest(venue_id="mall", wifi=wifi_scan(12, 4, T)),
                                  timeout=20).estimate
        return fix.floor, round(fix.x_m, 6), round(fix.y_m, 6)

    def assert_serves(self, expected=None):
        """The server answers health, and Locate on the published version works: it lands
        where the scan was made, or (expected) exactly where it did before."""
        self.assertEqual(base.curl(self.server.http + "/healthz")[0], 200)
        fix = self.locate()
        if expected is not None:
            self.assertEqual(fix, expected)
        else:
            self.assertEqual(fix[0], "F1")
            self.assertLess(((fix[1] - 12) ** 2 + (fix[2] - 4) ** 2) ** 0.5, 3.0, fix)

    def upload(self, reqs):
        self.admin.UploadSurvey(iter(reqs), metadata=self.auth(), timeout=120)

    def mount_or_skip(self, *args):
        ok, why = mount(*args)
        if not ok:
            self.skipTest(f"cannot mount here ({why or 'not permitted'}); needs root with "
                          "CAP_SYS_ADMIN")

    # --- SIGKILL during publish --------------------------------------------------------------
    def test_sigkill_during_publish_then_restart_loses_nothing(self):
        a = base.pb["admin_pb2"]
        self.upload(heavy_survey(3000, 40))
        draft = self.draft_fingerprints()
        t0 = time.time()
        self.admin.Publish(a.PublishRequest(venue_id="mall", note="timed"), metadata=self.auth(),
                           timeout=120)
        publish_s = time.time() - t0
        # Every later version is published from this same draft: the same fix.
        heavy_fix = self.locate()
        outcomes = []
        for fraction in (0.1, 0.3, 0.6, 1.0, 1.5, 3.0):
            before, versions = self.published()
            done = threading.Event()

            def publish():
                try:
                    self.admin.Publish(a.PublishRequest(venue_id="mall", note="killed"),
                                       metadata=self.auth(), timeout=120)
                except self.grpc.RpcError:
                    pass
                done.set()

            threading.Thread(target=publish, daemon=True).start()
            time.sleep(publish_s * fraction)
            self.server.stop(base.signal.SIGKILL)
            done.wait(10)
            self.assertEqual(self.integrity(), "ok")
            self.assertEqual(self.draft_fingerprints(), draft)
            self.restart()
            after, after_versions = self.published()
            # The publish either happened whole or not at all.
            self.assertIn(after, (before, before + 1))
            self.assertEqual(after_versions, list(range(1, after + 1)))
            self.assert_serves(heavy_fix)
            outcomes.append(after - before)
        # A publish after all that works.
        v = self.admin.Publish(a.PublishRequest(venue_id="mall", note="after"),
                               metadata=self.auth(), timeout=120)
        self.assertEqual(v.version, self.published()[0])
        print(f"publish takes {publish_s:.2f} s; killed at 10..300% of it: "
              f"{outcomes.count(0)} rolled back, {outcomes.count(1)} completed", flush=True)

    # --- disk full during upload -------------------------------------------------------------
    def test_disk_full_during_upload_is_resource_exhausted_and_keeps_serving(self):
        self.server.stop(base.signal.SIGKILL)
        small = os.path.join(self.dir, "small")
        os.makedirs(small)
        self.mount_or_skip("-t", "tmpfs", "-o", "size=3m", "tmpfs", small)
        self.mounts.append(small)
        self.db_dir = "small"
        self.restart()
        create_surveyed_venue(self, "mall")
        published = self.published()
        draft = self.draft_fingerprints()
        survey = heavy_survey(4000, 40)
        with self.assertRaises(self.grpc.RpcError) as e:
            self.upload(survey)
        self.assertEqual(e.exception.code(), self.grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("disk", e.exception.details())
        self.assert_serves()
        self.assertEqual(self.published(), published)
        self.assertEqual(self.draft_fingerprints(), draft)
        # Space again: the same upload goes through, and nothing earlier is missing.
        ok, why = mount("-o", "remount,size=256m", small)
        self.assertTrue(ok, why)
        self.upload(survey)
        self.assertEqual(self.draft_fingerprints(), draft + 4000)
        self.assertEqual(self.integrity(), "ok")

    # --- read-only store ---------------------------------------------------------------------
    def test_a_read_only_store_is_a_clear_start_up_error_and_loses_nothing(self):
        # (A mount turned read-only under a running xinsd does not stop its writes: its files
        # are open on the writable mount. So the fault is xinsd starting on a read-only store.)
        published = self.published()
        self.server.stop()
        var = os.path.join(self.dir, "var")
        self.mount_or_skip("--bind", var, var)
        self.mounts.append(var)
        ok, why = mount("-o", "remount,bind,ro", var)
        self.assertTrue(ok, why)
        s = base.Xinsd(self.dir, db=self.db_file()).start(expect_ready=False)
        s.proc.wait(timeout=30)
        time.sleep(0.1)
        self.assertNotEqual(s.proc.returncode, 0)
        self.assertIn("xins.db", s.log())
        self.assertIn("write permission", s.log())
        ok, why = mount("-o", "remount,bind,rw", var)
        self.assertTrue(ok, why)
        self.restart()
        self.assertEqual(self.published(), published)
        self.assert_serves()


if __name__ == "__main__":
    base.main()
