// The phoneme-Isomap browser (animator, paper sections 4–5): a phone's map with its nodes'
// trajectories; hovering or clicking a point shows its interpolated face; clicking a node selects
// it to play its clip or delete it (with undo); draw mode turns a dragged trajectory into a new
// node. The map is loaded again when a rebuild rewrites it (its orientation is kept by the
// rebuild). `window.efase` exposes the page's state for tests and benchmarks.

import { getJson, getBinary, getFrames, postJson, setOptions, subscribe } from "./api.js";
import { MapView } from "./map_view.js";
import { Player } from "./timeline.js";
import { $, lazyFaceView, message, showConnection } from "./page.js";

const early = window.efaseEarly || {};
const state = {
  phone: null,
  map: null, // the map JSON
  picks: 0, // frames picked and shown
  lastPick: null, // {x, y, nodes, weights, xyz}
  selected: null, // the selected node's JSON
  clip: null, // {node, frames, rate, xyz}
  undo: [], // [{node, phone}] deleted here, the last first to restore
  ready: false,
  mapsLoaded: 0,
};
let face = null;
window.efase = { state };

function dbState(text, kind = "") {
  const p = $("db-state");
  p.textContent = text;
  p.className = `db-state ${kind}`;
}

// The face (three.js) loads after the first map is drawn.
const loadFace = lazyFaceView((f) => {
  face = f;
  window.efase.face = face;
});

function showFace(xyz, tag) {
  if (!face) return;
  if (!face.points) face.setLayout(state.map.markers, xyz);
  face.setFrame(xyz, tag);
}

const player = new Player($("player"), {
  onFrame: (i) => {
    const c = state.clip;
    if (!c) return;
    const n = c.markers * 3;
    showFace(c.xyz.subarray(i * n, (i + 1) * n), { clip: c.node, frame: i });
    $("face-what").textContent = `node ${c.node}, frame ${i + 1} of ${c.frames}`;
  },
});

// --- picking ----------------------------------------------------------------------------------
// One pick request at a time; a move while one is on its way asks again for the latest point.
let picking = false;
let wanted = null;
async function pick(x, y) {
  if (picking) {
    wanted = [x, y];
    return;
  }
  picking = true;
  state.picking = true;
  try {
    const phone = state.phone;
    const r = await getBinary(`/api/db/maps/${phone}/pick?x=${x}&y=${y}${actorParam("&")}`);
    if (phone !== state.phone) return;
    const xyz = new Float32Array(r.bytes);
    const nodes = r.headers.nodes.split(",").map(Number);
    const weights = r.headers.weights.split(",").map(Number);
    state.lastPick = { x, y, nodes, weights, xyz, snapped: r.headers.snapped === "1" };
    state.picks += 1;
    await loadFace();
    showFace(xyz, { pick: state.picks });
    const share = new Map();
    nodes.forEach((n, k) => share.set(n, (share.get(n) || 0) + weights[k]));
    const mix = [...share]
      .filter(([, w]) => w >= 0.005)
      .map(([n, w]) => `${Math.round(w * 100)} % node ${n}`)
      .join(", ");
    $("face-what").textContent =
      `(${x.toFixed(2)}, ${y.toFixed(2)}): ${mix}${state.lastPick.snapped ? " (nearest point of the map)" : ""}`;
  } catch (e) {
    message(`pick: ${e.message}`);
  } finally {
    picking = false;
    state.picking = Boolean(wanted);
    if (wanted) {
      const [wx, wy] = wanted;
      wanted = null;
      pick(wx, wy);
    }
  }
}

const mapView = new MapView($("map"), {
  onHover: (x, y) => {
    $("where").textContent = `(${x.toFixed(2)}, ${y.toFixed(2)})`;
    pick(x, y);
  },
  onClick: ({ x, y, node }) => {
    pick(x, y);
    select(node);
  },
  onDrawn: (line) => drawNode(line),
});
window.efase.mapView = mapView;

// --- the selected node ------------------------------------------------------------------------
function select(n) {
  mapView.selected = n;
  mapView.draw();
  const node = n >= 0 ? state.map.nodes[n] : null;
  state.selected = node;
  $("node-panel").hidden = !node;
  if (!node) return;
  $("node-id").textContent = node.id;
  // A pause node is made when the library is read, not stored: there is no clip of it to play
  // and nothing to delete.
  const pause = node.id < 0;
  $("node-play").disabled = pause;
  $("node-delete").disabled = pause;
  const rows = [
    ["take", node.take ?? "drawn"],
    ["sentence", node.sentence || "–"],
    ["emotion", node.emotion],
    ["context", `/${node.prev_phoneme}/ ${state.phone} /${node.next_phoneme}/`],
    ["frames", `${node.frames}${node.take ? ` from ${node.first_frame}` : ""}`],
    [
      "time",
      node.take ? `${node.start.toFixed(3)}–${node.end.toFixed(3)} s` : `${node.end.toFixed(3)} s`,
    ],
  ];
  $("node-info").replaceChildren(
    ...rows.flatMap(([k, v]) => {
      const dt = document.createElement("dt");
      const dd = document.createElement("dd");
      dt.textContent = k;
      dd.textContent = v;
      return [dt, dd];
    }),
  );
}

