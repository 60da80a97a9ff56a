"""Shared pieces of the integration tests that need a localisable venue.

A 20 m x 20 m square floor (xinsd_test.SQUARE_FLOOR, with a 4 m shop in the middle) and a
synthetic WiFi survey: four APs near the corners whose RSSI falls off with distance
(log-distance path loss), fingerprinted on a 2 m grid outside the shop. Scans made with the
same model at a point localise near that point, so positions in the tests are known.
"""
import http.client
import json
import math
import urllib.parse

import xinsd_test as base

APS = {  # BSSID -> (x, y) in meters
    "02:00:00:00:00:01": (1.0, 1.0),
    "02:00:00:00:00:02": (19.0, 1.0),
    "02:00:00:00:00:03": (19.0, 19.0),
    "02:00:00:00:00:04": (1.0, 19.0),
    "02:00:00:00:00:05": (10.0, 2.0),
}


def rssi_at(x, y, ap_xy):
    d = max(1.0, math.hypot(x - ap_xy[0], y - ap_xy[1]))
    return int(round(-35 - 25 * math.log10(d)))


def wifi_scan(x, y, t_us):
    c = base.pb["common_pb2"]
    return c.WifiScan(t_us=t_us, aps=[c.WifiAp(bssid=b, rssi_dbm=rssi_at(x, y, xy),
                                               frequency_mhz=2437)
                                      for b, xy in APS.items()])


def in_shop(x, y):
    return 7.5 <= x <= 12.5 and 7.5 <= y <= 12.5


def survey_points():
    return [(x, y) for x in range(1, 20, 2) for y in range(1, 20, 2) if not in_shop(x, y)]


def create_surveyed_venue(test, vid, surveyed=True):
    """Creates vid with floor F1 (20 x 20 m) and, if surveyed, the WiFi survey; publishes."""
    a = base.pb["admin_pb2"]
    test.create_venue(vid)
    f = a.Floor(venue_id=vid, name="F1", geojson=base.SQUARE_FLOOR,
                extent=a.FloorExtent(width_m=20, height_m=20))
    test.admin.PutFloor(a.PutFloorRequest(floor=f), metadata=test.auth(), timeout=10)
    if surveyed:
        upload_survey(test, vid)
    test.admin.Publish(a.PublishRequest(venue_id=vid, note="fixture"), metadata=test.auth(),
                       timeout=30)


def box(x0, y0, x1, y1):
    """A GeoJSON Polygon of the rectangle x0..x1, y0..y1 (meters) of a 20 x 20 m floor whose
    outline is box(0, 0, 20, 20) (1e-5 degrees a meter, as SQUARE_FLOOR)."""
    c = [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]
    return {"type": "Polygon", "coordinates": [[[x * 1e-5, y * 1e-5] for x, y in c]]}


def feature(geometry, **properties):
    return {"type": "Feature", "properties": properties, "geometry": geometry}


def create_two_floor_venue(test, vid):
    """Creates vid with floors F1 and F2 (20 x 20 m each), stairs joining them in their
    south-west corners (2..4 m), the WiFi survey of F1, and publishes. F1 has the "Tea House"
    (place "tea", category cafe) at 8..12 m; F2 a toilet ("wc-up", 15..19 x 15..19 m)."""
    import json
    from google.protobuf import wrappers_pb2
    a = base.pb["admin_pb2"]
    test.create_venue(vid)
    floors = {
        "F1": [feature(box(0, 0, 20, 20), type="floor"),
               feature(box(8, 8, 12, 12), name="Tea House", **{"xins:id": "tea",
                                                                "xins:category": "cafe"})],
        "F2": [feature(box(0, 0, 20, 20), type="floor"),
               feature(box(15, 15, 19, 19), **{"xins:id": "wc-up", "xins:category": "toilet"})],
    }
    for ordinal, (name, fs) in enumerate(floors.items()):
        test.admin.PutFloor(a.PutFloorRequest(floor=a.Floor(
            venue_id=vid, name=name, ordinal=wrappers_pb2.Int32Value(value=ordinal),
            geojson=json.dumps({"type": "FeatureCollection", "features": fs}),
            extent=a.FloorExtent(width_m=20, height_m=20))), metadata=test.auth(), timeout=10)
    for name, other in (("F1", "F2"), ("F2", "F1")):
        test.admin.PutLandmark(a.PutLandmarkRequest(landmark=a.Landmark(
            venue_id=vid, id="stairs-" + name, floor=name, kind=a.Landmark.KIND_STAIRS,
            geojson=json.dumps(box(2, 2, 4, 4)), connects_floors=[other])),
            metadata=test.auth(), timeout=10)
    upload_survey(test, vid)
    test.admin.Publish(a.PublishRequest(venue_id=vid, note="fixture"), metadata=test.auth(),
                       timeout=30)


