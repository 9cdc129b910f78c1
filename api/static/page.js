// The page: list the worked problems, edit a body, Plan / Min-time, show the figure, key numbers and errors.
// A task-plan body ("method": "task_plan") is planned by POST /v1/task-plan and drawn by /v1/task-plan/plot;
// every other body by /v1/plan and /v1/plot. Min-time takes either (POST /v1/min-time).
"use strict";

const $ = (id) => document.getElementById(id);
let current = null; // the selected problem (with its expected values), or null for a hand-written body
let figureUrl = null;

function fmt(x, digits = 6) {
  if (typeof x !== "number") return String(x);
  if (x === 0 || Math.abs(x) < 1e-12) return "0";
  return Number(x.toPrecision(digits)).toString();
}

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
  for (const c of children) node.append(c instanceof Node ? c : document.createTextNode(String(c)));
  return node;
}

function table(headers, rows) {
  const t = el("table");
  t.append(el("tr", {}, ...headers.map((h) => el("th", {}, h))));
  for (const r of rows) t.append(el("tr", {}, ...r.map((c) => (c instanceof Node ? el("td", {}, c) : el("td", {}, c)))));
  return t;
}

function showMessage(text) {
  // an error found before or without an HTTP answer (the editor's JSON, the network): no status to show
  const box = $("errors");
  box.textContent = text;
  box.hidden = false;
  syncHead();
}

function showErrors(status, payload) {
  const box = $("errors");
  let text = `HTTP ${status}`;
  if (payload && Array.isArray(payload.detail)) {
    text += "\n" + payload.detail.map((d) => `${(d.loc || []).join(".") || "body"}: ${d.msg}`).join("\n");
  } else if (payload && payload.detail) {
    text += `: ${payload.detail}`;
  } else if (typeof payload === "string") {
    text += `: ${payload}`;
  }
  box.textContent = text;
  box.hidden = false;
  syncHead();
}

const DEFAULT_TITLE = "Pick a problem, or write a body";

function showHead(problem) {
  $("problem-title").textContent = problem ? problem.title : DEFAULT_TITLE;
  $("problem-source").textContent = problem ? `${problem.source} · ${problem.endpoint}` : "";
  $("problem-description").textContent = problem ? problem.description || "" : "";
  for (const b of document.querySelectorAll("#problem-list button")) b.setAttribute("aria-current", String(!!problem && b.dataset.name === problem.name));
}

function syncHead() {
  // the head names the selected problem only while the editor holds its body
  if (current && JSON.stringify(current.body) === JSON.stringify(readBodyQuiet())) return;
  current = null;
  showHead(null);
}

function clearOutput() {
  $("errors").hidden = true;
  $("numbers").replaceChildren();
  $("figure-box").hidden = true;
}

function readBody() {
  let body;
  try {
    body = JSON.parse($("editor").value);
  } catch (error) {
    showMessage(`the body is not valid JSON: ${error.message}`);
    return null;
  }
  if (body === null || typeof body !== "object" || Array.isArray(body)) {
    showMessage(`the body must be a JSON object such as {"method": "cubic_spline", ...}, not ${Array.isArray(body) ? "an array" : body === null ? "null" : "a " + typeof body}`);
    return null;
  }
  return body;
}

async function postJson(path, body) {
  const response = await fetch(path, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  let payload = null;
  try { payload = await response.json(); } catch (_) { payload = await response.text().catch(() => null); }
  return { ok: response.ok, status: response.status, payload };
}

async function showFigure(url, body, caption) {
  const response = await fetch(url, { method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body) });
  if (!response.ok) {
    let payload = null;
    try { payload = await response.json(); } catch (_) {}
    showErrors(response.status, payload);
    return;
  }
  const blob = await response.blob();
  if (figureUrl) URL.revokeObjectURL(figureUrl);
  figureUrl = URL.createObjectURL(blob);
  const img = $("figure");
  await new Promise((resolve) => { img.onload = resolve; img.onerror = resolve; img.src = figureUrl; });
  $("figure-caption").textContent = caption;
  $("figure-box").hidden = false;
}

