// The synthesis page (animator, paper section 6 and Figs. 8–11): a phrase typed (Festival speaks
// it), a captured take's sentence, or a phoneme file with audio; an emotion timeline whose
// intervals are dragged and labelled; per phone utterance the recommendations on its
// phoneme-Isomap (time-correct frames coloured by the cost of the best path through them,
// context-correct nodes drawn), a click on one constrains the utterance and the animation
// updates at once; the face plays with the sound; one marker's trajectory is plotted against a
// captured take; export as C3D, TRC or CSV. `window.efase` exposes the state for tests and
// benchmarks.

import { getJson, getFrames, postJson, postSynthesis, setOptions, subscribe } from "./api.js";
import { EmotionTrack } from "./emotion_track.js";
import { MapView, costColour } from "./map_view.js";
import { SynthTimeline } from "./synth_timeline.js";
import { TrajectoryPlot } from "./trajectory_plot.js";
import { Player } from "./timeline.js";
import { $, lazyFaceView, message, showConnection } from "./page.js";

const early = window.efaseEarly || {};
const state = {
  result: null, // the last synthesis report
  frames: null, // its frames {frames, markers, rate, xyz}
  track: null, // EmotionTrack
  constraints: new Map(), // input phone index → node id
  chosen: null, // {index, relative_time}: the utterance whose recommendations are shown
  recs: null,
  map: null,
  audioUrl: null, // the audio file loaded here, for a phoneme file's phrase
  takes: [],
  captured: new Map(), // take id → its clean frames
  synths: 0,
  perf: { constrain: [] }, // per constraint click: ms to the updated face on screen
  pendingPerf: null,
  plotted: null, // {marker, axis, series: [{label, frames}], drawn: TrajectoryPlot.drawn}
  library: null, // /api/synth/library: the actors, whose nodes, the non-speech nodes
  ready: false,
};
window.efase = { state };
let face = null;

// The result on the face model the face view shows, as glTF and Live Link Face CSV.
function faceExports() {
  const model = face && face.model ? face.model.name : "";
  for (const f of ["glb", "livelink"]) {
    const a = $(`export-${f}`);
    a.hidden = !model || !state.result;
    if (!a.hidden)
      a.href = `/api/synth/${state.result.id}/face?model=${encodeURIComponent(model)}&format=${f}`;
  }
}

const loadFace = lazyFaceView((f) => {
  face = f;
  face.onDraw = (tag) => faceDrawn(tag);
  face.onModel = () => faceExports();
  window.efase.face = face;
  if (state.frames) showFrame(player.lastFrame >= 0 ? player.lastFrame : 0);
});

// A constraint click is done when the face shows a frame of its result.
function faceDrawn(tag) {
  const p = state.pendingPerf;
  if (!p || !tag || tag.result !== p.result) return;
  state.pendingPerf = null;
  const ms = performance.now() - p.t0;
  state.perf.constrain.push({
    ms,
    post_ms: p.post_ms,
    server_ms: p.server_ms,
    handler_ms: p.handler_ms,
    headers_ms: p.headers_ms,
    applied_ms: p.applied_ms,
  });
  $("summary").textContent += ` · updated on screen in ${ms.toFixed(0)} ms`;
}

function showFrame(i) {
  const f = state.frames;
  if (!f || !face) return;
  const n = f.markers * 3;
  const xyz = f.xyz.subarray(i * n, (i + 1) * n);
  if (!face.points) face.setLayout(state.result.markers, xyz);
  face.setFrame(xyz, { result: state.result.id, frame: i });
}

const player = new Player($("player"), {
  onFrame: (i) => {
    showFrame(i);
    timeline.time = i / (state.frames ? state.frames.rate : 120);
    timeline.draw();
    const p =
      state.result &&
      state.result.path.find((q) => timeline.time >= q.start && timeline.time < q.end);
    $("face-what").textContent = p
      ? `${timeline.time.toFixed(2)} s · /${p.phone}/${p.node !== null ? ` node ${p.node} (${p.emotion})` : ""}`
      : "–";
  },
});

const timeline = new SynthTimeline($("timeline"), {
  onSeek: (t) => player.seek(t),
  onChoosePhone: (index, rel) => choose(index, rel),
  onMoveBoundary: (k, t, done) => {
    try {
      state.track = state.track.moveBoundary(k, t);
      timeline.set({ track: state.track });
      if (done) resynthesize("moved an emotion boundary");
    } catch (e) {
      if (done) message(`refused: ${e.message}`);
    }
  },
  onSelectEmotion: (k) => {
    $("emotion-label").disabled = k < 0;
    if (k >= 0) $("emotion-label").value = state.track.intervals[k].label;
  },
});
window.efase.timeline = timeline;

