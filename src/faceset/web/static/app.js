// faceset's page: plain JavaScript, no external resources.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { photo: null, landmarks: null, detected: null, history: [], info: null,
                datasetJob: null };

function showError(message) {
  const box = $("error");
  box.textContent = message;
  box.hidden = !message;
}

// Every text from the server (names, spec values, file names, errors) goes into the page as
// text (textContent, option.text), never as HTML.
function el(tag, props = {}, ...children) {
  const node = Object.assign(document.createElement(tag), props);
  node.append(...children);
  return node;
}

// State-changing requests carry the server's per-session token (the server refuses them
// without it, and a page of another site cannot read it).
async function api(path, options = {}) {
  const method = (options.method || "GET").toUpperCase();
  if (method !== "GET" && !state.info) state.info = await (await fetch("/api/info")).json();
  if (method !== "GET") {
    options = { ...options, headers: { ...(options.headers || {}), "x-faceset-token": state.info.token } };
  }
  const response = await fetch(path, options);
  const type = response.headers.get("content-type") || "";
  if (!response.ok) {
    let message = `${response.status} ${response.statusText}`;
    if (type.includes("json")) message = (await response.json()).error || message;
    throw new Error(message);
  }
  return type.includes("json") ? response.json() : response.blob();
}

function guarded(fn) {
  return async (...args) => {
    try { showError(""); await fn(...args); } catch (err) { showError(err.message); }
  };
}

// -- 1. upload --------------------------------------------------------------------------------

async function upload(file) {
  const form = new FormData();
  form.append("file", file);
  const record = await api("/api/photos", { method: "POST", body: form });
  showPhoto(record);
}

function showPhoto(record) {
  state.photo = record;
  state.landmarks = record.landmarks ? record.landmarks.map((p) => p.slice()) : null;
  state.detected = state.landmarks ? state.landmarks.map((p) => p.slice()) : null;
  state.history = [];
  $("photo-message").textContent = record.message || `${record.name}: ${record.width} x ${record.height}`;
  const faces = $("faces");
  faces.replaceChildren();
  if (record.faces.length > 1) {
    record.faces.forEach((f, i) => {
      const b = document.createElement("button");
      b.textContent = `face ${i}` + (i === record.face ? " (used)" : "");
      b.onclick = guarded(async () => showPhoto(await api(`/api/photos/${record.id}/face/${i}`, { method: "POST" })));
      faces.appendChild(b);
    });
  }
  $("landmark-section").hidden = false;
  $("fit-section").hidden = false;
  $("download-pts").href = `/api/photos/${record.id}/landmarks.pts`;
  $("download-json").href = `/api/photos/${record.id}/landmarks.json`;
  drawLandmarks();
}

// -- 2. landmarks -----------------------------------------------------------------------------

function drawLandmarks() {
  const svg = $("canvas");
  const { width, height, id } = state.photo;
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  svg.setAttribute("width", Math.min(width, 640));
  svg.replaceChildren();
  const image = document.createElementNS("http://www.w3.org/2000/svg", "image");
  image.setAttribute("href", `/api/photos/${id}/image`);
  image.setAttribute("width", width);
  image.setAttribute("height", height);
  svg.appendChild(image);
  if (!state.landmarks) return;
  const radius = Math.max(2, Math.max(width, height) / 200);
  state.landmarks.forEach(([x, y], i) => {
    const c = document.createElementNS("http://www.w3.org/2000/svg", "circle");
    c.setAttribute("cx", x);
    c.setAttribute("cy", y);
    c.setAttribute("r", radius);
    c.dataset.index = i;
    if (i < 17) c.classList.add("jaw");
    c.addEventListener("pointerdown", startDrag);
    svg.appendChild(c);
  });
}

function svgPoint(event) {
  const svg = $("canvas");
  const p = svg.createSVGPoint();
  p.x = event.clientX;
  p.y = event.clientY;
  return p.matrixTransform(svg.getScreenCTM().inverse());
}

