#!/usr/bin/env python3
"""Browser test of the web viewer: real xinsd, real headless Chromium (Debian's `chromium`).

xinsd runs on port 0 with a surveyed venue; a Locator.Track session over gRPC (Python grpcio)
moves between two WiFi positions. Chromium is driven through its own DevTools protocol
(python3-websocket). The test loads the viewer page, checks that the floor plan is drawn in the
floor's frame (outline 20 x 20 m, the 4 m shop at its place), sees the session's dot at the
first estimate, then move to the second on the next poll, and saves a screenshot (PNG). A
second test draws a route across two floors (the URL's from/to, a floor button, a click on a
shop) and a guided session's route, the sessions streamed as server-sent events; screenshots.

    viewer_browser_test.py --xinsd build/bin/xinsd --proto-dir proto --out-dir DIR

Exit code 77 (ctest SKIP_RETURN_CODE) only when Chromium is missing or cannot start here; the
reason is printed.
"""
import base64
import json
import math
import os
import queue
import shutil
import signal
import subprocess
import sys
import time
import unittest
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import xinsd_test as base  # noqa: E402
from xins_fixture import create_surveyed_venue, create_two_floor_venue, wifi_scan  # noqa: E402

SKIP = 77
SKIPPED = None  # the reason, when Chromium cannot run
T0 = 1_700_000_000_000_000
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--hide-scrollbars",
                  "--window-size=1280,800", "--remote-debugging-port=0"]


class ChromiumUnavailable(Exception):
    pass