const mapView = new MapView($("map"), {
  hover: false,
  onClick: ({ px, py }) => {
    const r = nearestRecommendation(px, py);
    if (r && state.recs) constrain(state.recs.index, r.node);
  },
});
window.efase.mapView = mapView;
const plot = new TrajectoryPlot($("plot"));

// --- synthesis --------------------------------------------------------------------------------
// Whose nodes every request synthesizes from, and whether pauses are searched.
function nodesFields() {
  const several = state.library && state.library.actors.length > 1;
  return {
    ...(several ? { actor: $("actor").value, library: $("library").value } : {}),
    pause_nodes: $("pause-nodes").checked,
  };
}

function constraintsText() {
  return [...state.constraints].map(([i, n]) => `${i} ${n}`).join("\n");
}

// Of synthesis requests that overlap (quick clicks) the last one asked for is shown.
let synthRequest = 0;

// A new phrase: `input` is {text, emotion} | {take} | {phonemes}.
async function synthesizePhrase(input, what) {
  message(`${what}…`, "warn");
  const n = ++synthRequest;
  const { report: r, frames } = await postSynthesis({ ...input, ...nodesFields() });
  if (n !== synthRequest) return;
  state.constraints = new Map();
  state.chosen = null;
  state.recs = null;
  mapView.recommendations = [];
  mapView.draw();
  const end = r.path.length ? r.path[r.path.length - 1].end : 0;
  const first = r.path.find((p) => p.node !== null);
  state.track = EmotionTrack.whole(end, first ? first.target_emotion : "neutral");
  show(r, frames, true);
  message(`${what}: done`, "ok");
}

// The same phrase again with the emotions and constraints of now.
async function resynthesize(what, perf = null) {
  if (!state.result) return;
  try {
    const t1 = performance.now();
    const n = ++synthRequest;
    const {
      report: r,
      frames,
      serverMs,
      headersMs,
    } = await postSynthesis({
      from: state.result.id,
      emotions: state.track.text(),
      constraints: constraintsText(),
      ...nodesFields(),
    });
    if (n !== synthRequest) return;
    if (perf) {
      perf.post_ms = performance.now() - t1;
      perf.server_ms = r.timings.total_ms;
      perf.handler_ms = serverMs;
      perf.headers_ms = headersMs;
      perf.result = r.id;
      state.pendingPerf = perf;
    }
    show(r, frames, false, perf);
    message(what, "ok");
  } catch (e) {
    if (perf) state.pendingPerf = null;
    message(`refused: ${e.message}`);
  }
}

// Shows result `r` with its frames; `fresh`: a new phrase (else the same one again, whose speech
// stays loaded).
function show(r, frames, fresh, perf = null) {
  const time = fresh ? 0 : player.time;
  const playing = player.playing;
  // The speech of the phrase (one URL for all its results, so it is not loaded again), or the
  // audio file loaded here.
  state.audio = r.audio_url || state.audioUrl;
  state.result = r;
  state.frames = frames;
  state.synths += 1;
  player.load({ frames: frames.frames, rate: frames.rate, audioUrl: state.audio, intervals: [] });
  if (time > 0) player.seek(time);
  if (playing) player.play();
  timeline.chosen = state.chosen ? state.chosen.index : -1;
  timeline.set({ path: r.path, track: state.track, duration: frames.frames / frames.rate });
  const spoken = r.path.filter((p) => p.node !== null).length;
  $("summary").textContent =
    `${r.path.length} phones, ${spoken} with nodes, ${state.constraints.size} constrained · cost ${r.cost.total.toFixed(3)} · search ${r.timings.search_ms.toFixed(1)} ms, synthesis ${r.timings.total_ms.toFixed(1)} ms`;
  for (const f of ["c3d", "trc", "csv"])
    $(`export-${f}`).href = `/api/synth/${r.id}/export?format=${f}`;
  faceExports();
  showConstraints();
  showNonSpeech(r);
  if (fresh) fillPlotChoices(r);
  loadFace();
  if (perf) perf.applied_ms = performance.now() - perf.t0;
  // The plot and the recommendations (which the server computes on the cores the browser draws
  // with) wait until the face shows the new result.
  afterPaint(() => {
    drawPlot().catch((e) => message(`plot: ${e.message}`));
    if (state.chosen) recommend().catch((e) => message(e.message));
  });
}

