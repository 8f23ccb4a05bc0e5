// The lasalle tuning page. It talks to the server only through the JSON API
// (/api/systems, /api/simulate, /api/verify, /api/sweep); the URL's query string holds every
// setting that differs from its default, so a link reproduces the view.
"use strict";

const INTEGRATION = [
  { name: "t_final", label: "t_final", unit: "s", kind: "number" },
  { name: "solver", label: "solver", unit: "", kind: "choice", choices: ["dopri5", "rk4", "euler"] },
  { name: "dt", label: "dt", unit: "s", kind: "number", when: (s) => s.solver !== "dopri5" },
  { name: "rtol", label: "rtol", unit: "-", kind: "number", when: (s) => s.solver === "dopri5" },
  { name: "atol", label: "atol", unit: "-", kind: "number", when: (s) => s.solver === "dopri5" },
  { name: "sample_period", label: "sample period", unit: "s", kind: "number", optional: true },
  { name: "t_step", label: "t_step", unit: "s", kind: "number", optional: true },
];
const METRICS = [
  ["settling_time", "2 % settling time [s]"],
  ["overshoot", "overshoot [-]"],
  ["peak_input", "peak |u|"],
  ["chattering_index", "chattering [-]"],
  ["final_error", "final error"],
  ["input_energy", "input energy"],
];

const app = {
  info: null,          // /api/systems
  system: null,        // the SystemInfo shown
  values: {},          // param name -> number | number[] | string | bool
  integ: {},           // integration field -> value (null: off / default)
  result: null,        // the last /api/simulate response shown
  shownBody: null,     // the request it answers
  pinned: null,        // a pinned response
  seq: 0,              // requests sent
  shown: 0,            // the request whose result is shown
  verifySeq: 0,
  timer: null,
  verifyTimer: null,
  frame: 0,
  playing: false,
};
window.lasalle = app;

const $ = (id) => document.getElementById(id);

function fmt(v) {
  if (v === null || v === undefined) return "-";
  if (typeof v !== "number") return String(v);
  if (v === 0) return "0";
  const a = Math.abs(v);
  if (a < 1e-3 || a >= 1e5) return v.toExponential(3);
  const t = v.toPrecision(4);
  return t.includes(".") && !t.includes("e") ? t.replace(/\.?0+$/, "") : t;
}

function setStatus(text, isError) {
  const el = $("status");
  el.textContent = text;
  el.className = isError ? "error" : "";
}

// ------------------------------------------------------------------------------------------
// Controls
// ------------------------------------------------------------------------------------------
function specApplies(spec) {
  if (!spec.requires) return true;
  return Object.entries(spec.requires).every(([k, v]) => String(app.values[k]) === v);
}

function numberRow(id, label, unit, value, spec, onChange) {
  const row = document.createElement("div");
  row.className = "row";
  const lab = document.createElement("label");
  lab.textContent = label;
  lab.title = unit ? `${label} [${unit}]` : label;
  lab.htmlFor = "n-" + id;
  const num = document.createElement("input");
  num.type = "number";
  num.step = "any";
  num.id = "n-" + id;
  num.value = value;
  row.appendChild(lab);
  if (spec && spec.min !== null && spec.max !== null) {
    const rng = document.createElement("input");
    rng.type = "range";
    rng.id = "p-" + id;
    rng.min = Math.min(spec.min, value);
    rng.max = Math.max(spec.max, value);
    rng.step = spec.step || "any";
    rng.value = value;
    rng.addEventListener("input", () => { num.value = rng.value; onChange(parseFloat(rng.value)); });
    num.addEventListener("change", () => {
      const v = parseFloat(num.value);
      if (Number.isFinite(v)) {
        if (v < parseFloat(rng.min)) rng.min = v;
        if (v > parseFloat(rng.max)) rng.max = v;
        rng.value = v;
      }
      onChange(v);
    });
    row.appendChild(rng);
  } else {
    row.className = "row wide";
    num.addEventListener("change", () => onChange(parseFloat(num.value)));
  }
  row.appendChild(num);
  return row;
}

