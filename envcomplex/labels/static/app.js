// The labelling page: one segment at a time, answered by keys 0-4, D, S, U (or clicks).
// Three <video> elements: the one shown, the next segment loaded ahead, and the previous
// one (what undo brings back), so that the next segment is usually ready to play.
"use strict";

const $ = (id) => document.getElementById(id);
const state = { volunteer: null, current: null, notDriving: false, busy: false, pressedAt: null };
window.labelTimings = [];  // key press -> next segment's first frame shown [ms]
const players = [$("va"), $("vb"), $("vc")];
let front = players[0], previous = null;

async function api(path, body) {
  const response = await fetch(path, {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  });
  const data = await response.json().catch(() => ({ error: response.statusText }));
  if (!response.ok) throw new Error(data.error || response.statusText);
  return data;
}

function onFrames(video, callback) {  // every presented frame (or timeupdate without rVFC)
  if (video.requestVideoFrameCallback) {
    const step = (now, meta) => { callback(meta.mediaTime); video.requestVideoFrameCallback(step); };
    video.requestVideoFrameCallback(step);
  } else {
    video.addEventListener("timeupdate", () => callback(video.currentTime));
  }
}

function loopWithin(video) {  // keep each element inside its own segment's 4 s
  onFrames(video, (t) => {
    const seg = video.segment;
    if (!seg || video !== front) return;
    if (state.pressedAt !== null && t >= seg.start_s - 0.05 && t < seg.end_s) {
      window.labelTimings.push(performance.now() - state.pressedAt);
      state.pressedAt = null;
    }
    if (t >= seg.end_s - 0.04 || t < seg.start_s - 0.25) video.currentTime = seg.start_s;
  });
}
players.forEach(loopWithin);

function load(video, url, seg) {
  video.segment = seg;
  if (video.getAttribute("src") !== url) video.src = url;
  video.currentTime = seg.start_s;
}

const holding = (seg) => players.find((v) => v.segment && v.segment.id === seg.id);
const spare = () => players.find((v) => v !== front && v !== previous) || front;

function show(seg) {
  let video = holding(seg);
  if (!video) {
    video = spare();
    load(video, seg.video_url, seg);
  }
  if (video !== front) previous = front;
  front = video;
  players.forEach((v) => { if (v !== front) { v.pause(); v.hidden = true; } });
  front.hidden = false;
  front.play().catch(() => {});
  state.current = seg;
  state.notDriving = false;
  $("driving").setAttribute("aria-pressed", "false");
  $("where").textContent = `${seg.video}  ${seg.start_s}-${seg.end_s} s`;
  $("strip").replaceChildren(...Array.from({ length: 12 }, (_, k) => {
    const img = document.createElement("img");
    img.alt = `keyframe ${k + 1}`;
    img.src = `/api/keyframe?segment=${encodeURIComponent(seg.id)}&k=${k}`;
    return img;
  }));
  drawTrace(seg.trace);
}

function preload(progress) {
  const next = progress.upcoming_segment;
  if (next && !holding(next)) load(spare(), next.video_url, next);
}

function drawTrace(trace) {
  const canvas = $("trace");
  canvas.hidden = !trace;
  if (!trace) return;
  const g = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
  g.clearRect(0, 0, w, h);
  const series = [["speed", "#3a7bd5", 0, 40, "speed 0..40 m/s"],
                  ["a_x", "#d53a3a", -5, 5, "a_x -5..5 m/s²"],
                  ["a_y", "#2e9e44", -5, 5, "a_y -5..5 m/s²"]];
  series.forEach(([key, color, lo, hi, name], i) => {
    const v = trace[key];
    g.strokeStyle = color; g.beginPath();
    v.forEach((y, j) => {
      const px = (j / Math.max(v.length - 1, 1)) * w;
      const py = h - ((Math.min(Math.max(y, lo), hi) - lo) / (hi - lo)) * (h - 4) - 2;
      j ? g.lineTo(px, py) : g.moveTo(px, py);
    });
    g.stroke(); g.fillStyle = color; g.fillText(name, 4 + 130 * i, 12);
  });
}

function progress(p) {
  const done = p.labelled + p.skipped;
  $("bar").style.width = `${(100 * done) / Math.max(p.total, 1)}%`;
  $("status").textContent = `${p.labelled} labelled, ${p.skipped} skipped of ${p.total}; ` +
    p.counts.map((c, k) => `level ${k}: ${c}`).join(", ");
  if (!p.next) {
    $("work").hidden = true; $("done").hidden = false;
    front.pause();
    return;
  }
  $("work").hidden = false; $("done").hidden = true;
  show(p.next);
  preload(p);
}

async function send(event, extra) {
  if (state.busy || !state.current) return;
  state.busy = true;
  $("error").textContent = "";
  try {
    const body = { volunteer: state.volunteer, event, segment: state.current.id, ...extra };
    progress(await api("/api/answer", body));
  } catch (e) {
    state.pressedAt = null;
    $("error").textContent = e.message;
  } finally {
    state.busy = false;
  }
}

function act(key) {
  if ("01234".includes(key) && key.length === 1) {
    state.pressedAt = performance.now();
    send("label", { level: Number(key), driving: state.notDriving ? 0 : 1 });
  } else if (key === "d") {
    state.notDriving = !state.notDriving;
    $("driving").setAttribute("aria-pressed", String(state.notDriving));
  } else if (key === "s") {
    state.pressedAt = performance.now();
    send("skip", {});
  } else if (key === "u") {
    state.pressedAt = performance.now();
    send("undo", {});
  }
}

document.addEventListener("keydown", (e) => {
  if (!state.volunteer || e.target.tagName === "INPUT" || e.ctrlKey || e.metaKey || e.altKey) return;
  act(e.key.toLowerCase());
});
document.querySelectorAll("[data-key]").forEach((b) => b.addEventListener("click", () => act(b.dataset.key)));

async function begin(name) {
  $("start-error").textContent = "";
  try {
    const p = await api("/api/session", { volunteer: name });
    state.volunteer = name;
    localStorage.setItem("envcomplex-volunteer", name);
    $("start").hidden = true;
    $("who").textContent = `volunteer: ${name}`;
    progress(p);
  } catch (e) {
    $("start-error").textContent = e.message;
  }
}

$("name-form").addEventListener("submit", (e) => { e.preventDefault(); begin($("name").value.trim()); });
$("name").value = localStorage.getItem("envcomplex-volunteer") || "";

fetch("/api/levels").then((r) => r.json()).then((data) => {
  $("levels").replaceChildren(...data.definitions.map((text, k) => {
    const li = document.createElement("li"), b = document.createElement("button");
    b.dataset.key = String(k);
    b.innerHTML = `<b>${k}</b>`;
    b.append(text);
    b.addEventListener("click", () => act(String(k)));
    li.append(b);
    return li;
  }));
});
