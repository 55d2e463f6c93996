// ALTAR mission control page: one WebSocket to the dashboard server, a Leaflet map in local
// metres (CRS.Simple: lat = y north, lng = x east), a uPlot of cross-track error, the controls.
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
    route: [], link: null, tel: null, trail: [], xteT: [], xteV: [],
    viewSet: false, ws: null, wsDelay: 250, nextId: 1, pending: new Map(),
    field: null, coverage: null,
  };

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
  const trailLine = L.polyline([], { color: "#16a34a", weight: 2, interactive: false }).addTo(map);
  const aimLine = L.polyline([], { color: "#ea580c", weight: 1.5, dashArray: "4 4", interactive: false });
  const aimMarker = L.circleMarker([0, 0], { radius: 5, color: "#ea580c", fillOpacity: 0.9, interactive: false });
  const gpsMarker = L.circleMarker([0, 0], { radius: 3, color: "#64748b", fillOpacity: 1, interactive: false });
  const vehicleBody = L.polygon([], { pane: "vehicle", color: "#111827", weight: 1.5,
    fillColor: "#dc2626", fillOpacity: 0.85, interactive: false });
  const vehicleDot = L.circleMarker([0, 0], { pane: "vehicle", radius: 4, color: "#111827",
    fillColor: "#fff", fillOpacity: 1, weight: 2, interactive: false });

  function vehicleShape(x, y, th) {
    const Lh = st.vehicleSize.length_m / 2, Wh = st.vehicleSize.width_m / 2;
    const body = [[-Lh, Wh], [-Lh, -Wh], [0.45 * Lh, -Wh], [Lh, 0], [0.45 * Lh, Wh]];
    const c = Math.cos(th), s = Math.sin(th);
    return body.map(([f, l]) => POS_LL(x + f * c - l * s, y + f * s + l * c));
  }

  map.on("click", (ev) => {
    if (!$("click-adds").checked) return;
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
  function addXte(samples) {
    const last = st.xteT.length ? st.xteT[st.xteT.length - 1] : -Infinity;
    for (const [t, v] of samples) if (t > last) { st.xteT.push(t); st.xteV.push(v); }
    const cut = Date.now() / 1000 - PLOT_WINDOW_S - 5;
    while (st.xteT.length && st.xteT[0] < cut) { st.xteT.shift(); st.xteV.shift(); }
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

  function command(cmd, args = {}, label = cmd) {
    if (!st.ws || st.ws.readyState !== WebSocket.OPEN) {
      const text = `${label}: not sent, the dashboard server is unreachable`;
      log(text, "error"); toast(text);
      return;
    }
    const id = st.nextId++;
    st.pending.set(id, { cmd, label });
    st.ws.send(JSON.stringify({ type: "cmd", id, cmd, ...args }));
  }

  function handle(m) {
    switch (m.type) {
      case "link": st.link = m; renderLink(); break;
      case "frame":
        st.origin = m.origin; if (m.vehicle) st.vehicleSize = m.vehicle; break;
      case "route": st.route = m.points; renderRoute(); break;
      case "history":
        st.trail = m.trail.map(([x, y]) => [x, y]);
        trailLine.setLatLngs(st.trail.map(([x, y]) => POS_LL(x, y)));
        st.xteT = []; st.xteV = []; addXte(m.xte); break;
      case "telemetry": st.tel = m; renderTelemetry(); break;
      case "field": st.field = m; renderField(); break;
      case "coverage": renderCoverage(m); break;
      case "reply": onReply(m); break;
      case "notice": log(m.text, m.level === "error" ? "error" : "warn"); break;
      case "system_error": {
        const text = `robot reports: ${m.meaning} (system error 0x${m.code.toString(16).padStart(2, "0")})`;
        log(text, "error"); toast(text); break;
      }
    }
  }

  function onReply(m) {
    const p = st.pending.get(m.id);
    st.pending.delete(m.id);
    const label = p ? p.label : m.cmd;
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
  function renderLink() {
    const l = st.link;
    document.body.dataset.link = l.state;
    const pill = $("link-pill");
    pill.className = `pill link-${l.state}`;
    pill.textContent = l.state === "connected" ? `robot ${l.robot}: connected`
      : l.state === "lost" ? `robot ${l.robot}: LINK LOST` : `robot ${l.robot}: connecting…`;
    if (l.state === "lost") {
      st.retryAt = l.retry_in_s == null ? null : Date.now() + 1000 * l.retry_in_s;
      log(`link to the robot lost: ${l.reason}`, "error");
      releaseAll();
    } else if (l.state === "connected") {
      log(`connected to the robot at ${l.robot}`, "ok");
    }
    renderBanner();
  }

  function renderBanner() {
    const b = $("banner");
    if (document.body.dataset.ws === "closed") {
      b.textContent = "Dashboard server unreachable — the page reconnects by itself. The robot's dead-man stops manual driving.";
      b.hidden = false; return;
    }
    const l = st.link;
    if (l && l.state !== "connected" && (l.state === "lost" || l.failures > 0 || l.connects > 0)) {
      const wait = st.retryAt ? Math.max(0, (st.retryAt - Date.now()) / 1000) : 0;
      const next = l.state === "lost" ? `retrying in ${wait.toFixed(1)} s` : "reconnecting now…";
      b.textContent = `Link to the robot lost (${l.robot}): ${l.reason || "no connection"} — ${next}`;
      b.hidden = false; return;
    }
    b.hidden = true;
  }
  setInterval(() => { if (st.link && st.link.state === "lost") renderBanner(); }, 200);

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
    $("plan-summary").textContent = s
      ? `${s.rows} rows at ${s.angle_deg.toFixed(1)}° (${s.pattern}), ${s.headland_passes} headland passes, ` +
        `${s.waypoints} waypoints, ${s.distance_m.toFixed(0)} m, work ${(s.work_time_s / 60).toFixed(1)} min + turns ${(s.turn_time_s / 60).toFixed(1)} min`
      : f.draft.points.length ? `route ${f.draft.source}: ${f.draft.points.length} waypoints (not sent yet)` : "";
  }

  function renderCoverage(m) {
    if (m.reset) coverLayer.clearLayers();
    for (const poly of m.polygons) {
      L.polygon(rings(poly), { pane: "coverage", stroke: false, fillColor: "#65a30d", fillOpacity: 0.45,
        interactive: false }).addTo(coverLayer);
    }
    st.coverage = m;
    $("f-coverage").textContent = m.width_m === null ? "– (plan and send a route)"
      : `${m.ratio === null || m.ratio === undefined ? "–" : (100 * m.ratio).toFixed(2) + " %"} of the field, ` +
        `${(m.covered_m2 || 0).toFixed(1)} m² at ${m.width_m} m`;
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

  function renderTelemetry() {
    const t = st.tel;
    const p = t.pose, g = t.guidance;
    if (p && p.x !== null) {
      const th = p.heading_rad;
      vehicleBody.setLatLngs(vehicleShape(p.x, p.y, th));
      vehicleDot.setLatLng(POS_LL(p.x, p.y));
      if (!map.hasLayer(vehicleBody)) { vehicleBody.addTo(map); vehicleDot.addTo(map); }
      const last = st.trail[st.trail.length - 1];
      if (!last || Math.hypot(p.x - last[0], p.y - last[1]) >= TRAIL_STEP_M) {
        st.trail.push([p.x, p.y]); trailLine.addLatLng(POS_LL(p.x, p.y));
      }
      if (!st.viewSet) { map.setView(POS_LL(p.x, p.y), 4, { animate: false }); st.viewSet = true; }
      else if ($("follow").checked) {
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
    if (t.xte_tail) addXte(t.xte_tail);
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
  $("abort").addEventListener("click", () => command("abort", {}, "ABORT"));
  for (const b of document.querySelectorAll("[data-mode]")) {
    b.addEventListener("click", () => command("set_mode", { mode: b.dataset.mode }, `set mode ${b.dataset.mode}`));
  }
  $("add-here").addEventListener("click", () => command("add_waypoint_here", {}, "add waypoint at the vehicle"));
  $("clear-route").addEventListener("click", () => command("clear_waypoints", {}, "clear route"));
  $("fit").addEventListener("click", () => {
    const pts = st.route.filter((p) => p.x !== null).map((p) => POS_LL(p.x, p.y));
    if (st.tel && st.tel.pose && st.tel.pose.x !== null) pts.push(POS_LL(st.tel.pose.x, st.tel.pose.y));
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
    if (ev.key === "Escape") { ev.preventDefault(); command("abort", {}, "ABORT"); return; }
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
    map, st, vehicleDot,
    vehicle: () => (map.hasLayer(vehicleDot) ? vehicleDot.getLatLng() : null),
    plotPoints: () => st.xteV.filter((v) => v !== null).length,
    toContainer: (x, y) => map.latLngToContainerPoint(POS_LL(x, y)),
    fieldInfo: () => ({
      boundary: fieldLayer.getLayers().length, lines: rowLayer.getLayers().length,
      rows: st.field ? st.field.rows.length : 0, headlands: st.field ? st.field.headlands.length : 0,
      fence: fenceLayer.getLayers().length, draft: st.field ? st.field.draft.points.length : 0,
      coverage: coverLayer.getLayers().length, ratio: st.coverage ? st.coverage.ratio : null,
    }),
  };
})();
