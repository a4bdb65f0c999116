// The alignment editor (linguist): a take's waveform, spectrogram and phones and words tiers,
// edited with the mouse and the keyboard as in Praat, the face at the cursor (and in step with
// the sound while playing), undo and redo, saving revisions (editor_save.js). `window.efase`
// exposes the editor's state for tests and benchmarks.

import { getJson, getBinary, getFrames, subscribe } from "./api.js";
import { AlignmentDoc, EditError, History, SILENCE, nearestZeroCrossing } from "./align_model.js";
import { AlignView, TIERS } from "./align_view.js";
import { Sound } from "./sound.js";
import { Saving } from "./editor_save.js";
import { $, lazyFaceView, message, showConnection } from "./page.js";

const sound = new Sound();
// The face (three.js) loads once the first take is drawn: waveform, spectrogram and tiers do
// not wait for it, nor share the browser's connections with its modules.
let face = null;
const loadFace = lazyFaceView((f) => {
  face = f;
  window.efase.face = face;
});
const state = {
  take: null, // {id, info, duration, frames, names}
  history: null,
  base: 0, // the revision the editor's document started from
  samples: null,
  phoneSet: new Set(),
  perf: {},
};
window.efase = { state, face, sound };

// While a boundary is dragged the face shows the boundary's frame whenever the pointer rests
// (a tenth of a second without moving), and on release: on a machine without a GPU a face
// picture costs more than the editor's own drawing, and the drag stays smooth.
let faceTimer = null;
function followCursor(t) {
  clearTimeout(faceTimer);
  if (!(view.drag && view.drag.kind === "boundary")) {
    showFace(t);
    return;
  }
  showWhere();
  faceTimer = setTimeout(() => showFace(t), 100);
}

const view = new AlignView($("align"), {
  onCursor: (t) => followCursor(t),
  snap: (t) => (state.samples ? nearestZeroCrossing(state.samples, state.take.rate, t) : t),
  onMoveBoundary: (tier, i, t) =>
    edit((d) => d.moveBoundary(tier, i, t), `moved a ${tier} boundary to ${t.toFixed(3)} s`),
  onEditLabel: (tier, k, initial) => openLabelEditor(tier, k, initial),
});
window.efase.view = view;

// --- edits -------------------------------------------------------------------------------------
export function edit(change, what) {
  if (!state.history) return false;
  try {
    const doc = change(state.history.doc);
    state.history.push(doc, what);
    message(what, "ok");
    showDoc();
    return true;
  } catch (e) {
    if (!(e instanceof EditError)) throw e;
    message(`refused: ${e.message}`);
    view.requestDraw();
    return false;
  }
}

export function showDoc() {
  const h = state.history;
  view.setDoc(h.doc);
  // A selection that no longer exists is dropped.
  const sel = view.selected;
  if (sel && sel.index >= h.doc.tiers[sel.tier].length) view.selected = null;
  $("undo").disabled = !h.canUndo();
  $("redo").disabled = !h.canRedo();
  $("edits").textContent = h.dirty() ? "unsaved edits" : "saved";
  $("edits").classList.toggle("dirty", h.dirty());
  saving.refreshHistoryButtons();
  showWhere();
}

function showWhere() {
  const sel = view.selected;
  const doc = state.history && state.history.doc;
  let text = `cursor ${view.cursor.toFixed(3)} s`;
  if (sel && doc) {
    const tier = doc.tiers[sel.tier];
    if (sel.kind === "interval") {
      const iv = tier[sel.index];
      text += ` · ${sel.tier} "${iv.label}" ${iv.start.toFixed(3)}–${iv.end.toFixed(3)} s (${Math.round((iv.end - iv.start) * 1000)} ms)`;
      if (typeof iv.confidence === "number")
        text += ` · aligner's confidence ${iv.confidence.toFixed(2)}`;
    } else {
      text += ` · ${sel.tier} boundary at ${tier[sel.index].start.toFixed(3)} s`;
    }
  }
  if (view.selection) text += ` · selection ${(view.selection.b - view.selection.a).toFixed(3)} s`;
  $("where").textContent = text;
}

