// The campaign lead's pages: the campaign's progress (/status) and the review view (/review).
"use strict";

const $ = (id) => document.getElementById(id);
const cell = (text) => { const td = document.createElement("td"); td.textContent = text; return td; };
const fixed = (x, digits = 2) => (x === null || x === undefined || Number.isNaN(x) ? "n/a" : Number(x).toFixed(digits));

function ago(seconds) {
  if (seconds === null || seconds === undefined) return "never";
  if (seconds < 90) return `${Math.round(seconds)} s ago`;
  if (seconds < 5400) return `${Math.round(seconds / 60)} min ago`;
  return `${(seconds / 3600).toFixed(1)} h ago`;
}

async function status() {
  const response = await fetch("/api/status");
  const s = await response.json();
  if (!response.ok) { $("summary").textContent = s.error; return; }
  const k = s.per_segment ? `${s.per_segment} volunteers a segment` : "no cap on volunteers a segment";
  $("summary").textContent = `${s.segments_labelled} of ${s.segments - s.gold_segments} segments have a label ` +
    `(${k}; ${s.gold_segments} gold). ${s.to_review} to review, ${s.reviewed} of them reviewed.`;
  $("volunteers").tBodies[0].replaceChildren(...s.volunteers.map((v) => {
    const tr = document.createElement("tr");
    const g = v.gold || {};
    [v.volunteer, v.labelled, v.skipped, ago(v.last_answer_s_ago), v.labels_last_hour,
     fixed(v.labels_per_hour, 0), g.segments ?? 0, fixed(g.kappa), g.segments ? `${fixed(100 * g.exact, 0)} %` : "n/a",
     g.flagged ? "yes" : ""].forEach((x) => tr.append(cell(String(x))));
    if (g.flagged) tr.className = "flagged";
    return tr;
  }));
  $("alpha").textContent = `Krippendorff's alpha (ordinal): ${fixed(s.alpha_ordinal, 3)} ` +
    `(95 % interval ${fixed(s.alpha_ci95 && s.alpha_ci95[0], 3)} .. ${fixed(s.alpha_ci95 && s.alpha_ci95[1], 3)}; ` +
    `${s.segments_multiply_labelled} segments labelled by two or more)`;
  $("pairs").tBodies[0].replaceChildren(...s.pairs.map((p) => {
    const tr = document.createElement("tr");
    [p.a, p.b, p.segments, fixed(p.kappa), `${fixed(100 * p.exact, 0)} %`].forEach((x) => tr.append(cell(String(x))));
    return tr;
  }));
  $("short").textContent = s.per_segment ? `${s.short_of_k} segments have fewer than ${s.per_segment} labels.` : "No cap: every volunteer may label every segment.";
  $("short-list").replaceChildren(...s.short_of_k_first.map((x) => {
    const li = document.createElement("li"); li.textContent = `${x.segment}: ${x.labels}`; return li;
  }));
  $("updated").textContent = `updated ${new Date().toLocaleTimeString()}; refreshes every 30 s`;
  setTimeout(status, 30000);
}

const reviewState = { rows: [], at: 0 };

function showReview(k) {
  const rows = reviewState.rows;
  if (!rows.length) { $("summary").textContent = "Nothing to review."; return; }
  reviewState.at = Math.min(Math.max(k, 0), rows.length - 1);
  const r = rows[reviewState.at], video = $("review-video");
  video.src = r.video_url;
  video.currentTime = r.start_s;
  video.ontimeupdate = () => { if (video.currentTime >= r.end_s - 0.05) video.currentTime = r.start_s; };
  video.play().catch(() => {});
  $("review-where").textContent = `${reviewState.at + 1} of ${rows.length}: ${r.video} ${r.start_s}-${r.end_s} s`;
  $("review-levels").textContent = "Volunteers: " + Object.entries(r.levels).map(([n, l]) => `${n} ${l}`).join(", ") +
    (r.final === null ? "" : `; your final level: ${r.final}`);
}

function drawReviewList() {
  const rows = reviewState.rows;
  $("summary").textContent = `${rows.length} segments, ${rows.filter((r) => r.final !== null).length} given a final level.`;
  $("review-list").tBodies[0].replaceChildren(...rows.map((r, k) => {
    const tr = document.createElement("tr");
    [r.id, Object.entries(r.levels).map(([n, l]) => `${n} ${l}`).join(", "), r.final ?? ""].forEach((x) => tr.append(cell(String(x))));
    tr.addEventListener("click", () => showReview(k));
    return tr;
  }));
}

async function setFinal(level) {
  const r = reviewState.rows[reviewState.at];
  if (!r) return;
  const response = await fetch("/api/review", { method: "POST", headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ segment: r.id, level, driving: 1 }) });
  const data = await response.json();
  if (!response.ok) { $("review-error").textContent = data.error; return; }
  r.final = level;
  drawReviewList();
  showReview(reviewState.at + 1);
}

async function review() {
  const response = await fetch("/api/review");
  const data = await response.json();
  if (!response.ok) { $("summary").textContent = data.error; return; }
  reviewState.rows = data.segments;
  $("final").replaceChildren(...[0, 1, 2, 3, 4].map((k) => {
    const li = document.createElement("li"), b = document.createElement("button");
    b.textContent = `${k}`; b.tabIndex = -1;
    b.addEventListener("mousedown", (e) => e.preventDefault());
    b.addEventListener("click", () => setFinal(k));
    li.append(b); return li;
  }));
  drawReviewList();
  const first = reviewState.rows.findIndex((r) => r.final === null);
  showReview(first < 0 ? 0 : first);
  document.addEventListener("keydown", (e) => {
    if (e.repeat || e.ctrlKey || e.metaKey || e.altKey) return;
    if ("01234".includes(e.key) && e.key.length === 1) setFinal(Number(e.key));
    else if (e.key.toLowerCase() === "n") showReview(reviewState.at + 1);
    else if (e.key.toLowerCase() === "p") showReview(reviewState.at - 1);
  });
}