function buildControls() {
  for (const g of ["controller", "initial", "plant", "integration"]) $("group-" + g).innerHTML = "";
  for (const spec of app.system.params) {
    if (!specApplies(spec)) continue;
    const box = $("group-" + spec.group);
    const value = app.values[spec.name];
    if (spec.kind === "number") {
      box.appendChild(numberRow(spec.name, spec.label, spec.unit, value, spec, (v) => setValue(spec.name, v)));
    } else if (spec.kind === "vector") {
      const big = spec.size > 3;
      value.forEach((v, i) => {
        const label = spec.components ? spec.components[i] : spec.size === 1 ? spec.label : `${spec.label} ${i + 1}`;
        box.appendChild(numberRow(`${spec.name}-${i}`, label, spec.unit, v, big ? null : spec, (x) => {
          const vec = app.values[spec.name].slice();
          vec[i] = x;
          setValue(spec.name, vec);
        }));
      });
    } else if (spec.kind === "choice") {
      const row = document.createElement("div");
      row.className = "row wide";
      row.innerHTML = `<label for="p-${spec.name}">${spec.label}</label>`;
      const sel = document.createElement("select");
      sel.id = "p-" + spec.name;
      for (const c of spec.choices) sel.add(new Option(c, c, false, c === value));
      sel.addEventListener("change", () => { setValue(spec.name, sel.value); buildControls(); });
      row.appendChild(sel);
      box.appendChild(row);
    } else if (spec.kind === "bool") {
      const row = document.createElement("div");
      row.className = "row wide";
      row.innerHTML = `<label for="p-${spec.name}">${spec.label}</label>`;
      const cb = document.createElement("input");
      cb.type = "checkbox";
      cb.id = "p-" + spec.name;
      cb.checked = !!value;
      cb.addEventListener("change", () => setValue(spec.name, cb.checked));
      row.appendChild(cb);
      box.appendChild(row);
    }
  }
  buildIntegration();
  buildMapControls();
}

function buildIntegration() {
  const box = $("group-integration");
  box.innerHTML = "";
  for (const f of INTEGRATION) {
    if (f.when && !f.when(app.integ)) continue;
    if (f.kind === "choice") {
      const row = document.createElement("div");
      row.className = "row wide";
      row.innerHTML = `<label for="p-${f.name}">${f.label}</label>`;
      const sel = document.createElement("select");
      sel.id = "p-" + f.name;
      for (const c of f.choices) sel.add(new Option(c, c, false, c === app.integ[f.name]));
      sel.addEventListener("change", () => {
        app.integ.solver = sel.value;
        if (sel.value !== "dopri5" && !(app.integ.dt > 0)) app.integ.dt = 0.01;
        buildIntegration();
        schedule();
      });
      row.appendChild(sel);
      box.appendChild(row);
      continue;
    }
    const row = numberRow(f.name, f.label, f.unit, app.integ[f.name] ?? "", null, (v) => {
      app.integ[f.name] = Number.isFinite(v) ? v : null;
      schedule();
    });
    row.querySelector("input").placeholder = f.optional ? "off" : "";
    box.appendChild(row);
  }
}

function setValue(name, v) {
  app.values[name] = v;
  schedule();
}

function loadSystem(name, fromUrl) {
  app.system = app.info.systems.find((s) => s.name === name) || app.info.systems[0];
  $("system").value = app.system.name;
  $("system-title").textContent = app.system.title;
  app.values = {};
  for (const s of app.system.params) app.values[s.name] = Array.isArray(s.default) ? s.default.slice() : s.default;
  app.integ = { t_final: app.system.t_final, solver: "dopri5", dt: null, rtol: app.info.solver_defaults.rtol,
                atol: app.info.solver_defaults.atol, sample_period: null, t_step: null };
  if (fromUrl) readUrl();
  app.pinned = null;
  buildControls();
  schedule(0);
}

