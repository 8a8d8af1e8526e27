/* EAAUVS operator console: the page. Plain JavaScript, no build step, nothing fetched from elsewhere.
 *
 * One WebSocket to the console process: it sends "hello", then "frame"s (what changed per vehicle),
 * "answer"s to this page's commands, and "reset" when a replay jumps back. The page sends "command"s
 * (the server signs them) and, in replay, "replay" controls. Plots and the plan view are drawn on
 * <canvas> here. window.eaauvs holds the state (tests read it, and the data attributes on the page).
 */
"use strict";

const LINK_LOST_S = 1.5;       // nothing from a vehicle for this long: "link lost"
const AXES_HZ = 20, HEARTBEAT_HZ = 5;
const SEVERITIES = ["debug", "info", "warning", "error", "critical"];
const ALARM_SEVERITIES = new Set(["warning", "error", "critical"]);
const MAX_EVENTS_SHOWN = 400, MAX_REPLIES_SHOWN = 200;
const DEG = 180 / Math.PI;

const C = {
  ws: null, hello: null, mode: "connecting", vehicles: {}, order: [], current: null, link: null, replay: null,
  lastFrame: 0, nextId: 1, requests: {}, keys: new Set(), axes: {surge: 0, heave: 0, yaw: 0},
  gamepad: null, controlPending: {}, owned: {}, silencedAlarm: null, sliderDragging: false, sent: {axes: 0, heartbeat: 0},
};
window.eaauvs = C;

const $ = (sel, root) => (root || document).querySelector(sel);
const el = (tag, attrs, ...children) => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (k === "class") e.className = v; else if (k === "text") e.textContent = v; else e.setAttribute(k, v);
  }
  for (const c of children) if (c != null) e.append(c);
  return e;
};
const fmt = (x, nd = 2, unit = "") => (x === null || x === undefined || !isFinite(x)) ? "\u2013" : x.toFixed(nd) + unit;
const wrap360 = (deg) => ((deg % 360) + 360) % 360;

/* ---------------------------------------------------------------- the WebSocket */

function connect() {
  const ws = new WebSocket(`ws://${location.host}/ws`);
  C.ws = ws;
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch (e) { return; }
    if (msg.type === "hello") onHello(msg);
    else if (msg.type === "frame") onFrame(msg);
    else if (msg.type === "answer") onAnswer(msg);
    else if (msg.type === "reset") onReset();
  };
  ws.onclose = () => { C.ws = null; setTimeout(connect, 1000); };
}

function send(obj) {
  if (C.ws && C.ws.readyState === WebSocket.OPEN) { C.ws.send(JSON.stringify(obj)); return true; }
  return false;
}

function onHello(h) {
  C.hello = h;
  C.mode = h.mode;
  document.body.dataset.mode = h.mode;
  const mode = $("#mode");
  mode.dataset.mode = h.mode;
  mode.textContent = h.mode === "replay" ? "REPLAY" : "LIVE";
  const who = $("#who");
  who.textContent = h.can_command ? `commands as ${h.signer} (${h.role})` : "watching only";
  who.title = h.can_command ? "commands are signed with this operator's key" : h.why_not;
  if (h.mode === "replay") setupReplay(h.replay);
  if (h.mode === "live") $("#no-vehicle-detail").textContent =
    `Nothing has arrived yet on eaauvs/*/telemetry or eaauvs/*/health/** through ${h.endpoints.join(", ")}.`;
  for (const v of Object.values(C.vehicles)) applyPermissions(v);
}

function onReset() {
  for (const v of Object.values(C.vehicles)) {
    v.est = []; v.truthS = []; v.events = []; v.replies = []; v.waypoints = [];
    v.dom.events.replaceChildren(); v.dom.replies.replaceChildren(); v.dom.trackBody.replaceChildren();
    v.eventsDirty = true;
  }
  C.silencedAlarm = null;
}

function onFrame(f) {
  C.lastFrame = performance.now();
  if (f.link) C.link = f.link;
  if (f.replay) updateReplay(f.replay);
  for (const [name, d] of Object.entries(f.vehicles || {})) applyDelta(vehicle(name), d);
  scheduleRender();
}

/* ---------------------------------------------------------------- vehicles */

function vehicle(name) {
  let v = C.vehicles[name];
  if (v) return v;
  const node = $("#vehicle-template").content.firstElementChild.cloneNode(true);
  node.id = `v-${name}`;
  node.dataset.vehicle = name;
  const q = (role) => $(`[data-role="${role}"]`, node);
  v = C.vehicles[name] = {
    name, node, est: [], truthS: [], events: [], replies: [], waypoints: [], telemetry: null, truth: null,
    reps: {}, health: {}, decision: null, safety: null, authority: null, camera: null, chart: null, vehicleType: "",
    age: null, t: null, eventsDirty: true, repliesDirty: true,
    dom: {
      link: q("link"), authority: q("authority"), safety: q("safety"), plan: q("plan-state"), clock: q("clock"),
      source: q("source"), safetyDetail: q("safety-detail"), authorityDetail: q("authority-detail"),
      planCanvas: q("plan"), trackBody: $("tbody", q("track-table")), camera: q("camera"),
      noCamera: q("no-camera"), cameraInfo: q("camera-info"), reps: q("reps"), decisionTask: q("decision-task"),
      decisionReason: q("decision-reason"), candidates: q("candidates"), events: q("events"),
      severity: q("severity"), eventFilter: q("event-filter"), health: q("health"), replies: q("replies"),
      cannot: q("cannot"), tasks: q("tasks"), skipTask: q("skip-task"), behaviour: q("behaviour"),
      paramAgent: q("param-agent"), paramName: q("param-name"), paramValue: q("param-value"),
      ackLimits: q("ack-limits"), ackText: q("ack-text"), gain: q("gain"), teleop: q("teleop"),
      gamepad: q("gamepad"), teleopState: q("teleop-state"), window: q("window"),
      plots: {depth: q("plot-depth"), attitude: q("plot-attitude"), heading: q("plot-heading"), speed: q("plot-speed")},
    },
  };
  $(".vname", node).textContent = name;
  const dl = `tasks-${name}`;
  v.dom.tasks.id = dl;
  v.dom.skipTask.setAttribute("list", dl);
  v.dom.severity.onchange = v.dom.eventFilter.oninput = () => { v.eventsDirty = true; scheduleRender(); };
  v.dom.window.onchange = () => scheduleRender();
  for (const b of node.querySelectorAll("button[data-cmd]")) b.onclick = () => onCommandButton(v, b.dataset.cmd);
  $("#vehicles").append(node);
  const tab = el("button", {type: "button", role: "tab", "data-vehicle": name}, el("span", {class: "dot"}), el("span", {text: name}));
  tab.onclick = () => select(name);
  v.tab = tab;
  $("#tabs").append(tab);
  C.order.push(name);
  if (!C.current) select(name); else node.hidden = true;
  $("#no-vehicle").hidden = true;
  applyPermissions(v);
  return v;
}

