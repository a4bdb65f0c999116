// Talking to the stage server: JSON requests whose errors carry the server's message, binary
// frame downloads, and the live event stream.

export class ApiError extends Error {
  constructor(status, message, body = null) {
    super(message);
    this.status = status;
    this.body = body; // the server's whole answer (a conflict carries the latest revision)
  }
}

async function answer(response) {
  const type = response.headers.get("Content-Type") || "";
  const body = type.startsWith("application/json") ? await response.json() : await response.text();
  if (!response.ok) {
    throw new ApiError(
      response.status,
      body && body.error ? body.error : `HTTP ${response.status}`,
      body,
    );
  }
  return body;
}

// A GET of `url`, or the answer of one already on its way (`pending`, a fetch's promise).
function get(url, pending) {
  return pending || fetch(url, { credentials: "same-origin" });
}

export async function getJson(url, pending = null) {
  return answer(await get(url, pending));
}

function post(url, body) {
  return fetch(url, {
    method: "POST",
    credentials: "same-origin",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify(body),
  });
}

export async function postJson(url, body = {}) {
  return answer(await post(url, body));
}

// A post whose answer is a text file (an alignment written in some format).
export async function postForText(url, body = {}) {
  const response = await post(url, body);
  if (!response.ok) await answer(response);
  return response.text();
}

// A binary answer with its X-Efase-* headers as numbers: {headers: {name: value}, bytes}.
export async function getBinary(url, pending = null) {
  const response = await get(url, pending);
  if (!response.ok) await answer(response);
  const headers = {};
  for (const [name, value] of response.headers) {
    if (name.startsWith("x-efase-")) headers[name.slice(8)] = value;
  }
  return { headers, bytes: await response.arrayBuffer() };
}

// Frames as the server sends them: float32 markers × 3 per frame, with the counts in headers.
export async function getFrames(url) {
  const response = await fetch(url, { credentials: "same-origin" });
  if (!response.ok) await answer(response);
  const frames = Number(response.headers.get("X-Efase-Frames"));
  const markers = Number(response.headers.get("X-Efase-Markers"));
  const rate = Number(response.headers.get("X-Efase-Rate"));
  const xyz = new Float32Array(await response.arrayBuffer());
  return { frames, markers, rate, xyz };
}

// A synthesis with its frames in one answer (POST /api/synth?frames=1): {report, frames,
// serverMs (the request's time in the server), headersMs (until the answer's headers came)}.
export async function postSynthesis(body) {
  const t0 = performance.now();
  const response = await post("/api/synth?frames=1", body);
  const headersMs = performance.now() - t0;
  if (!response.ok) await answer(response);
  const bytes = await response.arrayBuffer();
  const length = new DataView(bytes).getUint32(0, true);
  const report = JSON.parse(new TextDecoder().decode(new Uint8Array(bytes, 4, length)));
  const frames = {
    frames: Number(response.headers.get("X-Efase-Frames")),
    markers: Number(response.headers.get("X-Efase-Markers")),
    rate: Number(response.headers.get("X-Efase-Rate")),
    xyz: new Float32Array(bytes, 4 + length),
  };
  const timing = /dur=([0-9.]+)/.exec(response.headers.get("Server-Timing") || "");
  return { report, frames, serverMs: timing ? Number(timing[1]) : null, headersMs };
}

// Subscribes to the named events; `handlers` maps a name to a function of the parsed data.
export function subscribe(names, handlers, onOpenChange = () => {}) {
  const source = new EventSource(`/api/events?names=${names.join(",")}`);
  for (const name of names) {
    source.addEventListener(name, (e) => handlers[name](JSON.parse(e.data)));
  }
  source.onopen = () => onOpenChange(true);
  source.onerror = () => onOpenChange(false);
  return source;
}

// Replaces the options of `select` (a <select> or <datalist>) with `items`, each a string or
// {value, label}: built as elements with their text set, so names from the database (take ids,
// texts, marker labels) are shown as text, never read as markup.
export function setOptions(select, items) {
  select.replaceChildren(
    ...items.map((item) => {
      const o = document.createElement("option");
      const { value, label } = typeof item === "string" ? { value: item, label: item } : item;
      o.value = value;
      if (label !== undefined) o.textContent = label;
      return o;
    }),
  );
}
