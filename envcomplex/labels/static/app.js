// The labelling page: one segment at a time, answered by keys 0-4, D, S, U (or clicks).
// Three <video> elements: the one shown, the next segment loaded ahead, and the previous
// one (what undo brings back). A label or skip shows the segment loaded ahead at once and
// sends the answer alongside; the server's reply confirms it (or names another).
// A label needs a fresh key press (auto-repeat never labels) and the campaign's minimum
// watching time, counted from the segment's first frame on screen.
"use strict";

const $ = (id) => document.getElementById(id);
const TAB_KEY = "envcomplex-tab", NAME_KEY = "envcomplex-volunteer";
const state = {
  volunteer: null, mode: "label", current: null, upcoming: null, notDriving: false,
  busy: false, pressedAt: null, minWatch: 0, firstFrameAt: null, practice: null,
  canUndo: false, changeFrom: null, lastProgress: null,
};
state.tab = sessionStorage.getItem(TAB_KEY) || (crypto.randomUUID ? crypto.randomUUID() :
  String(Math.random()).slice(2) + String(Date.now())).replace(/-/g, "").slice(0, 32);
sessionStorage.setItem(TAB_KEY, state.tab);
window.labelTimings = [];  // key press -> the next segment's first frame on screen [ms]
window.answerTimings = [];  // each answer request's round trip [ms]
window.stripTimings = [];  // a segment shown -> its keyframe strip on screen [ms]
const players = [$("va"), $("vb"), $("vc")];
let front = players[0], previous = null;
const held = new Set();  // keys down now: a label needs a fresh press

async function api(path, body, method = "POST") {
  const started = performance.now();
  const response = await fetch(path, method === "GET" ? {} : {
    method, headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  });
  const data = await response.json().catch(() => ({ error: response.statusText }));
  if (path === "/api/answer") window.answerTimings.push(performance.now() - started);
  if (!response.ok) {
    const error = new Error(data.error || response.statusText);
    error.progress = data.progress;
    throw error;
  }
  return data;
}

// -- video ---------------------------------------------------------------------------

function onFrame(video, callback) {  // every presented frame (timeupdate without rVFC)
  if (video.requestVideoFrameCallback) {
    const step = (now, meta) => { callback(meta, now); video.requestVideoFrameCallback(step); };
    video.requestVideoFrameCallback(step);
  } else {
    video.addEventListener("timeupdate", () => callback({ mediaTime: video.currentTime }, performance.now()));
  }
}

function within(seg, t) { return seg && t >= seg.start_s - 0.08 && t < seg.end_s + 0.02; }

players.forEach((video) => onFrame(video, (meta, now) => {
  const seg = video.segment, t = meta.mediaTime;
  if (!seg || video !== front || !state.current || seg.id !== state.current.id) return;
  if (within(seg, t)) {
    if (state.firstFrameAt === null) state.firstFrameAt = now;
    if (state.pressedAt !== null) {  // the new segment's first frame is on screen
      const shown = meta.presentationTime || now;
      window.labelTimings.push(Math.max(0, shown - state.pressedAt));
      state.pressedAt = null;
    }
  }
  if (t >= seg.end_s - 0.04 || t < seg.start_s - 0.25) video.currentTime = seg.start_s;
}));

function load(video, seg) {
  video.segment = seg;
  if (video.getAttribute("src") !== seg.video_url) video.src = seg.video_url;
  video.currentTime = seg.start_s;
}

const holding = (seg) => players.find((v) => v.segment && v.segment.id === seg.id);
const spare = () => players.find((v) => v !== front && v !== previous) || front;

function show(seg) {
  if (state.current && state.current.id === seg.id && !front.hidden) return;
  let video = holding(seg);
  if (!video) { video = spare(); load(video, seg); }
  video.segment = seg;
  if (video !== front) previous = front;
  front = video;
  front.playbackRate = $("half").getAttribute("aria-pressed") === "true" ? 0.5 : 1;
  front.hidden = false;
  players.forEach((v) => { if (v !== front) { v.pause(); v.hidden = true; } });
  if (!within(seg, front.currentTime)) front.currentTime = seg.start_s;
  front.play().catch(() => {});
  state.current = seg;
  state.firstFrameAt = null;
  state.notDriving = false;
  $("driving").setAttribute("aria-pressed", "false");
  $("where").textContent = `${seg.video}  ${seg.start_s}-${seg.end_s} s`;
  loadStrip(seg);
  loadTrace(seg);
}

