// xins web viewer: draws a venue's floor plan from its stored GeoJSON and the live sessions'
// last estimates on it, from the server-sent events of GET /v1/sessions/stream (polling
// GET /v1/sessions when the stream breaks); routes to a place (POST /v1/venues/ID/route,
// the places from GET /v1/venues/ID/places), drawn on every floor they cross, and each guided
// session's route and next instruction. Served by xinsd (no external resources).
//
// URL: /?venue=ID&floor=NAME&poll_ms=1000[&from=FROM&to=TO][&transport=poll] (poll_ms: the
// stream's or the polling's interval; transport=poll: no stream, e.g. behind a proxy that
// buffers responses); FROM and TO are FLOOR,X,Y (meters),
// place:ID or category:NAME (to only), and route at once. A click on the
// floor sets the start, a click on a shop the goal. The admin token (needed by /v1/venues and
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
                  trails: new Map(),  // session id -> recent [x, y] on the shown floor
                  places: [], from: endpointOf(params.get("from")), to: endpointOf(params.get("to")),
                  route: null };
  const enc = encodeURIComponent;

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

  // A route end from its URL form (see the top), or null.
  function endpointOf(text) {
    if (!text) return null;
    if (text.startsWith("place:")) return { place: text.slice(6) };
    if (text.startsWith("category:")) return { category: text.slice(9) };
    const [floor, x, y] = text.split(",");
    if (floor && x !== undefined && y !== undefined && isFinite(+x) && isFinite(+y)) {
      return { point: { floor, xM: +x, yM: +y } };
    }
    return null;
  }

  async function api(path, body) {
    const init = { headers: { authorization: "Bearer " + token() }, cache: "no-store" };
    if (body !== undefined) {
      init.method = "POST";
      init.headers["content-type"] = "application/json";
      init.body = JSON.stringify(body);
    }
    const res = await fetch(path, init);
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
    await loadPlaces(id);
    await loadFloor(sel.value);
    if (state.from && state.to) await route();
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
    drawRoute();
    document.body.dataset.state = "ready";
    setStatus("venue " + state.venue.id + " v" + version + ", floor " + name +
              " (" + state.frame.W.toFixed(1) + " x " + state.frame.H.toFixed(1) + " m)");
    stream();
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
    $("route-layer").replaceChildren();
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

  // ---- places and routes ----------------------------------------------------------------
  async function loadPlaces(id) {
    state.places = [];
    state.route = null;
    let body = { places: [], categories: [] };
    try {
      body = JSON.parse(await api("/v1/venues/" + enc(id) + "/places?limit=1000"));
    } catch (e) { /* not published yet: no places, no routes */ }
    state.places = body.places || [];
    $("place-list").replaceChildren(...state.places.filter((p) => p.name).map((p) => new Option(p.name)));
    $("category").replaceChildren(new Option("or the nearest\u2026", ""),
        ...(body.categories || []).map((c) => new Option(c.category + " (" + c.places + ")", c.category)));
  }

  const placeName = (p) => p.name || p.id;
  function endText(e) {
    if (!e) return "not set";
    if (e.point) return e.point.floor + " (" + e.point.xM.toFixed(1) + ", " + e.point.yM.toFixed(1) + ")";
    if (e.place) {
      const p = state.places.find((q) => q.id === e.place);
      return p ? placeName(p) : e.place;
    }
    return "the nearest " + e.category;
  }
  function showEnds() {
    $("route-ends").textContent = "From " + endText(state.from) + " to " + endText(state.to) +
        ". Click the floor to set the start; click a shop to go there.";
  }

  async function route() {
    showEnds();
    if (!state.from || !state.to || !state.venue) return;
    document.body.dataset.route = "routing";
    try {
      state.route = JSON.parse(await api("/v1/venues/" + enc(state.venue.id) + "/route",
          { from: state.from, to: state.to, accessible: $("accessible").checked }));
      document.body.dataset.route = "ready";
    } catch (e) {
      state.route = null;
      document.body.dataset.route = "error";
      setStatus(e.message, true);
    }
    describeRoute();
    drawRoute();
  }

  function describeRoute() {
    const info = $("route-info"), steps = $("route-steps");
    info.replaceChildren();
    steps.replaceChildren();
    const r = state.route;
    if (!r) return;
    const minutes = Math.max(1, Math.round((r.etaS || 0) / 60));
    info.appendChild(document.createElement("div")).textContent =
        (r.lengthM || 0).toFixed(0) + " m, about " + minutes + " min" +
        (r.toPlace ? " to " + placeName(r.toPlace) : "");
    // One button a floor the route crosses, in walking order.
    for (const leg of r.legs || []) {
      const b = info.appendChild(document.createElement("button"));
      b.type = "button";
      b.textContent = leg.floor + (leg.viaKind ? " \u2192 " + leg.viaKind : "");
      b.dataset.floor = leg.floor;
      b.addEventListener("click", () => {
        $("floor").value = leg.floor;
        loadFloor(leg.floor).catch((e) => setStatus(e.message, true));
      });
    }
    for (const i of r.instructions || []) steps.appendChild(document.createElement("li")).textContent = i.text;
  }

  // The legs of `r` on the shown floor as polylines of class `cls` into `layer`; with markers
  // (start, goal, connectors) when `marks`.
  function drawLegs(layer, r, cls, attrs, marks) {
    const f = state.frame;
    const legs = r.legs || [];
    const dotR = Math.max(0.3, Math.max(f.W, f.H) / 80);
    legs.forEach((leg, k) => {
      if (leg.floor !== state.floor.name) return;
      const pts = (leg.points || []).map((p) => [sx(f, p.xM || 0), sy(f, p.yM || 0)]);
      if (!pts.length) return;
      layer.appendChild(el("polyline", Object.assign({ class: cls, "data-leg": k,
          points: pts.map((p) => p.join(",")).join(" ") }, attrs)));
      if (!marks) return;
      const last = pts[pts.length - 1];
      if (k === 0) layer.appendChild(el("circle", { class: "route-start", cx: pts[0][0], cy: pts[0][1], r: dotR }));
      if (k === legs.length - 1) {
        layer.appendChild(el("circle", { class: "route-goal", cx: last[0], cy: last[1], r: dotR }));
      } else {
        const c = el("rect", { class: "route-connector", x: last[0] - dotR, y: last[1] - dotR,
                               width: 2 * dotR, height: 2 * dotR });
        c.appendChild(el("title")).textContent = "take the " + leg.viaKind + " to " + legs[k + 1].floor;
        layer.appendChild(c);
      }
    });
  }

  function drawRoute() {
    const layer = $("route-layer");
    layer.replaceChildren();
    if (state.route && state.frame) drawLegs(layer, state.route, "route", {}, true);
  }

  // Floor meters of a click on the plan.
  function metersAt(ev) {
    const svg = $("plan");
    const pt = svg.createSVGPoint();
    pt.x = ev.clientX;
    pt.y = ev.clientY;
    const p = pt.matrixTransform(svg.getScreenCTM().inverse());
    return [p.x, state.frame.H - p.y];
  }

  $("plan").addEventListener("click", (ev) => {
    if (!state.frame || !state.floor) return;
    const [x, y] = metersAt(ev);
    const t = ev.target;
    if (t.classList && (t.classList.contains("obstacle") || t.classList.contains("landmark"))) {
      // The place whose centre is in the clicked shape's box, the nearest to the click.
      const b = t.getBBox();
      const inside = state.places.filter((p) => p.floor === state.floor.name && p.center &&
          sx(state.frame, p.center.xM || 0) >= b.x && sx(state.frame, p.center.xM || 0) <= b.x + b.width &&
          sy(state.frame, p.center.yM || 0) >= b.y && sy(state.frame, p.center.yM || 0) <= b.y + b.height);
      inside.sort((p, q) => Math.hypot((p.center.xM || 0) - x, (p.center.yM || 0) - y) -
                            Math.hypot((q.center.xM || 0) - x, (q.center.yM || 0) - y));
      if (inside.length) {
        state.to = { place: inside[0].id };
        $("place-query").value = placeName(inside[0]);
        route();
        return;
      }
    }
    state.from = { point: { floor: state.floor.name, xM: x, yM: y } };
    route();
  });

  $("route-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    const q = $("place-query").value.trim().toLowerCase();
    const category = $("category").value;
    if (q) {
      const p = state.places.find((p) => p.id.toLowerCase() === q || (p.name || "").toLowerCase() === q) ||
                state.places.find((p) => (p.name || "").toLowerCase().startsWith(q));
      if (!p) {
        setStatus("no place named " + JSON.stringify(q), true);
        return;
      }
      state.to = { place: p.id };
    } else if (category) {
      state.to = { category };
    }
    route();
  });

  // ---- sessions ------------------------------------------------------------------------
  function hue(id) {
    let h = 0;
    for (const c of id) h = (h * 31 + c.charCodeAt(0)) % 360;
    return h;
  }

  // The live sessions as server-sent events (GET /v1/sessions/stream, read with fetch so that
  // it carries the token); when the stream cannot be had or breaks, polling takes over.
  async function stream() {
    clearTimeout(state.timer);
    if (state.abort) state.abort.abort();
    if (!state.venue) return;
    if (params.get("transport") === "poll") return poll();
    const abort = new AbortController();
    state.abort = abort;
    try {
      const res = await fetch("/v1/sessions/stream?interval_ms=" + pollMs + "&venue_id=" +
                              enc(state.venue.id),
                              { headers: { authorization: "Bearer " + token() },
                                cache: "no-store", signal: abort.signal });
      if (!res.ok || !res.body) throw new Error("no stream: " + res.status);
      document.body.dataset.transport = "sse";
      const reader = res.body.getReader();
      const decoder = new TextDecoder();
      let text = "";
      for (;;) {
        const { done, value } = await reader.read();
        if (done) break;
        text += decoder.decode(value, { stream: true });
        let end;
        while ((end = text.indexOf("\n\n")) >= 0) {
          const event = text.slice(0, end);
          text = text.slice(end + 2);
          const data = event.split("\n").filter((l) => l.startsWith("data: "))
                            .map((l) => l.slice(6)).join("\n");
          if (!data) continue;
          drawSessions(JSON.parse(data).sessions || []);
          state.polls += 1;
          document.body.dataset.polls = String(state.polls);
        }
      }
    } catch (e) {
      if (abort.signal.aborted) return;  // a new floor or venue opened its own
    }
    if (state.abort === abort) poll();
  }

  async function poll() {
    clearTimeout(state.timer);
    if (!state.venue) return;
    document.body.dataset.transport = "poll";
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
      const guide = s.guidance;
      const age = s.lastEstimateUnixMs ? ((now - Number(s.lastEstimateUnixMs)) / 1000).toFixed(1) + " s" : "-";
      const guidance = !guide ? "" : guide.arrived ? "arrived" :
          ((guide.next && guide.next.text) || "") + " \u00b7 " + (guide.distanceLeftM || 0).toFixed(0) +
          " m left" + (guide.offRoute ? " (off route)" : "") +
          (guide.routeSeq > 1 ? " \u00b7 route " + guide.routeSeq : "");
      rows.push([s.sessionId.slice(0, 8), s.deviceModel || s.transport, e ? e.floor : "-",
                 e ? (e.xM || 0).toFixed(1) + ", " + (e.yM || 0).toFixed(1) : "no fix yet",
                 e ? (e.uncertaintyM || 0).toFixed(1) : "-", age, guidance]);
      const color = "hsl(" + hue(s.sessionId) + ", 70%, 45%)";
      if (guide && guide.route) {
        drawLegs(layer, guide.route, "guided", { stroke: color, "data-session-id": s.sessionId }, false);
      }
      if (!e || e.floor !== state.floor.name) continue;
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
