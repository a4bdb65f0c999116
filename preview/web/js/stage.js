// The stage page (capture technician): live markers in 3D, the device's status, record / stop
// with the take's tags, the take list with each take's state, and playback of a take with its
// audio. `window.efase` exposes the live counters for tests and benchmarks.

import { getJson, postJson, getFrames, subscribe } from "./api.js";
import { FaceView } from "./face_view.js";
import { Player } from "./timeline.js";
import { VideoWindow } from "./video_window.js";
import { $, message, showConnection } from "./page.js";

const view = new FaceView($("face"));
const live = { received: 0, gaps: 0, last: -1, latencies: [], drawn: 0, layoutKnown: false };
let mode = "live"; // or the id of the take being played
let playback = null;
window.efase = { live, view, mode: () => mode };

// Live frames: each drawn picture records how long after its frame arrived it was drawn.
view.onDraw = (tag) => {
  if (tag.kind !== "live") return;
  live.drawn += 1;
  live.latencies.push(Date.now() - tag.t);
  if (live.latencies.length > 100000) live.latencies.splice(0, 50000);
};

async function ensureLayout(frame) {
  if (live.layoutKnown || live.loading) return;
  live.loading = true;
  try {
    const layout = await getJson("/api/layout");
    if (mode === "live" && layout.markers.length * 3 === frame.m.length) {
      view.setLayout(layout.markers, frame.m, { headFrame: false });
      live.layoutKnown = true;
    }
  } finally {
    live.loading = false;
  }
}

function onFrame(f) {
  if (live.last >= 0 && f.i !== live.last + 1) live.gaps += 1;
  live.last = f.i;
  live.received += 1;
  if (mode !== "live") return;
  if (!live.layoutKnown) {
    ensureLayout(f);
    return;
  }
  view.setFrame(f.m, { kind: "live", t: f.t, i: f.i });
}

function showStatus(s) {
  const d = s.device;
  $("device-kind").textContent =
    d.address && d.address !== d.kind ? `${d.kind} (${d.address})` : d.kind;
  $("device-state").textContent = d.connected
    ? "streaming"
    : d.kind === "none"
      ? "no device"
      : "not connected";
  $("device-protocol").textContent = d.protocol
    ? d.protocol + (d.server ? ` from ${d.server}` : "")
    : "–";
  $("device-models").textContent = d.models && d.models.length ? d.models.join("; ") : "–";
  $("device-rate").textContent = d.connected
    ? `${d.rate_hz.toFixed(1)} Hz (nominal ${d.nominal_rate_hz} Hz)`
    : "–";
  $("device-markers").textContent = d.markers ?? "–";
  $("device-missing").textContent = d.missing_markers ?? "–";
  $("device-dropped").textContent =
    d.frames_lost !== undefined ? `${d.frames_lost} lost, ${d.frames_dropped} dropped` : "–";
  $("live-frames").textContent = `${live.received} received, ${live.gaps} gaps`;
  const r = s.recording;
  const recording = r && r.active;
  $("record-state").textContent = recording
    ? `recording ${r.take}: ${r.seconds.toFixed(1)} s, ${r.frames} frames, ${r.gaps} gaps`
    : "idle";
  $("record-state").classList.toggle("recording", Boolean(recording));
  $("record-start").disabled = Boolean(recording) || !d.connected;
  $("record-stop").disabled = !recording;
  const c = s.camera || { kind: "none" };
  hasCamera = c.kind !== "none";
  $("camera-state").textContent = !hasCamera
    ? "no camera"
    : c.streaming
      ? `${c.name}: ${c.format} ${c.width}×${c.height} at ${c.fps} fps, ${c.dropped} dropped`
      : `${c.name || c.kind}: not streaming${c.last_error ? ` (${c.last_error})` : ""}`;
  if (mode === "live") video.live(hasCamera);
  const t = s.trigger || { kind: "none" };
  $("trigger-state").textContent =
    t.kind === "none"
      ? "no trigger"
      : `${t.name}: ${t.attached ? "attached" : "unplugged"}, ${t.presses} presses` +
        (t.armed ? `; next take ${t.armed}` : "");
}

// The form's tags are the take the record trigger records next.
function formTags() {
  return {
    id: $("take-id").value.trim(),
    sentence: $("take-sentence").value.trim(),
    text: $("take-text").value.trim(),
    emotion: $("take-emotion").value,
    notes: $("take-notes").value.trim(),
  };
}
let armTimer = 0;
$("record-form").addEventListener("input", () => {
  clearTimeout(armTimer);
  armTimer = setTimeout(() => {
    const tags = formTags();
    if (/^[A-Za-z0-9._-]*$/.test(tags.id))
      postJson("/api/record/arm", tags).catch((e) => message(e.message));
  }, 300);
});

let hasCamera = false;
const video = new VideoWindow($("video"));
window.efase.video = video;

function takeState(t) {
  if (t.state !== "clean") return "recorded";
  if (t.alignment_revision === 0) return "cleaned";
  return t.nodes_stale ? "aligned" : "in_database";
}

const STATE_LABEL = {
  recorded: "recorded",
  cleaned: "cleaned",
  aligned: "aligned",
  in_database: "in the database",
};

