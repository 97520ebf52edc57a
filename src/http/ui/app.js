// The clinician's page: plain DOM, the service's own API, the key in sessionStorage.
"use strict";

const $ = (id) => document.getElementById(id);
const KEY = "dmp-planner-key";
const state = { patient: null, task: null, urls: {} };

function key() { return sessionStorage.getItem(KEY); }

function say(text) { $("status").textContent = text; }

function alarm(text) {
  const a = $("alert");
  a.textContent = text || "";
  a.hidden = !text;
  if (text) a.scrollIntoView({ block: "nearest" });
}

// Every call carries the key; a problem+json answer becomes an Error with its detail.
async function api(path, options = {}) {
  const headers = Object.assign({ Authorization: "Bearer " + key() }, options.headers || {});
  const res = await fetch(path, Object.assign({}, options, { headers }));
  if (!res.ok) {
    let detail = res.status + " " + res.statusText;
    try { const p = await res.json(); detail = p.detail || p.title || detail; } catch (_) { /* not JSON */ }
    if (res.status === 401) signOut();
    throw new Error(detail);
  }
  return res;
}

function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "onclick") e.addEventListener("click", v); else e.setAttribute(k, v);
  }
  for (const c of children) e.append(c);
  return e;
}

function choose(list, chosen) {
  for (const b of list.querySelectorAll("button")) b.setAttribute("aria-current", String(b === chosen));
}

function signOut() {
  sessionStorage.removeItem(KEY);
  for (const id of ["patients", "patient", "task"]) $(id).hidden = true;
  $("sign-in").hidden = false;
  $("sign-out").hidden = true;
  say("Signed out.");
}

async function loadPatients() {
  const { patients } = await (await api("/v1/patients")).json();
  const list = $("patient-list");
  list.replaceChildren();
  for (const p of patients) {
    const b = el("button", { type: "button", class: "choice" }, p.label || p.id.slice(0, 8));
    b.addEventListener("click", () => { choose(list, b); selectPatient(p).catch((e) => alarm(e.message)); });
    list.append(el("li", {}, b));
  }
  $("sign-in").hidden = true;
  $("patients").hidden = false;
  $("sign-out").hidden = false;
  say(patients.length + " patient(s).");
}

async function selectPatient(p) {
  state.patient = p;
  $("patient-title").textContent = "Patient " + (p.label || p.id);
  $("patient").hidden = false;
  $("task").hidden = true;
  await loadTasks();
}

async function loadTasks() {
  const { tasks } = await (await api(`/v1/patients/${state.patient.id}/tasks`)).json();
  const list = $("task-list");
  list.replaceChildren();
  for (const t of tasks) {
    const b = el("button", { type: "button", class: "choice" }, t.task);
    b.addEventListener("click", () => { choose(list, b); showTask(t.task).catch((e) => alarm(e.message)); });
    list.append(el("li", {}, b));
  }
  $("no-tasks").hidden = tasks.length > 0;
}

function pct(x) { return (100 * x).toFixed(2); }

function renderSummary(s) {
  const rows = [];
  for (const sub of s.subtasks) {
    for (const d of sub.dimensions) {
      rows.push(el("tr", {},
        el("td", {}, `${sub.index}: ${d.space} ${d.name}`),
        el("td", {}, String(d.kernels)),
        el("td", {}, pct(d.nde_max)),
        el("td", {}, pct(d.nde_rms)),
        el("td", {}, d.msi == null ? "-" : d.msi.toFixed(3)),
        el("td", {}, String(d.bytes))));
    }
  }
  const head = el("tr", {}, ...["subtask: dimension", "kernels", "NDE max (%)", "NDE rms (%)", "MSI", "bytes"]
    .map((h) => el("th", { scope: "col" }, h)));
  const table = el("table", {}, el("caption", {}, "Learned per subtask and dimension"),
    el("thead", {}, head), el("tbody", {}, ...rows));
  const kernels = s.subtasks.flatMap((x) => x.dimensions).reduce((a, d) => a + d.kernels, 0);
  const totals = el("dl", { class: "totals" },
    el("dt", {}, "kernels"), el("dd", { id: "total-kernels" }, String(kernels)),
    el("dt", {}, "parameter bytes (eq. 14)"), el("dd", { id: "parameter-bytes" }, String(s.parameter_bytes)),
    el("dt", {}, "patient database"), el("dd", {}, s.database_bytes + " bytes"),
    el("dt", {}, "learned at"), el("dd", {}, s.learned_at));
  $("summary").replaceChildren(totals, table);
}

