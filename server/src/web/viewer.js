// xins web viewer: draws a venue's floor plan from its stored GeoJSON and the live sessions'
// last estimates on it, polling GET /v1/sessions. Served by xinsd (no external resources).
//
// URL: /?venue=ID&floor=NAME&poll_ms=1000. The admin token (needed by /v1/venues and
// /v1/sessions) is typed into the token field, or given in the fragment (#token=...: fragments
// never reach the server, so it is never logged); it is kept in sessionStorage and sent as
// `authorization: Bearer ...`.
//
// GeoJSON -> floor frame, as the importer does (mapstore/include/xins/mapstore/geojson.h):
// the outline is the feature with properties.type "floor", else the first feature; with an
// extent W x H its outer rings' lon/lat bounding box maps linearly onto [0,W] x [0,H]; without
// one, an equirectangular projection about the south-west corner (R = 6371008.8 m).
(function () {
  "use strict";
  const R = 6371008.8;
  const DEG = Math.PI / 180;
  const SVG_NS = "http://www.w3.org/2000/svg";
  const params = new URLSearchParams(location.search);
  const pollMs = Math.max(200, Number(params.get("poll_ms")) || 1000);
  const $ = (id) => document.getElementById(id);
  const state = { venue: null, floors: [], floor: null, frame: null, polls: 0, timer: null,
                  trails: new Map() };  // session id -> recent [x, y] on the shown floor

  // ---- token ---------------------------------------------------------------------------
  const hash = new URLSearchParams(location.hash.slice(1));
  if (hash.get("token")) {
    sessionStorage.setItem("xins.token", hash.get("token"));
    history.replaceState(null, "", location.pathname + location.search);
  }
  const token = () => sessionStorage.getItem("xins.token") || "";
  $("token").value = token();
  $("token-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    sessionStorage.setItem("xins.token", $("token").value.trim());
    loadVenues();
  });

  function setStatus(text, error) {
    $("status").textContent = text;
    $("status").className = error ? "error" : "";
  }

  async function api(path) {
    const res = await fetch(path, { headers: { authorization: "Bearer " + token() },
                                    cache: "no-store" });
    const text = await res.text();
    if (!res.ok) {
      let msg = res.status + " " + res.statusText;
      try { msg = JSON.parse(text).error.message || msg; } catch (e) { /* not JSON */ }
      throw new Error(path.split("?")[0] + ": " + msg);
    }
    return text;
  }

  // ---- venues and floors ---------------------------------------------------------------
  async function loadVenues() {
    document.body.dataset.state = "loading";
    try {
      const list = JSON.parse(await api("/v1/venues?page_size=1000")).venues || [];
      const sel = $("venue");
      sel.replaceChildren(...list.map((v) => new Option(v.name ? v.name + " (" + v.id + ")" : v.id, v.id)));
      const want = params.get("venue");
      if (want && list.some((v) => v.id === want)) sel.value = want;
      if (!list.length) {
        setStatus("no venues yet");
        document.body.dataset.state = "ready";
        return;
      }
      await loadVenue(sel.value);
    } catch (e) {
      setStatus(e.message, true);
      document.body.dataset.state = "error";
    }
  }

  async function loadVenue(id) {
    const venue = JSON.parse(await api("/v1/venues/" + encodeURIComponent(id)));
    state.venue = venue;
    state.floors = (venue.floors || []).slice().sort(
        (a, b) => ((a.ordinal || 0) - (b.ordinal || 0)) || a.name.localeCompare(b.name));
    const sel = $("floor");
    sel.replaceChildren(...state.floors.map((f) => new Option(f.name, f.name)));
    const want = params.get("floor");
    if (want && state.floors.some((f) => f.name === want)) sel.value = want;
    if (!state.floors.length) {
      clearPlan();
      setStatus("venue " + id + " has no floors");
      document.body.dataset.state = "ready";
      return;
    }
    await loadFloor(sel.value);
  }

  async function loadFloor(name) {
    const floor = state.floors.find((f) => f.name === name);
    const version = Number(state.venue.floorsVersion || 0);
    const url = "/v1/venues/" + encodeURIComponent(state.venue.id) + "/floors/" +
                encodeURIComponent(name) + ".geojson?version=" + version;
    const geojson = JSON.parse(await api(url));
    state.floor = floor;
    state.trails.clear();
    state.frame = frameOf(geojson, floor.extent || {});
    drawFloor(geojson, state.frame);
    document.body.dataset.state = "ready";
    setStatus("venue " + state.venue.id + " v" + version + ", floor " + name +
              " (" + state.frame.W.toFixed(1) + " x " + state.frame.H.toFixed(1) + " m)");
    poll();
  }

  $("venue").addEventListener("change", (ev) => loadVenue(ev.target.value).catch((e) => setStatus(e.message, true)));
  $("floor").addEventListener("change", (ev) => loadFloor(ev.target.value).catch((e) => setStatus(e.message, true)));

  // ---- geometry ------------------------------------------------------------------------
  function features(geojson) {
    if (geojson.type === "FeatureCollection") return geojson.features || [];
    if (geojson.type === "Feature") return [geojson];
    return [];
  }
  function polygonsOf(geometry) {
    if (!geometry) return [];
    if (geometry.type === "Polygon") return [geometry.coordinates];
    if (geometry.type === "MultiPolygon") return geometry.coordinates;
    return [];
  }
  function linesOf(geometry) {
    if (!geometry) return [];
    if (geometry.type === "LineString") return [geometry.coordinates];
    if (geometry.type === "MultiLineString") return geometry.coordinates;
    return [];
  }

  function frameOf(geojson, extent) {
    const fs = features(geojson);
    let outline = fs.findIndex((f) => f.properties && f.properties.type === "floor");
    if (outline < 0) outline = 0;
    let lonMin = Infinity, lonMax = -Infinity, latMin = Infinity, latMax = -Infinity;
    for (const poly of polygonsOf(fs[outline] && fs[outline].geometry)) {
      for (const [lon, lat] of poly[0] || []) {
        lonMin = Math.min(lonMin, lon); lonMax = Math.max(lonMax, lon);
        latMin = Math.min(latMin, lat); latMax = Math.max(latMax, lat);
      }
    }
    const dlon = lonMax - lonMin, dlat = latMax - latMin;
    let kx, ky;
    if (extent.widthM > 0 && extent.heightM > 0) {
      kx = extent.widthM / dlon; ky = extent.heightM / dlat;
    } else {
      kx = R * Math.cos(latMin * DEG) * DEG; ky = R * DEG;
    }
    return { outline, lon0: lonMin, lat0: latMin, kx, ky, W: dlon * kx, H: dlat * ky };
  }

  // Floor frame (x east, y north) -> SVG user units (y down).
  const sx = (f, x) => x;
  const sy = (f, y) => f.H - y;
  function toSvg(f, lon, lat) {
    return [sx(f, (lon - f.lon0) * f.kx), sy(f, (lat - f.lat0) * f.ky)];
  }
  function ringPath(f, ring, close) {
    return ring.map((p, i) => {
      const [x, y] = toSvg(f, p[0], p[1]);
      return (i ? "L" : "M") + x.toFixed(3) + " " + y.toFixed(3);
    }).join("") + (close ? "Z" : "");
  }

  function el(name, attrs) {
    const e = document.createElementNS(SVG_NS, name);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
    return e;
  }

  function clearPlan() {
    $("floor-layer").replaceChildren();
    $("session-layer").replaceChildren();
  }

  function drawFloor(geojson, f) {
    const layer = $("floor-layer");
    layer.replaceChildren();
    const pad = Math.max(f.W, f.H) * 0.03;
    $("plan").setAttribute("viewBox", [-pad, -pad, f.W + 2 * pad, f.H + 2 * pad].map((v) => v.toFixed(3)).join(" "));
    const fs = features(geojson);
    const order = [f.outline].concat(fs.map((_, i) => i).filter((i) => i !== f.outline));
    for (const i of order) {
      const feature = fs[i];
      if (!feature) continue;
      const props = feature.properties || {};
      const cls = i === f.outline ? "outline" : props["xins:landmark"] ? "landmark" : "obstacle";
      for (const poly of polygonsOf(feature.geometry)) {
        const d = poly.map((ring) => ringPath(f, ring, true)).join("");
        const path = el("path", { d, class: cls, "fill-rule": "evenodd", "data-feature": i });
        if (props.name || props.type) path.appendChild(el("title")).textContent = props.name || props.type;
        layer.appendChild(path);
      }
      for (const line of linesOf(feature.geometry)) {
        layer.appendChild(el("path", { d: ringPath(f, line, false), class: "wall", "data-feature": i }));
      }
    }
  }

  // ---- sessions ------------------------------------------------------------------------
  function hue(id) {
    let h = 0;
    for (const c of id) h = (h * 31 + c.charCodeAt(0)) % 360;
    return h;
  }

  async function poll() {
    clearTimeout(state.timer);
    if (!state.venue) return;
    try {
      const body = JSON.parse(await api("/v1/sessions?venue_id=" + encodeURIComponent(state.venue.id)));
      drawSessions(body.sessions || []);
    } catch (e) {
      setStatus(e.message, true);
    } finally {
      state.polls += 1;
      document.body.dataset.polls = String(state.polls);
      state.timer = setTimeout(poll, pollMs);
    }
  }

  function drawSessions(sessions) {
    const f = state.frame;
    const layer = $("session-layer");
    layer.replaceChildren();
    const rows = [];
    const dotR = Math.max(0.25, Math.max(f.W, f.H) / 90);
    const now = Date.now();
    const live = new Set(sessions.map((s) => s.sessionId));
    for (const id of state.trails.keys()) if (!live.has(id)) state.trails.delete(id);
    for (const s of sessions) {
      const e = s.lastEstimate;
      const age = s.lastEstimateUnixMs ? ((now - Number(s.lastEstimateUnixMs)) / 1000).toFixed(1) + " s" : "-";
      rows.push([s.sessionId.slice(0, 8), s.deviceModel || s.transport, e ? e.floor : "-",
                 e ? e.xM.toFixed(1) + ", " + e.yM.toFixed(1) : "no fix yet",
                 e ? e.uncertaintyM.toFixed(1) : "-", age]);
      if (!e || e.floor !== state.floor.name) continue;
      const color = "hsl(" + hue(s.sessionId) + ", 70%, 45%)";
      const x = sx(f, e.xM), y = sy(f, e.yM);
      const trail = state.trails.get(s.sessionId) || [];
      const lastPoint = trail[trail.length - 1];
      if (!lastPoint || lastPoint[0] !== x || lastPoint[1] !== y) trail.push([x, y]);
      if (trail.length > 100) trail.shift();
      state.trails.set(s.sessionId, trail);
      if (trail.length > 1) {
        layer.appendChild(el("polyline", { class: "trail", stroke: color,
                                           points: trail.map((p) => p.join(",")).join(" ") }));
      }
      const g = el("g", { class: "session", "data-session-id": s.sessionId,
                          "data-x-m": e.xM, "data-y-m": e.yM, "data-uncertainty-m": e.uncertaintyM,
                          "data-t-us": e.tUs });
      g.appendChild(el("circle", { class: "uncertainty", cx: x, cy: y,
                                   r: Math.max(0, e.uncertaintyM), fill: color, stroke: color }));
      const h = (e.headingDeg || 0) * DEG;
      g.appendChild(el("line", { class: "heading", x1: x, y1: y, x2: x + Math.sin(h) * dotR * 3,
                                 y2: y - Math.cos(h) * dotR * 3, stroke: color }));
      g.appendChild(el("circle", { class: "dot", cx: x, cy: y, r: dotR, fill: color }));
      g.appendChild(el("title")).textContent = s.sessionId + " (" + (s.deviceModel || s.transport) + ")";
      layer.appendChild(g);
    }
    $("session-count").textContent = String(sessions.length);
    const tbody = $("sessions").tBodies[0];
    tbody.replaceChildren(...rows.map((r) => {
      const tr = document.createElement("tr");
      for (const c of r) tr.appendChild(document.createElement("td")).textContent = c;
      return tr;
    }));
  }

  if (token()) {
    loadVenues();
  } else {
    setStatus("enter the admin token to list venues and sessions");
    document.body.dataset.state = "needs-token";
  }
})();