function select(name) {
  C.current = name;
  for (const [n, v] of Object.entries(C.vehicles)) {
    v.node.hidden = n !== name;
    v.tab.setAttribute("aria-selected", String(n === name));
  }
  const v = C.vehicles[name];
  if (v) { v.eventsDirty = v.repliesDirty = true; }
  scheduleRender();
}

function applyDelta(v, d) {
  v.age = d.age_s; v.t = d.t;
  for (const k of ["telemetry", "truth", "reps", "health", "decision", "safety", "authority", "camera", "chart"])
    if (k in d) { v[k] = d[k]; v[k + "Dirty"] = true; }
  if ("vehicle_type" in d) v.vehicleType = d.vehicle_type || "";
  const a = d.append || {};
  if (a.est) v.est.push(...a.est);
  if (a.truth) { v.truthS.push(...a.truth); appendTrackRows(v, a.truth); }
  if (a.waypoints) v.waypoints.push(...a.waypoints);
  if (a.events) { v.events.push(...a.events); v.eventsDirty = true; checkAlarm(v, a.events); }
  if (a.replies) { v.replies.push(...a.replies); v.repliesDirty = true; }
  for (const arr of [v.est, v.truthS]) if (arr.length > 12000) arr.splice(0, arr.length - 12000);
  if (v.events.length > 2000) v.events.splice(0, v.events.length - 2000);
  if (v.replies.length > 500) v.replies.splice(0, v.replies.length - 500);
}

function appendTrackRows(v, items) {
  const body = v.dom.trackBody;
  const frag = document.createDocumentFragment();
  for (const s of items) {
    if (s.n === null || s.e === null) continue;
    frag.append(el("tr", {}, el("td", {text: String(s.t)}), el("td", {text: String(s.n)}), el("td", {text: String(s.e)})));
  }
  body.append(frag);
  while (body.childElementCount > 12000) body.firstElementChild.remove();
}

/* ---------------------------------------------------------------- alarms and link */

function checkAlarm(v, events) {
  for (const e of events) {
    if (!ALARM_SEVERITIES.has(e.severity)) continue;
    C.alarm = {vehicle: v.name, event: e, key: `${v.name}|${e.t}|${e.kind}|${e.text}`};
  }
}

function renderAlarm() {
  const a = C.alarm, box = $("#alarm");
  if (!a || a.key === C.silencedAlarm) { box.hidden = true; return; }
  box.hidden = false;
  box.dataset.severity = a.event.severity;
  $("#alarm-severity").textContent = `${a.event.severity} \u00b7 ${a.vehicle}`;
  $("#alarm-text").textContent = `${a.event.kind}: ${a.event.text} (t = ${fmt(a.event.t, 1)} s)`;
}

function vehicleLinkState(v) {
  if (C.mode === "replay") return v.age === null ? "unknown" : (v.age > LINK_LOST_S && C.replay && C.replay.playing ? "lost" : "ok");
  const consoleLost = performance.now() - C.lastFrame > LINK_LOST_S * 1000;
  if (consoleLost) return "lost";
  if (v.age === null || v.age === undefined) return "unknown";
  if (v.age > LINK_LOST_S) return "lost";
  if (C.link && (C.link.session !== "open" || C.link.peers === 0)) return "lost";
  return "ok";
}

function renderLink() {
  const pill = $("#link-status");
  const consoleLost = performance.now() - C.lastFrame > LINK_LOST_S * 1000;
  let state, text, title = "";
  if (!C.ws || consoleLost) { state = "lost"; text = "CONSOLE LINK LOST"; title = "no frame from the console process"; }
  else if (C.mode === "replay") { state = "replay"; text = "replay"; }
  else if (!C.link || C.link.session !== "open") { state = "connecting"; text = "NO ZENOH SESSION"; title = C.link ? C.link.error : ""; }
  else if (C.link.peers === 0) { state = "nopeer"; text = "NO ZENOH PEER"; title = `nothing reached at ${C.link.endpoints.join(", ")}`; }
  else { state = "ok"; text = `zenoh: ${C.link.peers} peer${C.link.peers === 1 ? "" : "s"}`; title = C.link.endpoints.join(", "); }
  pill.dataset.state = state; pill.textContent = text; pill.title = title;
}

/* ---------------------------------------------------------------- rendering */

let renderQueued = false;
function scheduleRender() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(() => { renderQueued = false; render(); });
}

function render() {
  renderLink();
  renderAlarm();
  for (const v of Object.values(C.vehicles)) {
    const link = vehicleLinkState(v);
    v.node.dataset.link = link;
    v.tab.dataset.link = link;
    v.tab.dataset.alarm = String(!!(v.safety && v.safety.level !== "nominal") || (v.authority && v.authority.authority === "failsafe"));
    if (v.name === C.current) renderVehicle(v, link);
  }
}

function latestEst(v) {
  // the numbers: Telemetry (the vehicle's estimates) where the interface agent sends them, field by field;
  // what it has no estimate of, from the simulation's truth when there is one
  const tm = v.telemetry, tr = v.truth;
  const fromTruth = tr ? {t: tr.t, pos: tr.eta.slice(0, 3), att: tr.eta.slice(3), depth: tr.eta[2], altitude: null,
                          speed: Math.hypot(tr.nu[0], tr.nu[1])} : null;
  if (!tm) return fromTruth ? {...fromTruth, src: "truth"} : null;
  const est = {t: tm.t, pos: tm.position, att: tm.attitude, depth: tm.depth ?? (tm.position ? tm.position[2] : null),
               altitude: tm.altitude, speed: tm.speed ?? (tm.velocity ? Math.hypot(tm.velocity[0], tm.velocity[1]) : null)};
  let mixed = false;
  if (fromTruth) for (const k of ["pos", "att", "depth", "speed"]) if (est[k] === null || est[k] === undefined) { est[k] = fromTruth[k]; mixed = true; }
  est.src = mixed ? "telemetry; truth where it has no estimate" : "telemetry";
  return est;
}

function setField(v, name, text) {
  const e = $(`[data-field="${name}"]`, v.node);
  if (e.textContent !== text) e.textContent = text;
}