function lookup(value, path) {
  for (const part of path.split(".")) {
    if (value === null || value === undefined) return undefined;
    value = Array.isArray(value) ? value[Number(part)] : value[part];
  }
  return value;
}

function checkExpected(item, response) {
  const got = lookup(response, item.path);
  if ("equals" in item) return JSON.stringify(got) === JSON.stringify(item.equals);
  if ("value" in item) {
    const want = Array.isArray(item.value) ? item.value : [item.value];
    const have = Array.isArray(item.value) ? got : [got];
    return Array.isArray(have) && have.length === want.length && want.every((w, i) => typeof have[i] === "number" && Math.abs(have[i] - w) <= item.tolerance);
  }
  return typeof got === "number" && got >= ("min" in item ? item.min : -Infinity) && got <= ("max" in item ? item.max : Infinity);
}

function expectedSummary(endpoint, response) {
  if (!current || current.endpoint !== endpoint || JSON.stringify(current.body) !== JSON.stringify(readBodyQuiet())) return null;
  const results = current.expected.map((item) => checkExpected(item, response));
  const passed = results.filter(Boolean).length;
  const failed = current.expected.filter((_, i) => !results[i]).map((item) => item.path);
  return el("p", { id: "expected", class: passed === results.length ? "ok" : "bad" },
    `Expected values of ${current.name}: ${passed}/${results.length} reproduced` + (failed.length ? ` (not met: ${failed.join(", ")})` : ""));
}

function pretty(body) {
  // two-space JSON with lists of numbers kept on one line
  return JSON.stringify(body, null, 2).replace(/\[\s+([^\[\]{}]*?)\s+\]/g, (_, inner) => `[${inner.split(/,\s*/).join(", ")}]`);
}

function readBodyQuiet() {
  try { return JSON.parse($("editor").value); } catch (_) { return null; }
}

function jointName(body, j) {
  return Array.isArray(body.joint_names) && body.joint_names[j] ? body.joint_names[j] : `joint ${j}`;
}

function isTaskBody(body) {
  // a task-plan body names its method "task_plan" (the default of POST /v1/task-plan, so a body with a path and no method is one too)
  return body.method === "task_plan" || (body.method === undefined && "path" in body && "robot" in body);
}

function renderTaskPlan(r) {
  const box = $("numbers");
  const names = { joint_names: r.robot.joint_names };
  const sing = r.singularity;
  const key = el("div", { class: "key" },
    el("div", {}, "robot", el("b", { id: "robot" }, `${r.robot.name} (${r.robot.dof} joints)`)),
    el("div", {}, "duration", el("b", { id: "duration" }, `${fmt(r.duration)} s`)),
    el("div", {}, "samples", el("b", {}, r.samples.time.length)),
    el("div", {}, "task error", el("b", { id: "task-error" }, `${r.task_error.position.toExponential(1)} m, ${r.task_error.orientation.toExponential(1)} rad`)),
    el("div", {}, "min σ(J)", el("b", { id: "sigma-min", class: sing.events.length ? "bad" : "" }, `${fmt(sing.sigma_min, 4)} at ${fmt(sing.time, 4)} s`)),
    el("div", {}, "limits", el("b", { id: "limits-state", class: r.limits_check ? (r.limits_check.satisfied ? "ok" : "bad") : "" },
      r.limits_check ? (r.limits_check.satisfied ? "satisfied" : "violated") : "none given")));
  if (r.time_scaling) {
    const s = r.time_scaling;
    key.append(el("div", {}, `scaling factor (${s.applied ? "applied" : "reported"})`, el("b", { id: "scaling-factor" }, fmt(s.factor, 5))));
    if (s.binding) key.append(el("div", {}, "binding", el("b", {}, `${jointName(names, s.binding.joint)} ${s.binding.quantity}`)));
  }
  box.append(key);
  const rows = [];
  for (let j = 0; j < r.robot.dof; j++) {
    const row = [jointName(names, j), r.robot.joint_types[j]];
    for (const q of ["velocity", "acceleration", "jerk"]) {
      const p = r.peaks[q][j];
      row.push(`${fmt(p.value)} @ ${fmt(p.time, 5)} s`);
    }
    rows.push(row);
  }
  const t = table(["joint", "type", "velocity", "acceleration", "jerk"], rows);
  t.id = "joint-peaks";
  box.append(el("h3", {}, `Joint peaks (over the ${r.peaks_from})`), t);
  const tp = r.task_peaks;
  box.append(el("p", {}, `Tip peaks: linear velocity ${fmt(tp.linear_velocity.value, 5)}, angular velocity ${fmt(tp.angular_velocity.value, 5)}, ` +
    `linear acceleration ${fmt(tp.linear_acceleration.value, 5)}, angular acceleration ${fmt(tp.angular_acceleration.value, 5)}.`));
  if (sing.events.length) {
    box.append(el("p", { class: "bad" }, "Singular: " + sing.events
      .map((e) => `σ(J) ${fmt(e.minimum, 3)} < ${fmt(sing.threshold)} from ${fmt(e.start_time, 4)} to ${fmt(e.end_time, 4)} s`).join("; ")));
  }
  if (r.ik.branch_switches.length) box.append(el("p", { class: "bad" }, `IK branch switches: ${r.ik.branch_switches.length}`));
  if (r.limits_check && r.limits_check.violations.length) {
    box.append(el("p", { class: "bad" }, "Violations: " + r.limits_check.violations
      .map((v) => `${jointName(names, v.joint)} ${v.quantity} |${fmt(v.peak)}| > ${fmt(v.limit)} at ${fmt(v.time, 5)} s`).join("; ")));
  }
  for (const note of [...r.ik.notes, ...(r.time_scaling ? r.time_scaling.notes : [])]) box.append(el("p", { class: "muted" }, note));
  const expected = expectedSummary("/v1/task-plan", r);
  if (expected) box.append(expected);
}