def upload_survey(test, vid):
    """Uploads two scans at each survey point of F1."""
    a = base.pb["admin_pb2"]
    fps = []
    t = 1_600_000_000_000_000
    for i, (x, y) in enumerate(survey_points()):
        for k in range(2):  # two scans per point
            fps.append(a.Fingerprint(floor="F1", x_m=x, y_m=y, position_sigma_m=0.5,
                                     wifi=wifi_scan(x, y, t + (2 * i + k) * 1_000_000)))
    reqs = [a.UploadSurveyRequest(header=a.SurveyHeader(venue_id=vid, source="synthetic",
                                                        device_model="Test Phone")),
            a.UploadSurveyRequest(chunk=a.FingerprintChunk(fingerprints=fps))]
    resp = test.admin.UploadSurvey(iter(reqs), metadata=test.auth(), timeout=30)
    test.assertEqual(resp.fingerprints, len(fps))


def http_json(base_url, method, path, body=None, token=None, raw=None, source=None,
              headers=None):
    """(status, parsed JSON or text, headers) with the standard library's http.client; from
    the local address `source` (e.g. "127.0.0.2") when given, with `headers` added."""
    u = urllib.parse.urlparse(base_url)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=30,
                                      source_address=(source, 0) if source else None)
    headers = dict(headers or {})
    data = None
    if raw is not None:
        data = raw.encode() if isinstance(raw, str) else raw
    elif body is not None:
        data = json.dumps(body).encode()
    if data is not None:
        headers["content-type"] = "application/json"
    if token:
        headers["authorization"] = f"Bearer {token}"
    conn.request(method, path, body=data, headers=headers)
    resp = conn.getresponse()
    text = resp.read().decode()
    conn.close()
    try:
        parsed = json.loads(text)
    except ValueError:
        parsed = text
    return resp.status, parsed, dict((k.lower(), v) for k, v in resp.getheaders())


def metric_total(base_url, name, labels=""):
    """The sum of /metrics' samples of family `name` whose labels begin with `labels`
    ('limit="x"', or several, comma-separated, in the order xinsd writes them); all of the
    family's samples when `labels` is empty."""
    _, text, _ = http_json(base_url, "GET", "/metrics")
    total = 0.0
    for line in text.splitlines():
        sample, _, value = line.rpartition(" ")
        family, _, rest = sample.partition("{")
        if family != name:
            continue
        have = rest.rstrip("}")
        if not labels or have == labels or have.startswith(labels + ","):
            total += float(value)
    return total


def create_sim_venue(test, vid, bin_dir, workdir):
    """Builds the simulator's venue (xins-sim venue: the paper's 5.35 m x 13.35 m block, two
    floors) in vid with xins-survey import-ilc from two simulated survey walks on F1, and
    returns the path of a third simulated walk (ILC 2.0 trace with waypoints) to replay."""
    import os
    import subprocess

    def run(*cmd):
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        test.assertEqual(r.returncode, 0, f"{' '.join(cmd)}:\n{r.stdout}\n{r.stderr}")
        return r

    site = os.path.join(workdir, "sim-site")
    os.makedirs(workdir, exist_ok=True)
    run(os.path.join(bin_dir, "xins-sim"), "venue", site)
    traces = os.path.join(site, "F1", "traces")
    os.makedirs(traces, exist_ok=True)
    for seed, direction in ((1, "cw"), (2, "ccw")):
        run(os.path.join(bin_dir, "xins-sim"), "walk", "--seed", str(seed), "--direction",
            direction, "--out", os.path.join(traces, f"survey{seed}.txt.gz"))
    run(os.path.join(bin_dir, "xins-survey"), "import-ilc", "--server", test.server.grpc,
        "--token-file", test.server.token_file, "--venue", vid, site)
    walk = os.path.join(workdir, "walk7.txt.gz")
    run(os.path.join(bin_dir, "xins-sim"), "walk", "--seed", "7", "--out", walk)
    return walk