function preload(seg) {
  if (seg && !holding(seg)) load(spare(), seg);
}

// -- strip and trace: fetched once the segment is shown, never in the answer's way --------

let stripCall = null;
async function loadStrip(seg) {
  if (stripCall) stripCall.abort();
  const call = stripCall = new AbortController();
  const img = $("strip"), started = performance.now();
  img.classList.add("loading");
  for (let tries = 0; tries < 80 && state.current === seg; tries++) {
    let response;
    try {
      response = await fetch(`/api/strip?segment=${encodeURIComponent(seg.id)}`, { signal: call.signal });
    } catch (e) { return; }
    if (response.status === 200) {
      const url = URL.createObjectURL(await response.blob());
      if (state.current !== seg) return;
      if (img.src.startsWith("blob:")) URL.revokeObjectURL(img.src);
      img.src = url;
      img.classList.remove("loading");
      window.stripTimings.push(performance.now() - started);
      return;
    }
    if (response.status !== 202) return;  // cannot be made: the video still plays
    const { retry_ms } = await response.json();
    await new Promise((r) => setTimeout(r, retry_ms || 250));
  }
}

async function loadTrace(seg) {
  const canvas = $("trace");
  canvas.hidden = true;
  if (!seg.has_trace) return;
  const data = await api(`/api/trace?segment=${encodeURIComponent(seg.id)}`, null, "GET").catch(() => null);
  if (!data || !data.trace || state.current !== seg) return;
  const trace = data.trace, g = canvas.getContext("2d"), w = canvas.width, h = canvas.height;
  canvas.hidden = false;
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
    g.stroke(); g.fillStyle = color; g.fillText(name, 4 + 130 * i, 11);
  });
}

// -- the watching time ------------------------------------------------------------------

function watchedEnough() {
  return state.firstFrameAt !== null && performance.now() - state.firstFrameAt >= 1000 * state.minWatch;
}

(function tickWatch() {
  const need = 1000 * state.minWatch;
  const seen = state.firstFrameAt === null ? 0 : performance.now() - state.firstFrameAt;
  const share = need > 0 ? Math.min(1, seen / need) : 1;
  $("watch-fill").style.width = `${100 * share}%`;
  $("watch").classList.toggle("ready", share >= 1);
  $("levels").classList.toggle("locked", share < 1);
  requestAnimationFrame(tickWatch);
})();

// -- progress, answers ------------------------------------------------------------------

function hideAll() { ["start", "instructions", "work", "done", "answers"].forEach((id) => { $(id).hidden = true; }); }

function progress(p) {
  state.lastProgress = p;
  state.canUndo = p.can_undo;
  state.minWatch = p.min_watch_s;
  const total = Math.max(p.total, 1);
  $("bar").style.width = `${(100 * p.labelled) / total}%`;  // skips are not done
  const skipped = p.skipped ? ` (${p.skipped} skipped: they come back at the end)` : "";
  $("status").textContent = `${p.labelled} labelled, ${p.remaining} to go${skipped}; ` +
    p.counts.map((c, k) => `level ${k}: ${c}`).join(", ");
  if (state.mode !== "label") return;
  if (!p.next) {
    hideAll(); $("done").hidden = false;
    $("done-undo").hidden = !p.can_undo;
    front.pause();
    state.current = null;
    return;
  }
  hideAll(); $("work").hidden = false;
  $("mode").textContent = "";
  show(p.next);
  state.upcoming = p.upcoming_segment;
  preload(p.upcoming_segment);
}

async function send(event, extra) {
  if (state.busy) return;
  const seg = state.current;
  if (!seg && event !== "undo") return;
  if (event === "label" && !watchedEnough()) {
    const left = Math.max(0, state.minWatch - (performance.now() - (state.firstFrameAt || performance.now())) / 1000);
    $("error").textContent = `watch the whole segment first (${left.toFixed(1)} s more)`;
    return;
  }
  state.busy = true;
  $("error").textContent = ""; $("done-error").textContent = "";
  state.pressedAt = performance.now();
  const body = { volunteer: state.volunteer, tab: state.tab, event, ...extra };
  if (seg && event !== "undo") body.segment = seg.id;
  if (event !== "undo" && state.upcoming && state.mode === "label") show(state.upcoming);  // at once
  try {
    progress(await api("/api/answer", body));
  } catch (e) {
    state.pressedAt = null;
    if (e.progress) progress(e.progress);
    ($("work").hidden ? $("done-error") : $("error")).textContent = e.message;
  } finally {
    state.busy = false;
  }
}

