#!/usr/bin/python3
"""A minimal xins client in Python (Debian's python3-grpcio), reading a recorded ILC 2.0 trace.

  (a) Locator.Locate with the trace's first WiFi scan: a one-shot WiFi fix.
  (b) Locator.Track: a start message, then the first --seconds of the trace as 200 ms sensor
      batches (accelerometer, gyroscope, magnetometer, WiFi); prints what the server sends back.

    python3 -m grpc_tools.protoc ...        # or let this script do it (see xins_stubs.py)
    clients/python/xins_example.py --server 127.0.0.1:50051 --venue demo \\
        --trace ../shared/data/ilc20/site2/F1/traces/5dd35c7327889b0006b76850.txt.gz

The stubs are generated into --stubs-dir (default build/python) when missing or older than
proto/. Output: one JSON
object per line, {"locate": {...}}, {"started": {...}}, {"estimate": {...}}, {"revised": {...}},
{"smoothed": N}, ...; exit 0 when
the stream ended OK, 1 on a gRPC error (the status is printed). A stream that breaks with
UNAVAILABLE or CANCELLED (a fleet's replica drained or died) is resumed, on whichever replica the address
leads to (track()).
"""
import argparse
import gzip
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import xins_stubs  # noqa: E402

IMU = {"TYPE_ACCELEROMETER": "accelerometer", "TYPE_GYROSCOPE": "gyroscope",
       "TYPE_MAGNETIC_FIELD": "magnetometer"}


def read_trace(path, seconds):
    """(header model, [(t_ms, kind, fields)]) of the first `seconds` of an ILC 2.0 trace."""
    opener = gzip.open if path.endswith(".gz") else open
    model, rows, t0 = "unknown", [], None
    with opener(path, "rt", encoding="utf-8", errors="replace") as f:
        for line in f:
            p = line.rstrip("\n").split("\t")
            if p[0] == "#":
                model = next((x[6:] for x in p if x.startswith("Model:")), model)
                continue
            if len(p) < 3 or not p[0].isdigit() or p[1] not in (*IMU, "TYPE_WIFI"):
                continue
            t = int(p[0])
            t0 = t if t0 is None else t0
            if t - t0 > seconds * 1000:
                break
            rows.append((t, p[1], p[2:]))
    return model, rows


def wifi_scans(pb, rows):
    """WifiScan messages, one per distinct TYPE_WIFI time stamp (ILC: one scan)."""
    c = pb["common_pb2"]
    scans = {}
    for t, kind, f in rows:
        if kind == "TYPE_WIFI" and len(f) >= 5:  # ssid, bssid, rssi, frequency, last seen
            ap = c.WifiAp(ssid=f[0], bssid=f[1], rssi_dbm=int(f[2]), frequency_mhz=int(f[3]),
                          last_seen_us=int(f[4]) * 1000)
            scans.setdefault(t, c.WifiScan(t_us=t * 1000)).aps.append(ap)
    return [scans[t] for t in sorted(scans)]