async function playNode() {
  const node = state.selected;
  if (!node) return;
  try {
    const f = await getFrames(`/api/db/nodes/${node.id}/frames`);
    await loadFace();
    state.clip = { node: node.id, ...f };
    player.load({
      frames: f.frames,
      rate: f.rate,
      audioUrl: node.take ? `/api/db/nodes/${node.id}/audio` : null,
    });
    player.play();
  } catch (e) {
    message(`play: ${e.message}`);
  }
}

function author() {
  const a = $("author").value.trim();
  if (!a) {
    $("author").focus();
    throw new Error("give your name as the author first");
  }
  localStorage.setItem("efase.author", a);
  return a;
}

async function setDeleted(node, deleted, note = "") {
  const verb = deleted ? "delete" : "restore";
  const r = await postJson(`/api/db/nodes/${node}/${verb}`, { author: author(), note });
  state.job = r.job;
  dbState(`${deleted ? "deleted" : "restored"} node ${node}; rebuilding the map…`, "busy");
  return r;
}

async function deleteSelected() {
  const node = state.selected;
  if (!node) return;
  try {
    await setDeleted(node.id, true, "contaminated");
    state.undo.push({ node: node.id, phone: state.phone });
    mapView.hide([...mapView.hidden, node.id]);
    select(-1);
    $("undo").disabled = false;
    message(`deleted node ${node.id}: out of synthesis; Undo brings it back`, "ok");
    showEdits();
  } catch (e) {
    message(`not deleted: ${e.message}`);
  }
}

async function undo() {
  const last = state.undo[state.undo.length - 1];
  if (!last) return;
  try {
    await setDeleted(last.node, false);
    state.undo.pop();
    $("undo").disabled = state.undo.length === 0;
    message(`restored node ${last.node}`, "ok");
    showEdits();
  } catch (e) {
    message(`not restored: ${e.message}`);
  }
}

async function drawNode(line) {
  try {
    const r = await postJson(`/api/db/maps/${state.phone}/draw`, {
      trajectory: line,
      duration_s: Number($("draw-duration").value),
      emotion: $("draw-emotion").value,
      prev_phone: $("draw-prev").value.trim(),
      next_phone: $("draw-next").value.trim(),
      author: author(),
      note: `drawn on the /${state.phone}/ map`,
    });
    state.drawn = r.node;
    state.job = r.job;
    message(
      `drew node ${r.node.id} (${r.node.frames} frames); it joins the map after the rebuild`,
      "ok",
    );
    dbState("rebuilding the map with the new node…", "busy");
    showEdits();
  } catch (e) {
    message(`not drawn: ${e.message}`);
  }
}

async function showEdits() {
  const edits = await getJson("/api/db/edits");
  const last = new Map();
  for (const e of edits) last.set(e.node, e.kind);
  const body = $("edits").querySelector("tbody");
  body.innerHTML = "";
  for (const e of edits.slice(-12).reverse()) {
    const tr = document.createElement("tr");
    tr.innerHTML = "<td></td><td></td><td></td><td></td>";
    const [kind, node, who, act] = tr.children;
    kind.textContent = e.kind;
    node.textContent = `${e.node} /${e.phone}/`;
    who.textContent = e.author;
    if (e.kind === "delete" && last.get(e.node) === "delete") {
      const b = document.createElement("button");
      b.textContent = "Restore";
      b.onclick = () =>
        setDeleted(e.node, false)
          .then(showEdits)
          .catch((err) => message(err.message));
      act.appendChild(b);
    }
    body.appendChild(tr);
  }
}

// --- maps -------------------------------------------------------------------------------------
// Loads the phone's map; of loads that overlap (a node edit's and its rebuild's) the last one
// asked for wins.
let mapRequest = 0;

// The actor whose own map is shown ("" for the stored map of every actor), as a query.
function actorParam(prefix) {
  const actor = $("map-actor").value;
  return actor ? `${prefix}actor=${encodeURIComponent(actor)}` : "";
}