function startDrag(event) {
  const circle = event.target;
  const index = Number(circle.dataset.index);
  state.history.push(state.landmarks.map((p) => p.slice()));
  circle.setPointerCapture(event.pointerId);
  const move = (e) => {
    const p = svgPoint(e);
    state.landmarks[index] = [p.x, p.y];
    circle.setAttribute("cx", p.x);
    circle.setAttribute("cy", p.y);
  };
  const end = guarded(async () => {
    circle.removeEventListener("pointermove", move);
    circle.removeEventListener("pointerup", end);
    await saveLandmarks();
  });
  circle.addEventListener("pointermove", move);
  circle.addEventListener("pointerup", end);
}

async function saveLandmarks() {
  const record = await api(`/api/photos/${state.photo.id}/landmarks`, {
    method: "PUT", headers: { "content-type": "application/json" },
    body: JSON.stringify({ landmarks: state.landmarks }),
  });
  state.photo = record;
}

$("undo").onclick = guarded(async () => {
  if (!state.history.length) return;
  state.landmarks = state.history.pop();
  drawLandmarks();
  await saveLandmarks();
});
$("reset").onclick = guarded(async () => {
  if (!state.detected) return;
  state.history.push(state.landmarks.map((p) => p.slice()));
  state.landmarks = state.detected.map((p) => p.slice());
  drawLandmarks();
  await saveLandmarks();
});
$("landmark-file").onchange = guarded(async (event) => {
  const form = new FormData();
  form.append("file", event.target.files[0]);
  const record = await api(`/api/photos/${state.photo.id}/landmarks`, { method: "POST", body: form });
  state.history.push(state.landmarks ? state.landmarks.map((p) => p.slice()) : null);
  state.photo = record;
  state.landmarks = record.landmarks;
  drawLandmarks();
});

// -- 3. fit -----------------------------------------------------------------------------------

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function waitForJob(id, onProgress) {
  for (;;) {
    const job = await api(`/api/jobs/${id}`);
    onProgress(job);
    if (job.status === "done") return job;
    if (["failed", "interrupted"].includes(job.status)) throw new Error(job.error || job.status);
    await sleep(400);
  }
}

function drawCurve(curve) {
  const canvas = $("curve");
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (!curve || curve.length < 2) return;
  // the title in a band of its own above the plot, so that the curve never crosses it
  const title = 24, margin = 10;
  g.fillStyle = "#333";
  g.textBaseline = "middle";
  g.fillText(`learning curve (log cost), stage ${curve[curve.length - 1][0]}`, 12, title / 2);
  const costs = curve.map((c) => Math.log10(Math.max(c[2], 1e-9)));
  const lo = Math.min(...costs), hi = Math.max(...costs);
  const height = canvas.height - title - margin;
  g.strokeStyle = "#1565c0";
  g.beginPath();
  costs.forEach((c, i) => {
    const x = margin + (i / (costs.length - 1)) * (canvas.width - 2 * margin);
    const y = title + height - ((c - lo) / Math.max(hi - lo, 1e-9)) * height;
    i ? g.lineTo(x, y) : g.moveTo(x, y);
  });
  g.stroke();
}

$("fit").onclick = guarded(async () => {
  $("fit").disabled = true;
  try {
    const job = await api(`/api/photos/${state.photo.id}/fit`, {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ optimizer: $("optimizer").value }),
    });
    const done = await waitForJob(job.id, (j) => {
      $("fit-status").textContent = `${j.status} ${j.progress.stage || ""}`;
      drawCurve(j.progress.curve);
    });
    const r = done.result;
    $("fit-status").textContent = `fitted: yaw ${r.yaw.toFixed(1)}, pitch ${r.pitch.toFixed(1)}, roll ${r.roll.toFixed(1)}`;
    $("fidelity").textContent = `re-render: PSNR ${r.psnr.toFixed(2)} dB, SSIM ${r.ssim.toFixed(3)}`;
    const overlay = $("overlay");
    overlay.src = `/api/photos/${state.photo.id}/fit/overlay.png?${Date.now()}`;
    overlay.hidden = false;
    $("glb").href = `/api/photos/${state.photo.id}/fit/face.glb`;
    $("preview-section").hidden = false;
    $("dataset-section").hidden = false;
    await renderPreview();
  } finally {
    $("fit").disabled = false;
  }
});