function afterPaint(f) {
  requestAnimationFrame(() => setTimeout(f, 0));
}

function showConstraints() {
  const box = $("constraints");
  box.innerHTML = "";
  for (const [index, node] of state.constraints) {
    const p = state.result.path[index];
    const chip = document.createElement("span");
    chip.className = "chip";
    chip.textContent = `#${index} /${p ? p.phone : "?"}/ → node ${node} `;
    const x = document.createElement("button");
    x.textContent = "✕";
    x.title = "remove the constraint";
    x.onclick = () => {
      state.constraints.delete(index);
      resynthesize(`removed the constraint on phone ${index}`);
    };
    chip.appendChild(x);
    box.appendChild(chip);
  }
}

// --- non-speech nodes (a smile between two lines) ----------------------------------------------
// The library's non-speech nodes and the result's pauses, for placing one into the other.
function showNonSpeech(r) {
  const nodes = state.library ? state.library.nonspeech : [];
  const pauses = r.path.filter((p) => p.phone === "pau");
  $("nonspeech-box").hidden = nodes.length === 0 || pauses.length === 0;
  setOptions(
    $("nonspeech"),
    nodes.map((n) => ({
      value: String(n.id),
      label: `${n.phone.slice(3)} · ${n.seconds.toFixed(1)} s (node ${n.id}, ${n.take})`,
    })),
  );
  setOptions(
    $("nonspeech-pause"),
    pauses.map((p) => ({
      value: String(p.index),
      label: `pause #${p.index} at ${p.start.toFixed(2)}–${p.end.toFixed(2)} s`,
    })),
  );
}

function placeNonSpeech() {
  const node = Number($("nonspeech").value);
  const index = Number($("nonspeech-pause").value);
  const n = state.library.nonspeech.find((x) => x.id === node);
  state.constraints.set(index, node);
  return resynthesize(`placed ${n ? n.phone : "node"} (node ${node}) in pause #${index}`);
}

// The library of the actor and nodes chosen: its actors offered, its non-speech nodes listed.
async function loadLibrary() {
  const params = new URLSearchParams();
  if (state.library && state.library.actors.length > 1) {
    params.set("actor", $("actor").value);
    params.set("library", $("library").value);
  }
  let lib = await getJson(`/api/synth/library?${params}`);
  if (lib.actor === null && lib.actors.length > 1) {
    // Several actors and none chosen yet: the first, until the animator picks another.
    setOptions($("actor"), lib.actors);
    lib = await getJson(
      `/api/synth/library?actor=${encodeURIComponent(lib.actors[0])}&library=${$("library").value}`,
    );
  }
  state.library = lib;
  const several = lib.actors.length > 1;
  if (several) {
    // The database's actors now (a rebuild may have brought one), the chosen one kept.
    const keep = lib.actor;
    setOptions($("actor"), lib.actors);
    $("actor").value = keep;
  }
  $("actor-choice").hidden = !several;
  $("library-choice").hidden = !several;
  $("library-info").textContent = several
    ? `${lib.candidates} nodes${lib.others.length ? ` (with ${lib.others.join(", ")})` : ""}`
    : "";
  if (state.result) showNonSpeech(state.result);
}

// Another actor or library: the nodes of the old one do not hold, so their constraints go.
async function changeLibrary(what) {
  await loadLibrary();
  state.constraints = new Map();
  if (state.result) await resynthesize(what);
}

// --- recommendations --------------------------------------------------------------------------
async function choose(index, rel) {
  state.chosen = { index, relative_time: Math.max(0, Math.min(1, rel)) };
  timeline.chosen = index;
  timeline.draw();
  // The dots of another utterance go at once: a click on one would constrain this one.
  state.recs = null;
  mapView.recommendations = [];
  mapView.draw();
  await recommend();
}