def batches(pb, rows, batch_ms=200):
    """SensorBatch messages covering consecutive batch_ms windows."""
    l, c = pb["locator_pb2"], pb["common_pb2"]
    scans = {s.t_us // 1000: s for s in wifi_scans(pb, rows)}
    out, current, end = [], None, None
    for t, kind, f in rows:
        if current is None or t >= end:
            current = l.SensorBatch(seq=len(out) + 1)
            end = t + batch_ms
            out.append(current)
        if kind in IMU:
            getattr(current, IMU[kind]).append(
                c.Vector3Sample(t_us=t * 1000, x=float(f[0]), y=float(f[1]), z=float(f[2])))
        elif t in scans:
            current.wifi.append(scans.pop(t))
    return out


def estimate_json(e):
    return {"t_us": e.t_us, "floor": e.floor, "x_m": round(e.x_m, 3), "y_m": round(e.y_m, 3),
            "heading_deg": round(e.heading_deg, 1), "uncertainty_m": round(e.uncertainty_m, 2),
            "next_wifi_scan_delay_ms": e.next_wifi_scan_delay_ms}


def print_response(l, resp):
    kind = resp.WhichOneof("kind")
    if kind == "started":
        s = resp.started
        print(json.dumps({"started": {"session_id": s.session_id, "map_version": s.map_version,
                                      "mode": l.TrackMode.Name(s.mode),
                                      "step_scale": s.step_scale, "resumed": s.resumed}}))
    elif kind == "estimate" and resp.estimate.revised:
        # A fixed-lag smoothed revision of an earlier moment (TrackOptions.smoothing_lag_s).
        print(json.dumps({"revised": estimate_json(resp.estimate.estimate),
                          "batch_seq": resp.estimate.batch_seq}))
    elif kind == "estimate":
        print(json.dumps({"estimate": estimate_json(resp.estimate.estimate),
                          "batch_seq": resp.estimate.batch_seq}))
    elif kind == "smoothed":
        # The last response: the whole walk smoothed.
        print(json.dumps({"smoothed": len(resp.smoothed.estimates)}))
    elif kind == "warning":
        print(json.dumps({"warning": resp.warning.message}))


def track(grpc, stub, l, start, all_batches, max_resumes=8):
    """One Track session over all_batches. When the stream breaks with UNAVAILABLE or
    CANCELLED (a replica drained or died, the network dropped), it resumes the session with
    its id and token through the same address (a balancer picks a replica that can restore
    it), and sends the batches after TrackStarted.resume_from_seq again; answers it printed
    before are not printed twice. Any other error is raised."""
    import threading
    import time
    session, delivered, backoff = None, 0, 0.2
    for attempt in range(max_resumes + 1):
        started, resume_from = threading.Event(), [0]
        redelivered = delivered

        def requests():
            if session is None:
                yield l.TrackRequest(start=start)
            else:
                yield l.TrackRequest(start=l.TrackStart(resume_session_id=session[0],
                                                        resume_token=session[1]))
            if not started.wait(60):
                return
            for b in all_batches:
                if b.seq > resume_from[0]:
                    yield l.TrackRequest(batch=b)
        try:
            for resp in stub.Track(requests(), timeout=120):
                kind = resp.WhichOneof("kind")
                if kind == "started":
                    session = (resp.started.session_id, resp.started.resume_token)
                    resume_from[0] = resp.started.resume_from_seq if resp.started.resumed else 0
                    started.set()
                elif kind == "checkpoint":
                    continue  # this client keeps every batch; nothing to drop
                elif kind in ("estimate", "warning"):
                    seq = getattr(resp, kind).batch_seq
                    if seq <= redelivered:
                        continue  # answered before the resume, printed then
                    delivered = max(delivered, seq)
                print_response(l, resp)
            return
        except grpc.RpcError as e:
            # CANCELLED, which this client never does itself: a proxy reset the stream (HAProxy
            # does when its replica goes away).
            broken = e.code() in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.CANCELLED)
            if not broken or session is None or attempt == max_resumes:
                raise
            print(f"xins_example: {e.details()}; resuming the session", file=sys.stderr)
            time.sleep(backoff)
            backoff = min(5.0, backoff * 2)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--server", default="127.0.0.1:50051")
    ap.add_argument("--venue", required=True)
    ap.add_argument("--trace", required=True, help="ILC 2.0 trace (.txt or .txt.gz)")
    ap.add_argument("--seconds", type=float, default=30, help="how much of the trace to stream")
    ap.add_argument("--stubs-dir", default=os.path.join(REPO, "build", "python"))
    ap.add_argument("--proto-dir", default=os.path.join(REPO, "proto"))
    args = ap.parse_args()

    import grpc  # python3-grpcio
    stub_file = os.path.join(args.stubs_dir, "xins", "v1", "locator_pb2_grpc.py")
    protos = [os.path.join(args.proto_dir, "xins", "v1", p) for p in xins_stubs.PROTOS]
    if (not os.path.exists(stub_file) or
            max(os.path.getmtime(p) for p in protos) > os.path.getmtime(stub_file)):
        xins_stubs.generate(args.proto_dir, args.stubs_dir)  # missing or older than proto/
    pb = xins_stubs.load(args.stubs_dir)
    l = pb["locator_pb2"]

    model, rows = read_trace(args.trace, args.seconds)
    scans = wifi_scans(pb, rows)
    if not scans:
        sys.exit(f"xins_example: no TYPE_WIFI lines in the first {args.seconds} s of {args.trace}")
    stub = pb["locator_pb2_grpc"].LocatorStub(grpc.insecure_channel(args.server))

    try:
        # (a) One-shot WiFi fix.
        r = stub.Locate(l.LocateRequest(venue_id=args.venue, device_model=model, wifi=scans[0]),
                        timeout=30)
        print(json.dumps({"locate": estimate_json(r.estimate), "map_version": r.map_version}))

        # (b) A tracking session: start first, then the batches; responses stream back.
        start = l.TrackStart(venue_id=args.venue, device_id="python-example",
                             device_model=model,
                             options=l.TrackOptions(mode=l.TRACK_MODE_FULL, seed=1))
        track(grpc, stub, l, start, batches(pb, rows))
    except grpc.RpcError as e:
        print(f"xins_example: {e.code().name}: {e.details()}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