// Undo and redo drop the selected interval or boundary: its index may name another one now.
function undo() {
  const what = state.history && state.history.undo();
  if (what) {
    view.selected = null;
    message(`undid: ${what}`, "ok");
    showDoc();
  }
}

function redo() {
  const what = state.history && state.history.redo();
  if (what) {
    view.selected = null;
    message(`redid: ${what}`, "ok");
    showDoc();
  }
}

function addBoundary() {
  const tier = view.activeTier;
  const t = view.cursor;
  if (edit((d) => d.addBoundary(tier, t), `added a ${tier} boundary at ${t.toFixed(3)} s`)) {
    const i = state.history.doc.intervalAt(tier, t);
    view.selected = { tier, kind: "boundary", index: i };
    showDoc();
  }
}

function removeBoundary() {
  const sel = view.selected;
  if (!sel || sel.kind !== "boundary") {
    message("select a boundary first (click on it in a tier)");
    return;
  }
  const t = state.history.doc.tiers[sel.tier][sel.index].start;
  if (
    edit(
      (d) => d.removeBoundary(sel.tier, sel.index),
      `removed the ${sel.tier} boundary at ${t.toFixed(3)} s`,
    )
  ) {
    view.selected = null;
    showDoc();
  }
}

function selectedInterval() {
  const sel = view.selected;
  if (sel && sel.kind === "interval") return sel;
  message("select an interval first (click on it in a tier)");
  return null;
}

function split() {
  const sel = selectedInterval();
  if (!sel) return;
  if (edit((d) => d.split(sel.tier, sel.index, view.cursor), `split a ${sel.tier} interval`)) {
    const k = sel.index + 1;
    view.selected = { tier: sel.tier, kind: "interval", index: k };
    const iv = state.history.doc.tiers[sel.tier][k];
    view.selection = { a: iv.start, b: iv.end };
    showDoc();
    openLabelEditor(sel.tier, k, null);
  }
}

function merge() {
  const sel = selectedInterval();
  if (!sel) return;
  if (edit((d) => d.merge(sel.tier, sel.index), `merged two ${sel.tier} intervals`)) {
    const iv = state.history.doc.tiers[sel.tier][sel.index];
    view.selection = { a: iv.start, b: iv.end };
    showDoc();
  }
}

// The label editor: an input over the interval; Enter keeps the label, Escape drops it.
function openLabelEditor(tier, k, initial) {
  const input = $("label-edit");
  const r = view.intervalRect(tier, k);
  const iv = state.history.doc.tiers[tier][k];
  view.selected = { tier, kind: "interval", index: k };
  view.activeTier = tier;
  view.requestDraw();
  input.style.left = `${r.x}px`;
  input.style.top = `${r.y + 4}px`;
  input.style.width = `${Math.max(60, r.w)}px`;
  input.value = initial === null ? iv.label : initial;
  input.dataset.tier = tier;
  input.dataset.index = String(k);
  input.hidden = false;
  input.focus();
  if (initial === null) input.select();
}

// Keeps (or drops) the typed label. A refused label keeps the editor open with its text when
// Enter was pressed (`refocus`), so it can be corrected; leaving the field elsewhere keeps the
// focus where it went.
function closeLabelEditor(keep, refocus) {
  const input = $("label-edit");
  if (input.hidden) return;
  const tier = input.dataset.tier;
  const k = Number(input.dataset.index);
  const old = state.history.doc.tiers[tier][k].label;
  if (keep && input.value.trim() !== old) {
    const ok = edit(
      (d) => d.relabel(tier, k, input.value),
      `relabelled ${tier} "${old}" as "${input.value.trim()}"`,
    );
    if (!ok && refocus) return;
  }
  input.hidden = true;
  if (refocus) view.canvas.focus();
}