// Of recommendations asked for one after the other the last one asked for is shown.
let recRequest = 0;
async function recommend() {
  const { index, relative_time } = state.chosen;
  const n = ++recRequest;
  const recs = await postJson(`/api/synth/${state.result.id}/recommend`, { index, relative_time });
  if (n !== recRequest) return;
  if (
    !state.map ||
    state.map.phone !== recs.phone ||
    state.map.version !== recs.map_version ||
    state.map.actor !== recs.map_actor
  ) {
    // One actor's own nodes show on that actor's own map.
    const actor = recs.map_actor ? `actor=${encodeURIComponent(recs.map_actor)}` : "";
    const map = await getJson(`/api/db/maps/${recs.phone}${actor ? `?${actor}` : ""}`);
    const width = Math.round(($("map").clientWidth || 480) * (window.devicePixelRatio || 1));
    const shown = await mapView.setMap(
      map,
      `/api/db/maps/${recs.phone}/image.png?width=${Math.min(2048, Math.max(256, width))}&v=${map.version}${actor ? `&${actor}` : ""}`,
    );
    if (!shown || n !== recRequest) return;
    state.map = map;
  }
  state.recs = recs;
  state.recsFor = state.result.id;
  const costs = recs.nodes.map((n) => n.cost).sort((a, b) => a - b);
  const span = Math.max(1e-9, costs[Math.floor(0.9 * (costs.length - 1))] - recs.best_cost);
  const constrained = state.constraints.get(index);
  const own = recs.nodes.filter((n) => n.phone === recs.phone);
  mapView.recommendations = own.map((n) => ({
    ...n,
    colour: costColour((n.cost - recs.best_cost) / span),
    ring: n.context_correct,
    chosen: constrained !== undefined ? n.node === constrained : n.chosen,
  }));
  const indexOf = new Map(state.map.nodes.map((n, k) => [n.id, k]));
  mapView.highlight = new Set(
    own.filter((n) => n.context_correct && indexOf.has(n.node)).map((n) => indexOf.get(n.node)),
  );
  mapView.selected =
    constrained !== undefined && indexOf.has(constrained) ? indexOf.get(constrained) : -1;
  mapView.draw();
  const p = state.result.path[index];
  $("map-title").textContent =
    `Recommendations for #${index} /${p.phone}/ at ${(relative_time * 100).toFixed(0)} % of it (${recs.nodes.length} candidates)`;
  showRecommendations(recs, span, constrained);
}

function showRecommendations(recs, span, constrained) {
  const body = $("recommendations").querySelector("tbody");
  body.innerHTML = "";
  const byId = new Map(state.map.nodes.map((n) => [n.id, n]));
  for (const n of recs.nodes.slice(0, 14)) {
    const node = byId.get(n.node);
    const tr = document.createElement("tr");
    tr.innerHTML = "<td></td><td></td><td></td><td></td><td></td>";
    const [id, cost, emotion, context, act] = tr.children;
    id.textContent = n.node;
    cost.textContent = n.cost.toFixed(3);
    cost.style.color = costColour((n.cost - recs.best_cost) / span);
    emotion.textContent = n.emotion;
    context.textContent = node
      ? `${node.prev_phoneme}–${node.next_phoneme}${n.context_correct ? " ✓" : ""}`
      : n.phone;
    const use = document.createElement("button");
    const on = constrained === n.node;
    use.textContent = on ? "constrained" : n.chosen && constrained === undefined ? "chosen" : "Use";
    use.disabled = on;
    use.onclick = () => constrain(recs.index, n.node);
    act.appendChild(use);
    body.appendChild(tr);
  }
}

function nearestRecommendation(px, py) {
  let best = null;
  let bestD = 12 * 12;
  for (const r of mapView.recommendations) {
    if (r.x === null) continue;
    const [qx, qy] = mapView.toPixel(r.x, r.y);
    const d = (qx - px) ** 2 + (qy - py) ** 2;
    if (d < bestD) {
      bestD = d;
      best = r;
    }
  }
  return best;
}

function constrain(index, node) {
  const perf = { t0: performance.now() };
  state.constraints.set(index, node);
  return resynthesize(`phone ${index} constrained to node ${node}`, perf);
}

// --- the trajectory plot ----------------------------------------------------------------------
function fillPlotChoices(r) {
  const marker = $("plot-marker");
  const keep = marker.value;
  setOptions(marker, r.markers);
  marker.value = r.markers.includes(keep)
    ? keep
    : r.markers.includes("LLO_C")
      ? "LLO_C"
      : r.markers[0];
  const text = (t) =>
    (t || "")
      .toLowerCase()
      .replace(/[^a-z0-9 ]/g, "")
      .trim();
  const same = state.takes.filter((t) => text(t.text) && text(t.text) === text(r.text));
  const select = $("plot-take");
  setOptions(select, [
    { value: "", label: "none" },
    ...state.takes.map((t) => ({
      value: t.id,
      label: `${t.id}${same.includes(t) ? " (same sentence)" : ""}`,
    })),
  ]);
  const used =
    state.usedTake && state.takes.some((t) => t.id === state.usedTake) ? state.usedTake : null;
  select.value = used || (same[0] ? same[0].id : "");
}