function renderPlan(body, r) {
  const box = $("numbers");
  const key = el("div", { class: "key" },
    el("div", {}, "duration", el("b", { id: "duration" }, `${fmt(r.duration)} s`)),
    el("div", {}, "segments", el("b", {}, r.segments.length)),
    el("div", {}, "limits", el("b", { class: r.limits_check ? (r.limits_check.satisfied ? "ok" : "bad") : "" },
      r.limits_check ? (r.limits_check.satisfied ? "satisfied" : "violated") : "none given")));
  if (r.time_scaling) {
    const s = r.time_scaling;
    key.append(el("div", {}, `scaling factor (${s.applied ? "applied" : "reported"})`, el("b", { id: "scaling-factor" }, fmt(s.factor, 5))));
    key.append(el("div", {}, "scaled duration", el("b", { id: "scaled-duration" }, `${fmt(s.duration, 5)} s`)));
    if (s.binding) key.append(el("div", {}, "binding", el("b", {}, `${jointName(body, s.binding.joint)} ${s.binding.quantity}`)));
  }
  box.append(key);
  const rows = [];
  for (let j = 0; j < r.dof; j++) {
    const row = [jointName(body, j)];
    for (const q of ["velocity", "acceleration", "jerk"]) {
      const p = r.peaks[q][j];
      row.push(`${fmt(p.value)} @ ${fmt(p.time, 5)} s`);
    }
    rows.push(row);
  }
  box.append(el("h3", {}, "Exact peaks"), table(["joint", "velocity", "acceleration", "jerk"], rows));
  if (r.limits_check && r.limits_check.violations.length) {
    box.append(el("p", { class: "bad" }, "Violations: " + r.limits_check.violations
      .map((v) => `${jointName(body, v.joint)} ${v.quantity} |${fmt(v.peak)}| > ${fmt(v.limit)} at ${fmt(v.time, 5)} s`).join("; ")));
  }
  if (r.time_scaling) for (const note of r.time_scaling.notes) box.append(el("p", { class: "muted" }, note));
  const expected = expectedSummary("/v1/plan", r);
  if (expected) box.append(expected);
}