function renderVehicle(v, link) {
  const d = v.dom;
  const lb = d.link;
  lb.dataset.state = link;
  lb.textContent = link === "lost" ? (v.age === null ? "LINK LOST" : `LINK LOST ${fmt(v.age, 1)} s`) : link === "ok" ? "LINK OK" : "NO DATA";
  $(".vtype", v.node).textContent = v.vehicleType || (v.telemetry ? v.telemetry.vehicle_type : "");
  d.clock.textContent = v.t !== null && v.t !== undefined ? `t = ${fmt(v.t, 1)} s` : "";
  const est = latestEst(v);
  const tm = v.telemetry;
  d.source.textContent = est ? `from ${est.src}` : "";
  setField(v, "depth", est ? fmt(est.depth, 2, " m") : "\u2013");
  setField(v, "altitude", est ? fmt(est.altitude, 2, " m") : "\u2013");
  setField(v, "heading", est && est.att ? fmt(wrap360(est.att[2] * DEG), 1, "\u00b0") : "\u2013");
  setField(v, "roll", est && est.att ? fmt(est.att[0] * DEG, 1, "\u00b0") : "\u2013");
  setField(v, "pitch", est && est.att ? fmt(est.att[1] * DEG, 1, "\u00b0") : "\u2013");
  setField(v, "speed", est ? fmt(est.speed, 2, " m/s") : "\u2013");
  setField(v, "north", est && est.pos ? fmt(est.pos[0], 1, " m") : "\u2013");
  setField(v, "east", est && est.pos ? fmt(est.pos[1], 1, " m") : "\u2013");
  const dec = v.decision;
  setField(v, "task", tm && tm.task ? `${tm.task} (#${tm.task_index})` : dec ? `${dec.task} (#${dec.task_index})` : "\u2013");
  setField(v, "active", tm ? (tm.active.join(", ") || "none") : dec ? (dec.active.join(", ") || "none") : "\u2013");
  setField(v, "operator", tm && tm.operator ? tm.operator : (v.authority && v.authority.operator) || "\u2013");
  setField(v, "battery", tm && tm.battery_soc !== null && tm.battery_soc !== undefined ? fmt(tm.battery_soc * 100, 0, " %") : "\u2013");
  setField(v, "t", est ? fmt(est.t, 2, " s") : "\u2013");

  const auth = v.authority ? v.authority.authority : tm ? tm.authority : "autonomy";
  const holder = v.authority ? v.authority.operator : tm ? tm.operator : "";
  d.authority.dataset.authority = auth;
  d.authority.textContent = auth === "operator" ? `OPERATOR${holder ? " " + holder : ""}${iHold(v) ? " (you)" : ""}` : auth.toUpperCase();
  d.authorityDetail.textContent = v.authority ? `since t = ${fmt(v.authority.since, 1)} s${v.authority.reason ? ": " + v.authority.reason : ""}; lease ${fmt(v.authority.lease_s, 1)} s` : "";
  const level = v.safety ? v.safety.level : tm ? tm.safety_level : "nominal";
  d.safety.dataset.level = level;
  d.safety.textContent = `SAFETY ${level.toUpperCase().replace("_", " ")}`;
  d.safetyDetail.replaceChildren();
  if (v.safety) {
    if (v.safety.reasons.length) d.safetyDetail.append(el("div", {text: v.safety.reasons.join("; ")}));
    if (v.safety.latched.length) d.safetyDetail.append(el("div", {class: "latched", text: `latched until acknowledged: ${v.safety.latched.join(", ")}`}));
  }
  const planState = tm ? tm.plan_state : "";
  d.plan.dataset.state = planState;
  d.plan.textContent = planState ? `plan ${planState}` : (dec ? `task ${dec.task}` : "plan ?");

  renderPlan(v, est);
  renderPlots(v);
  if (v.cameraDirty) renderCamera(v);
  if (v.repsDirty || performance.now() - (v.repsAt || 0) > 500) renderReps(v);  // and twice a second: staleness
  if (v.decisionDirty) renderDecision(v);
  if (v.healthDirty) renderHealth(v);
  if (v.eventsDirty) renderEvents(v);
  if (v.repliesDirty) renderReplies(v);
  renderTeleop(v);
}

function renderCamera(v) {
  v.cameraDirty = false;
  const c = v.camera;
  if (!c) { v.dom.camera.hidden = true; v.dom.noCamera.hidden = false; return; }
  v.dom.camera.src = `data:image/jpeg;base64,${c.jpeg}`;
  v.dom.camera.hidden = false; v.dom.noCamera.hidden = true;
  v.dom.cameraInfo.textContent = `${c.width}\u00d7${c.height}, ${c.edges} edge${c.edges === 1 ? "" : "s"}, t = ${fmt(c.t, 1)} s`;
}

function renderReps(v) {
  v.repsDirty = false;
  v.repsAt = performance.now();
  const reps = Object.values(v.reps || {}).sort((a, b) => (a.kind + a.source).localeCompare(b.kind + b.source));
  if (!reps.length) return;
  const now = v.t;
  const rows = reps.map((r) => {
    const stale = now !== null && now - r.stamp > 2.0;
    const row = el("div", {class: "rep", "data-kind": r.kind, "data-source": r.source, "data-valid": String(r.valid),
                           "data-confidence": String(r.confidence), "data-stale": String(stale),
                           title: JSON.stringify(r.value)},
      el("span", {class: "name", text: `${r.kind}/${r.source}`}),
      el("span", {class: "bar"}, barFill(r.confidence)),
      el("span", {class: "conf", text: r.confidence.toFixed(2)}));
    if (!r.valid) row.append(el("span", {class: "reason", text: `invalid: ${r.reason || "no reason given"}`}));
    return row;
  });
  v.dom.reps.replaceChildren(...rows);
}

function barFill(frac) {
  const i = el("i");
  i.style.width = `${Math.max(0, Math.min(1, frac)) * 100}%`;
  return i;
}

function renderDecision(v) {
  v.decisionDirty = false;
  const d = v.decision;
  if (!d) return;
  v.dom.decisionTask.textContent = `task ${d.task} (#${d.task_index}) at t = ${fmt(d.t, 1)} s`;
  v.dom.decisionReason.textContent = d.reason;
  const active = new Set(d.active), inhibited = new Set(d.inhibited || []);
  const rows = d.scores.map((c) => el("tr", {"data-behaviour": c.behaviour, "data-active": String(active.has(c.behaviour)), "data-eligible": String(c.eligible)},
    el("td", {}, el("b", {text: c.behaviour}), el("div", {class: "dim", text: c.type + (inhibited.has(c.behaviour) ? " (inhibited)" : "")})),
    el("td", {class: "num", text: c.score.toFixed(3)}),
    el("td", {}, ...Object.entries(c.terms).map(([k, x]) => el("span", {class: "term", text: `${k} ${x.toFixed(2)}`}))),
    el("td", {text: c.reason || (active.has(c.behaviour) ? "active" : "")})));
  v.dom.candidates.replaceChildren(...rows);
  // the behaviour selector offers the current task's behaviours
  const sel = v.dom.behaviour, keep = sel.value;
  const names = d.scores.map((c) => c.behaviour);
  if (names.join("|") !== [...sel.options].map((o) => o.value).join("|")) {
    sel.replaceChildren(...names.map((n) => el("option", {value: n, text: n})));
    if (names.includes(keep)) sel.value = keep;
  }
}