class Chromium:
    """One headless Chromium with a fresh profile, driven over the DevTools protocol."""

    def __init__(self, workdir):
        self.profile = os.path.join(workdir, "chromium-profile")
        os.makedirs(self.profile)
        self.proc = None
        self.ws = None
        self.next_id = 0

    def start(self, timeout=30):
        binary = shutil.which("chromium") or shutil.which("chromium-browser")
        if not binary:
            raise ChromiumUnavailable("no chromium binary on PATH (Debian package `chromium`; "
                                      "scripts/install-deps.sh installs it)")
        try:
            import websocket  # python3-websocket
        except ImportError as e:
            raise ChromiumUnavailable(f"python3-websocket is not installed: {e}")
        self.stderr = open(os.path.join(self.profile, "..", "chromium.log"), "w")
        self.proc = subprocess.Popen(
            [binary] + CHROMIUM_FLAGS + [f"--user-data-dir={self.profile}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=self.stderr, start_new_session=True)
        port_file = os.path.join(self.profile, "DevToolsActivePort")
        deadline = time.time() + timeout
        while not os.path.exists(port_file) or os.path.getsize(port_file) == 0:
            if self.proc.poll() is not None or time.time() > deadline:
                self.stderr.flush()
                with open(self.stderr.name) as f:
                    log = f.read()[-3000:]
                raise ChromiumUnavailable(
                    f"chromium did not open its DevTools port (exit code {self.proc.poll()}):\n"
                    f"{log}")
            time.sleep(0.1)
        time.sleep(0.2)
        with open(port_file) as f:
            port = int(f.readline().strip())
        pages = []
        while time.time() < deadline and not pages:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            if not pages:
                time.sleep(0.1)
        if not pages:
            raise AssertionError("chromium has no page target")
        self.ws = websocket.create_connection(pages[0]["webSocketDebuggerUrl"], timeout=30,
                                              suppress_origin=True)
        self.send("Page.enable")
        self.send("Runtime.enable")
        return self

    def send(self, method, **params):
        self.next_id += 1
        my_id = self.next_id
        self.ws.send(json.dumps({"id": my_id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == my_id:
                if "error" in msg:
                    raise AssertionError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            if msg.get("method") == "Runtime.exceptionThrown":
                self.exceptions.append(msg["params"])

    exceptions = []

    def eval(self, expression):
        r = self.send("Runtime.evaluate", expression=expression, returnByValue=True,
                      awaitPromise=True)
        if "exceptionDetails" in r:
            raise AssertionError(f"{expression}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def wait_for(self, expression, timeout=20, what=None):
        deadline = time.time() + timeout
        value = None
        while time.time() < deadline:
            value = self.eval(expression)
            if value:
                return value
            time.sleep(0.1)
        status = self.eval("document.getElementById('status').textContent")
        raise AssertionError(f"timed out waiting for {what or expression}; last value "
                             f"{value!r}; page status: {status!r}")

    def stop(self):
        if self.ws:
            self.ws.close()
        if self.proc and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)
        if self.proc:
            self.stderr.close()


# The session's drawn state: data attributes (meters) and the dot's place on screen (pixels).
DOT_JS = """(() => {
  const g = document.querySelector('#session-layer g.session[data-session-id="%s"]');
  if (!g) return null;
  const dot = g.querySelector('circle.dot'), unc = g.querySelector('circle.uncertainty');
  const b = dot.getBoundingClientRect();
  return {x: +g.dataset.xM, y: +g.dataset.yM, u: +g.dataset.uncertaintyM,
          r: +unc.getAttribute('r'), px: b.x + b.width / 2, py: b.y + b.height / 2,
          tUs: g.dataset.tUs, polls: +document.body.dataset.polls};
})()"""


class ViewerBrowserTest(base.XinsdFixture, unittest.TestCase):
    dir_prefix = "viewer_browser_test_"

    def setUp(self):
        super().setUp()
        self.browser = Chromium(self.dir)
        try:
            self.browser.start()
        except ChromiumUnavailable as e:
            global SKIPPED
            SKIPPED = f"headless Chromium cannot run here: {e}"
            self.tearDown()
            self.skipTest(SKIPPED)

    def tearDown(self):
        self.browser.stop()
        super().tearDown()

    def next_estimate(self, stream):
        for r in stream:
            if r.HasField("estimate"):
                return r.estimate.estimate
        raise AssertionError("the Track stream ended without an estimate")

    def test_viewer_draws_the_floor_and_a_moving_session(self):
        l = base.pb["locator_pb2"]
        create_surveyed_venue(self, "mall")
        requests = queue.Queue()
        requests.put(l.TrackRequest(start=l.TrackStart(
            venue_id="mall", device_id="walker", device_model="Browser Test Phone",
            options=l.TrackOptions(mode=l.TRACK_MODE_WIFI_ONLY))))
        stream = self.locator.Track(iter(requests.get, None), timeout=60)
        sid = next(stream).started.session_id
        requests.put(l.TrackRequest(batch=l.SensorBatch(seq=1, wifi=[wifi_scan(4, 4, T0)])))
        first = self.next_estimate(stream)

        b = self.browser
        # Polling (the stream has its own test below).
        b.send("Page.navigate", url=f"{self.server.http}/?venue=mall&floor=F1&poll_ms=250"
                                    f"&transport=poll#token={self.token}")
        b.wait_for("document.body && document.body.dataset.state === 'ready'", what="the floor")
        # The floor plan, in the floor's frame: outline 20 x 20 m, the shop 4 x 4 m at (8, 8).
        plan = b.eval("""(() => {
          const box = (el) => { const b = el.getBBox(); return [b.x, b.y, b.width, b.height]; };
          const outline = document.querySelector('#floor-layer path.outline');
          const shops = [...document.querySelectorAll('#floor-layer path.obstacle')];
          const r = document.getElementById('plan').getBoundingClientRect();
          return {outline: outline && box(outline), shops: shops.map(box),
                  svg: [r.width, r.height], venue: document.getElementById('venue').value,
                  floor: document.getElementById('floor').value,
                  stored: sessionStorage.getItem('xins.token') !== null, url: location.href};
        })()""")
        self.assertEqual((plan["venue"], plan["floor"]), ("mall", "F1"))
        for got, want in zip(plan["outline"], [0, 0, 20, 20]):
            self.assertAlmostEqual(got, want, delta=0.01, msg=plan)
        self.assertEqual(len(plan["shops"]), 1, plan)
        # SVG y grows downwards: the shop's north edge (y = 12 m) is at 20 - 12 = 8.
        for got, want in zip(plan["shops"][0], [8, 8, 4, 4]):
            self.assertAlmostEqual(got, want, delta=0.01, msg=plan)
        self.assertGreater(min(plan["svg"]), 300)
        self.assertTrue(plan["stored"])
        self.assertNotIn(self.token, plan["url"])  # the fragment is cleared from the URL

        dot1 = b.wait_for(DOT_JS % sid, what="the session's dot")
        self.assertAlmostEqual(dot1["x"], first.x_m, places=6)
        self.assertAlmostEqual(dot1["y"], first.y_m, places=6)
        self.assertAlmostEqual(dot1["r"], first.uncertainty_m, places=6)
        self.assertGreater(dot1["r"], 0)

        requests.put(l.TrackRequest(batch=l.SensorBatch(
            seq=2, wifi=[wifi_scan(16, 15, T0 + 2_000_000)])))
        second = self.next_estimate(stream)
        self.assertGreater(math.hypot(second.x_m - first.x_m, second.y_m - first.y_m), 5)
        dot2 = b.wait_for(f"(() => {{ const d = {DOT_JS % sid}; "
                          f"return d && d.tUs === '{second.t_us}' ? d : null; }})()",
                          what="the dot to move")
        self.assertAlmostEqual(dot2["x"], second.x_m, places=6)
        self.assertAlmostEqual(dot2["y"], second.y_m, places=6)
        self.assertGreater(dot2["polls"], dot1["polls"])
        # On screen: east is right, north is up.
        self.assertGreater(dot2["px"] - dot1["px"], 50, (dot1, dot2))
        self.assertLess(dot2["py"] - dot1["py"], -50, (dot1, dot2))
        rows = b.eval("document.querySelectorAll('#sessions tbody tr').length")
        self.assertEqual(rows, 1)
        self.assertEqual(b.eval("document.body.dataset.transport"), "poll")
        self.assertEqual(b.exceptions, [])

        self.screenshot("viewer.png")

        requests.put(None)
        list(stream)
        self.assertNotIn(self.token, self.server.log())


    def screenshot(self, name):
        shot = self.browser.send("Page.captureScreenshot", format="png")
        png = base64.b64decode(shot["data"])
        self.assertTrue(png.startswith(b"\x89PNG\r\n\x1a\n"))
        os.makedirs(base.ARGS.out_dir, exist_ok=True)
        path = os.path.join(base.ARGS.out_dir, name)
        with open(path, "wb") as f:
            f.write(png)
        print(f"screenshot: {path} ({len(png)} bytes)", flush=True)
        self.assertGreater(len(png), 10000)

    def test_viewer_draws_a_route_on_every_floor_it_crosses_and_a_guided_session(self):
        l = base.pb["locator_pb2"]
        create_two_floor_venue(self, "tower")
        b = self.browser
        # A route given in the URL, from F1's south-east to the toilet upstairs: by the stairs.
        b.send("Page.navigate", url=f"{self.server.http}/?venue=tower&floor=F1&poll_ms=250"
                                    f"&from=F1,17,3&to=place:wc-up#token={self.token}")
        b.wait_for("document.body && document.body.dataset.route === 'ready'", what="the route")
        legs_js = """(() => [...document.querySelectorAll('#route-layer polyline.route')].map(
            (p) => +p.dataset.leg))()"""
        self.assertEqual(b.eval(legs_js), [0])  # F1's leg on F1
        info = b.eval("""(() => ({
            text: document.getElementById('route-info').textContent,
            floors: [...document.querySelectorAll('#route-info button')].map((b) => b.dataset.floor),
            steps: [...document.querySelectorAll('#route-steps li')].map((li) => li.textContent),
            marks: ['route-start', 'route-goal', 'route-connector'].map(
                (c) => document.querySelectorAll('#route-layer .' + c).length)}))()""")
        self.assertEqual(info["floors"], ["F1", "F2"], info)
        self.assertIn(" m, about ", info["text"])
        self.assertTrue(any("take the stairs up to F2" in t for t in info["steps"]), info)
        self.assertEqual(info["marks"], [1, 0, 1], info)  # the start and the stairs on F1
        self.screenshot("viewer-route-F1.png")
        # Its floor button shows the second leg on F2, ending at the goal.
        b.eval("document.querySelector('#route-info button[data-floor=\"F2\"]').click()")
        b.wait_for(f"JSON.stringify({legs_js}) === '[1]'", what="the F2 leg")
        self.assertEqual(b.eval("document.querySelectorAll('#route-layer .route-goal').length"), 1)
        self.screenshot("viewer-route-F2.png")

        # Back on F1, a click on the tea house routes there from the start.
        b.eval("""(() => { const f = document.getElementById('floor'); f.value = 'F1';
                          f.dispatchEvent(new Event('change')); })()""")
        b.wait_for(f"JSON.stringify({legs_js}) === '[0]' && "
                   "document.querySelectorAll('#floor-layer path.obstacle').length === 1",
                   what="F1 again")
        b.eval("""(() => { const shop = document.querySelector('#floor-layer path.obstacle');
            const r = shop.getBoundingClientRect();
            shop.dispatchEvent(new MouseEvent('click', {bubbles: true,
                clientX: r.x + r.width / 2, clientY: r.y + r.height / 2})); })()""")
        b.wait_for("document.getElementById('route-info').textContent.includes('Tea House')",
                   what="the route to the tea house")

        # A guided session (WiFi only) to the toilet upstairs: its route and next instruction.
        requests = queue.Queue()
        requests.put(l.TrackRequest(start=l.TrackStart(
            venue_id="tower", device_id="guided", device_model="Guided Phone",
            options=l.TrackOptions(mode=l.TRACK_MODE_WIFI_ONLY),
            destination=l.RouteEndpoint(place="wc-up"))))
        stream = self.locator.Track(iter(requests.get, None), timeout=60)
        sid = next(stream).started.session_id
        requests.put(l.TrackRequest(batch=l.SensorBatch(seq=1, wifi=[wifi_scan(16, 4, T0)])))
        for r in stream:
            if r.HasField("estimate"):
                self.assertTrue(r.estimate.HasField("guidance"), r)
                self.assertEqual(r.estimate.guidance.route.legs[-1].floor, "F2")
                break
        b.wait_for(f"!!document.querySelector('#session-layer polyline.guided"
                   f"[data-session-id=\"{sid}\"]')", what="the guided session's route")
        # The sessions come as server-sent events here, one every 250 ms.
        self.assertEqual(b.eval("document.body.dataset.transport"), "sse")
        events = b.eval("+document.body.dataset.polls")
        b.wait_for(f"+document.body.dataset.polls >= {events + 2}", what="two more events")
        row = b.wait_for("""(() => { const r = [...document.querySelectorAll('#sessions tbody tr')]
            .find((tr) => tr.textContent.includes('Guided Phone'));
            return r && r.lastChild.textContent; })()""", what="the guidance column")
        self.assertIn("m left", row)
        self.screenshot("viewer-guided.png")
        self.assertEqual(b.exceptions, [])
        requests.put(None)
        list(stream)


def main():
    program = base.main(("--out-dir",), exit=False)
    if SKIPPED:
        print(f"SKIP viewer_browser_test: {SKIPPED}", flush=True)
        sys.exit(SKIP)
    sys.exit(0 if program.result.wasSuccessful() else 1)


if __name__ == "__main__":
    main()