async function refreshTakes() {
  const [takes, recordings] = await Promise.all([
    getJson("/api/takes"),
    getJson("/api/recordings"),
  ]);
  const body = $("takes").querySelector("tbody");
  body.replaceChildren();
  const rows = takes.map((t) => ({ ...t, shown: takeState(t) }));
  for (const r of recordings) {
    if (r.state !== "ingested")
      rows.push({
        id: r.take,
        sentence: "",
        emotion: null,
        frames: r.frames,
        rate: r.rate,
        shown: "recorded",
        recording: true,
      });
  }
  for (const t of rows) {
    const tr = document.createElement("tr");
    tr.dataset.take = t.id;
    if (t.id === mode) tr.classList.add("selected");
    const seconds = t.rate > 0 ? (t.frames / t.rate).toFixed(2) : "–";
    // Text only (tags come from whoever recorded the take).
    for (const text of [t.id, t.sentence || "", t.emotion || "–", seconds]) {
      const td = document.createElement("td");
      td.textContent = text;
      tr.appendChild(td);
    }
    const state = document.createElement("span");
    state.className = `tag ${t.shown}`;
    state.textContent = STATE_LABEL[t.shown];
    tr.appendChild(document.createElement("td")).appendChild(state);
    tr.appendChild(document.createElement("td"));
    if (!t.recording) {
      const play = document.createElement("button");
      play.type = "button";
      play.textContent = "Play";
      play.className = "play-take";
      play.addEventListener("click", () => playTake(t.id));
      tr.lastChild.appendChild(play);
    }
    if (t.state === "clean") {
      const editLink = document.createElement("a");
      editLink.href = `/editor.html?take=${encodeURIComponent(t.id)}`;
      editLink.className = "edit-take";
      editLink.textContent = "Edit alignment";
      tr.lastChild.appendChild(editLink);
    }
    body.appendChild(tr);
  }
  $("take-count").textContent = `(${rows.length})`;
}

let playRequest = 0; // the latest Play or Back to live click wins

async function playTake(id) {
  message("");
  const request = ++playRequest;
  try {
    const info = await getJson(`/api/takes/${encodeURIComponent(id)}`);
    const clean = info.state === "clean";
    const frames = await getFrames(
      `/api/takes/${encodeURIComponent(id)}/frames?stage=${clean ? "clean" : "raw"}`,
    );
    const names = clean ? info.clean_markers : info.raw_markers;
    let intervals = [];
    try {
      const a = await getJson(`/api/takes/${encodeURIComponent(id)}/alignment`);
      intervals = a.alignment.phones.map((p) => ({ start: p.start, end: p.end, label: p.phone }));
    } catch {
      intervals = []; // a take without an alignment plays without its phones
    }
    if (request !== playRequest) return; // another take, or live, was asked for meanwhile
    mode = id;
    playback = { frames, names };
    live.layoutKnown = false; // the live layout comes back with the first frame after playback
    view.setLayout(names, frames.xyz.subarray(0, names.length * 3), { headFrame: clean });
    const withVideo = await video.load(id);
    if (request !== playRequest) return;
    player.load({
      frames: frames.frames,
      rate: frames.rate,
      audioUrl: info.attachments.includes("audio")
        ? `/api/takes/${encodeURIComponent(id)}/audio`
        : null,
      intervals,
    });
    const extras = [
      info.attachments.includes("audio") ? "its audio" : "",
      withVideo ? "its video" : "",
    ].filter(Boolean);
    $("mode").textContent =
      `playing ${id}` + (extras.length ? ` with ${extras.join(" and ")}` : "");
    $("back-to-live").hidden = false;
    refreshTakes();
    player.play();
  } catch (e) {
    message(e.message);
  }
}

const player = new Player($("player"), {
  onFrame: (k) => {
    if (!playback) return;
    const n = playback.names.length * 3;
    view.setFrame(playback.frames.xyz.subarray(k * n, (k + 1) * n), { kind: "playback", frame: k });
    video.showFrame(k, playback.frames.rate);
  },
});
window.efase.player = player;

$("back-to-live").addEventListener("click", () => {
  ++playRequest;
  player.pause();
  mode = "live";
  playback = null;
  video.hide();
  video.live(hasCamera);
  $("mode").textContent = "live";
  $("back-to-live").hidden = true;
  refreshTakes();
});

$("record-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  message("");
  try {
    await postJson("/api/record/start", formTags());
    $("record-start").disabled = true;
    $("record-stop").disabled = false;
    refreshTakes();
  } catch (err) {
    message(err.message);
  }
});

$("record-stop").addEventListener("click", async () => {
  message("");
  try {
    const r = await postJson("/api/record/stop");
    $("record-stop").disabled = true;
    $("jobs").textContent = `${r.take}: ${r.frames} frames recorded; cleaning and adding it…`;
    refreshTakes();
  } catch (err) {
    message(err.message);
  }
});

function showJob(j) {
  const p = j.progress;
  const progress = p.total > 0 ? ` ${p.stage} ${p.done}/${p.total}` : "";
  $("jobs").textContent =
    j.state === "done" || j.state === "failed"
      ? `${j.kind} ${j.what}: ${j.message}`
      : `${j.kind} ${j.what}: ${j.state}${progress}`;
  if (j.state === "done" || j.state === "failed") refreshTakes();
}

subscribe(
  ["frame", "status", "job", "takes", "recording", "trigger"],
  {
    frame: onFrame,
    trigger: (e) => {
      if (e.result)
        $("jobs").textContent = `trigger button ${e.button + 1} (${e.action}): ${e.result}`;
    },
    status: showStatus,
    job: showJob,
    takes: () => refreshTakes(),
    recording: () => refreshTakes(),
  },
  showConnection,
);
getJson("/api/status")
  .then(showStatus)
  .catch((e) => message(e.message));
refreshTakes().catch((e) => message(e.message));