function renderHealth(v) {
  v.healthDirty = false;
  const agents = Object.values(v.health || {}).sort((a, b) => a.agent.localeCompare(b.agent));
  v.dom.health.replaceChildren(...agents.map((h) => el("tr", {"data-agent": h.agent, "data-state": h.state, "data-misses": String(h.deadline_misses > 0), title: h.error || ""},
    el("td", {text: h.agent}), el("td", {class: "dim", text: h.type}), el("td", {text: h.state}),
    el("td", {class: "num misses", text: String(h.deadline_misses)}), el("td", {class: "num", text: String(h.restarts)}),
    el("td", {class: "num", text: h.step_wall_mean_s ? `${(h.step_wall_mean_s * 1e3).toFixed(2)} ms` : ""}))));
  const sel = v.dom.paramAgent, keep = sel.value;
  const names = agents.map((h) => h.agent);
  if (names.join("|") !== [...sel.options].map((o) => o.value).join("|")) {
    sel.replaceChildren(...names.map((n) => el("option", {value: n, text: n})));
    if (names.includes(keep)) sel.value = keep;
  }
}

function renderEvents(v) {
  v.eventsDirty = false;
  const min = SEVERITIES.indexOf(v.dom.severity.value);
  const text = v.dom.eventFilter.value.trim().toLowerCase();
  const shown = [];
  const tasks = new Set();
  for (let i = v.events.length - 1; i >= 0 && shown.length < MAX_EVENTS_SHOWN; i--) {
    const e = v.events[i];
    if (e.kind.startsWith("task.") && e.data && e.data.task) tasks.add(e.data.task);
    if (SEVERITIES.indexOf(e.severity) < min) continue;
    if (text && !(`${e.kind} ${e.text} ${e.source}`.toLowerCase().includes(text))) continue;
    shown.push(el("li", {class: "event", "data-severity": e.severity, "data-kind": e.kind},
      el("span", {class: "mono", text: fmt(e.t, 1)}), el("span", {class: "sev", text: e.severity}),
      el("span", {}, el("span", {class: "kind", text: e.kind}), " ", e.text, el("span", {class: "dim", text: ` (${e.source})`}))));
  }
  v.dom.events.replaceChildren(...shown);
  for (const e of v.events) if (e.data && typeof e.data.task === "string") tasks.add(e.data.task);
  const dl = v.dom.tasks;
  if (dl.childElementCount !== tasks.size) dl.replaceChildren(...[...tasks].map((t) => el("option", {value: t})));
}

function renderReplies(v) {
  v.repliesDirty = false;
  const items = [];
  for (let i = v.replies.length - 1; i >= 0 && items.length < MAX_REPLIES_SHOWN; i--) {
    const r = v.replies[i];
    items.push(el("li", {class: "reply", "data-accepted": String(r.accepted), "data-command": r.command, "data-origin": r.origin || "vehicle"},
      el("span", {class: "mono", text: r.t === null || r.t === undefined ? "console" : fmt(r.t, 1)}),
      el("span", {}, el("span", {class: "mark", text: r.accepted ? "\u2713 " : "\u2717 "}), r.command),
      el("span", {}, el("span", {class: "reason", text: r.accepted ? "accepted" : r.reason}), el("span", {class: "dim", text: r.signer ? ` (${r.signer})` : ""}))));
  }
  v.dom.replies.replaceChildren(...items);
}

/* ---------------------------------------------------------------- canvases */

function sizeCanvas(cv) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(10, cv.clientWidth), h = Math.max(10, cv.clientHeight);
  if (cv.width !== Math.round(w * dpr) || cv.height !== Math.round(h * dpr)) { cv.width = Math.round(w * dpr); cv.height = Math.round(h * dpr); }
  const ctx = cv.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return {ctx, w, h};
}

function niceStep(span, target) {
  const raw = span / Math.max(1, target);
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
  return 10 * p;
}