$("label-edit").addEventListener("keydown", (e) => {
  e.stopPropagation();
  if (e.key === "Enter") {
    e.preventDefault();
    closeLabelEditor(true, true);
  } else if (e.key === "Escape") {
    e.preventDefault();
    closeLabelEditor(false, true);
  }
});
$("label-edit").addEventListener("blur", () => closeLabelEditor(true, false));

// --- playing -----------------------------------------------------------------------------------
let playing = 0; // the latest play's number: an older play's loop ends

function play(a, b) {
  if (!sound.buffer) {
    message("this take has no audio to play");
    return;
  }
  const mine = ++playing;
  sound.play(a, Math.min(b, state.take.duration), () => {
    view.playhead = null;
    view.requestDraw();
    showFace(view.cursor);
  });
  const tick = () => {
    const t = sound.time();
    if (t === null || mine !== playing) return;
    view.playhead = t;
    view.requestDraw();
    showFace(t);
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
}

function playSelection() {
  if (view.selection) play(view.selection.a, view.selection.b);
  else play(view.cursor, view.t1);
}

function playWindow() {
  play(view.t0, view.t1);
}

// The face at time t: the take's frame under it.
function showFace(t) {
  const take = state.take;
  if (face && take && take.frames) {
    const n = take.names.length * 3;
    const k = Math.max(0, Math.min(take.frames.frames - 1, Math.floor(t * take.frames.rate)));
    face.setFrame(take.frames.xyz.subarray(k * n, (k + 1) * n), { kind: "editor", frame: k });
    state.faceFrame = k;
    $("face-time").textContent = `${t.toFixed(3)} s · frame ${k}`;
  }
  showWhere();
}

// --- keys --------------------------------------------------------------------------------------
function moveToBoundary(step) {
  const doc = state.history.doc;
  const tier = doc.tiers[view.activeTier];
  const times = tier.slice(1).map((iv) => iv.start);
  const t = view.cursor;
  const i =
    step > 0 ? times.findIndex((x) => x > t + 1e-6) : times.findLastIndex((x) => x < t - 1e-6);
  if (i < 0) return;
  view.cursor = times[i];
  view.selected = { tier: view.activeTier, kind: "boundary", index: i + 1 };
  view.reveal(view.cursor);
  showFace(view.cursor);
  view.requestDraw();
}

const CTRL_KEYS = {
  z: undo,
  y: redo,
  s: () => saving.save(),
  i: () => view.zoom(2),
  o: () => view.zoom(0.5),
  e: () => view.zoomToSelection(),
  a: () => view.showAll(),
  enter: split,
  backspace: merge,
};

const KEYS = {
  Tab: (e) => (e.shiftKey ? playWindow() : playSelection()),
  Escape: () => {
    if (sound.playing) sound.stop();
    else {
      view.selection = null;
      view.selected = null;
      view.requestDraw();
    }
  },
  Enter: addBoundary,
  ArrowLeft: () => moveToBoundary(-1),
  ArrowRight: () => moveToBoundary(1),
  ArrowUp: () => {
    view.activeTier = TIERS[Math.max(0, TIERS.indexOf(view.activeTier) - 1)];
    view.requestDraw();
  },
  ArrowDown: () => {
    view.activeTier = TIERS[Math.min(TIERS.length - 1, TIERS.indexOf(view.activeTier) + 1)];
    view.requestDraw();
  },
  PageUp: () => view.scroll(-1),
  PageDown: () => view.scroll(1),
  Home: () => {
    view.cursor = 0;
    view.reveal(0);
    showFace(0);
  },
  End: () => {
    view.cursor = state.take.duration;
    view.reveal(view.cursor);
    showFace(view.cursor);
  },
};

document.addEventListener("keydown", (e) => {
  if ($("conflict").open || !state.history) return;
  if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === "s") {
    e.preventDefault();
    saving.save();
    return;
  }
  // The editor's keys act on the editor (its canvas, or the page with nothing focused), not on
  // a field, a button or a menu that has the focus.
  if (e.target !== view.canvas && e.target !== document.body) return;
  if ((e.ctrlKey || e.metaKey) && !e.altKey) {
    const f = CTRL_KEYS[e.key.toLowerCase()];
    if (f) {
      e.preventDefault();
      if (e.key.toLowerCase() === "z" && e.shiftKey) redo();
      else f();
    }
    return;
  }
  if (e.altKey && e.key === "Backspace") {
    e.preventDefault();
    removeBoundary();
    return;
  }
  if (e.altKey) return;
  const f = KEYS[e.key];
  if (f) {
    e.preventDefault();
    f(e);
    return;
  }
  // Typing relabels the selected interval.
  if (
    e.key.length === 1 &&
    /[\p{L}\p{N}_'.]/u.test(e.key) &&
    view.selected &&
    view.selected.kind === "interval"
  ) {
    e.preventDefault();
    openLabelEditor(view.selected.tier, view.selected.index, e.key);
  }
});

// After a button of the editor, its keys work again at once.
for (const b of document.querySelectorAll(".edit-bar button, #undo, #redo")) {
  b.addEventListener("click", () => view.canvas.focus());
}
$("undo").addEventListener("click", undo);
$("redo").addEventListener("click", redo);
$("play-selection").addEventListener("click", playSelection);
$("play-window").addEventListener("click", playWindow);
$("stop").addEventListener("click", () => sound.stop());
$("add-boundary").addEventListener("click", addBoundary);
$("remove-boundary").addEventListener("click", removeBoundary);
$("split").addEventListener("click", split);
$("merge").addEventListener("click", merge);

// --- loading a take ------------------------------------------------------------------------------
function parsePeaks({ headers, bytes }) {
  const samples = Number(headers.samples);
  const all = new Float32Array(bytes);
  const levels = [];
  let at = 0;
  for (const spp of headers.levels.split(",").map(Number)) {
    const count = Math.ceil(samples / spp);
    levels.push({
      spp,
      min: all.subarray(at, at + count),
      max: all.subarray(at + count, at + 2 * count),
    });
    at += 2 * count;
  }
  return { rate: Number(headers.rate), samples, levels, raw: null };
}

function parseSpectrogram({ headers, bytes }) {
  return {
    frames: Number(headers.frames),
    bins: Number(headers.bins),
    hop: Number(headers["hop-s"]),
    binHz: Number(headers["bin-hz"]),
    window: Number(headers["window-s"]),
    levels: new Uint8Array(bytes),
  };
}

// The take's latest alignment, or one silent interval when it has none yet.
function alignedDoc(a, duration) {
  if (a)
    return {
      revision: a.revision,
      doc: AlignmentDoc.fromJson(a.alignment, duration, state.phoneSet),
      about: a,
    };
  const doc = new AlignmentDoc(
    { phones: [{ label: SILENCE, start: 0, end: duration }], words: [] },
    state.phoneSet,
  );
  return { revision: 0, doc, about: null };
}

// An answer the page asked for before its modules loaded (editor.html), taken once; else null.
function early(url) {
  const answers = window.efaseEarly || {};
  const pending = answers[url] || null;
  delete answers[url];
  return pending;
}

// GETs through the early answers.
const getJsonEarly = (url) => getJson(url, early(url));
const getBinaryEarly = (url) => getBinary(url, early(url));

// The phone set, asked for once at the start.
const phonesReady = getJsonEarly("/api/phones").then((p) => {
  state.phoneSet = new Set(p.phones);
});

// An answer that may not exist (a take without audio or without an alignment): null for 404.
const orNone = (promise) =>
  promise.catch((e) => {
    if (e.status === 404) return null;
    throw e;
  });

// Puts `doc` (revision `revision` of the take) into the editor as a fresh, saved document.
export function startDoc(doc, revision, about) {
  state.history = new History(doc);
  state.base = revision;
  $("revision").textContent = about
    ? `revision ${revision} by ${about.author}, ${about.created}: ${about.description}`
    : "no alignment yet";
  showDoc();
}

let opening = 0; // the latest openTake's number: an older, slower one stops at its next await

async function openTake(id) {
  const started = performance.now();
  const mine = ++opening;
  const current = () => mine === opening;
  sound.stop();
  sound.forget();
  message("");
  const enc = encodeURIComponent(id);
  // Everything the first picture needs, asked for at once; the spectrogram first with 8 ms
  // between frames (a quarter of the bytes and the work), the full one with 2 ms after it.
  const [info, peaks, spectrogram, alignment] = await Promise.all([
    getJsonEarly(`/api/takes/${enc}`),
    orNone(getBinaryEarly(`/api/takes/${enc}/waveform`).then(parsePeaks)),
    orNone(getBinaryEarly(`/api/takes/${enc}/spectrogram?hop_ms=8`).then(parseSpectrogram)),
    orNone(getJsonEarly(`/api/takes/${enc}/alignment`)),
    phonesReady,
  ]);
  if (!current()) return;
  const rate = info.rate;
  const duration0 = info.frames / rate;
  const hasAudio = info.attachments.includes("audio");
  const aligned = alignedDoc(alignment, duration0);
  state.perf.fetchedMs = performance.now() - started;
  const duration = peaks ? Math.max(peaks.samples / peaks.rate, duration0) : duration0;
  state.take = {
    id,
    info,
    rate: peaks ? peaks.rate : rate,
    duration,
    frames: null,
    names: info.clean_markers,
  };
  state.samples = null;
  view.selected = null;
  view.selection = null;
  view.cursor = 0;
  view.setSignals({ peaks, spectrogram, duration });
  startDoc(aligned.doc, aligned.revision, aligned.about);
  const drawing = performance.now();
  view.draw();
  state.perf.drawMs = performance.now() - drawing;
  // The first picture with the signals: how long opening took. What it does not need (the full
  // spectrogram, the frames, the sound, the face's three.js) is asked for once it is on screen,
  // so that none of it delays that picture.
  await new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(resolve)));
  state.perf.openMs = performance.now() - started;
  state.perf.openedAt = performance.now();
  state.perf.take = id;
  if (!current()) return;
  saving.openTake(id);
  loadFace();
  const clean = info.state === "clean";
  const fine = spectrogram
    ? getBinary(`/api/takes/${enc}/spectrogram?hop_ms=2`).then(parseSpectrogram)
    : null;
  if (fine) {
    fine.then((s) => current() && view.setSpectrogram(s)).catch((e) => message(e.message));
  }
  const [frames, , samples] = await Promise.all([
    getFrames(`/api/takes/${enc}/frames?stage=${clean ? "clean" : "raw"}`),
    fine && fine.catch(() => null),
    hasAudio
      ? sound.load(`/api/takes/${enc}/audio`, state.take.rate, current).catch(() => null)
      : null,
  ]);
  if (!current()) return;
  if (hasAudio && !samples)
    message("the take's audio could not be decoded: it shows but does not play");
  state.take.names = clean ? info.clean_markers : info.raw_markers;
  state.take.frames = frames;
  state.samples = samples;
  if (peaks) peaks.raw = samples;
  view.layerKey = "";
  await loadFace();
  if (!current()) return;
  face.setLayout(state.take.names, frames.xyz.subarray(0, state.take.names.length * 3), {
    headFrame: clean,
  });
  showFace(view.cursor);
  state.ready = true;
}