// ------------------------------------------------------------------------------------------
// URL <-> settings
// ------------------------------------------------------------------------------------------
function same(a, b) { return JSON.stringify(a) === JSON.stringify(b); }

function writeUrl() {
  const q = new URLSearchParams();
  q.set("system", app.system.name);
  for (const s of app.system.params) {
    const v = app.values[s.name];
    if (!specApplies(s) || same(v, s.default)) continue;
    q.set(s.name, Array.isArray(v) ? v.join(",") : String(v));
  }
  const d = { t_final: app.system.t_final, solver: "dopri5", rtol: app.info.solver_defaults.rtol,
              atol: app.info.solver_defaults.atol };
  for (const f of INTEGRATION) {
    const v = app.integ[f.name];
    if (v === null || v === undefined || (f.when && !f.when(app.integ)) || v === d[f.name]) continue;
    q.set(f.name, String(v));
  }
  history.replaceState(null, "", "?" + q.toString());
}

function readUrl() {
  const q = new URLSearchParams(location.search);
  for (const s of app.system.params) {
    if (!q.has(s.name)) continue;
    const t = q.get(s.name);
    if (s.kind === "vector") app.values[s.name] = t.split(",").map(parseFloat);
    else if (s.kind === "number") app.values[s.name] = parseFloat(t);
    else if (s.kind === "bool") app.values[s.name] = t === "true";
    else app.values[s.name] = t;
  }
  for (const f of INTEGRATION) {
    if (!q.has(f.name)) continue;
    app.integ[f.name] = f.kind === "choice" ? q.get(f.name) : parseFloat(q.get(f.name));
  }
}

// ------------------------------------------------------------------------------------------
// Requests
// ------------------------------------------------------------------------------------------
function params(withInitial) {
  const p = {};
  for (const s of app.system.params) {
    if (!specApplies(s) || (!withInitial && s.group === "initial")) continue;
    p[s.name] = app.values[s.name];
  }
  return p;
}

function integration() {
  const out = {};
  for (const f of INTEGRATION) {
    const v = app.integ[f.name];
    if (v === null || v === undefined || (f.when && !f.when(app.integ))) continue;
    out[f.name] = v;
  }
  return out;
}

function simulateBody() {
  return { system: app.system.name, params: params(true), ...integration() };
}

async function post(url, body) {
  const r = await fetch(url, { method: "POST", headers: { "content-type": "application/json" },
                               body: JSON.stringify(body) });
  const data = await r.json();
  return { ok: r.ok, status: r.status, data };
}

