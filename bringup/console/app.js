// The operator console page (issue #14): one WebSocket for live frames (hello, state, scan,
// path, summary), POST /api/command for commands, a canvas for the map. What the page shows is
// also exposed on <body data-…> so a test (and a person with dev tools) can read it.
"use strict";

const $ = (id) => document.getElementById(id);
const body = document.body;
const canvas = $("map");
const ctx = canvas.getContext("2d");

// The token comes once in the URL's fragment (never sent to a server, kept out of logs).
const fragment = new URLSearchParams(location.hash.slice(1));
if (fragment.get("token")) {
  sessionStorage.setItem("robot-console-token", fragment.get("token"));
  history.replaceState(null, "", location.pathname);
}
const token = sessionStorage.getItem("robot-console-token") || "";

const view = {
  map: null, mapImage: null, footprint: null,
  state: null, scan: null, path: null, summary: null,
  scale: 1, offsetX: 0, offsetY: 0, cssWidth: 0, cssHeight: 0,
  mode: null, drag: null, lastFrameAt: 0, frames: 0, dropped: 0,
};

// ---- geometry: map (m) ↔ grid (m from the map's lower-left corner) ↔ canvas CSS pixels ----
function mapToGrid(x, y) {
  const [ox, oy, oth] = view.map.origin;
  const dx = x - ox, dy = y - oy, c = Math.cos(oth), s = Math.sin(oth);
  return [c * dx + s * dy, -s * dx + c * dy];
}
function gridToMap(gx, gy) {
  const [ox, oy, oth] = view.map.origin;
  const c = Math.cos(oth), s = Math.sin(oth);
  return [ox + c * gx - s * gy, oy + s * gx + c * gy];
}
function toCanvas(x, y) {
  const [gx, gy] = mapToGrid(x, y);
  return [view.offsetX + gx * view.scale, view.offsetY + (view.map.heightM - gy) * view.scale];
}
function fromCanvas(px, py) {
  return gridToMap((px - view.offsetX) / view.scale, view.map.heightM - (py - view.offsetY) / view.scale);
}
function headingOnCanvas(theta) {
  return theta - view.map.origin[2];
}

// ---- drawing ----
function buildMapImage(map) {
  const image = document.createElement("canvas");
  image.width = map.width; image.height = map.height;
  const g = image.getContext("2d");
  const data = g.createImageData(map.width, map.height);
  const colours = { "0": [236, 240, 243], "1": [38, 44, 52], "2": [120, 128, 138] };
  for (let iy = 0; iy < map.height; iy++) {
    const row = map.height - 1 - iy; // grid row 0 is the bottom
    for (let ix = 0; ix < map.width; ix++) {
      const c = colours[map.cells[iy * map.width + ix]] || colours["2"];
      const k = 4 * (row * map.width + ix);
      data.data[k] = c[0]; data.data[k + 1] = c[1]; data.data[k + 2] = c[2]; data.data[k + 3] = 255;
    }
  }
  g.putImageData(data, 0, 0);
  return image;
}

function resize() {
  if (!view.map) return;
  const box = $("canvas-box");
  const width = box.clientWidth;
  const aspect = view.map.heightM / view.map.widthM;
  const maxHeight = Math.max(240, window.innerHeight * 0.72);
  const height = Math.min(width * aspect, maxHeight);
  const ratio = window.devicePixelRatio || 1;
  // The map keeps its aspect: on a wide screen it is as tall as allowed and centred.
  const drawnWidth = Math.min(width, height / aspect);
  canvas.style.height = height + "px";
  canvas.style.width = drawnWidth + "px";
  canvas.width = Math.round(drawnWidth * ratio); canvas.height = Math.round(height * ratio);
  view.cssWidth = drawnWidth; view.cssHeight = height;
  view.scale = Math.min(drawnWidth / view.map.widthM, height / view.map.heightM);
  view.offsetX = (drawnWidth - view.map.widthM * view.scale) / 2;
  view.offsetY = (height - view.map.heightM * view.scale) / 2;
  ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
  draw();
}

