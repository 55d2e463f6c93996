// ALTAR mission control page: one WebSocket to the dashboard server, a Leaflet map in local
// metres (CRS.Simple: lat = y north, lng = x east), a uPlot of cross-track error, the controls.
// A fleet of one or more robots: every robot's message carries robot_id; each robot is drawn in
// the colour the server gives it, and the panels and controls are the selected robot's.
"use strict";
(() => {
  const HALF_TRACK_M = 0.34;        // RobuROC4: turning alone pivots about the inner wheel pair
  const DRIVE_PERIOD_MS = 100;      // Set differential at 10 Hz while a drive key is held
  const TRAIL_STEP_M = 0.1;
  const PLOT_WINDOW_S = 60;
  const POS_LL = (x, y) => L.latLng(y, x);

  const $ = (id) => document.getElementById(id);
  const st = {
    origin: null, vehicleSize: { length_m: 1.38, width_m: 0.812 },
    viewSet: false, ws: null, wsDelay: 250, nextId: 1, pending: new Map(),
    field: null, team: null, robots: new Map(), sel: null, rows: [],
  };
  // The selected robot's state, as the single-robot page had it.
  const cur = () => (st.sel === null ? null : st.robots.get(st.sel));
  for (const [key, none] of [["link", null], ["tel", null], ["route", []], ["trail", []],
    ["xteT", []], ["xteV", []], ["coverage", null], ["retryAt", null]]) {
    Object.defineProperty(st, key, { get: () => { const R = cur(); return R ? R[key] : none; } });
  }
  const isSel = (R) => R !== null && R.id === st.sel;
  // A robot named apart from its address (NAME=HOST:PORT) is named in the messages.
  const named = (R) => R !== null && (!R.link || R.id !== R.link.robot);
  const who = (R) => (named(R) ? `${R.id}: ` : "");

  // ------------------------------------------------------------------ map
  const map = L.map("map", {
    crs: L.CRS.Simple, minZoom: -6, maxZoom: 8, zoomSnap: 0.25, zoomDelta: 0.5,
    doubleClickZoom: false, attributionControl: false, keyboard: false, zoomControl: false,
  });
  L.control.zoom({ position: "topright" }).addTo(map);   // the left edge carries the grid labels
  map.setView([0, 0], 3);
  map.createPane("grid").style.zIndex = 250;
  map.createPane("vehicle").style.zIndex = 450;
  L.control.scale({ imperial: false, metric: true, maxWidth: 150 }).addTo(map);

  const gridLayer = L.layerGroup().addTo(map);
  function niceStep(span) {
    const raw = span / 8, p = Math.pow(10, Math.floor(Math.log10(raw)));
    for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
    return 10 * p;
  }
  function drawGrid() {
    gridLayer.clearLayers();
    const b = map.getBounds();
    const w = b.getWest(), e = b.getEast(), s = b.getSouth(), n = b.getNorth();
    const step = niceStep(Math.max(e - w, n - s));
    const fmt = (v) => (Math.abs(v) < 1e-9 ? "0" : +v.toFixed(6)) + " m";
    for (let x = Math.ceil(w / step) * step; x <= e; x += step) {
      const axis = Math.abs(x) < step / 2;
      L.polyline([[s, x], [n, x]], { pane: "grid", interactive: false,
        color: axis ? "#8a94a6" : "#d4d9e1", weight: axis ? 1.5 : 1 }).addTo(gridLayer);
      L.marker([s, x], { pane: "grid", interactive: false, icon: L.divIcon({
        className: "grid-label grid-x", html: fmt(x), iconSize: null }) }).addTo(gridLayer);
    }
    for (let y = Math.ceil(s / step) * step; y <= n; y += step) {
      const axis = Math.abs(y) < step / 2;
      L.polyline([[y, w], [y, e]], { pane: "grid", interactive: false,
        color: axis ? "#8a94a6" : "#d4d9e1", weight: axis ? 1.5 : 1 }).addTo(gridLayer);
      L.marker([y, w], { pane: "grid", interactive: false, icon: L.divIcon({
        className: "grid-label grid-y", html: fmt(y), iconSize: null }) }).addTo(gridLayer);
    }
  }
  map.on("moveend zoomend resize", drawGrid);

  // Cursor readout: local metres and lat/lon.
  const Readout = L.Control.extend({
    onAdd() { const d = L.DomUtil.create("div", "readout"); d.id = "readout"; d.textContent = "–"; return d; },
  });
  new Readout({ position: "bottomleft" }).addTo(map);
  map.on("mousemove", (ev) => {
    const x = ev.latlng.lng, y = ev.latlng.lat;
    let text = `x ${x.toFixed(2)} m, y ${y.toFixed(2)} m`;
    if (st.origin) {
      const [lat, lon] = AltarGeo.localToLatLon(st.origin.lat, st.origin.lon, x, y);
      text += ` · ${lat.toFixed(7)}°, ${lon.toFixed(7)}°`;
    }
    $("readout").textContent = text;
  });

  // Field work, under the route: coverage, field boundary and holes, headlands, rows, the draft
  // route (planned or loaded, not sent yet) and the robot's geofence.
  map.createPane("coverage").style.zIndex = 300;
  const coverLayer = L.layerGroup().addTo(map);
  const fieldLayer = L.layerGroup().addTo(map);
  const rowLayer = L.layerGroup().addTo(map);
  const fenceLayer = L.layerGroup().addTo(map);
  const draftLine = L.polyline([], { color: "#0ea5e9", weight: 2, dashArray: "6 5", interactive: false }).addTo(map);
  const ring = (pts) => pts.map(([x, y]) => POS_LL(x, y));
  const rings = (poly) => [ring(poly.exterior), ...poly.holes.map(ring)];

  const routeLine = L.polyline([], { color: "#2563eb", weight: 3, interactive: false }).addTo(map);
  const activeLine = L.polyline([], { color: "#f59e0b", weight: 7, opacity: 0.9, interactive: false }).addTo(map);
  const wpLayer = L.layerGroup().addTo(map);
  const aimLine = L.polyline([], { color: "#ea580c", weight: 1.5, dashArray: "4 4", interactive: false });
  const aimMarker = L.circleMarker([0, 0], { radius: 5, color: "#ea580c", fillOpacity: 0.9, interactive: false });
  const gpsMarker = L.circleMarker([0, 0], { radius: 3, color: "#64748b", fillOpacity: 1, interactive: false });

  // One robot: its state and its layers, in its colour (grey until the robot list gives it).
  function robot(id) {
    let R = st.robots.get(id);
    if (R) return R;
    const colour = "#6b7280";
    R = {
      id, colour, link: null, tel: null, route: [], trail: [], xteT: [], xteV: [], coverage: null,
      retryAt: null,
      body: L.polygon([], { pane: "vehicle", color: "#111827", weight: 1.5, fillColor: colour,
        fillOpacity: 0.85, interactive: false, bubblingMouseEvents: false }),
      dot: L.circleMarker([0, 0], { pane: "vehicle", radius: 4, color: "#111827",
        fillColor: "#fff", fillOpacity: 1, weight: 2, interactive: false }),
      label: L.marker([0, 0], { pane: "vehicle", interactive: false, icon: L.divIcon({
        className: "robot-label", html: "", iconSize: null, iconAnchor: [-10, 22] }) }),
      trailLine: L.polyline([], { color: colour, weight: 2, interactive: false }).addTo(map),
      routeLine: L.polyline([], { color: colour, weight: 2, dashArray: "2 5", opacity: 0.9,
        interactive: false }).addTo(map),
      cover: L.layerGroup().addTo(coverLayer),
    };
    // In a fleet a click on a robot selects it (and adds no waypoint there).
    R.body.on("click", () => select(id));
    st.robots.set(id, R);
    if (st.sel === null) st.sel = id;
    return R;
  }
  function setColour(R, colour) {
    if (R.colour === colour) return;
    R.colour = colour;
    R.body.setStyle({ fillColor: colour });
    R.trailLine.setStyle({ color: colour });
    R.routeLine.setStyle({ color: colour });
    R.cover.eachLayer((l) => l.setStyle({ fillColor: colour }));
  }

  function vehicleShape(x, y, th) {
    const Lh = st.vehicleSize.length_m / 2, Wh = st.vehicleSize.width_m / 2;
    const body = [[-Lh, Wh], [-Lh, -Wh], [0.45 * Lh, -Wh], [Lh, 0], [0.45 * Lh, Wh]];
    const c = Math.cos(th), s = Math.sin(th);
    return body.map(([f, l]) => POS_LL(x + f * c - l * s, y + f * s + l * c));
  }

  map.on("click", (ev) => {
    if (!$("click-adds").checked || !cur()) return;
    const x = +ev.latlng.lng.toFixed(3), y = +ev.latlng.lat.toFixed(3);
    command("add_waypoint", { x, y }, `add waypoint at (${x.toFixed(2)}, ${y.toFixed(2)}) m`);
  });

  // ------------------------------------------------------------------ plot
  const plotEl = $("plot");
  const plot = new uPlot({
    width: plotEl.clientWidth || 300, height: 150,
    legend: { show: false }, cursor: { drag: { x: false, y: false } },
    scales: {
      x: { time: true, range: () => { const t = Date.now() / 1000; return [t - PLOT_WINDOW_S, t]; } },
      y: { range: (u, lo, hi) => { const m = Math.max(0.5, Math.abs(lo ?? 0), Math.abs(hi ?? 0)) * 1.1; return [-m, m]; } },
    },
    series: [{}, { label: "cross-track (m)", stroke: "#dc2626", width: 2, spanGaps: false }],
    axes: [{ size: 30 }, { label: "xte, m (left +)", size: 50 }],
  }, [[], []], plotEl);
  new ResizeObserver(() => plot.setSize({ width: plotEl.clientWidth, height: 150 })).observe(plotEl);
  function addXte(R, samples) {
    const last = R.xteT.length ? R.xteT[R.xteT.length - 1] : -Infinity;
    for (const [t, v] of samples) if (t > last) { R.xteT.push(t); R.xteV.push(v); }
    const cut = Date.now() / 1000 - PLOT_WINDOW_S - 5;
    while (R.xteT.length && R.xteT[0] < cut) { R.xteT.shift(); R.xteV.shift(); }
  }
  setInterval(() => plot.setData([st.xteT, st.xteV]), 250);

  // ------------------------------------------------------------------ messages
  function log(text, level = "info") {
    const ul = $("log"), first = ul.firstElementChild;
    if (first && first.dataset.text === text) {
      const n = (+first.dataset.count || 1) + 1;
      first.dataset.count = n;
      first.querySelector(".count").textContent = ` ×${n}`;
      return;
    }
    const li = document.createElement("li");
    li.className = level; li.dataset.text = text;
    const time = new Date().toLocaleTimeString();
    li.innerHTML = `<span class="t">${time}</span> <span class="msg"></span><span class="count"></span>`;
    li.querySelector(".msg").textContent = text;
    ul.prepend(li);
    while (ul.children.length > 100) ul.lastElementChild.remove();
  }
  let toastTimer = null;
  function toast(text, level = "error") {
    const t = $("toast");
    t.textContent = text; t.className = level; t.hidden = false;
    clearTimeout(toastTimer);
    toastTimer = setTimeout(() => { t.hidden = true; }, 8000);
  }

  // ------------------------------------------------------------------ WebSocket
  function connect() {
    const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`);
    st.ws = ws;
    ws.onopen = () => { st.wsDelay = 250; document.body.dataset.ws = "open"; renderBanner(); };
    ws.onmessage = (ev) => handle(JSON.parse(ev.data));
    ws.onclose = () => {
      document.body.dataset.ws = "closed";
      for (const [, p] of st.pending) log(`${p.label}: no answer (dashboard connection closed)`, "error");
      st.pending.clear();
      releaseAll();
      renderBanner();
      setTimeout(connect, st.wsDelay);
      st.wsDelay = Math.min(5000, st.wsDelay * 2);
    };
  }

  // Commands the dashboard runs for the whole page, not for the selected robot.
  const PAGE_COMMANDS = new Set(["fleet_abort", "load_field", "plan", "load_route"]);
  function command(cmd, args = {}, label = cmd) {
    const R = PAGE_COMMANDS.has(cmd) ? null : cur();
    label = `${who(R)}${label}`;
    if (!st.ws || st.ws.readyState !== WebSocket.OPEN) {
      const text = `${label}: not sent, the dashboard server is unreachable`;
      log(text, "error"); toast(text);
      return;
    }
    const id = st.nextId++;
    st.pending.set(id, { cmd, label });
    const target = R ? { robot_id: R.id } : {};
    st.ws.send(JSON.stringify({ type: "cmd", id, cmd, ...args, ...target }));
  }

  function handle(m) {
    const R = m.robot_id !== undefined && m.type !== "reply" ? robot(m.robot_id) : null;
    switch (m.type) {
      case "link": R.link = m; onLink(R); break;
      case "frame":
        st.origin = m.origin; if (m.vehicle) st.vehicleSize = m.vehicle; break;
      case "route":
        R.route = m.points;
        if (isSel(R)) renderRoute(); else drawOtherRoute(R);
        break;
      case "history":
        R.trail = m.trail.map(([x, y]) => [x, y]);
        R.trailLine.setLatLngs(R.trail.map(([x, y]) => POS_LL(x, y)));
        R.xteT = []; R.xteV = []; addXte(R, m.xte); break;
      case "telemetry":
        R.tel = m; drawVehicle(R);
        if (isSel(R)) renderTelemetry(); else if (m.xte_tail) addXte(R, m.xte_tail);
        break;
      case "robots": st.rows = m.robots; renderList(); break;
      case "field": st.field = m; renderField(); break;
      case "coverage": renderCoverage(R, m); break;
      case "reply": onReply(m); break;
      case "notice": log(who(R) + m.text, m.level === "error" ? "error" : "warn"); break;
      case "system_error": {
        const text = `${named(R) ? `robot ${R.id}` : "robot"} reports: ${m.meaning} (system error 0x${m.code.toString(16).padStart(2, "0")})`;
        log(text, "error"); toast(text); break;
      }
    }
  }

  function onReply(m) {
    const p = st.pending.get(m.id);
    st.pending.delete(m.id);
    const label = p ? p.label : m.cmd;
    if (m.per_robot && m.per_robot.length > 1) {   // the fleet Abort: each robot's answer
      for (const r of m.per_robot) log(`${label} → ${r.robot_id}: ${r.text}`, r.ok ? "ok" : "error");
    }
    if (m.ok) {
      if (m.cmd !== "drive") log(`${label}: ${m.text || "accepted"}`, "ok");
      if (m.cmd === "load_field" || m.cmd === "load_route") fitField();
      return;
    }
    if (m.cmd === "move_waypoint" || m.cmd === "delete_waypoint") renderRoute();  // snap back
    // A code means the robot answered and refused; no code means it never got there.
    const text = m.code !== undefined
      ? `${label} REFUSED by the robot: ${m.text} (0x${m.code.toString(16).padStart(2, "0")} ${m.meaning})`
      : m.refused ? `${label} REFUSED: ${m.text}` : `${label} FAILED: ${m.text}`;
    log(text, "error"); toast(text);
  }

  // ------------------------------------------------------------------ rendering
  function onLink(R) {
    const l = R.link, name = named(R) ? ` ${R.id}` : "";
    R.body.setStyle({ fillOpacity: l.state === "connected" ? 0.85 : 0.3 });   // a robot not heard
    if (l.state === "lost") {
      R.retryAt = l.retry_in_s == null ? null : Date.now() + 1000 * l.retry_in_s;
      log(`link to the robot${name} lost: ${l.reason}`, "error");
      if (isSel(R)) releaseAll();
    } else if (l.state === "connected") {
      log(`connected to the robot${name} at ${l.robot}`, "ok");
    }
    if (isSel(R)) renderLink();
    renderBanner();
  }

  function renderLink() {
    const l = st.link;
    if (!l) return;
    document.body.dataset.link = l.state;
    const pill = $("link-pill"), R = cur();
    const name = named(R) ? `${R.id} (${l.robot})` : l.robot;
    pill.className = `pill link-${l.state}`;
    pill.textContent = l.state === "connected" ? `robot ${name}: connected`
      : l.state === "lost" ? `robot ${name}: LINK LOST` : `robot ${name}: connecting…`;
  }

  function renderBanner() {
    const b = $("banner");
    if (document.body.dataset.ws === "closed") {
      b.textContent = "Dashboard server unreachable — the page reconnects by itself. The robot's dead-man stops manual driving.";
      b.hidden = false; return;
    }
    const parts = [];
    for (const R of st.robots.values()) {
      const l = R.link;
      if (!(l && l.state !== "connected" && (l.state === "lost" || l.failures > 0 || l.connects > 0))) continue;
      const wait = R.retryAt ? Math.max(0, (R.retryAt - Date.now()) / 1000) : 0;
      const next = l.state === "lost" ? `retrying in ${wait.toFixed(1)} s` : "reconnecting now…";
      const name = named(R) ? ` ${R.id}` : "";
      parts.push(`Link to the robot${name} lost (${l.robot}): ${l.reason || "no connection"} — ${next}`);
    }
    b.textContent = parts.join(" · ");
    b.hidden = parts.length === 0;
  }
  setInterval(() => { for (const R of st.robots.values()) if (R.link && R.link.state === "lost") { renderBanner(); return; } }, 200);

  function drawOtherRoute(R) {
    R.routeLine.setLatLngs(isSel(R) ? [] : R.route.filter((p) => p.x !== null).map((p) => POS_LL(p.x, p.y)));
  }

  function renderRoute() {
    const pts = st.route.filter((p) => p.x !== null);
    routeLine.setLatLngs(pts.map((p) => POS_LL(p.x, p.y)));
    wpLayer.clearLayers();
    const list = $("route-list");
    list.innerHTML = "";
    pts.forEach((p, i) => {
      // Drag moves a waypoint, right-click deletes it: both clear and resend the whole route.
      const mk = L.marker(POS_LL(p.x, p.y), { draggable: true, autoPan: true, icon: L.divIcon({
        className: "wp draggable", html: `${i + 1}`, iconSize: [22, 22] }) }).addTo(wpLayer);
      mk.on("dragend", () => {
        const ll = mk.getLatLng(), x = +ll.lng.toFixed(3), y = +ll.lat.toFixed(3);
        command("move_waypoint", { index: i, x, y }, `move waypoint ${i + 1} to (${x.toFixed(2)}, ${y.toFixed(2)}) m`);
      });
      mk.on("contextmenu", (ev) => {
        L.DomEvent.stop(ev);
        command("delete_waypoint", { index: i }, `delete waypoint ${i + 1}`);
      });
      const li = document.createElement("li");
      li.textContent = `${p.x.toFixed(2)}, ${p.y.toFixed(2)} m  (${p.lat.toFixed(7)}, ${p.lon.toFixed(7)})`;
      list.appendChild(li);
    });
    $("route-count").textContent = `(${st.route.length})`;
    renderActive();
  }

  function renderField() {
    const f = st.field;
    fieldLayer.clearLayers(); rowLayer.clearLayers(); fenceLayer.clearLayers();
    for (const poly of f.field || []) {
      L.polygon(rings(poly), { color: "#111827", weight: 2, fillColor: "#fde68a", fillOpacity: 0.18,
        interactive: false }).addTo(fieldLayer);
    }
    for (const h of f.headlands) {
      L.polyline(ring(h), { color: "#a16207", weight: 1.5, dashArray: "3 3", interactive: false }).addTo(rowLayer);
    }
    for (const r of f.rows) {
      L.polyline(ring(r), { color: "#15803d", weight: 1.5, opacity: 0.8, interactive: false }).addTo(rowLayer);
    }
    if (f.geofence) {
      L.polygon([ring(f.geofence.exterior), ...f.geofence.holes.map(ring)], { color: "#dc2626", weight: 2,
        dashArray: "8 4", fill: false, interactive: false }).addTo(fenceLayer);
    }
    draftLine.setLatLngs(ring(f.draft.points));
    $("field-name").textContent = f.source ? `(${f.source}${f.field_m2 ? `, ${(f.field_m2 / 1e4).toFixed(2)} ha` : ""})` : "";
    const s = f.summary;
    // A new plan (from the form or `--width` at start): the form shows its width.
    if (s && JSON.stringify(s) !== st.planShown) { st.planShown = JSON.stringify(s); $("plan-width").value = s.width_m; }
    $("plan-summary").textContent = s
      ? `${s.rows} rows at ${s.angle_deg.toFixed(1)}° (${s.pattern}), ${s.headland_passes} headland passes, ` +
        `${s.waypoints} waypoints, ${s.distance_m.toFixed(0)} m, work ${(s.work_time_s / 60).toFixed(1)} min + turns ${(s.turn_time_s / 60).toFixed(1)} min`
      : f.draft.points.length ? `route ${f.draft.source}: ${f.draft.points.length} waypoints (not sent yet)` : "";
  }

  // Each robot's strips in its colour; the Coverage line is the team's (the union).
  function renderCoverage(R, m) {
    if (m.colour) setColour(R, m.colour);
    if (m.reset) R.cover.clearLayers();
    for (const poly of m.polygons) {
      L.polygon(rings(poly), { pane: "coverage", stroke: false, fillColor: R.colour, fillOpacity: 0.45,
        interactive: false }).addTo(R.cover);
    }
    R.coverage = m;
    st.team = m.width_m === null ? null : m.team;
    const t = st.team;
    $("f-coverage").textContent = m.width_m === null ? "– (plan and send a route)"
      : `${t.ratio === null || t.ratio === undefined ? "–" : (100 * t.ratio).toFixed(2) + " %"} of the field, ` +
        `${(t.covered_m2 || 0).toFixed(1)} m² at ${m.width_m} m`;
  }

  function fitField() {
    const f = st.field, pts = [];
    if (f) for (const poly of f.field || []) pts.push(...ring(poly.exterior));
    if (f && !pts.length) pts.push(...ring(f.draft.points));
    if (pts.length) { map.fitBounds(L.latLngBounds(pts).pad(0.1)); st.viewSet = true; $("follow").checked = false; }
  }

  function planForm() {
    return { width: +$("plan-width").value, angle: $("plan-angle").value,
      pattern: $("plan-pattern").value, headland_passes: $("plan-passes").value };
  }

  function loadFile(file) {
    const reader = new FileReader();
    reader.onload = () => {
      const text = String(reader.result);
      if (/\.(csv|toml)$/i.test(file.name)) command("load_route", { name: file.name, text }, `load route ${file.name}`);
      else command("load_field", { name: file.name, text, plan: planForm() }, `load field ${file.name}`);
    };
    reader.onerror = () => { const t = `cannot read ${file.name}`; log(t, "error"); toast(t); };
    reader.readAsText(file);
  }

  function renderActive() {
    const g = st.tel && st.tel.guidance;
    const seg = g && g.route_active ? g.segment : null;
    if (seg !== null && seg + 1 < st.route.length && st.route[seg].x !== null) {
      const a = st.route[seg], b = st.route[seg + 1];
      activeLine.setLatLngs([POS_LL(a.x, a.y), POS_LL(b.x, b.y)]);
    } else activeLine.setLatLngs([]);
  }

  const set = (id, text) => { $(id).textContent = text; };
  const fix = (v, n, unit) => (v === null || v === undefined ? "–" : `${v.toFixed(n)} ${unit}`);

  // Every robot on the map: its outline in its colour, its trail, its name in a fleet.
  function drawVehicle(R) {
    const p = R.tel.pose;
    if (!p || p.x === null) return;
    R.body.setLatLngs(vehicleShape(p.x, p.y, p.heading_rad));
    R.dot.setLatLng(POS_LL(p.x, p.y));
    R.label.setLatLng(POS_LL(p.x, p.y));
    if (!map.hasLayer(R.body)) { R.body.addTo(map); R.dot.addTo(map); }
    const showLabel = st.robots.size > 1 || st.rows.length > 1;
    if (showLabel && !map.hasLayer(R.label)) {
      R.label.addTo(map);
      R.label.getElement().textContent = R.id;
    }
    const last = R.trail[R.trail.length - 1];
    if (!last || Math.hypot(p.x - last[0], p.y - last[1]) >= TRAIL_STEP_M) {
      R.trail.push([p.x, p.y]); R.trailLine.addLatLng(POS_LL(p.x, p.y));
    }
    initialView();
  }

  // The first view, once the robot list says how many robots there are: one robot, centred on
  // it; a fleet, fitted to every robot that is connected and has a pose (one that is down is not
  // waited for; Fit view takes it in later).
  function initialView() {
    if (st.viewSet || !st.rows.length) return;
    const all = st.rows.map((r) => st.robots.get(r.robot_id)).filter((R) => R);
    const hasPose = (R) => R.tel && R.tel.pose && R.tel.pose.x !== null;
    if (all.length === 1) {
      if (!hasPose(all[0])) return;
      const p = all[0].tel.pose;
      map.setView(POS_LL(p.x, p.y), 4, { animate: false }); st.viewSet = true;
      return;
    }
    const up = all.filter((R) => R.link && R.link.state === "connected");
    if (up.length && up.every(hasPose)) fitRobots();
  }

  function robotPoints() {
    const pts = [];
    for (const R of st.robots.values()) {
      const p = R.tel && R.tel.pose;
      if (p && p.x !== null) pts.push(POS_LL(p.x, p.y));
    }
    return pts;
  }
  function fitRobots() {
    const pts = robotPoints(), robots = pts.length;
    if (robots && st.field) for (const poly of st.field.field || []) pts.push(...ring(poly.exterior));
    if (!robots) return;
    map.fitBounds(L.latLngBounds(pts).pad(pts.length > robots ? 0.08 : 0.5), { maxZoom: 4, animate: false });
    st.viewSet = true;
  }

  // The robot list: the server's rows, drawn; a click selects the robot the controls aim at.
  function renderList() {
    for (const row of st.rows) setColour(robot(row.robot_id), row.colour);
    initialView();
    const fleet = st.rows.length > 1;
    document.body.dataset.fleet = fleet ? "yes" : "no";
    $("fleet-panel").hidden = !fleet;
    $("abort").textContent = fleet ? "ABORT ALL" : "ABORT";
    $("abort").title = fleet ? "Stop every robot now (Abort to each; mode becomes manual). Key: Esc"
      : "Stop the vehicle now (mode becomes manual). Key: Esc";
    // Rows are updated in place: rebuilt at 10 Hz they would swallow a click (mouse down on one
    // row, up on its replacement).
    const body = $("robot-rows");
    const seen = new Set();
    for (const row of st.rows) {
      seen.add(row.robot_id);
      let tr = [...body.children].find((r) => r.dataset.robot === row.robot_id);
      if (!tr) {
        tr = document.createElement("tr");
        tr.dataset.robot = row.robot_id;
        for (let i = 0; i < 7; i++) tr.appendChild(document.createElement("td"));
        const sw = document.createElement("span");
        sw.className = "swatch";
        tr.children[0].append(sw, document.createElement("span"));
        tr.addEventListener("click", () => select(row.robot_id));
        body.appendChild(tr);
      }
      tr.className = `${row.robot_id === st.sel ? "selected" : ""} link-row-${row.link}`;
      tr.title = `${row.address}${row.last_error ? ` — last error: ${row.last_error}` : ""}` +
        `${row.link_reason ? ` — ${row.link_reason}` : ""}`;
      const [name, mode, state, link, ctl, errs, cover] = tr.children;
      name.firstChild.style.background = row.colour;
      name.lastChild.textContent = row.robot_id;
      mode.textContent = row.mode ?? "–";
      state.textContent = row.state;
      state.className = row.state === "SAFETY STOP" ? "bad" : "";
      link.textContent = row.link;
      link.className = row.link === "connected" ? "good" : "bad";
      ctl.textContent = row.holds_control === null ? "–" : row.holds_control ? "here" : "other";
      errs.textContent = `${row.errors}`;
      errs.className = row.errors ? "bad" : "";
      cover.textContent = row.covered_m2 === null ? "–" : row.covered_m2.toFixed(0);
    }
    for (const tr of [...body.children]) if (!seen.has(tr.dataset.robot)) tr.remove();
    for (const R of st.robots.values()) {
      if (fleet && !R.body.options.interactive) {   // Leaflet reads it when the layer is added
        R.body.options.interactive = true;
        if (map.hasLayer(R.body)) { R.body.remove(); R.body.addTo(map); R.dot.bringToFront(); }
      }
      if (R.label.getElement()) R.label.getElement().style.color = R.colour;
      R.body.setStyle({ weight: fleet && isSel(R) ? 3.5 : 1.5 });
    }
    $("sel-name").textContent = fleet ? `selected: ${st.sel}` : "";
    $("sel-name").hidden = !fleet;
  }

  // Aim the panels and controls at another robot; a drive key held for the last one is released.
  function select(id) {
    if (!st.robots.has(id) || id === st.sel) return;
    releaseAll();
    st.sel = id;
    for (const R of st.robots.values()) drawOtherRoute(R);
    renderRoute();
    renderLink();
    // The panels are the new robot's: blank until it has reported.
    for (const dd of document.querySelectorAll("aside dd")) if (dd.id !== "f-coverage") { dd.textContent = "–"; dd.className = ""; }
    for (const mk of [gpsMarker, aimMarker, aimLine]) mk.remove();
    if (st.tel) renderTelemetry();
    $("save-route").href = `/api/route.csv?robot=${encodeURIComponent(id)}`;
    renderList();
  }

  function renderTelemetry() {
    const t = st.tel;
    const p = t.pose, g = t.guidance;
    if (p && p.x !== null) {
      if ($("follow").checked && st.viewSet) {
        const inner = map.getBounds().pad(-0.2);
        if (!inner.contains(POS_LL(p.x, p.y))) map.panTo(POS_LL(p.x, p.y));
      }
      set("v-posmode", `${p.position_mode_name}`);
      $("v-posmode").className = p.position_mode === 3 ? "good" : p.position_mode === 2 ? "warn" : "bad";
      set("v-sats", `${p.satellites}`);
      set("v-heading", `${p.heading_deg.toFixed(1)}° (from north)`);
      set("v-xy", `${p.x.toFixed(2)}, ${p.y.toFixed(2)} m`);
    }
    if (t.differential) {
      set("v-speed", fix(t.differential.v_mps, 2, "m/s"));
      set("v-omega", fix(t.differential.w_radps, 2, "rad/s"));
    } else if (p) set("v-speed", fix(p.speed_mps, 2, "m/s"));
    if (t.battery) {
      set("v-battery", `${t.battery.percent} % (${t.battery.state_name})`);
      $("v-battery").className = t.battery.state === 3 ? "bad" : "";
    }
    if (t.gps) { gpsMarker.setLatLng(POS_LL(t.gps.x, t.gps.y)); if (!map.hasLayer(gpsMarker)) gpsMarker.addTo(map); }
    else gpsMarker.remove();
    if (t.aim && p && p.x !== null) {
      aimMarker.setLatLng(POS_LL(t.aim.x, t.aim.y));
      aimLine.setLatLngs([POS_LL(p.x, p.y), POS_LL(t.aim.x, t.aim.y)]);
      if (!map.hasLayer(aimMarker)) { aimMarker.addTo(map); aimLine.addTo(map); }
    } else if (map.hasLayer(aimMarker)) { aimMarker.remove(); aimLine.remove(); }
    if (g) {
      const pill = $("mode-pill");
      pill.textContent = `mode ${g.mode_name}`;
      pill.title = "last mode reported by the robot";
      pill.className = `pill mode-${g.mode_name}`;
      for (const b of document.querySelectorAll("[data-mode]")) b.classList.toggle("active", b.dataset.mode === g.mode_name);
      set("control-pill", g.holds_control ? "control: this dashboard" : "control: not held here");
      $("control-pill").className = `pill ${g.holds_control ? "ctl-held" : ""}`;
      set("g-segment", g.segment === null ? "none" : `${g.segment + 1} → ${g.segment + 2}`);
      set("g-xte", fix(g.xte_m, 2, "m"));
      set("g-dist", fix(g.distance_m, 1, "m"));
      set("g-cal", g.calibrated ? "valid" : "NONE (run calibrate)");
      $("g-cal").className = g.calibrated ? "good" : "bad";
      set("g-stop", g.safety_stop ? "ACTIVE (set a mode to clear)" : "no");
      $("g-stop").className = g.safety_stop ? "bad" : "";
    }
    if (g) {
      $("route-pill").hidden = !g.route_complete;
      document.body.dataset.route = g.route_complete ? "complete" : g.route_active ? "driving" : "idle";
    }
    if (t.diagnostics) renderDiagnostics(t.diagnostics);
    if (t.xte_tail) addXte(cur(), t.xte_tail);
    renderActive();
  }

  // Status 0x15: null = not known yet (the chain has not settled or learnt it).
  function renderDiagnostics(d) {
    set("d-latency", d.gps_latency_s === null ? "–" : `${(d.gps_latency_s * 1000).toFixed(0)} ms`);
    set("d-clock", d.clock_settled && d.clock_offset_s !== null
      ? `${d.clock_offset_s >= 0 ? "+" : ""}${d.clock_offset_s.toFixed(3)} s` : "settling…");
    $("d-clock").className = d.clock_settled ? "" : "warn";
    set("d-lever", d.antenna_x_m === null || d.antenna_y_m === null ? "–"
      : `${d.antenna_x_m.toFixed(3)}, ${d.antenna_y_m.toFixed(3)} m (${d.lever_arm_learnt ? "learnt" : "configured"})`);
    set("d-scales", d.yaw_rate_scale === null || d.speed_scale === null ? "–"
      : `yaw ${d.yaw_rate_scale.toFixed(3)}, speed ${d.speed_scale.toFixed(3)}`);
    set("d-suspect", d.configuration_suspect ? `${d.suspect_name} (check the configuration)` : "none");
    $("d-suspect").className = d.configuration_suspect ? "bad" : "good";
    set("d-rtcm", d.correction_age_s === null ? "none"
      : `${d.correction_age_s.toFixed(1)} s old${d.corrections_flowing ? "" : " (lost)"}`);
    $("d-rtcm").className = d.correction_age_s === null ? "" : d.corrections_flowing ? "good" : "bad";
  }

  // ------------------------------------------------------------------ controls
  // The header's Abort is the whole fleet's (one robot: that robot's); the Mode panel has the
  // selected robot's own.
  const fleetAbort = () => command("fleet_abort", {}, st.rows.length > 1 ? "ABORT ALL" : "ABORT");
  $("abort").addEventListener("click", fleetAbort);
  $("abort-one").addEventListener("click", () => command("abort", {}, "abort"));
  for (const b of document.querySelectorAll("[data-mode]")) {
    b.addEventListener("click", () => command("set_mode", { mode: b.dataset.mode }, `set mode ${b.dataset.mode}`));
  }
  $("add-here").addEventListener("click", () => command("add_waypoint_here", {}, "add waypoint at the vehicle"));
  $("clear-route").addEventListener("click", () => command("clear_waypoints", {}, "clear route"));
  $("fit").addEventListener("click", () => {
    const pts = st.route.filter((p) => p.x !== null).map((p) => POS_LL(p.x, p.y));
    pts.push(...robotPoints());
    if (pts.length) map.fitBounds(L.latLngBounds(pts).pad(0.2), { maxZoom: 5 });
  });
  $("field-file").addEventListener("change", (ev) => { const f = ev.target.files[0]; if (f) loadFile(f); ev.target.value = ""; });
  $("route-file").addEventListener("change", (ev) => { const f = ev.target.files[0]; if (f) loadFile(f); ev.target.value = ""; });
  $("plan").addEventListener("click", () => command("plan", planForm(), "plan the field"));
  $("send-route").addEventListener("click", () => command("send_route", {}, "send route"));
  const mapEl = $("map");
  mapEl.addEventListener("dragover", (ev) => { ev.preventDefault(); mapEl.classList.add("dropping"); });
  mapEl.addEventListener("dragleave", () => mapEl.classList.remove("dropping"));
  mapEl.addEventListener("drop", (ev) => {
    ev.preventDefault(); mapEl.classList.remove("dropping");
    const f = ev.dataTransfer && ev.dataTransfer.files[0];
    if (f) loadFile(f);
  });
  for (const [id, out] of [["speed", "speed-out"], ["turn", "turn-out"]]) {
    $(id).addEventListener("input", () => { $(out).textContent = (+$(id).value).toFixed(1); });
    $(id).addEventListener("change", () => $(id).blur());   // arrow keys drive, not slide
  }

  // Hold-to-drive: while any drive key is held, Set differential every 100 ms; nothing otherwise.
  const held = new Set();
  let driveTimer = null;
  function driveCommand() {
    const fwd = (held.has("ArrowUp") ? 1 : 0) - (held.has("ArrowDown") ? 1 : 0);
    const turn = (held.has("ArrowLeft") ? 1 : 0) - (held.has("ArrowRight") ? 1 : 0);
    const w = turn * +$("turn").value;
    let v = fwd * +$("speed").value;
    if (fwd === 0 && turn !== 0) v = Math.abs(w) * HALF_TRACK_M;   // pivot on the inner pair
    return { v: +v.toFixed(3), w: +w.toFixed(3) };
  }
  function sendDrive() { command("drive", driveCommand(), "drive"); }
  function press(key) {
    if (held.has(key)) return;
    held.add(key);
    document.querySelector(`.drive[data-key="${key}"]`)?.classList.add("held");
    sendDrive();
    if (!driveTimer) driveTimer = setInterval(sendDrive, DRIVE_PERIOD_MS);
  }
  function release(key) {
    if (!held.delete(key)) return;
    document.querySelector(`.drive[data-key="${key}"]`)?.classList.remove("held");
    if (held.size === 0) { clearInterval(driveTimer); driveTimer = null; command("drive", { v: 0, w: 0 }, "drive"); }
    else sendDrive();
  }
  function releaseAll() { for (const k of [...held]) release(k); }
  for (const b of document.querySelectorAll(".drive")) {
    b.addEventListener("pointerdown", (ev) => { ev.preventDefault(); b.setPointerCapture(ev.pointerId); press(b.dataset.key); });
    for (const e of ["pointerup", "pointercancel", "lostpointercapture"]) b.addEventListener(e, () => release(b.dataset.key));
  }
  const DRIVE_KEYS = new Set(["ArrowUp", "ArrowDown", "ArrowLeft", "ArrowRight"]);
  window.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape") { ev.preventDefault(); fleetAbort(); return; }
    if (!DRIVE_KEYS.has(ev.key) || ev.target instanceof HTMLInputElement) return;
    ev.preventDefault();
    press(ev.key);
  });
  window.addEventListener("keyup", (ev) => { if (DRIVE_KEYS.has(ev.key)) release(ev.key); });
  window.addEventListener("blur", releaseAll);
  document.addEventListener("visibilitychange", () => { if (document.hidden) releaseAll(); });

  drawGrid();
  connect();

  // For the browser tests and the curious: the live objects.
  window.altar = {
    map, st, select,
    vehicle: () => { const R = cur(); return R && map.hasLayer(R.dot) ? R.dot.getLatLng() : null; },
    // Every robot's marker as drawn: its fill colour and position.
    markers: () => [...st.robots.values()].filter((R) => map.hasLayer(R.body)).map((R) => {
      const ll = R.dot.getLatLng();
      return { id: R.id, fill: R.body.options.fillColor, x: ll.lng, y: ll.lat, trail: R.trail.length };
    }),
    coverageFills: () => [...st.robots.values()].flatMap((R) => R.cover.getLayers().map((l) => [R.id, l.options.fillColor])),
    plotPoints: () => st.xteV.filter((v) => v !== null).length,
    toContainer: (x, y) => map.latLngToContainerPoint(POS_LL(x, y)),
    fieldInfo: () => ({
      boundary: fieldLayer.getLayers().length, lines: rowLayer.getLayers().length,
      rows: st.field ? st.field.rows.length : 0, headlands: st.field ? st.field.headlands.length : 0,
      fence: fenceLayer.getLayers().length, draft: st.field ? st.field.draft.points.length : 0,
      coverage: [...st.robots.values()].reduce((n, R) => n + R.cover.getLayers().length, 0),
      ratio: st.team ? st.team.ratio : null,
    }),
  };
})();