async function chooseTake(id) {
  state.ready = false;
  const url = new URL(window.location.href);
  url.searchParams.set("take", id);
  window.history.replaceState(null, "", url);
  try {
    await openTake(id);
  } catch (e) {
    message(e.message);
  }
}

const saving = new Saving({ state, view, message, startDoc, edit, showDoc });

// The review list: takes by the aligner's least confident phone; a row opens its take there.
async function showReview() {
  const body = $("review").querySelector("tbody");
  const { takes } = await getJson("/api/review");
  body.replaceChildren();
  for (const t of takes) {
    const row = document.createElement("tr");
    row.dataset.take = t.take;
    for (const text of [
      t.take,
      t.phone,
      `${t.start.toFixed(2)} s`,
      t.confidence.toFixed(2),
      t.mean_confidence.toFixed(2),
      `${t.revision} (${t.author})`,
    ]) {
      const cell = document.createElement("td");
      cell.textContent = text;
      row.appendChild(cell);
    }
    row.classList.toggle("current", !!state.take && state.take.id === t.take);
    row.addEventListener("click", () => openAtPhone(t.take, t.start));
    body.appendChild(row);
  }
  if (!takes.length) {
    const row = document.createElement("tr");
    const cell = document.createElement("td");
    cell.colSpan = 6;
    cell.textContent =
      "no take has the aligner's confidences (takes aligned automatically show here)";
    row.appendChild(cell);
    body.appendChild(row);
  }
}