function arrow(x, y, theta, length, colour, width) {
  const [px, py] = toCanvas(x, y);
  const a = headingOnCanvas(theta);
  const ex = px + Math.cos(a) * length, ey = py - Math.sin(a) * length;
  ctx.strokeStyle = colour; ctx.fillStyle = colour; ctx.lineWidth = width;
  ctx.beginPath(); ctx.moveTo(px, py); ctx.lineTo(ex, ey); ctx.stroke();
  ctx.beginPath();
  ctx.moveTo(ex + Math.cos(a) * 6, ey - Math.sin(a) * 6);
  ctx.lineTo(ex + Math.cos(a + 2.5) * 9, ey - Math.sin(a + 2.5) * 9);
  ctx.lineTo(ex + Math.cos(a - 2.5) * 9, ey - Math.sin(a - 2.5) * 9);
  ctx.closePath(); ctx.fill();
}

function footprint(pose, fill, stroke, dashed) {
  const f = view.footprint, [x, y, th] = pose;
  const corners = [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([sx, sy]) => {
    const bx = f.center_x_m + sx * f.length_m / 2, by = sy * f.width_m / 2;
    return toCanvas(x + Math.cos(th) * bx - Math.sin(th) * by, y + Math.sin(th) * bx + Math.cos(th) * by);
  });
  ctx.beginPath();
  corners.forEach(([px, py], i) => (i ? ctx.lineTo(px, py) : ctx.moveTo(px, py)));
  ctx.closePath();
  ctx.setLineDash(dashed ? [4, 3] : []);
  if (fill) { ctx.fillStyle = fill; ctx.fill(); }
  ctx.strokeStyle = stroke; ctx.lineWidth = 2; ctx.stroke();
  ctx.setLineDash([]);
}

function points(flat, colour, size) {
  ctx.fillStyle = colour;
  for (let i = 0; i + 1 < flat.length; i += 2) {
    const [px, py] = toCanvas(flat[i], flat[i + 1]);
    ctx.fillRect(px - size / 2, py - size / 2, size, size);
  }
}

function draw() {
  if (!view.map) return;
  ctx.clearRect(0, 0, view.cssWidth, view.cssHeight);
  ctx.imageSmoothingEnabled = false;
  ctx.drawImage(view.mapImage, view.offsetX, view.offsetY, view.map.widthM * view.scale, view.map.heightM * view.scale);
  body.dataset.mapDrawn = "1";
  if (view.path && view.path.points.length >= 4) {
    ctx.strokeStyle = "#a371f7"; ctx.lineWidth = 3; ctx.lineJoin = "round";
    ctx.beginPath();
    for (let i = 0; i + 1 < view.path.points.length; i += 2) {
      const [px, py] = toCanvas(view.path.points[i], view.path.points[i + 1]);
      i ? ctx.lineTo(px, py) : ctx.moveTo(px, py);
    }
    ctx.stroke();
  }
  if (view.scan) {
    points(view.scan.points, "#ff5c5c", 3);
    points(view.scan.obstacles, "#f0883e", 6);
  }
  const s = view.state;
  if (s && s.goal) {
    const [gx, gy] = toCanvas(s.goal[0], s.goal[1]);
    ctx.strokeStyle = "#3fb950"; ctx.lineWidth = 3;
    ctx.beginPath(); ctx.arc(gx, gy, 10, 0, 2 * Math.PI); ctx.stroke();
    arrow(s.goal[0], s.goal[1], s.goal[2], 26, "#3fb950", 3);
  }
  if (s && s.truth) footprint(s.truth, null, "rgba(200,210,220,0.8)", true);
  if (s && s.pose) {
    footprint(s.pose, "rgba(56,139,253,0.45)", "#388bfd", false);
    arrow(s.pose[0], s.pose[1], s.pose[2], 0.3 * view.scale, "#0b3d91", 3);
    body.dataset.robotDrawn = "1";
  }
  if (view.drag) {
    const d = view.drag;
    arrow(d.x, d.y, d.theta, 40, view.mode === "goal" ? "#3fb950" : "#388bfd", 4);
  }
}

// ---- state shown as text ----
const STATE_LABELS = { waiting: "Idle", aligning: "Aligning", following: "Following", final_turn: "Final turn", done: "Goal reached", manual: "Manual" };
function describeState(s) {
  if (!s || !s.state) return ["No rt-loop", "lost", "no status from rt-loop"];
  if (s.rt_age_ms !== null && s.rt_age_ms > 500) return ["rt-loop silent", "lost", `last status ${(s.rt_age_ms / 1000).toFixed(1)} s ago`];
  const reason = s.reason && s.reason !== "none" ? s.reason.replace(/_/g, " ") : "";
  if (s.state === "blocked") return [s.reason === "no_path" ? "Blocked · NO_PATH" : "Blocked · too close", "blocked", reason];
  if (s.state === "fault") {
    const lost = s.reason === "heartbeat_lost" || s.reason === "pose_fix_lost";
    return [lost ? "LOST" : "Fault", lost ? "lost" : "fault", reason];
  }
  if (s.state === "waiting" && s.reason === "operator_stop") return ["Stopped", "idle", "operator stop"];
  const cls = s.state === "done" ? "done" : ["aligning", "following", "final_turn"].includes(s.state) ? "moving" : "idle";
  return [STATE_LABELS[s.state] || s.state, cls, reason];
}