async function showTask(name) {
  state.task = name;
  const base = `/v1/patients/${state.patient.id}/tasks/${name}`;
  const summary = await (await api(base)).json();
  $("task-title").textContent = "Task " + name;
  renderSummary(summary);
  $("task").hidden = false;
  say(`Task ${name}: ${summary.subtasks.length} subtask(s), ${summary.parameter_bytes} parameter bytes.`);
  await loadExecutions();
  await showFigure();
}

async function loadExecutions() {
  const base = `/v1/patients/${state.patient.id}/tasks/${state.task}`;
  const { executions } = await (await api(`${base}/executions`)).json();
  const list = $("execution-list");
  list.replaceChildren();
  $("tracking-figure").hidden = true;
  for (const e of executions) {
    const b = el("button", { type: "button", class: "choice" }, `${e.created_at.slice(0, 19).replace("T", " ")} ${e.outcome}`);
    b.addEventListener("click", guard(async () => {
      choose(list, b);
      const img = $("tracking-img");
      await svgInto(img, "tracking", `${base}/executions/${e.id}/tracking.svg`);
      img.alt = `Commanded and measured joints of the execution of ${e.created_at}.`;
      $("tracking-figure").hidden = false;
    }));
    list.append(el("li", {}, b));
  }
  $("no-executions").hidden = executions.length > 0;
}

const FIGURES = {
  reproduction: "Demonstration (black) and learned primitive (blue) per dimension; the error between them shaded orange.",
  error: "Reproduction error over normalised time, in percent of each dimension's normaliser.",
  kernels: "Kernel centres and widths, with the demonstration's critical points.",
  fan: "The hand's path as recorded (black) and as planned (blue) for a 5 x 5 grid of object positions (for an activity) or of final positions, from above and from the front.",
};

// Figures need the key, so they are fetched and shown from a local object URL.
async function svgInto(img, slot, path) {
  const blob = await (await api(path)).blob();
  if (state.urls[slot]) URL.revokeObjectURL(state.urls[slot]);
  state.urls[slot] = URL.createObjectURL(blob);
  await new Promise((resolve, reject) => {
    img.onload = resolve;
    img.onerror = () => reject(new Error("The figure could not be shown."));
    img.src = state.urls[slot];
  });
}

async function showFigure() {
  const kind = $("figure-kind").value;
  const q = new URLSearchParams(kind === "fan" ? {} : { space: $("figure-space").value });
  if (kind === "kernels") {
    if ($("figure-dimension").value.trim()) q.set("dimension", $("figure-dimension").value.trim());
    q.set("subtask", $("figure-subtask").value || "0");
  }
  const path = `/v1/patients/${state.patient.id}/tasks/${state.task}/plots/${kind}.svg?${q}`;
  const img = $("figure-img");
  await svgInto(img, "figure", path);
  img.alt = FIGURES[kind];
  $("figure-caption").textContent = FIGURES[kind];
  $("figure").hidden = false;
}

function vector(id) {
  const v = $(id).value.trim();
  if (!v) return null;
  const xs = v.split(",").map((x) => Number(x.trim()));
  if (xs.length !== 7 || xs.some((x) => !Number.isFinite(x))) throw new Error(`${$(id).labels[0].textContent}: give 7 numbers separated by commas.`);
  return xs.join(",");
}