async function drawPlot() {
  const f = state.frames;
  if (!f) return;
  const k = state.result.markers.indexOf($("plot-marker").value);
  const axis = Number($("plot-axis").value);
  if (k < 0) return;
  const series = [];
  const take = $("plot-take").value;
  const marker = $("plot-marker").value;
  const shown = `${marker} ${"xyz"[axis]}`;
  if (take) {
    if (!state.captured.has(take))
      state.captured.set(take, await getFrames(`/api/takes/${encodeURIComponent(take)}/frames`));
    const c = state.captured.get(take);
    series.push({
      label: `captured ${shown} (${take})`,
      colour: "#9aa3ab",
      rate: c.rate,
      values: TrajectoryPlot.values(c.xyz, c.markers, k, axis),
    });
  }
  series.push({
    label: `synthesized ${shown}`,
    colour: "#ff6b57",
    width: 2,
    rate: f.rate,
    values: TrajectoryPlot.values(f.xyz, f.markers, k, axis),
  });
  const boundaries = state.result.path.slice(1).map((p) => p.start);
  const title = take
    ? `Trajectory of ${shown}: synthesized against captured take ${take}`
    : `Trajectory of ${shown}: synthesized`;
  plot.set({ series, boundaries, title, yLabel: `${shown} (mm)` });
  state.plotted = {
    marker,
    axis,
    series: series.map((s) => ({ label: s.label, frames: s.values.length })),
    drawn: plot.drawn,
  };
  $("plot-info").textContent = take ? "" : "choose a captured take to compare";
}

// --- inputs -----------------------------------------------------------------------------------
async function start() {
  await loadLibrary().catch((e) => message(`library: ${e.message}`));
  state.takes = await getJson("/api/takes", early["/api/takes"]);
  setOptions(
    $("take"),
    state.takes.map((t) => ({ value: t.id, label: `${t.id} — ${t.text || t.sentence || ""}` })),
  );
  state.ready = true;
}

const guard =
  (f) =>
  (...a) =>
    f(...a).catch((e) => message(e.message));