// -- 4. preview -------------------------------------------------------------------------------

const SLIDERS = [["yaw", -60, 60], ["pitch", -30, 30], ["roll", -30, 30],
                 ["light_azimuth", -90, 90], ["light_elevation", -60, 60]];

function buildSliders() {
  const box = $("sliders");
  const add = (name, lo, hi, step, value) => {
    const label = document.createElement("label");
    label.append(el("span", { textContent: name.replace("_", " ") }));
    const input = document.createElement("input");
    Object.assign(input, { type: "range", min: lo, max: hi, step, value, id: `slider-${name}` });
    const out = document.createElement("output");
    out.textContent = value;
    input.oninput = () => {
      out.textContent = input.value;
      if (name.startsWith("light_")) $("preview-photographed").checked = false;  // a light given
      schedulePreview();
    };
    label.append(input, out);
    box.appendChild(label);
  };
  $("preview-shadows").onchange = schedulePreview;
  $("preview-photographed").onchange = schedulePreview;
  SLIDERS.forEach(([n, lo, hi]) => add(n, lo, hi, 1, 0));
  state.info.expressions.forEach((e) => add(e, 0, 1, 0.05, 0));
  const boxes = $("expression-boxes");
  ["neutral", "photo", ...state.info.expressions].forEach((e) => {
    const box = el("input", { type: "checkbox", name: "expression", value: e, checked: e === "neutral" });
    boxes.appendChild(el("label", {}, box, ` ${e}`));
  });
}

let previewTimer = null, previewBusy = false, previewAgain = false;
function schedulePreview() {
  clearTimeout(previewTimer);
  previewTimer = setTimeout(guarded(renderPreview), 30);
}

async function renderPreview() {
  if (previewBusy) { previewAgain = true; return; }
  previewBusy = true;
  try {
    const body = { expressions: {}, shadows: $("preview-shadows").checked };
    // lit as photographed: no light sent, the fitted light (as faceset make lights such a view)
    const asPhotographed = $("preview-photographed").checked;
    SLIDERS.forEach(([n]) => {
      if (!(asPhotographed && n.startsWith("light_"))) body[n] = Number($(`slider-${n}`).value);
    });
    state.info.expressions.forEach((e) => { body.expressions[e] = Number($(`slider-${e}`).value); });
    const blob = await api(`/api/photos/${state.photo.id}/preview`, {
      method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify(body),
    });
    const img = $("preview");
    if (img.src) URL.revokeObjectURL(img.src);
    img.src = URL.createObjectURL(blob);
    img.dataset.yaw = body.yaw;
  } finally {
    previewBusy = false;
    if (previewAgain) { previewAgain = false; schedulePreview(); }
  }
}

// -- 5. datasets ------------------------------------------------------------------------------

function specFromForm() {
  const f = new FormData($("dataset-form"));
  const n = (k) => Number(f.get(k));
  const range = (a) => ({ min: n(`${a}_min`), max: n(`${a}_max`), step: n(`${a}_step`) });
  return {
    size: n("size"), format: f.get("format"),
    poses: { yaw: range("yaw"), pitch: range("pitch"), roll: 0 },
    lights: { azimuth: range("az"), elevation: range("el"), shadows: f.get("shadows") === "on" },
    random: { count: n("random") },
    expressions: f.getAll("expression").length ? f.getAll("expression") : ["neutral"],
    fit: { optimizer: $("optimizer").value },
  };
}

async function runDataset(job) {
  const bar = $("dataset-progress");
  bar.hidden = false;
  $("gallery-tools").hidden = true;
  $("gallery").replaceChildren();
  const done = await waitForJob(job.id, (j) => {
    const p = j.progress || {};
    bar.max = p.total || 1;
    bar.value = p.done || 0;
    // before the first image: the photo's step (fitting, texture, writing) and the fit's stage
    $("dataset-status").textContent =
      p.total === undefined
        ? `${j.status}: ${p.stage || "starting"}${p.step ? ` (${p.step})` : ""}`
        : `${j.status}: ${p.done || 0} / ${p.total} images`;
  });
  $("dataset-status").textContent = `done: ${done.result.images} images`;
  state.datasetJob = done.id;
  await showGallery(true);
  refreshJobs();
}