function renderPlan(v, est) {
  const cv = v.dom.planCanvas;
  const {ctx, w, h} = sizeCanvas(cv);
  ctx.clearRect(0, 0, w, h);
  const pts = [];
  for (const s of v.truthS) if (s.n !== null) pts.push(s);
  for (const s of v.est) if (s.n !== null) pts.push(s);
  for (const s of v.waypoints) pts.push(s);
  if (est && est.pos) pts.push({n: est.pos[0], e: est.pos[1]});
  const chart = v.chart;
  if (chart) {
    for (const r of chart.routes) for (const [n, e] of r.points) pts.push({n, e});
    for (const o of chart.obstacles) {
      if (o.centre) { pts.push({n: o.centre[0] - o.radius, e: o.centre[1] - o.radius}); pts.push({n: o.centre[0] + o.radius, e: o.centre[1] + o.radius}); }
      if (o.start) { pts.push({n: o.start[0], e: o.start[1]}); pts.push({n: o.end[0], e: o.end[1]}); }
    }
    const g = chart.region;
    if (g && g.centre_m) { pts.push({n: g.centre_m[0] - g.radius_m, e: g.centre_m[1] - g.radius_m}); pts.push({n: g.centre_m[0] + g.radius_m, e: g.centre_m[1] + g.radius_m}); }
    if (g && g.north_m && g.east_m) { pts.push({n: g.north_m[0], e: g.east_m[0]}); pts.push({n: g.north_m[1], e: g.east_m[1]}); }
  }
  if (!pts.length) { ctx.fillStyle = "#8296a8"; ctx.fillText("no position yet", 10, 20); return; }
  let n0 = Infinity, n1 = -Infinity, e0 = Infinity, e1 = -Infinity;
  for (const p of pts) { n0 = Math.min(n0, p.n); n1 = Math.max(n1, p.n); e0 = Math.min(e0, p.e); e1 = Math.max(e1, p.e); }
  const span = Math.max(n1 - n0, e1 - e0, 10) * 1.15;
  const cn = (n0 + n1) / 2, ce = (e0 + e1) / 2;
  const scale = Math.min(w, h) / span;  // px per m, the same both ways
  const X = (e) => w / 2 + (e - ce) * scale, Y = (n) => h / 2 - (n - cn) * scale;
  // grid
  const step = niceStep(Math.max(w, h) / scale, 8);
  ctx.strokeStyle = "#1c2b3a"; ctx.fillStyle = "#5f7386"; ctx.lineWidth = 1; ctx.font = "10px sans-serif";
  const eMin = ce - w / 2 / scale, eMax = ce + w / 2 / scale, nMin = cn - h / 2 / scale, nMax = cn + h / 2 / scale;
  for (let e = Math.ceil(eMin / step) * step; e <= eMax; e += step) {
    ctx.beginPath(); ctx.moveTo(X(e), 0); ctx.lineTo(X(e), h); ctx.stroke(); ctx.fillText(`${+e.toFixed(6)} E`, X(e) + 2, h - 4);
  }
  for (let n = Math.ceil(nMin / step) * step; n <= nMax; n += step) {
    ctx.beginPath(); ctx.moveTo(0, Y(n)); ctx.lineTo(w, Y(n)); ctx.stroke(); ctx.fillText(`${+n.toFixed(6)} N`, 2, Y(n) - 2);
  }
  // north arrow
  ctx.fillStyle = "#d9e4ee"; ctx.font = "bold 12px sans-serif"; ctx.fillText("N", w - 18, 16);
  ctx.beginPath(); ctx.moveTo(w - 14, 20); ctx.lineTo(w - 18, 32); ctx.lineTo(w - 10, 32); ctx.closePath(); ctx.fill();
  const line = (arr, color, dash) => {
    ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.setLineDash(dash || []);
    ctx.beginPath(); let first = true;
    for (const s of arr) { if (s.n === null) continue; if (first) { ctx.moveTo(X(s.e), Y(s.n)); first = false; } else ctx.lineTo(X(s.e), Y(s.n)); }
    ctx.stroke(); ctx.setLineDash([]);
  };
  const routeCount = drawChart(ctx, v, X, Y, scale, w, h);
  line(v.truthS, "#a3a3a3", [5, 4]);
  line(v.est, "#38bdf8");
  drawDetectedObstacle(ctx, v, est, X, Y);
  // waypoints reached
  ctx.fillStyle = "#facc15"; ctx.strokeStyle = "#facc15";
  v.waypoints.forEach((p, i) => {
    ctx.beginPath(); ctx.arc(X(p.e), Y(p.n), 5, 0, 2 * Math.PI); ctx.stroke();
    ctx.fillText(String(i + 1), X(p.e) + 7, Y(p.n) - 7);
  });
  // the vehicle, pointing along its heading
  if (est && est.pos && est.att) {
    const psi = est.att[2];
    const x = X(est.pos[1]), y = Y(est.pos[0]);
    ctx.save(); ctx.translate(x, y); ctx.rotate(psi);
    ctx.fillStyle = "#38bdf8"; ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(0, -14); ctx.lineTo(8, 10); ctx.lineTo(0, 5); ctx.lineTo(-8, 10); ctx.closePath(); ctx.fill(); ctx.stroke();
    ctx.restore();
  }
  // a scale bar
  const bar = niceStep(span / 4, 1);
  ctx.strokeStyle = "#d9e4ee"; ctx.lineWidth = 2; ctx.beginPath(); ctx.moveTo(12, h - 18); ctx.lineTo(12 + bar * scale, h - 18); ctx.stroke();
  ctx.fillStyle = "#d9e4ee"; ctx.font = "11px sans-serif"; ctx.fillText(`${bar} m`, 12, h - 24);
  // numbers for tests and for anyone reading the page's data
  const lt = v.truthS[v.truthS.length - 1], le = v.est[v.est.length - 1];
  cv.dataset.truthPoints = String(v.truthS.length);
  cv.dataset.estPoints = String(v.est.length);
  if (lt) { cv.dataset.truthT = String(lt.t); cv.dataset.truthN = String(lt.n); cv.dataset.truthE = String(lt.e); }
  if (le) { cv.dataset.estT = String(le.t); cv.dataset.estN = String(le.n); cv.dataset.estE = String(le.e); }
  if (est && est.att) cv.dataset.headingDeg = wrap360(est.att[2] * DEG).toFixed(2);
  cv.dataset.routePoints = String(routeCount);
  cv.dataset.region = chart && chart.region ? (chart.region.centre_m ? "circle" : "box") : "";
  cv.dataset.obstacles = String(chart ? chart.obstacles.length : 0);
  cv.dataset.maxDepth = chart && chart.max_depth_m !== null ? String(chart.max_depth_m) : "";
  if (v.truth) cv.dataset.truthHeadingDeg = wrap360(v.truth.eta[5] * DEG).toFixed(2);
}

/* The chart: the safety region (orange, dashed; a box's open sides run to the edge), the obstacles the
 * mission declares (red), and the plan's routes (the running task's bright, the others dim, contingencies
 * dotted), each point numbered. Returns how many route points were drawn. */
function drawChart(ctx, v, X, Y, scale, w, h) {
  const chart = v.chart;
  if (!chart) return 0;
  const g = chart.region;
  if (g) {
    ctx.save();
    ctx.strokeStyle = "#fb923c"; ctx.fillStyle = "rgba(251, 146, 60, 0.06)"; ctx.lineWidth = 1.5; ctx.setLineDash([8, 5]);
    ctx.beginPath();
    if (g.centre_m) {
      ctx.arc(X(g.centre_m[1]), Y(g.centre_m[0]), g.radius_m * scale, 0, 2 * Math.PI);
    } else {
      const x0 = g.east_m ? X(g.east_m[0]) : -10, x1 = g.east_m ? X(g.east_m[1]) : w + 10;
      const y0 = g.north_m ? Y(g.north_m[1]) : -10, y1 = g.north_m ? Y(g.north_m[0]) : h + 10;
      ctx.rect(x0, y0, x1 - x0, y1 - y0);
    }
    ctx.fill(); ctx.stroke(); ctx.restore();
    ctx.fillStyle = "#fb923c"; ctx.font = "10px sans-serif";
    ctx.fillText("region", g.centre_m ? X(g.centre_m[1]) + 4 : (g.east_m ? X(g.east_m[0]) + 4 : 4),
                 g.centre_m ? Y(g.centre_m[0]) - g.radius_m * scale + 12 : (g.north_m ? Y(g.north_m[1]) + 12 : 12));
  }
  ctx.save();
  ctx.strokeStyle = "#f87171"; ctx.fillStyle = "rgba(248, 113, 113, 0.35)"; ctx.lineWidth = 2;
  for (const o of chart.obstacles) {
    ctx.beginPath();
    if (o.centre) { ctx.arc(X(o.centre[1]), Y(o.centre[0]), Math.max(2, o.radius * scale), 0, 2 * Math.PI); ctx.fill(); ctx.stroke(); }
    else if (o.start) { ctx.moveTo(X(o.start[1]), Y(o.start[0])); ctx.lineTo(X(o.end[1]), Y(o.end[0])); ctx.lineWidth = 4; ctx.stroke(); ctx.lineWidth = 2; }
  }
  ctx.restore();
  const tm = v.telemetry;
  const running = tm ? tm.task : (v.decision ? v.decision.task : "");
  let n = 0;
  ctx.save();
  ctx.font = "10px sans-serif";
  for (const r of chart.routes) {
    const on = r.task === running;
    const color = on ? "#a78bfa" : "rgba(167, 139, 250, 0.45)";
    ctx.strokeStyle = color; ctx.fillStyle = color; ctx.lineWidth = on ? 1.5 : 1;
    ctx.setLineDash(r.contingency ? [2, 4] : []);
    ctx.beginPath();
    r.points.forEach(([pn, pe], i) => { if (i === 0) ctx.moveTo(X(pe), Y(pn)); else ctx.lineTo(X(pe), Y(pn)); });
    ctx.stroke(); ctx.setLineDash([]);
    r.points.forEach(([pn, pe], i) => {
      ctx.beginPath(); ctx.arc(X(pe), Y(pn), 3, 0, 2 * Math.PI); ctx.fill();
      if (r.points.length <= 40) ctx.fillText(String(i + 1), X(pe) + 5, Y(pn) + 12);
    });
    n += r.points.length;
  }
  ctx.restore();
  return n;
}