async function plan() {
  $("plan-result").textContent = "";
  $("plan-figure").hidden = true;
  const q = new URLSearchParams();
  const goal = vector("plan-goal"), start = vector("plan-start");
  if ($("plan-objects").value.trim()) q.set("objects", $("plan-objects").value.trim());
  // The plan endpoint's defaults (an activity in Cartesian space, its joint setpoints given);
  // a goal typed here is joints, so it asks for a joint plan.
  if (goal) {
    q.set("goal", goal);
    q.set("space", "joint");
  }
  if (start) q.set("start_joints", start);
  if ($("plan-duration").value) q.set("duration", $("plan-duration").value);
  const base = `/v1/patients/${state.patient.id}/tasks/${state.task}`;
  const p = await (await api(`${base}/plan?${q}`)).json();
  const n = p.times.length;
  const joints = p.setpoints ? p.setpoints.position : p.position;
  const end = joints[n - 1].map((v) => v.toFixed(3)).join(", ");
  const slowed = (p.time_scale || []).some((k) => k > 1) ? `, slowed to stay within the robot's limits (time scale per subtask ${p.time_scale.map((k) => k.toFixed(2)).join(", ")})` : "";
  $("plan-result").textContent = `Plan: ${n} samples over ${p.times[n - 1].toFixed(2)} s every ${p.dt} s${slowed}, the joints ending at ${end}.`;
  const img = $("plan-img");
  await svgInto(img, "plan", `${base}/plots/plan.svg?${q}`);
  img.alt = "The plan against the recorded movement, one panel per joint.";
  $("plan-figure").hidden = false;
  say("Planned.");
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// The upload asks for a learn job and polls it, so a long kernel search shows its progress.
async function upload() {
  const task = $("upload-task").value.trim();
  const file = $("upload-file").files[0];
  if (!file) throw new Error("Choose a CSV file.");
  const q = new URLSearchParams({ layout: $("upload-layout").value, regression: $("upload-regression").value });
  if ($("upload-boundaries").value.trim()) q.set("boundaries", $("upload-boundaries").value.trim());
  const base = `/v1/patients/${state.patient.id}/tasks/${task}`;
  const bar = $("learn-bar"), text = $("learn-text");
  $("learn-progress").hidden = false;
  bar.value = 0;
  text.textContent = "uploading";
  const res = await api(`${base}/demonstrations?${q}`, {
    method: "POST",
    headers: { "Content-Type": "text/csv", Prefer: "respond-async" },
    body: await file.text(),
  });
  let job = await res.json();
  const at = res.headers.get("Location");
  while (job.state === "running") {
    bar.value = job.progress;
    text.textContent = job.total ? `${job.done} of ${job.total} dimensions` : "preparing the trials";
    await sleep(250);
    job = await (await api(at)).json();
  }
  if (job.state === "failed") {
    text.textContent = "failed";
    throw new Error(job.error.detail);
  }
  bar.value = 1;
  text.textContent = `done: ${job.total} of ${job.total} dimensions`;
  await loadTasks();
  const b = [...$("task-list").querySelectorAll("button")].find((x) => x.textContent === task);
  if (b) choose($("task-list"), b);
  await showTask(task);
  say(`Learned ${task}.`);
}

function guard(f) {
  return (ev) => {
    ev.preventDefault();
    alarm("");
    say("");
    f().catch((e) => alarm(e.message));
  };
}

document.addEventListener("DOMContentLoaded", () => {
  $("sign-in-form").addEventListener("submit", guard(async () => {
    sessionStorage.setItem(KEY, $("key").value.trim());
    $("key").value = "";
    await loadPatients();
  }));
  $("sign-out").addEventListener("click", signOut);
  $("new-patient-form").addEventListener("submit", guard(async () => {
    await api("/v1/patients", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify($("patient-label").value.trim() ? { label: $("patient-label").value.trim() } : {}),
    });
    $("patient-label").value = "";
    await loadPatients();
  }));
  $("upload-form").addEventListener("submit", guard(upload));
  $("figure-form").addEventListener("submit", guard(showFigure));
  $("plan-form").addEventListener("submit", guard(plan));
  if (key()) loadPatients().catch((e) => alarm(e.message));
});