function markInvalid(field) {
  document.querySelectorAll(".invalid").forEach((e) => e.classList.remove("invalid"));
  if (!field) return;
  const name = field.replace(/^params\./, "").replace(/\[.*$/, "");
  document.querySelectorAll(`[id^="n-${name}"],[id="p-${name}"]`).forEach((e) => e.classList.add("invalid"));
}

function schedule(delay = 60) {
  clearTimeout(app.timer);
  app.timer = setTimeout(runSimulation, delay);
  clearTimeout(app.verifyTimer);
  app.verifyTimer = setTimeout(runVerify, 400);
}

async function runSimulation() {
  const seq = ++app.seq;
  writeUrl();
  const t0 = performance.now();
  const body = simulateBody();
  let res;
  try {
    res = await post("/api/simulate", body);
  } catch (e) {
    setStatus("no answer from the server: " + e, true);
    return;
  }
  if (seq !== app.seq) return; // a newer request is on its way
  if (!res.ok) {
    if (res.status === 429) { app.timer = setTimeout(runSimulation, 300); return; }
    setStatus(`${res.status}: ${res.data.error}`, true);
    markInvalid(res.data.field);
    return;
  }
  markInvalid(null);
  app.result = res.data;
  app.shown = seq;
  app.shownBody = body;
  render();
  const ms = Math.round(performance.now() - t0);
  setStatus(`${res.data.solver}; ${res.data.status_text.join(", ")}; ${res.data.t.length} points in ${ms} ms`, false);
  document.body.dataset.seq = String(seq);
}

async function runVerify() {
  const seq = ++app.verifySeq;
  $("verdict").textContent = "verifying...";
  $("verdict").className = "";
  let res;
  try {
    res = await post("/api/verify", { system: app.system.name, params: params(false) });
  } catch (e) {
    $("verdict").textContent = "no answer";
    return;
  }
  if (seq !== app.verifySeq) return;
  if (!res.ok) {
    if (res.status === 429) { app.verifyTimer = setTimeout(runVerify, 1000); return; }
    $("verdict").textContent = `${res.status}: ${res.data.error}`;
    return;
  }
  const c = res.data;
  app.certificate = c;
  $("verdict").textContent = c.verdict;
  $("verdict").className = c.verdict;
  $("verdict-note").textContent = c.cached ? "(cached)" : "";
  $("vdot").textContent = c.V_dot;
  $("counterexample").textContent = c.counterexample
    ? `counterexample x = (${c.counterexample.x.map(fmt).join(", ")}): V̇ = ${fmt(c.counterexample.V_dot)} > 0`
    : "";
  const j = c.certificate || {};
  const rows = [
    ["V̇ ≤ 0", c.verdict + (j.scope ? ` (${j.scope})` : "")],
    ["V positive definite", (j.V_positive || "-") + (j.V_positive_scope ? ` (${j.V_positive_scope})` : "")],
    ["V radially unbounded", j.V_radially_unbounded || "-"],
    ["invariance (LaSalle)", j.invariance || "-"],
  ];
  const body = $("premises").querySelector("tbody");
  body.innerHTML = "";
  for (const [name, value] of rows) {
    const tr = document.createElement("tr");
    const a = document.createElement("th");
    const b = document.createElement("td");
    a.textContent = name;
    b.textContent = value;
    b.className = value.split(" ")[0];
    tr.append(a, b);
    body.appendChild(tr);
  }
  $("conclusion").textContent = c.conclusion || j.conclusion || "-";
  $("argument").textContent = c.argument || j.argument || "";
  document.body.dataset.verifySeq = String(seq);
}

// ------------------------------------------------------------------------------------------
// Plots, metrics, animation
// ------------------------------------------------------------------------------------------
const LAYOUT = { margin: { l: 62, r: 10, t: 28, b: 36 }, legend: { orientation: "h" }, uirevision: "keep" };

function traces(res, names, pinned) {
  const out = [];
  if (!res) return out;
  res.series[names[0]].forEach((_, run) => {
    for (const n of names) {
      const suffix = (res.series[n].length > 1 ? ` #${run}` : "") + (pinned ? " (pinned)" : "");
      out.push({ x: res.t, y: res.series[n][run], name: n + suffix, mode: "lines",
                 line: pinned ? { dash: "dash", width: 1 } : { width: 2 } });
    }
  });
  return out;
}

// y-axis title from the units of the plotted series: "q [rad], dq [rad/s]"
function axisTitle(names) {
  const seen = new Map();
  for (const n of names) {
    const base = n.replace(/[0-9]+$/, "");
    if (!seen.has(base)) seen.set(base, app.system.units[n] || "");
  }
  return [...seen].map(([b, u]) => (u ? `${b} [${u}]` : b)).join(", ");
}

function render() {
  const res = app.result;
  const states = stateNames();
  const inputs = app.system.inputs;
  const cfg = { responsive: true, displaylogo: false };
  Plotly.react("plot-states", [...traces(res, states, false), ...traces(pinnedFor(), states, true)],
               { ...LAYOUT, title: { text: "states", font: { size: 13 } }, xaxis: { title: { text: "t [s]" } },
                 yaxis: { title: { text: axisTitle(states) } } }, cfg);
  Plotly.react("plot-inputs", [...traces(res, inputs, false), ...traces(pinnedFor(), inputs, true)],
               { ...LAYOUT, title: { text: "inputs", font: { size: 13 } }, xaxis: { title: { text: "t [s]" } },
                 yaxis: { title: { text: axisTitle(inputs) } } }, cfg);
  Plotly.react("plot-V", [...traces(res, ["V"], false), ...traces(pinnedFor(), ["V"], true)],
               { ...LAYOUT, title: { text: "V(t)", font: { size: 13 } }, xaxis: { title: { text: "t [s]" } },
                 yaxis: { title: { text: axisTitle(["V"]) } } }, cfg);
  renderMetrics();
  setupAnimation();
}

function stateNames() {
  return app.system.states;
}

function pinnedFor() {
  return app.pinned && app.pinned.system === app.system.name ? app.pinned : null;
}

function renderMetrics() {
  const body = $("metrics").querySelector("tbody");
  body.innerHTML = "";
  const pin = pinnedFor();
  for (const [key, name] of METRICS) {
    const unit = app.system.units[key];
    const label = unit ? `${name} [${unit}]` : name;
    const tr = document.createElement("tr");
    const cur = app.result.metrics[key];
    const p = pin ? pin.metrics[key] : null;
    const cell = (vals, which) => {
      const td = document.createElement("td");
      td.dataset.metric = key;
      td.dataset.which = which;
      if (vals) {
        td.dataset.value = JSON.stringify(vals);
        td.textContent = vals.map((v) => (v === null ? "not settled" : fmt(v))).join(", ");
      } else td.textContent = "";
      return td;
    };
    const th = document.createElement("td");
    th.textContent = label;
    tr.append(th, cell(cur, "current"), cell(p, "pinned"));
    body.appendChild(tr);
  }
}

function setupAnimation() {
  const res = app.result;
  const box = $("anim-box");
  if (!res.geometry) {
    box.style.display = "none";
    return;
  }
  box.style.display = "";
  const slider = $("anim-t");
  slider.max = res.t.length - 1;
  if (app.frame > res.t.length - 1) app.frame = 0;
  slider.value = app.frame;
  drawFrame(app.frame);
}

function drawFrame(k) {
  const res = app.result;
  const g = res.geometry;
  $("anim-time").textContent = `t = ${fmt(res.t[k])} s`;
  if (g.x1 !== undefined) {
    // a planar chain from the base (0, 0) through the points x1, y1, x2, y2, ...
    const n = Object.keys(g).filter((key) => /^x[0-9]+$/.test(key)).length;
    const x = [0], y = [0];
    let reach = 0;
    for (let i = 1; i <= n; i++) {
      x.push(g[`x${i}`][0][k]);
      y.push(g[`y${i}`][0][k]);
      for (let j = 0; j < g[`x${i}`][0].length; j++) {
        const r = Math.hypot(g[`x${i}`][0][j] || 0, g[`y${i}`][0][j] || 0);
        if (r > reach) reach = r;
      }
    }
    reach = reach || 1;
    const tip = n ? [g[`x${n}`][0].slice(0, k + 1), g[`y${n}`][0].slice(0, k + 1)] : [[], []];
    const data = [
      { x, y, mode: "lines+markers", line: { width: 5, color: "#243447" }, marker: { size: 9 }, name: "links" },
      { x: tip[0], y: tip[1], mode: "lines", line: { width: 1, color: "#aab" }, name: "tip path" },
    ];
    const layout = { ...LAYOUT, showlegend: false, title: { text: app.system.title, font: { size: 13 } },
                     xaxis: { range: [-reach * 1.1, reach * 1.1] },
                     yaxis: { range: [-reach * 1.1, reach * 1.1], scaleanchor: "x" } };
    Plotly.react("plot-anim", data, layout, { displaylogo: false });
  } else if (g.R !== undefined) {
    const R = g.R[0][k];
    const colors = ["#d62728", "#2ca02c", "#1f77b4"];
    const data = [0, 1, 2].map((i) => ({
      type: "scatter3d", mode: "lines", line: { width: 8, color: colors[i] }, name: `body ${"xyz"[i]}`,
      x: [0, R ? R[0][i] : 0], y: [0, R ? R[1][i] : 0], z: [0, R ? R[2][i] : 0],
    }));
    const ax = { range: [-1.1, 1.1], autorange: false };
    const layout = { margin: { l: 0, r: 0, t: 24, b: 0 }, showlegend: false, uirevision: "keep",
                     title: { text: "body frame", font: { size: 13 } },
                     scene: { xaxis: ax, yaxis: ax, zaxis: ax, aspectmode: "cube" } };
    Plotly.react("plot-anim", data, layout, { displaylogo: false });
  }
}

function play() {
  if (!app.playing || !app.result || !app.result.geometry) { app.playing = false; $("anim-play").textContent = "Play"; return; }
  const n = app.result.t.length;
  app.frame = (app.frame + Math.max(1, Math.round(n / 300))) % n;
  $("anim-t").value = app.frame;
  drawFrame(app.frame);
  requestAnimationFrame(play);
}

// ------------------------------------------------------------------------------------------
// Gain map
// ------------------------------------------------------------------------------------------
function mapChoices() {
  const out = [];
  for (const s of app.system.params) {
    if (!specApplies(s) || s.group === "initial") continue;
    if (s.kind === "number") out.push({ key: s.name, name: s.name, index: null, spec: s, value: app.values[s.name] });
    if (s.kind === "vector" && s.size <= 3) {
      app.values[s.name].forEach((v, i) => out.push({ key: `${s.name}[${i}]`, name: s.name, index: i, spec: s, value: v }));
    }
  }
  return out;
}

function buildMapControls() {
  const ch = mapChoices();
  // x: the first scalar controller gain, y: the next controller gain (k1 and Kp11 for the arm)
  const gains = ch.map((c, i) => [c, i]).filter(([c]) => c.spec.group === "controller");
  const xi = (gains.find(([c]) => c.index === null) || gains[0] || [null, 0])[1];
  const yi = (gains.find(([, i]) => i !== xi) || [null, xi === 0 ? 1 : 0])[1];
  for (const [axis, pick] of [["x", xi], ["y", yi]]) {
    const sel = $("map-" + axis);
    sel.innerHTML = "";
    ch.forEach((c) => sel.add(new Option(c.key, c.key)));
    sel.selectedIndex = Math.min(pick, ch.length - 1);
    const setRange = () => {
      const c = ch[sel.selectedIndex];
      if (!c) return;
      $(`map-${axis}-min`).value = c.spec.min > 0 ? Math.max(c.spec.min, c.value / 4) : c.value - 1;
      $(`map-${axis}-max`).value = c.spec.min > 0 ? c.value * 4 : c.value + 1;
    };
    sel.onchange = setRange;
    setRange();
  }
}

function linspace(a, b, n) {
  return Array.from({ length: n }, (_, i) => (n === 1 ? a : a + ((b - a) * i) / (n - 1)));
}

async function runMap() {
  const ch = mapChoices();
  const cx = ch[$("map-x").selectedIndex];
  const cy = ch[$("map-y").selectedIndex];
  const n = Math.max(2, Math.min(8, parseInt($("map-n").value, 10) || 6));
  const xs = linspace(parseFloat($("map-x-min").value), parseFloat($("map-x-max").value), n);
  const ys = linspace(parseFloat($("map-y-min").value), parseFloat($("map-y-max").value), n);
  const body = { ...simulateBody(), x: { name: cx.name, index: cx.index, values: xs },
                 y: { name: cy.name, index: cy.index, values: ys } };
  setStatus("computing the gain map ...", false);
  const res = await post("/api/sweep", body);
  if (!res.ok) { setStatus(`${res.status}: ${res.data.error}`, true); return; }
  app.map = { res: res.data, cx, cy };
  drawMap();
  setStatus(`gain map: ${n} x ${n} runs`, false);
}

function drawMap() {
  const m = app.map;
  if (!m) return;
  const key = $("map-metric").value;
  const z = m.res.metrics[key];
  Plotly.react("plot-map", [{ type: "heatmap", x: m.res.x.values, y: m.res.y.values, z, colorscale: "Viridis",
                              hovertemplate: `${m.cx.key} %{x:.4g}<br>${m.cy.key} %{y:.4g}<br>${key} %{z:.4g}<extra></extra>` }],
               { ...LAYOUT, xaxis: { title: { text: m.cx.key } }, yaxis: { title: { text: m.cy.key } } },
               { displaylogo: false });
  const div = $("plot-map");
  div.removeAllListeners && div.removeAllListeners("plotly_click");
  div.on("plotly_click", (ev) => {
    const pt = ev.points[0];
    applyAxis(m.cx, pt.x);
    applyAxis(m.cy, pt.y);
    buildControls();
    schedule(0);
  });
}

function applyAxis(c, v) {
  if (c.index === null) app.values[c.name] = v;
  else {
    const vec = app.values[c.name].slice();
    vec[c.index] = v;
    app.values[c.name] = vec;
  }
}

// ------------------------------------------------------------------------------------------
// Downloads
// ------------------------------------------------------------------------------------------
function csv() {
  const rows = [["trace", "run", "t", ...app.result.columns].join(",")];
  const add = (res, label) => {
    if (!res) return;
    res.series[res.columns[0]].forEach((_, run) => {
      res.t.forEach((t, k) => {
        const vals = res.columns.map((c) => res.series[c][run][k]);
        if (vals.some((v) => v === null)) return;
        rows.push([label, run, t, ...vals].join(","));
      });
    });
  };
  add(app.result, "current");
  add(pinnedFor(), "pinned");
  const blob = new Blob([rows.join("\n") + "\n"], { type: "text/csv" });
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = `lasalle-${app.system.name}.csv`;
  a.click();
  URL.revokeObjectURL(a.href);
}

// ------------------------------------------------------------------------------------------
// Start
// ------------------------------------------------------------------------------------------
async function start() {
  const r = await fetch("/api/systems");
  app.info = await r.json();
  const sel = $("system");
  for (const s of app.info.systems) sel.add(new Option(s.name, s.name));
  sel.addEventListener("change", () => { history.replaceState(null, "", "?system=" + sel.value); loadSystem(sel.value, false); });
  $("pin").addEventListener("click", () => { if (app.result) { app.pinned = app.result; render(); } });
  $("unpin").addEventListener("click", () => { app.pinned = null; if (app.result) render(); });
  $("csv").addEventListener("click", csv);
  $("png").addEventListener("click", () => Plotly.downloadImage("plot-states", { format: "png", filename: `lasalle-${app.system.name}` }));
  $("share").addEventListener("click", () => navigator.clipboard && navigator.clipboard.writeText(location.href));
  $("anim-t").addEventListener("input", () => { app.frame = parseInt($("anim-t").value, 10); drawFrame(app.frame); });
  $("anim-play").addEventListener("click", () => {
    app.playing = !app.playing;
    $("anim-play").textContent = app.playing ? "Pause" : "Play";
    if (app.playing) requestAnimationFrame(play);
  });
  $("map-run").addEventListener("click", runMap);
  $("map-metric").addEventListener("change", drawMap);
  const q = new URLSearchParams(location.search);
  loadSystem(q.get("system") || app.info.systems[0].name, true);
}

start();