/* The forward sonar's obstacle, where the obstacle representation gives a range: a red cross that far
 * ahead of the vehicle along its heading. */
function drawDetectedObstacle(ctx, v, est, X, Y) {
  const cv = v.dom.planCanvas;
  cv.dataset.obstacleRange = "";
  if (!est || !est.pos || !est.att) return;
  const rep = Object.values(v.reps || {}).find((r) => r.kind === "obstacle" && r.valid && r.value && typeof r.value.range === "number");
  if (!rep) return;
  const r = rep.value.range, psi = est.att[2];
  const n = est.pos[0] + r * Math.cos(psi), e = est.pos[1] + r * Math.sin(psi);
  const x = X(e), y = Y(n);
  ctx.save(); ctx.strokeStyle = "#f87171"; ctx.lineWidth = 2.5;
  ctx.beginPath(); ctx.moveTo(x - 6, y - 6); ctx.lineTo(x + 6, y + 6); ctx.moveTo(x + 6, y - 6); ctx.lineTo(x - 6, y + 6); ctx.stroke();
  ctx.fillStyle = "#f87171"; ctx.font = "10px sans-serif"; ctx.fillText(`${r.toFixed(1)} m`, x + 8, y - 6);
  ctx.restore();
  cv.dataset.obstacleRange = r.toFixed(2);
}

function renderPlots(v) {
  const win = +v.dom.window.value;
  const tEnd = v.t ?? 0, t0 = tEnd - win;
  const P = v.dom.plots;
  const limits = [];
  if (v.chart && v.chart.max_depth_m !== null) limits.push([v.chart.max_depth_m, "#f87171", "max depth"]);
  if (v.chart && v.chart.bottom_depth_m !== null) limits.push([v.chart.bottom_depth_m, "#b45309", "sea floor"]);
  drawPlot(P.depth, v, t0, tEnd, "depth (m, down is down)", [["d", "#38bdf8", "depth"]], {invert: true, limits});
  drawPlot(P.attitude, v, t0, tEnd, "attitude (deg)", [["roll", "#f472b6", "roll"], ["pitch", "#34d399", "pitch"]], {});
  drawPlot(P.heading, v, t0, tEnd, "heading (deg)", [["yaw", "#facc15", "heading"]], {heading: true});
  drawPlot(P.speed, v, t0, tEnd, "speed (m/s)", [["u", "#a78bfa", "speed"]], {zero: true});
}

function drawPlot(cv, v, t0, t1, title, lines, opts) {
  const {ctx, w, h} = sizeCanvas(cv);
  ctx.clearRect(0, 0, w, h);
  const L = 40, R = 6, T = 14, B = 14;
  // a heading near north is drawn in (-180, 180], elsewhere in [0, 360), so it does not jump across the plot
  let signed = false;
  if (opts.heading) {
    let near0 = false, near180 = false;
    for (const arr of [v.est, v.truthS]) for (let i = arr.length - 1; i >= 0 && arr[i].t >= t0; i--) {
      const x = arr[i].yaw; if (x === null || x === undefined) continue;
      const a = wrap360(x); if (a < 90 || a > 270) near0 = true; else near180 = true;
    }
    signed = near0 && !near180;
  }
  const val = (s, key) => {
    let x = s[key];
    if (x === null || x === undefined) return null;
    if (opts.heading) { x = wrap360(x); if (signed && x > 180) x -= 360; }
    return x;
  };
  const series = [];
  for (const [key, color, label] of lines) {
    series.push({arr: v.est, key, color, label, dash: []});
    series.push({arr: v.truthS, key, color, label, dash: [4, 3], alpha: 0.6});
  }
  let lo = Infinity, hi = -Infinity;
  for (const s of series) for (let i = s.arr.length - 1; i >= 0; i--) {
    const p = s.arr[i]; if (p.t < t0) break;
    const x = val(p, s.key); if (x === null) continue; lo = Math.min(lo, x); hi = Math.max(hi, x);
  }
  ctx.fillStyle = "#8296a8"; ctx.font = "10px sans-serif"; ctx.fillText(title, L, 10);
  if (!isFinite(lo)) { ctx.fillText("no data", L + 4, h / 2); return; }
  if (opts.zero) lo = Math.min(lo, 0);
  if (opts.heading) { lo = Math.max(signed ? -180 : 0, lo - 5); hi = Math.min(signed ? 180 : 360, hi + 5); }
  if (hi - lo < 1e-6) { lo -= 0.5; hi += 0.5; }
  const pad = (hi - lo) * 0.08; lo -= pad; hi += pad;
  const X = (t) => L + (t - t0) / (t1 - t0) * (w - L - R);
  const Y = opts.invert ? (x) => T + (x - lo) / (hi - lo) * (h - T - B) : (x) => h - B - (x - lo) / (hi - lo) * (h - T - B);
  // limits (the envelope's maximum depth, the sea floor): a dashed line where they fall on the plot, else
  // their value written at the edge they lie beyond
  const offPlot = [];
  for (const [y, color, label] of opts.limits || []) {
    if (y >= lo && y <= hi) {
      ctx.strokeStyle = color; ctx.setLineDash([6, 4]); ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(L, Y(y)); ctx.lineTo(w - R, Y(y)); ctx.stroke(); ctx.setLineDash([]);
      ctx.fillStyle = color; ctx.fillText(`${label} ${y} m`, L + 4, Y(y) - 3);
    } else offPlot.push([y, color, label]);
  }
  offPlot.forEach(([y, color, label], i) => {
    ctx.fillStyle = color;
    ctx.fillText(`${label} ${y} m ${(y > hi) === !!opts.invert ? "\u2193" : "\u2191"}`, L + 4 + i * 110, (y > hi) === !!opts.invert ? h - B - 3 : T + 9);
  });
  cv.dataset.limits = (opts.limits || []).map(([y, , label]) => `${label}=${y}`).join(",");
  ctx.fillStyle = "#8296a8";
  ctx.strokeStyle = "#1c2b3a"; ctx.lineWidth = 1;
  const step = niceStep(hi - lo, 4);
  for (let y = Math.ceil(lo / step) * step; y <= hi; y += step) {
    ctx.beginPath(); ctx.moveTo(L, Y(y)); ctx.lineTo(w - R, Y(y)); ctx.stroke();
    ctx.fillText(String(+y.toFixed(3)), 2, Y(y) + 3);
  }
  const ts = niceStep(t1 - t0, 6);
  for (let t = Math.ceil(t0 / ts) * ts; t <= t1; t += ts) { if (t < 0) continue; ctx.fillText(`${+t.toFixed(1)}`, X(t) - 6, h - 2); }
  for (const s of series) {
    ctx.strokeStyle = s.color; ctx.globalAlpha = s.alpha || 1; ctx.setLineDash(s.dash); ctx.lineWidth = 1.5;
    ctx.beginPath(); let first = true, prev = null;
    for (const p of s.arr) {
      if (p.t < t0) continue;
      const x = val(p, s.key); if (x === null) { first = true; continue; }
      if (opts.heading && prev !== null && Math.abs(x - prev) > 180) first = true;  // no line across 0/360
      if (first) { ctx.moveTo(X(p.t), Y(x)); first = false; } else ctx.lineTo(X(p.t), Y(x));
      prev = x;
    }
    ctx.stroke(); ctx.setLineDash([]); ctx.globalAlpha = 1;
  }
  let lx = w - R - 4;
  ctx.textAlign = "right";
  for (const [key, color, label] of [...lines].reverse()) {
    const last = v.est.length ? v.est[v.est.length - 1] : v.truthS[v.truthS.length - 1];
    const x = last ? val(last, key) : null;
    ctx.fillStyle = color; const text = `${label} ${x === null ? "\u2013" : x.toFixed(2)}`;
    ctx.fillText(text, lx, 10); lx -= ctx.measureText(text).width + 10;
  }
  ctx.textAlign = "left";
}