// Opens `take` (unless it is open) with the phone that starts at `start` selected and in view.
async function openAtPhone(take, start) {
  if (!state.take || state.take.id !== take) {
    if (
      state.history &&
      state.history.dirty() &&
      !window.confirm("Drop the unsaved edits of this take?")
    )
      return;
    $("take").value = take;
    await chooseTake(take);
  }
  const phones = state.history.doc.tiers.phones;
  const k = phones.findIndex((iv) => Math.abs(iv.start - start) < 1e-6);
  if (k < 0) return;
  view.selected = { tier: "phones", kind: "interval", index: k };
  view.cursor = phones[k].start;
  const span = Math.max(0.5, view.t1 - view.t0);
  view.setWindow(phones[k].start - span / 3, phones[k].start - span / 3 + span);
  view.draw();
  showWhere();
}

$("align-again").addEventListener("click", () => saving.alignAgain());
$("review-toggle").addEventListener("click", () => {
  const panel = $("review");
  panel.hidden = !panel.hidden;
  if (!panel.hidden) showReview().catch((e) => message(e.message));
});

async function start() {
  // The take the link names is opened while the take list loads.
  const wanted = new URL(window.location.href).searchParams.get("take");
  const early = wanted ? chooseTake(wanted) : null;
  const takes = (await getJsonEarly("/api/takes")).filter((t) => t.state === "clean");
  const select = $("take");
  for (const t of takes) {
    const o = document.createElement("option");
    o.value = t.id;
    o.textContent = `${t.id}${t.sentence ? ` (${t.sentence})` : ""}`;
    select.appendChild(o);
  }
  select.addEventListener("change", () => {
    if (
      state.history &&
      state.history.dirty() &&
      !window.confirm("Drop the unsaved edits of this take?")
    ) {
      select.value = state.take.id;
      return;
    }
    chooseTake(select.value);
  });
  window.addEventListener("beforeunload", (e) => {
    if (state.history && state.history.dirty()) e.preventDefault();
  });
  const first =
    takes.find((t) => t.id === wanted) || takes.find((t) => t.alignment_revision > 0) || takes[0];
  if (!first) {
    message("the database has no takes yet");
    return;
  }
  select.value = first.id;
  if (first.id === wanted) {
    await early;
    return;
  }
  await early;
  await chooseTake(first.id);
  if (wanted) message(`take "${wanted}": no such take`);
}

subscribe(
  ["job", "alignment"],
  {
    job: (j) => saving.onJob(j),
    alignment: (a) => {
      saving.onAlignment(a);
      if (!$("review").hidden) showReview().catch(() => {});
    },
  },
  showConnection,
);
start().catch((e) => message(e.message));