$("dataset-form").onsubmit = guarded(async (event) => {
  event.preventDefault();
  const job = await api(`/api/photos/${state.photo.id}/datasets`, {
    method: "POST", headers: { "content-type": "application/json" },
    body: JSON.stringify({ spec: specFromForm() }),
  });
  refreshJobs();
  await runDataset(job);
});

$("spec-file").onchange = guarded(async (event) => {
  const form = new FormData();
  form.append("file", event.target.files[0]);
  const job = await api(`/api/photos/${state.photo.id}/datasets/spec`, { method: "POST", body: form });
  await runDataset(job);
});

function fillFilter(select, values) {
  select.replaceChildren(el("option", { value: "", text: "all" }),
    ...values.map((v) => el("option", { value: String(v), text: String(v) })));
}

async function showGallery(rebuildFilters) {
  const id = state.datasetJob;
  const params = new URLSearchParams();
  if ($("filter-yaw").value) params.set("yaw", $("filter-yaw").value);
  if ($("filter-az").value) params.set("light_azimuth", $("filter-az").value);
  const rows = await api(`/api/jobs/${id}/images?${params}`);
  if (rebuildFilters) {
    const uniq = (k) => [...new Set(rows.map((r) => r[k]))].sort((a, b) => a - b);
    fillFilter($("filter-yaw"), uniq("yaw"));
    fillFilter($("filter-az"), uniq("light_azimuth"));
  }
  $("gallery-tools").hidden = false;
  $("zip").href = `/api/jobs/${id}/dataset.zip`;
  const gallery = $("gallery");
  gallery.replaceChildren();
  rows.slice(0, 200).forEach((r) => {
    const img = el("img", { loading: "lazy", src: `/api/jobs/${encodeURIComponent(id)}/images/${Number(r.index)}.png`, alt: "" });
    const caption = el("figcaption", {
      textContent: `yaw ${r.yaw} pitch ${r.pitch} light ${r.light_azimuth}/${r.light_elevation} ${r.expression}`,
    });
    gallery.appendChild(el("figure", {}, img, caption));
  });
}
$("filter-yaw").onchange = guarded(() => showGallery(false));
$("filter-az").onchange = guarded(() => showGallery(false));

// -- jobs -------------------------------------------------------------------------------------

async function refreshJobs() {
  const jobs = await api("/api/jobs");
  const list = $("jobs");
  list.replaceChildren();
  jobs.slice(-20).reverse().forEach((j) => {
    const li = document.createElement("li");
    li.textContent = `${j.kind} ${j.id.slice(0, 8)}: ${j.status}` + (j.error ? ` (${j.error})` : "");
    if (j.kind === "dataset" && ["interrupted", "failed"].includes(j.status)) {
      const b = document.createElement("button");
      b.textContent = "resume";
      b.onclick = guarded(async () => runDataset(await api(`/api/jobs/${j.id}/resume`, { method: "POST" })));
      li.appendChild(b);
    }
    list.appendChild(li);
  });
}

// -- start ------------------------------------------------------------------------------------

const drop = $("drop");
drop.addEventListener("dragover", (e) => { e.preventDefault(); drop.classList.add("over"); });
drop.addEventListener("dragleave", () => drop.classList.remove("over"));
drop.addEventListener("drop", guarded(async (e) => {
  e.preventDefault();
  drop.classList.remove("over");
  if (e.dataTransfer.files.length) await upload(e.dataTransfer.files[0]);
}));
$("file").onchange = guarded(async (e) => upload(e.target.files[0]));

guarded(async () => {
  state.info = await api("/api/info");
  $("model").textContent = `model: ${state.info.model}`;
  buildSliders();
  await refreshJobs();
})();