/* ---------------------------------------------------------------- commands */

const CMD_LABEL = {start: "mission", pause: "mission", resume: "mission", abort: "mission", skip: "skip",
  "behaviour-select": "behaviour", "behaviour-inhibit": "behaviour", "behaviour-release": "behaviour",
  param: "param", ack: "ack", "control-request": "control", "control-release": "control"};

function applyPermissions(v) {
  const h = C.hello;
  const can = !!(h && h.can_command);
  const why = h ? (h.why_not || "") : "connecting to the console";
  for (const b of v.node.querySelectorAll("button[data-cmd]")) {
    b.disabled = !can;
    b.title = can ? "" : `cannot command: ${why}`;
  }
  v.dom.cannot.hidden = can;
  v.dom.cannot.textContent = can ? "" : `Commands disabled: ${why}`;
}

function confirmDialog(title, text, okLabel) {
  return new Promise((resolve) => {
    const d = $("#confirm");
    $("#confirm-title").textContent = title;
    $("#confirm-text").textContent = text;
    $("#confirm-ok").textContent = okLabel;
    d.returnValue = "";
    d.onclose = () => resolve(d.returnValue === "ok");
    d.showModal();
    $("#confirm-cancel").focus();
  });
}

function parseValue(text) {
  const t = text.trim();
  if (t === "true") return true;
  if (t === "false") return false;
  if (t !== "" && !isNaN(Number(t))) return Number(t);
  return t;
}

async function onCommandButton(v, which) {
  let command = CMD_LABEL[which], body = {};
  if (["start", "pause", "resume", "abort"].includes(which)) {
    body = {action: which};
    if (which === "abort") {
      const ok = await confirmDialog(`Abort ${v.name}'s mission?`, "The plan stops for good and the vehicle goes to its safe state. This cannot be resumed.", "Abort mission");
      if (!ok) return;
      body.reason = "operator pressed abort";
    }
  } else if (which === "skip") body = {task: v.dom.skipTask.value.trim()};
  else if (which.startsWith("behaviour-")) body = {behaviour: v.dom.behaviour.value, action: which.slice(10)};
  else if (which === "param") body = {agent: v.dom.paramAgent.value, name: v.dom.paramName.value.trim(), value: parseValue(v.dom.paramValue.value)};
  else if (which === "ack") {
    const limits = v.dom.ackLimits.value.split(/[\s,]+/).filter(Boolean);
    body = {limits, text: v.dom.ackText.value};
  } else if (which === "control-request") {
    const ok = await confirmDialog(`Take control of ${v.name}?`, "You drive the vehicle with the keyboard or a gamepad until you release control. If this console goes quiet, the failsafe takes over.", "Take control");
    if (!ok) return;
    body = {action: "request", reason: "operator took control from the console"};
    C.controlPending[v.name] = performance.now();
    C.owned[v.name] = true;
  } else if (which === "control-release") { body = {action: "release", reason: "operator released control"}; delete C.owned[v.name]; }
  command_(v, command, body);
}

function command_(v, command, body, quiet) {
  const id = C.nextId++;
  if (!quiet) C.requests[id] = {vehicle: v.name, command, at: performance.now()};
  if (!send({type: "command", id, vehicle: v.name, command, body}) && !quiet)
    toast({accepted: false, command, reason: "not sent: the page has no link to the console"});
  return id;
}

function onAnswer(a) {
  const req = C.requests[a.id];
  delete C.requests[a.id];
  if (!req && (a.command === "axes" || a.command === "heartbeat")) {
    if (!a.accepted) { C.lastTeleopRefusal = a.reason; scheduleRender(); }
    return;
  }
  if (a.command === "control" && !a.accepted) delete C.controlPending[a.vehicle];
  toast(a);
}

function toast(a) {
  let box = $(".toast");
  if (!box) { box = el("div", {class: "toast"}); document.body.append(box); }
  const item = el("div", {"data-accepted": String(!!a.accepted), class: "answer"},
    el("b", {text: `${a.vehicle ? a.vehicle + ": " : ""}${a.command} ${a.accepted ? "accepted" : "refused"}`}),
    a.accepted ? null : el("div", {class: "reason", text: a.reason}));
  box.append(item);
  setTimeout(() => item.remove(), a.accepted ? 3000 : 8000);
}

/* ---------------------------------------------------------------- teleoperation */

function iHold(v) {
  const h = C.hello;
  if (!h || !h.can_command) return false;
  const a = v.authority;
  if (a) return a.authority === "operator" && a.operator === h.signer;
  const tm = v.telemetry;
  return !!(tm && tm.authority === "operator" && tm.operator === h.signer);
}

// This console holds control of a vehicle (iHold), and this page is the one that took it (drives): only one
// window of a console sends the axes and the heartbeats; another window takes over with "Request control".
function drives(v) { return iHold(v) && !!C.owned[v.name]; }

function teleopTarget() {
  const v = C.vehicles[C.current];
  return v && drives(v) ? v : null;
}

const KEYMAP = {KeyW: ["surge", 1], ArrowUp: ["surge", 1], KeyS: ["surge", -1], ArrowDown: ["surge", -1],
  KeyE: ["yaw", 1], ArrowRight: ["yaw", 1], KeyQ: ["yaw", -1], ArrowLeft: ["yaw", -1], KeyF: ["heave", 1], KeyR: ["heave", -1]};