// -- practice and changing an answer ----------------------------------------------------

async function practice(answer) {
  const body = { volunteer: state.volunteer, tab: state.tab };
  if (answer) Object.assign(body, answer, { segment: state.current.id });
  const p = await api("/api/practice", body);
  state.practice = p;
  if (answer) {
    const same = p.given === p.known;
    $("feedback").className = same ? "right" : "off";
    $("feedback").textContent = `You said ${p.given}; the level agreed for this clip is ${p.known}.` +
      (p.next ? " Press any level key for the next clip." : " That was the last practice clip.");
    state.practiceShown = true;
    if (!p.next) {
      $("mode").textContent = "Practice done";
      $("feedback").textContent += " Press any level key to start labelling.";
    }
    return;
  }
  if (!p.next) { startLabelling(); return; }
  hideAll(); $("work").hidden = false;
  state.mode = "practice";
  $("mode").textContent = `Practice ${p.done + 1} of ${p.total}: these answers are not kept with the campaign's`;
  $("feedback").textContent = "";
  show(p.next);
}

async function practiceKey(level) {
  if (state.practiceShown) {  // the feedback is up: the key moves on
    state.practiceShown = false;
    $("feedback").textContent = "";
    const p = state.practice;
    if (!p.next) { startLabelling(); return; }
    $("mode").textContent = `Practice ${p.done + 1} of ${p.total}: these answers are not kept with the campaign's`;
    show(p.next);
    return;
  }
  if (!watchedEnough()) { $("error").textContent = "watch the whole clip first"; return; }
  $("error").textContent = "";
  await practice({ level, driving: state.notDriving ? 0 : 1 }).catch((e) => { $("error").textContent = e.message; });
}

async function startLabelling() {
  state.mode = "label";
  $("feedback").textContent = "";
  const p = await api("/api/session", { volunteer: state.volunteer, tab: state.tab });
  progress(p);
}

async function showAnswers() {
  const data = await api(`/api/answers?volunteer=${encodeURIComponent(state.volunteer)}`, null, "GET");
  hideAll(); $("answers").hidden = false;
  front.pause();
  state.mode = "answers";
  $("answer-list").tBodies[0].replaceChildren(...data.answers.map((a) => {
    const tr = document.createElement("tr");
    const button = document.createElement("button");
    button.textContent = "change"; button.tabIndex = -1;
    button.addEventListener("click", () => changeAnswer(a));
    [`${a.video} ${a.start_s}-${a.end_s} s`, a.level, a.driving ? "yes" : "no"].forEach((text) => {
      const td = document.createElement("td"); td.textContent = String(text); tr.append(td);
    });
    const td = document.createElement("td"); td.append(button); tr.append(td);
    return tr;
  }));
}

function changeAnswer(a) {
  hideAll(); $("work").hidden = false;
  state.mode = "change";
  state.changeFrom = a;
  $("mode").textContent = `Changing your answer (level ${a.level}): give the new level`;
  show(a);
}

async function sendChange(level) {
  if (!watchedEnough()) { $("error").textContent = "watch the whole segment first"; return; }
  const body = { volunteer: state.volunteer, tab: state.tab, event: "label", segment: state.current.id,
                 level, driving: state.notDriving ? 0 : 1, change: true };
  try {
    await api("/api/answer", body);
    await showAnswers();
  } catch (e) { $("error").textContent = e.message; }
}

// -- keys and buttons -------------------------------------------------------------------

function control(key) {
  if (key === " ") { if (front.paused) front.play().catch(() => {}); else front.pause(); return true; }
  if (key === "," || key === ".") {
    front.pause();
    const seg = front.segment, step = key === "," ? -1 / 30 : 1 / 30;
    if (seg) front.currentTime = Math.min(Math.max(front.currentTime + step, seg.start_s), seg.end_s - 0.05);
    return true;
  }
  if (key === "h") {
    const on = $("half").getAttribute("aria-pressed") !== "true";
    $("half").setAttribute("aria-pressed", String(on));
    players.forEach((v) => { v.playbackRate = on ? 0.5 : 1; });
    return true;
  }
  if (key === "f") {
    $("enlarge").setAttribute("aria-pressed", String($("player").classList.toggle("big")));
    return true;
  }
  return false;
}