async function loadMap(phone, keepSelection = false) {
  const base = `/api/db/maps/${phone}`;
  const url = base + actorParam("?");
  const pending = early[url];
  delete early[url];
  delete early[base]; // a prefetch of the stored map, once any map is shown, is out of date
  const request = ++mapRequest;
  const map = await getJson(url, pending);
  if (request !== mapRequest) return;
  const width = Math.min(
    2048,
    Math.max(256, Math.round(($("map").clientWidth || 512) * (window.devicePixelRatio || 1))),
  );
  const keep = keepSelection && state.selected ? state.selected.id : null;
  const shown = await mapView.setMap(
    map,
    `${base}/image.png?width=${width}&v=${map.version}.${request}${actorParam("&")}`,
  );
  if (!shown || request !== mapRequest) return;
  // The page's state changes only with the map on the canvas (picks and clicks use both).
  state.phone = phone;
  state.map = map;
  // Nodes are drawn on the stored map (an actor's own is made for viewing).
  $("mode-draw").disabled = map.actor !== null || phone === "pau";
  if ($("mode-draw").disabled && mapView.drawMode) mode(false);
  mapView.hide(map.nodes.filter((n) => n.deleted).map((n) => n.id));
  const deleted = map.nodes.filter((n) => n.deleted).length;
  $("map-info").textContent =
    `${map.points} frames of ${map.nodes.length - deleted} nodes · version ${map.version} · ${map.method}` +
    (map.isomap_emotion_accuracy !== null
      ? ` · emotion separation ${(map.isomap_emotion_accuracy * 100).toFixed(0)} % (PCA ${(map.pca_emotion_accuracy * 100).toFixed(0)} %)`
      : "");
  select(keep === null ? -1 : map.nodes.findIndex((n) => n.id === keep));
  const option = [...$("phone").options].find((o) => o.value === phone);
  if (option) option.textContent = `/${phone}/ · ${map.points} frames`;
  state.mapsLoaded += 1;
  history.replaceState(null, "", `?phone=${phone}`);
}

// In a database of several actors: each one's own map, the first by default, or the stored one.
async function offerActors() {
  const lib = await getJson("/api/synth/library");
  const several = lib.actors.length > 1;
  $("map-actor-choice").hidden = !several;
  setOptions($("map-actor"), [
    ...(several ? lib.actors : []),
    { value: "", label: several ? "all (the stored map)" : "" },
  ]);
}

async function start() {
  $("author").value = localStorage.getItem("efase.author") || "";
  await offerActors().catch(() => {});
  const pending = early["/api/db/maps"];
  const maps = await getJson("/api/db/maps", pending);
  const select = $("phone");
  for (const m of maps) {
    const o = document.createElement("option");
    o.value = m.phone;
    o.textContent = `/${m.phone}/ · ${m.points} frames`;
    select.appendChild(o);
  }
  // The pauses between words, whose nodes the library makes: their map is made when asked for.
  if (maps.length > 0) {
    const o = document.createElement("option");
    o.value = "pau";
    o.textContent = "/pau/ · the pauses";
    select.appendChild(o);
  }
  setOptions($("phones"), [...maps.map((m) => ({ value: m.phone })), { value: "pau" }]);
  if (maps.length === 0) {
    message("the database has no phoneme-Isomaps yet: rebuild it (efase db rebuild)");
    return;
  }
  const asked = new URL(location.href).searchParams.get("phone");
  const phone = maps.some((m) => m.phone === asked)
    ? asked
    : maps.reduce((a, b) => (b.points > a.points ? b : a)).phone;
  select.value = phone;
  await loadMap(phone);
  state.ready = true;
  loadFace();
  showEdits().catch(() => {});
}

$("phone").addEventListener("change", (e) =>
  loadMap(e.target.value).catch((err) => message(err.message)),
);
$("map-actor").addEventListener("change", () =>
  loadMap(state.phone).catch((err) => message(err.message)),
);
$("node-play").addEventListener("click", playNode);
$("node-delete").addEventListener("click", deleteSelected);
$("undo").addEventListener("click", undo);
const mode = (draw) => {
  mapView.drawMode = draw;
  $("mode-draw").classList.toggle("on", draw);
  $("mode-browse").classList.toggle("on", !draw);
  $("draw-panel").hidden = !draw;
  $("map").classList.toggle("drawing", draw);
};
$("mode-browse").addEventListener("click", () => mode(false));
$("mode-draw").addEventListener("click", () => mode(true));

subscribe(
  ["job", "model", "nodes"],
  {
    job: (j) => {
      if (j.id !== state.job) return;
      if (j.state === "failed") dbState(`the rebuild failed: ${j.message}`, "bad");
      else if (j.state !== "done")
        dbState(
          `rebuilding${j.progress && j.progress.total ? ` (${j.progress.stage} ${j.progress.done}/${j.progress.total})` : ""}…`,
          "busy",
        );
    },
    model: () => {
      if (!state.phone) return;
      loadMap(state.phone, true)
        .then(() => dbState(`the map is up to date (version ${state.map.version})`, "good"))
        .catch((e) => message(e.message));
    },
    nodes: (e) => {
      if (e.phone === state.phone && e.kind !== "draw") loadMap(state.phone, true).catch(() => {});
    },
  },
  showConnection,
);
start().catch((e) => message(e.message));