const fmt = (v, unit, digits = 0) => (v === null || v === undefined ? "—" : `${Number(v).toFixed(digits)} ${unit}`.trim());

function showState(s) {
  view.state = s;
  const [label, cls, reason] = describeState(s);
  $("state").textContent = label;
  $("state").className = "state " + cls;
  $("reason").textContent = reason;
  body.dataset.state = s.state || "";
  body.dataset.reason = s.reason || "";
  body.dataset.goal = s.goal ? s.goal.join(",") : "";
  body.dataset.pose = s.pose ? s.pose.join(",") : "";
  body.dataset.rtPlan = s.plan_id || 0;
  body.dataset.localized = s.perception.localized ? "1" : "0";
  const f = s.figures;
  $("fig-wake").textContent = fmt(f.wake_p99_us, "µs");
  $("fig-overruns").textContent = f.overruns === null ? "—" : String(f.overruns);
  $("fig-fix").textContent = fmt(f.scan_to_fix_p99_ms, "ms", 1);
  $("fig-age").textContent = fmt(f.fix_age_ms, "ms");
  const p = s.perception;
  const bits = [];
  if (p.age_ms === null) bits.push("no perception heartbeat");
  else if (p.age_ms > 500) bits.push(`perception silent ${(p.age_ms / 1000).toFixed(1)} s`);
  else {
    bits.push(p.localized ? "localised" : "NOT localised");
    bits.push(p.lidar_ok ? "lidar ok" : "lidar down");
    if (p.no_path) bits.push("NO PATH");
    if (p.obstacle_on_path) bits.push("obstacle on path");
    if (p.too_close) bits.push("too close");
  }
  if (s.collisions) bits.push(`${s.collisions} collision(s)`);
  $("perception").textContent = "perception: " + bits.join(" · ");
  draw();
}

function showSummary(m) {
  view.summary = m;
  const rows = [
    ["outcome", m.outcome + (m.reason !== "none" ? ` (${m.reason.replace(/_/g, " ")})` : "")],
    ["time", fmt(m.time_s, "s", 1)], ["driven", fmt(m.driven_m, "m", 2)],
    ["position error", m.final_position_error_m === null ? "—" : `${(m.final_position_error_m * 1000).toFixed(0)} mm`],
    ["heading error", fmt(m.final_heading_error_deg, "°", 1)], ["collisions", m.collisions === null ? "—" : String(m.collisions)],
    ["overruns", String(m.overruns)], ["replans", String(m.replans)],
  ];
  const list = $("summary-list");
  list.replaceChildren(...rows.map(([k, v]) => {
    const div = document.createElement("div");
    const dt = document.createElement("dt"); dt.textContent = k;
    const dd = document.createElement("dd"); dd.textContent = v;
    div.append(dt, dd); return div;
  }));
  $("summary").hidden = false;
  body.dataset.summary = m.outcome;
}