function typing(ev) {
  const t = ev.target;
  return t && (t.tagName === "INPUT" || t.tagName === "SELECT" || t.tagName === "TEXTAREA" || t.isContentEditable);
}

document.addEventListener("keydown", (ev) => {
  if (typing(ev) || ev.ctrlKey || ev.metaKey || ev.altKey) return;
  if (ev.code in KEYMAP || ev.code === "Space") {
    const fresh = !C.keys.has(ev.code);
    C.keys.add(ev.code);
    if (teleopTarget() || ev.code.startsWith("Arrow") || ev.code === "Space") ev.preventDefault();
    if (fresh && teleopTarget()) teleopTick();  // a new key reaches the vehicle now, not at the next tick
  }
});
document.addEventListener("keyup", (ev) => {
  const held = C.keys.delete(ev.code);
  if (held && teleopTarget()) teleopTick();
});
window.addEventListener("blur", () => C.keys.clear());

function readAxes(gain) {
  const a = {surge: 0, heave: 0, yaw: 0};
  for (const k of C.keys) if (k in KEYMAP) { const [axis, s] = KEYMAP[k]; a[axis] += s; }
  for (const k of Object.keys(a)) a[k] = Math.max(-1, Math.min(1, a[k])) * gain;
  C.gamepad = null;
  const pads = navigator.getGamepads ? navigator.getGamepads() : [];
  for (const p of pads) {
    if (!p || !p.connected) continue;
    C.gamepad = p.id;
    const dz = (x) => (x === undefined || Math.abs(x) < 0.12) ? 0 : x;
    // ArduSub's and Cockpit's default layout (the standard mapping's axes): left stick up/down heave
    // (down dives) and left/right yaw; right stick up/down surge
    a.heave += dz(p.axes[1]) * gain; a.yaw += dz(p.axes[0]) * gain; a.surge += -dz(p.axes[3]) * gain;
    break;
  }
  if (C.keys.has("Space")) { a.surge = a.heave = a.yaw = 0; }
  for (const k of Object.keys(a)) a[k] = Math.round(Math.max(-1, Math.min(1, a[k])) * 1000) / 1000;
  return a;
}

function teleopTick() {
  const v = C.vehicles[C.current];
  const gain = v ? +v.dom.gain.value : 0.6;
  C.axes = readAxes(gain);
  const target = teleopTarget();
  if (target) { command_(target, "axes", {...C.axes}, true); C.sent.axes++; }
}

function heartbeatTick() {
  // the vehicle whose axes flow (20 Hz) has its lease kept by them; the others held get a heartbeat
  const now = performance.now();
  const driven = teleopTarget();
  for (const v of Object.values(C.vehicles)) {
    const pending = C.controlPending[v.name];
    if (pending && now - pending > 3000) delete C.controlPending[v.name];
    if (v === driven) continue;
    if (drives(v) || C.controlPending[v.name]) { command_(v, "heartbeat", {}, true); C.sent.heartbeat++; }
  }
  for (const v of Object.values(C.vehicles)) if (iHold(v)) delete C.controlPending[v.name];
}

function renderTeleop(v) {
  const active = drives(v);
  v.dom.teleop.dataset.active = String(active);
  for (const axis of ["surge", "heave", "yaw"]) {
    const x = active ? C.axes[axis] : 0;
    const bar = $(`[data-axis="${axis}"]`, v.node);
    bar.style.left = x >= 0 ? "50%" : `${50 + x * 50}%`;
    bar.style.width = `${Math.abs(x) * 50}%`;
    $(`[data-axis-value="${axis}"]`, v.node).textContent = x.toFixed(2);
  }
  v.dom.gamepad.textContent = C.gamepad ? `gamepad: ${C.gamepad}` : "no gamepad";
  v.dom.teleopState.textContent = active ? `TELEOP ON: axes at ${AXES_HZ} Hz (they keep the lease; heartbeats at ${HEARTBEAT_HZ} Hz while another tab is shown)` +
    (C.lastTeleopRefusal ? ` (last refusal: ${C.lastTeleopRefusal})` : "") :
    iHold(v) ? "this console holds control from another window: Request control to drive from here" : "teleop off (you do not hold control)";
}

/* ---------------------------------------------------------------- replay */

function setupReplay(r) {
  const bar = $("#replay-bar");
  bar.hidden = false;
  const speed = $("#replay-speed");
  speed.replaceChildren(...r.speeds.map((s) => el("option", {value: String(s), text: `${s}x`})));
  speed.value = String(r.speed);
  speed.onchange = () => send({type: "replay", action: "speed", value: +speed.value});
  const slider = $("#replay-slider");
  slider.max = String(r.duration_s);
  slider.oninput = () => { C.sliderDragging = true; $("#replay-time").textContent = `${(+slider.value).toFixed(1)} / ${r.duration_s.toFixed(1)} s`; };
  slider.onchange = () => { C.sliderDragging = false; send({type: "replay", action: "seek", value: +slider.value}); };
  $("#replay-play").onclick = () => send({type: "replay", action: C.replay && C.replay.playing ? "pause" : "play"});
  $("#replay-file").textContent = r.file;
  document.addEventListener("keydown", (ev) => {
    if (ev.code === "Space" && !typing(ev) && C.mode === "replay") { ev.preventDefault(); $("#replay-play").click(); }
  });
  updateReplay(r);
}

function updateReplay(r) {
  C.replay = r;
  const play = $("#replay-play");
  play.innerHTML = r.playing ? "&#10074;&#10074;" : "&#9654;";
  play.dataset.playing = String(r.playing);
  const slider = $("#replay-slider");
  slider.max = String(r.duration_s);
  if (!C.sliderDragging) {
    slider.value = String(r.position_s);
    $("#replay-time").textContent = `${r.position_s.toFixed(1)} / ${r.duration_s.toFixed(1)} s`;
  }
  const speed = $("#replay-speed");
  if (document.activeElement !== speed) speed.value = String(r.speed);
  document.body.dataset.replayPosition = String(r.position_s);
  document.body.dataset.replayPlaying = String(r.playing);
}

/* ---------------------------------------------------------------- start */

document.addEventListener("DOMContentLoaded", () => {
  $("#alarm-silence").onclick = () => { if (C.alarm) C.silencedAlarm = C.alarm.key; renderAlarm(); };
  $("#help-button").onclick = () => $("#help").showModal();
  window.addEventListener("resize", scheduleRender);
  setInterval(teleopTick, 1000 / AXES_HZ);
  setInterval(heartbeatTick, 1000 / HEARTBEAT_HZ);
  setInterval(scheduleRender, 500);  // the link's age keeps counting when frames stop
  connect();
});