function renderMinTime(r) {
  const box = $("numbers");
  const rows = Object.entries(r.methods).map(([name, m]) => [
    name,
    m.status,
    m.status === "ok" ? fmt(m.duration, 5) : "–",
    m.ratio_to_uniform !== undefined ? fmt(m.ratio_to_uniform, 3) : "–",
    m.max_limit_ratio !== undefined ? fmt(m.max_limit_ratio, 5) : "–",
    fmt(1000 * m.solve_time_s, 3),
    m.message || [m.gridpoints ? `gridpoints ${m.gridpoints}` : "", m.mode || ""].filter(Boolean).join(", "),
  ]);
  box.append(el("div", { class: "key" },
    el("div", {}, "planned duration", el("b", { id: "duration" }, `${fmt(r.planned_duration)} s`)),
    el("div", {}, "uniform scaling", el("b", {}, r.baseline ? `${fmt(r.baseline.duration, 5)} s` : "–")),
    el("div", {}, "fastest", el("b", { id: "fastest" }, r.fastest || "none"))));
  const t = table(["method", "status", "duration [s]", "/ uniform", "max limit ratio", "solve [ms]", "detail"], rows);
  t.id = "method-table";
  box.append(el("h3", {}, "Methods"), t);
  const expected = expectedSummary("/v1/min-time", r);
  if (expected) box.append(expected);
}

async function run(kind) {
  clearOutput();
  const body = readBody();
  if (!body) return;
  syncHead();
  for (const b of [$("plan-button"), $("min-time-button")]) b.disabled = true;
  $("busy").hidden = false;
  try {
    if (kind === "plan" && isTaskBody(body)) {
      const { ok, status, payload } = await postJson("/v1/task-plan", body);
      if (!ok) return showErrors(status, payload);
      renderTaskPlan(payload);
      await showFigure("/v1/task-plan/plot?format=png", body,
        "The tip's path (target dashed, achieved solid) with the robot at a few instants; joint position, velocity and acceleration (limits dashed); σ_min(J) with its threshold.");
    } else if (kind === "plan") {
      const { ok, status, payload } = await postJson("/v1/plan", body);
      if (!ok) return showErrors(status, payload);
      renderPlan(body, payload);
      await showFigure(`/v1/plot?format=png&jerk=${$("jerk").checked}`, body,
        body.time_scaling === "none" || !body.limits ? "Planned motion." : "Planned motion (light) and uniformly scaled motion (solid); limits dashed, knots as dots.");
    } else {
      const { ok, status, payload } = await postJson("/v1/min-time", body);
      if (!ok) return showErrors(status, payload);
      renderMinTime(payload);
      if (isTaskBody(body)) $("numbers").append(el("p", { class: "muted" }, "Along a task path: Plan draws the path's figure (the min-time figure is for joint-space bodies)."));
      else await showFigure("/v1/plot?format=png&kind=min-time", body, "Velocity (and acceleration) profiles of the min-time methods; limits dashed.");
    }
  } catch (error) {
    showMessage(`the request failed: ${error.message || error}`);
  } finally {
    for (const b of [$("plan-button"), $("min-time-button")]) b.disabled = false;
    $("busy").hidden = true;
  }
}

async function select(name) {
  clearOutput();
  let response, payload;
  try {
    response = await fetch(`/v1/problems/${encodeURIComponent(name)}`);
    payload = await response.json();
  } catch (error) {
    current = null;
    showHead(null);
    return showMessage(`cannot load the problem ${name}: ${error.message || error}`);
  }
  if (!response.ok) {
    current = null;
    showHead(null);
    return showErrors(response.status, payload);
  }
  current = payload;
  showHead(payload);
  $("editor").value = pretty(payload.body);
}

async function loadList() {
  const list = $("problem-list");
  const response = await fetch("/v1/problems");
  const problems = await response.json();
  list.replaceChildren();
  for (const p of problems) {
    const button = el("button", { type: "button", "data-name": p.name },
      el("span", { class: "name" }, p.name), el("span", { class: "meta" }, `${p.method} · ${p.source}`));
    button.title = p.title;
    button.addEventListener("click", () => select(p.name));
    list.append(el("li", {}, button));
  }
}

$("plan-button").addEventListener("click", () => run("plan"));
$("min-time-button").addEventListener("click", () => run("min-time"));
loadList().catch((error) => showMessage(`cannot load the problem list: ${error.message || error}`));