// ---- live data ----
let socket = null, retryMs = 1000;
function connect() {
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws` + (token ? `?token=${encodeURIComponent(token)}` : "");
  socket = new WebSocket(url);
  socket.onopen = () => { retryMs = 1000; setConnection("open"); };
  socket.onmessage = (event) => {
    view.lastFrameAt = performance.now(); view.frames++;
    const m = JSON.parse(event.data);
    if (m.t === "hello") {
      view.map = Object.assign({}, m.map, { widthM: m.map.width * m.map.resolution, heightM: m.map.height * m.map.resolution });
      view.mapImage = buildMapImage(m.map);
      view.footprint = m.footprint;
      $("prefix").textContent = m.prefix ? `prefix ${m.prefix}` : "";
      $("teleop").dataset.available = m.teleop ? "1" : "0";
      resize();
    } else if (m.t === "state") showState(m);
    else if (m.t === "scan") { view.scan = m; body.dataset.scanSeq = m.seq; draw(); }
    else if (m.t === "path") { view.path = m; body.dataset.planId = m.plan_id; draw(); }
    else if (m.t === "summary") showSummary(m);
    else if (m.t === "dropped") view.dropped += m.frames;
  };
  socket.onclose = () => {
    setConnection("lost");
    setTimeout(connect, retryMs);
    retryMs = Math.min(retryMs * 2, 5000);
  };
}
function setConnection(state) {
  body.dataset.connection = state;
  $("connection").textContent = state === "open" ? "connected" : state === "lost" ? "connection lost" : "connecting…";
  $("lost").hidden = state !== "lost";
}
// A socket that is open but silent (the server hung, or the network went away) counts as lost.
setInterval(() => {
  if (socket && socket.readyState === WebSocket.OPEN && performance.now() - view.lastFrameAt > 3000) socket.close();
}, 1000);

// ---- commands ----
async function command(payload) {
  const message = $("message");
  message.className = "message"; message.textContent = `sending ${payload.kind}…`;
  try {
    const response = await fetch("/api/command", {
      method: "POST",
      headers: Object.assign({ "Content-Type": "application/json" }, token ? { Authorization: `Bearer ${token}` } : {}),
      body: JSON.stringify(payload),
    });
    const answer = await response.json().catch(() => ({ error: response.statusText }));
    if (!response.ok) throw new Error(answer.error || response.statusText);
    message.className = "message ok";
    message.textContent = `${payload.kind} sent` + (answer.note ? ` (${answer.note})` : "");
    body.dataset.lastCommand = `${payload.kind}:ok`;
  } catch (e) {
    message.className = "message error"; message.textContent = `${payload.kind} refused: ${e.message}`;
    body.dataset.lastCommand = `${payload.kind}:refused`;
  }
}
$("start").onclick = () => command({ kind: "start" });
$("stop").onclick = () => command({ kind: "stop" });
$("reset").onclick = () => command({ kind: "reset" });

function setMode(mode) {
  view.mode = view.mode === mode ? null : mode;
  $("mode-pose").setAttribute("aria-pressed", String(view.mode === "pose"));
  $("mode-goal").setAttribute("aria-pressed", String(view.mode === "goal"));
  $("hint").textContent = view.mode ? `Press on the map where the ${view.mode === "goal" ? "goal" : "robot"} is and drag towards its heading.` : "Choose “Set goal”, then press on the map and drag towards the heading.";
}
$("mode-pose").onclick = () => setMode("pose");
$("mode-goal").onclick = () => setMode("goal");

function canvasPoint(event) {
  const rect = canvas.getBoundingClientRect();
  return [event.clientX - rect.left, event.clientY - rect.top];
}
canvas.addEventListener("pointerdown", (event) => {
  if (!view.map || !view.mode) return;
  canvas.setPointerCapture(event.pointerId);
  const [px, py] = canvasPoint(event);
  const [x, y] = fromCanvas(px, py);
  view.drag = { x, y, px, py, theta: view.state && view.state.pose ? view.state.pose[2] : 0 };
  draw();
});
canvas.addEventListener("pointermove", (event) => {
  if (!view.drag) return;
  const [px, py] = canvasPoint(event);
  if (Math.hypot(px - view.drag.px, py - view.drag.py) > 8) {
    view.drag.theta = Math.atan2(-(py - view.drag.py), px - view.drag.px) + view.map.origin[2];
  }
  draw();
});
canvas.addEventListener("pointerup", () => {
  if (!view.drag) return;
  const d = view.drag, mode = view.mode;
  view.drag = null;
  setMode(mode); // one placement per press of the mode button
  command({ kind: mode, x: +d.x.toFixed(4), y: +d.y.toFixed(4), theta: +d.theta.toFixed(4) });
  draw();
});
canvas.addEventListener("pointercancel", () => { view.drag = null; draw(); });
window.addEventListener("resize", resize);

// For tests and tools: where a map point is on the screen (viewport CSS pixels).
window.robotConsole = {
  toClient(x, y) {
    const rect = canvas.getBoundingClientRect();
    const [px, py] = toCanvas(x, y);
    return { x: rect.left + px, y: rect.top + py };
  },
  // The drawn canvas's colour at a map point (device pixels), as [r, g, b, a].
  pixel(x, y) {
    const [px, py] = toCanvas(x, y);
    const ratio = canvas.width / view.cssWidth;
    return Array.from(ctx.getImageData(Math.floor(px * ratio), Math.floor(py * ratio), 1, 1).data);
  },
  stats: () => ({ frames: view.frames, dropped: view.dropped }),
};
setMode(null);
connect();