$("text-form").addEventListener(
  "submit",
  guard(async (e) => {
    e.preventDefault();
    const text = $("text").value.trim();
    if (!text) throw new Error("type a sentence first");
    state.usedTake = null;
    state.audioUrl = null;
    await synthesizePhrase(
      { text, emotion: $("text-emotion").value },
      `speaking and synthesizing "${text}"`,
    );
  }),
);
$("use-take").addEventListener(
  "click",
  guard(async () => {
    const take = $("take").value;
    state.usedTake = take;
    state.audioUrl = null;
    await synthesizePhrase({ take }, `synthesizing the sentence of ${take}`);
  }),
);
$("actor").addEventListener(
  "change",
  guard(() => changeLibrary(`now the nodes of ${$("actor").value}`)),
);
$("library").addEventListener(
  "change",
  guard(() => changeLibrary(`now ${$("library").selectedOptions[0].textContent} nodes`)),
);
$("pause-nodes").addEventListener(
  "change",
  guard(async () => {
    if (state.result)
      await resynthesize($("pause-nodes").checked ? "pauses searched" : "pauses relaxed");
  }),
);
$("place-nonspeech").addEventListener("click", guard(placeNonSpeech));
$("phonemes-file").addEventListener(
  "change",
  guard(async (e) => {
    const file = e.target.files[0];
    if (!file) return;
    state.usedTake = null;
    $("files").textContent = file.name + (state.audioUrl ? " with audio" : "");
    await synthesizePhrase({ phonemes: await file.text() }, `synthesizing ${file.name}`);
  }),
);
$("audio-file").addEventListener("change", (e) => {
  const file = e.target.files[0];
  if (!file) return;
  if (state.audioUrl) URL.revokeObjectURL(state.audioUrl);
  state.audioUrl = URL.createObjectURL(file);
  $("files").textContent = `${$("files").textContent} audio ${file.name}`.trim();
  if (state.result && !state.result.audio_url) {
    state.audio = state.audioUrl;
    player.load({ frames: state.frames.frames, rate: state.frames.rate, audioUrl: state.audio });
  }
});
// A recorded line as the server takes it: 16 kHz mono 16-bit WAV (the aligner's own rate; a
// request body holds about 24 s of it), in base64. The browser decodes any format it plays and
// resamples with its own band-limited converter.
const LINE_RATE = 16000;
const MAX_LINE_S = 24;
async function lineRecording(file) {
  const decoded = await new OfflineAudioContext(1, 1, LINE_RATE).decodeAudioData(
    await file.arrayBuffer(),
  );
  if (decoded.duration > MAX_LINE_S) {
    throw new Error(
      `${file.name} lasts ${decoded.duration.toFixed(1)} s: a line of at most ${MAX_LINE_S} s, please`,
    );
  }
  const n = decoded.length;
  const mono = new Float32Array(n);
  for (let c = 0; c < decoded.numberOfChannels; ++c) {
    const x = decoded.getChannelData(c);
    for (let i = 0; i < n; ++i) mono[i] += x[i] / decoded.numberOfChannels;
  }
  const bytes = new Uint8Array(44 + 2 * n);
  const v = new DataView(bytes.buffer);
  const text = (at, s) => [...s].forEach((ch, k) => v.setUint8(at + k, ch.charCodeAt(0)));
  text(0, "RIFF");
  v.setUint32(4, 36 + 2 * n, true);
  text(8, "WAVE");
  text(12, "fmt ");
  v.setUint32(16, 16, true);
  v.setUint16(20, 1, true);
  v.setUint16(22, 1, true);
  v.setUint32(24, LINE_RATE, true);
  v.setUint32(28, 2 * LINE_RATE, true);
  v.setUint16(32, 2, true);
  v.setUint16(34, 16, true);
  text(36, "data");
  v.setUint32(40, 2 * n, true);
  for (let i = 0; i < n; ++i)
    v.setInt16(44 + 2 * i, Math.round(Math.max(-1, Math.min(1, mono[i])) * 32767), true);
  let binary = "";
  for (let i = 0; i < bytes.length; i += 0x8000)
    binary += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(binary);
}
const lineReady = () => {
  $("use-line").disabled = !($("line-file").files[0] && $("line-text").value.trim());
};
$("line-file").addEventListener("change", () => {
  const file = $("line-file").files[0];
  $("line-name").textContent = file ? file.name : "";
  lineReady();
});
$("line-text").addEventListener("input", lineReady);
$("use-line").addEventListener(
  "click",
  guard(async () => {
    const file = $("line-file").files[0];
    const text = $("line-text").value.trim();
    if (!file || !text) return;
    state.usedTake = null;
    state.audioUrl = null;
    const recording = await lineRecording(file);
    await synthesizePhrase(
      { text, emotion: $("text-emotion").value, recording },
      `aligning ${file.name} to its text and synthesizing`,
    );
  }),
);
$("emotion-label").addEventListener("change", (e) => {
  const k = timeline.selectedEmotion;
  if (k < 0 || !state.track) return;
  state.track = state.track.label(k, e.target.value);
  timeline.set({ track: state.track });
  resynthesize(`emotion interval ${k + 1} is ${e.target.value}`);
});
$("emotion-split").addEventListener("click", () => {
  if (!state.track) return;
  try {
    state.track = state.track.split(player.time);
    timeline.selectedEmotion = state.track.indexAt(player.time);
    timeline.set({ track: state.track });
    $("emotion-label").disabled = false;
    $("emotion-label").value = state.track.intervals[timeline.selectedEmotion].label;
    message(
      `split the emotion track at ${player.time.toFixed(2)} s: choose the second interval's emotion`,
      "ok",
    );
  } catch (e) {
    message(`refused: ${e.message}`);
  }
});
$("emotion-merge").addEventListener("click", () => {
  const k = timeline.selectedEmotion;
  if (!state.track || k < 0) return;
  try {
    state.track = state.track.mergeNext(k);
    timeline.set({ track: state.track });
    resynthesize("merged two emotion intervals");
  } catch (e) {
    message(`refused: ${e.message}`);
  }
});
for (const id of ["plot-marker", "plot-axis", "plot-take"])
  $(id).addEventListener("change", () => drawPlot().catch((e) => message(e.message)));

subscribe(
  ["model"],
  {
    model: () =>
      loadLibrary()
        .then(() => state.result && resynthesize("the database was rebuilt: synthesized again"))
        .catch((e) => message(e.message)),
  },
  showConnection,
);
start().catch((e) => message(e.message));