function act(key) {
  if (control(key)) return;
  if (key === "d") {
    state.notDriving = !state.notDriving;
    $("driving").setAttribute("aria-pressed", String(state.notDriving));
    return;
  }
  const level = "01234".includes(key) && key.length === 1 ? Number(key) : null;
  if (state.mode === "practice") { if (level !== null) practiceKey(level); return; }
  if (state.mode === "change") { if (level !== null) sendChange(level); return; }
  if (state.mode !== "label") return;
  if (level !== null) send("label", { level, driving: state.notDriving ? 0 : 1 });
  else if (key === "s") send("skip", {});
  else if (key === "u") send("undo", {});
}

document.addEventListener("keydown", (e) => {
  if (!state.volunteer || e.target.tagName === "INPUT" || e.ctrlKey || e.metaKey || e.altKey) return;
  const key = e.key.toLowerCase();
  if (key === " " || key === "," || key === ".") e.preventDefault();  // never a focused button
  if (e.repeat || held.has(key)) { e.preventDefault(); return; }  // held down: one answer only
  held.add(key);
  act(key);
});
document.addEventListener("keyup", (e) => held.delete(e.key.toLowerCase()));
window.addEventListener("blur", () => held.clear());

function wire(button, handler) {  // a click never leaves focus on the button
  button.addEventListener("mousedown", (e) => e.preventDefault());
  button.addEventListener("click", (e) => { e.currentTarget.blur(); handler(); });
}
document.querySelectorAll("[data-key]").forEach((b) => wire(b, () => act(b.dataset.key)));
const actions = {
  answers: () => showAnswers().catch((e) => { $("error").textContent = e.message; }),
  help: () => showInstructions(false),
  back: () => startLabelling(),
  practice: () => practice(null).catch((e) => { $("error").textContent = e.message; }),
  label: () => startLabelling(),
};
document.querySelectorAll("[data-action]").forEach((b) => wire(b, () => actions[b.dataset.action]()));

// -- sign-in and instructions -----------------------------------------------------------

let levels = null;
const levelsReady = fetch("/api/levels").then((r) => r.json()).then((data) => {
  levels = data;
  $("levels").replaceChildren(...data.definitions.map((text, k) => {
    const li = document.createElement("li"), b = document.createElement("button");
    b.dataset.key = String(k); b.tabIndex = -1;
    b.innerHTML = `<b>${k}</b>`;
    b.append(text);
    wire(b, () => act(String(k)));
    li.append(b);
    return li;
  }));
  $("question").textContent = data.question;
  $("guidance").textContent = data.guidance;
  $("scale").replaceChildren(...data.definitions.map((text) => {
    const li = document.createElement("li"); li.textContent = text; return li;
  }));
  $("not-driving").textContent = data.not_driving;
  $("keys").tBodies[0].replaceChildren(...data.keys.map(([key, what]) => {
    const tr = document.createElement("tr");
    [key, what].forEach((text) => { const td = document.createElement("td"); td.textContent = text; tr.append(td); });
    return tr;
  }));
  $("watch-rule").textContent = data.min_watch_s > 0 ?
    `Each clip plays for at least ${data.min_watch_s} s before a level can be given (the bar under the video fills).` : "";
  return data;
});

function showInstructions(first) {
  hideAll(); $("instructions").hidden = false;
  front.pause();
  state.mode = "instructions";
  const p = state.session && state.session.practice;
  const left = p ? p.total - p.done : 0;
  $("start-practice").hidden = left === 0;
  $("practice-note").textContent = left > 0 ?
    `First, ${left} practice clip${left > 1 ? "s" : ""} with known levels: after each you see the level agreed for it. Practice answers are kept apart.` : "";
  $("start-labelling").textContent = first && left > 0 ? "Skip the practice and start" : "Start labelling";
}

async function begin(name) {
  $("start-error").textContent = "";
  try {
    await levelsReady;
    const p = await api("/api/session", { volunteer: name, tab: state.tab });
    state.volunteer = p.volunteer;
    state.session = p;
    localStorage.setItem(NAME_KEY, p.volunteer);
    $("who").textContent = `volunteer: ${p.volunteer}`;
    $("show-answers").hidden = false; $("show-help").hidden = false;
    if (p.new || (p.practice && p.practice.done < p.practice.total && p.practice.done > 0)) {
      state.mode = "instructions";
      progress(p);  // the counts, without showing a segment yet
      showInstructions(true);
    } else {
      state.mode = "label";
      progress(p);
    }
  } catch (e) {
    $("start-error").textContent = e.message;
  }
}

$("name-form").addEventListener("submit", (e) => { e.preventDefault(); begin($("name").value); });
$("name").value = localStorage.getItem(NAME_KEY) || "";
