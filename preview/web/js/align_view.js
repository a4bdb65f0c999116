// The alignment editor's drawing: waveform, spectrogram, the phones and words tiers, a time
// axis with an overview of the whole take, the cursor, the selection and the play head, on one
// canvas. Waveform and spectrogram are drawn into a cached layer only when the visible window
// or the size changes, so a drag redraws just the tiers and lines. Pointer input on the canvas
// is turned into calls of `handlers`: the page decides what an edit does.

const ROWS = [
  { name: "wave", height: 110 },
  { name: "spectrum", height: 150 },
  { name: "phones", height: 38 },
  { name: "words", height: 38 },
  { name: "axis", height: 30 },
];
const GRAB_PX = 5;
export const TIERS = ["phones", "words"];

// Phones the automatic aligner is less sure of than this are shaded on the phones tier.
export const CONFIDENT = 0.8;
// The shade of a phone of confidence c (0..1): transparent red, stronger the lower c is.
export function confidenceShade(c) {
  const a = Math.min(0.75, 0.15 + (CONFIDENT - Math.max(0, c)) * 0.75);
  return `rgba(230, 70, 50, ${a.toFixed(3)})`;
}

// A dark-to-bright colour ramp for the spectrogram levels (0..255).
function makeRamp() {
  const ramp = new Uint32Array(256);
  const stops = [
    [0, 20, 23, 27],
    [80, 40, 52, 92],
    [150, 150, 70, 110],
    [210, 240, 160, 70],
    [255, 255, 250, 220],
  ];
  for (let v = 0; v < 256; ++v) {
    let k = 0;
    while (k < stops.length - 2 && v > stops[k + 1][0]) ++k;
    const [a, b] = [stops[k], stops[k + 1]];
    const f = (v - a[0]) / (b[0] - a[0]);
    const c = [1, 2, 3].map((i) => Math.round(a[i] + f * (b[i] - a[i])));
    ramp[v] = (255 << 24) | (c[2] << 16) | (c[1] << 8) | c[0]; // little-endian RGBA
  }
  return ramp;
}
const RAMP = makeRamp();

export class AlignView {
  constructor(container, handlers) {
    this.handlers = handlers;
    this.canvas = document.createElement("canvas");
    this.canvas.className = "align-canvas";
    this.canvas.tabIndex = 0;
    container.appendChild(this.canvas);
    this.layer = document.createElement("canvas");
    this.layerKey = "";
    this.rows = {};
    let y = 0;
    for (const r of ROWS) {
      this.rows[r.name] = { top: y, height: r.height };
      y += r.height;
    }
    this.height = y;
    this.duration = 0;
    this.t0 = 0;
    this.t1 = 1;
    this.cursor = 0;
    this.selection = null; // {a, b} seconds
    this.selected = null; // {tier, kind: "interval"|"boundary", index}
    this.activeTier = "phones";
    this.playhead = null;
    this.doc = null;
    this.drag = null;
    // While a boundary is dragged: for each frame drawn, the time from the first pointer move
    // it shows to the end of its drawing, and the drawing's own time (ms).
    this.perf = { dragFrames: [], dragDrawMs: [], pendingSince: null };
    this.pending = false;
    this.canvas.addEventListener("pointerdown", (e) => this.pointerDown(e));
    this.canvas.addEventListener("pointermove", (e) => this.pointerMove(e));
    this.canvas.addEventListener("pointerup", (e) => this.pointerUp(e));
    this.canvas.addEventListener("dblclick", (e) => this.doubleClick(e));
    this.canvas.addEventListener("wheel", (e) => this.wheel(e), { passive: false });
    new ResizeObserver(() => this.requestDraw()).observe(container);
  }

  // The take's signals: peaks {rate, samples, levels: [{spp, min, max}]}, spectrogram
  // {frames, bins, hop, binHz, levels: Uint8Array}, samples (Float32Array or null).
  setSignals({ peaks, spectrogram, duration }) {
    this.peaks = peaks;
    // The waveform fills its row: scaled by the take's loudest sample.
    this.waveScale = 1;
    if (peaks) {
      const top = peaks.levels[peaks.levels.length - 1];
      let m = 0;
      for (let k = 0; k < top.min.length; ++k) m = Math.max(m, -top.min[k], top.max[k]);
      this.waveScale = m > 0 ? 1 / m : 1;
    }
    this.spectrogram = spectrogram;
    this.duration = duration;
    this.layerKey = "";
    this.showAll();
  }

  // A finer spectrogram of the same take, replacing the one shown.
  setSpectrogram(spectrogram) {
    this.spectrogram = spectrogram;
    this.layerKey = "";
    this.requestDraw();
  }

  setDoc(doc) {
    this.doc = doc;
    this.requestDraw();
  }

  // --- the visible window --------------------------------------------------------------------
  setWindow(t0, t1) {
    const d = this.duration || 1;
    const width = Math.min(d, Math.max(0.01, t1 - t0));
    const start = Math.max(0, Math.min(t0, d - width));
    this.t0 = start;
    this.t1 = start + width;
    this.requestDraw();
  }
  showAll() {
    this.setWindow(0, this.duration || 1);
  }
  zoom(factor, around = (this.t0 + this.t1) / 2) {
    const w = (this.t1 - this.t0) / factor;
    const f = (around - this.t0) / (this.t1 - this.t0);
    this.setWindow(around - f * w, around - f * w + w);
  }
  zoomToSelection() {
    if (this.selection) this.setWindow(this.selection.a, this.selection.b);
  }
  scroll(fraction) {
    const w = this.t1 - this.t0;
    this.setWindow(this.t0 + fraction * w, this.t1 + fraction * w);
  }
  // Scrolls so that t is visible.
  reveal(t) {
    if (t < this.t0 || t > this.t1) {
      const w = this.t1 - this.t0;
      this.setWindow(t - w / 2, t + w / 2);
    }
  }

  width() {
    return this.canvas.clientWidth || 800;
  }
  timeToX(t) {
    return ((t - this.t0) / (this.t1 - this.t0)) * this.width();
  }
  xToTime(x) {
    return this.t0 + (x / this.width()) * (this.t1 - this.t0);
  }
  rowAt(y) {
    for (const [name, r] of Object.entries(this.rows))
      if (y >= r.top && y < r.top + r.height) return name;
    return null;
  }
  // Where interval k of a tier is on the canvas (CSS pixels), for the label editor.
  intervalRect(tier, k) {
    const iv = this.doc.tiers[tier][k];
    const r = this.rows[tier];
    const x0 = Math.max(0, this.timeToX(iv.start));
    const x1 = Math.min(this.width(), this.timeToX(iv.end));
    return { x: x0, y: r.top, w: Math.max(40, x1 - x0), h: r.height };
  }

  // --- pointer input -------------------------------------------------------------------------
  local(e) {
    const b = this.canvas.getBoundingClientRect();
    return { x: e.clientX - b.left, y: e.clientY - b.top };
  }
  boundaryNear(tier, x) {
    const ivs = this.doc ? this.doc.tiers[tier] : [];
    let best = -1;
    let bestDx = GRAB_PX + 1;
    for (let i = 1; i < ivs.length; ++i) {
      const dx = Math.abs(this.timeToX(ivs[i].start) - x);
      if (dx < bestDx) {
        bestDx = dx;
        best = i;
      }
    }
    return bestDx <= GRAB_PX ? best : -1;
  }
  pointerDown(e) {
    if (e.button !== 0) return;
    this.canvas.focus();
    const { x, y } = this.local(e);
    const row = this.rowAt(y);
    const t = Math.max(0, Math.min(this.duration, this.xToTime(x)));
    this.canvas.setPointerCapture(e.pointerId);
    if (row === "axis") {
      this.drag = { kind: "overview" };
      this.overviewTo(x);
    } else if (TIERS.includes(row) && this.doc) {
      this.activeTier = row;
      const b = this.boundaryNear(row, x);
      if (b >= 1) {
        this.selected = { tier: row, kind: "boundary", index: b };
        this.cursor = this.doc.tiers[row][b].start;
        this.drag = {
          kind: "boundary",
          tier: row,
          index: b,
          t: this.cursor,
          from: this.cursor,
          moved: false,
        };
        this.perf.dragFrames = [];
        this.perf.dragDrawMs = [];
        this.perf.pendingSince = null;
      } else {
        const k = this.doc.intervalAt(row, t);
        if (k >= 0) {
          const iv = this.doc.tiers[row][k];
          this.selected = { tier: row, kind: "interval", index: k };
          this.selection = { a: iv.start, b: iv.end };
        }
        this.cursor = t;
      }
    } else {
      this.selected = null;
      this.selection = null;
      this.cursor = t;
      this.drag = { kind: "range", from: t };
    }
    this.handlers.onCursor(this.cursor);
    this.requestDraw();
  }
  pointerMove(e) {
    if (!this.drag) return;
    const { x } = this.local(e);
    const t = Math.max(0, Math.min(this.duration, this.xToTime(x)));
    if (this.drag.kind === "overview") {
      this.overviewTo(x);
    } else if (this.drag.kind === "range") {
      const a = Math.min(this.drag.from, t);
      const b = Math.max(this.drag.from, t);
      this.selection = b - a > 0.001 ? { a, b } : null;
      this.cursor = t;
      this.handlers.onCursor(t);
    } else {
      this.drag.t = e.shiftKey ? this.handlers.snap(t) : t;
      this.drag.moved =
        this.drag.moved || Math.abs(this.timeToX(this.drag.t) - this.timeToX(this.drag.from)) >= 1;
      if (this.perf.pendingSince === null) this.perf.pendingSince = e.timeStamp;
      this.cursor = this.drag.t;
      this.handlers.onCursor(this.drag.t);
    }
    this.requestDraw();
  }
  pointerUp(e) {
    const drag = this.drag;
    this.drag = null;
    if (!drag) return;
    if (drag.kind === "boundary" && drag.moved) {
      const t = e.shiftKey ? this.handlers.snap(drag.t) : drag.t;
      this.cursor = t;
      this.handlers.onCursor(t);
      this.handlers.onMoveBoundary(drag.tier, drag.index, t);
    }
    this.requestDraw();
  }
  doubleClick(e) {
    const { x, y } = this.local(e);
    const row = this.rowAt(y);
    if (!TIERS.includes(row) || !this.doc) return;
    const k = this.doc.intervalAt(row, this.xToTime(x));
    if (k >= 0) this.handlers.onEditLabel(row, k, null);
  }
  wheel(e) {
    e.preventDefault();
    if (e.ctrlKey || e.metaKey) {
      this.zoom(e.deltaY < 0 ? 1.25 : 0.8, this.xToTime(this.local(e).x));
    } else {
      const d = Math.abs(e.deltaX) > Math.abs(e.deltaY) ? e.deltaX : e.deltaY;
      this.scroll(Math.sign(d) * 0.1);
    }
  }
  overviewTo(x) {
    const t = (x / this.width()) * this.duration;
    const w = this.t1 - this.t0;
    this.setWindow(t - w / 2, t + w / 2);
  }

  // --- drawing -------------------------------------------------------------------------------
  requestDraw() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      this.pending = false;
      const started = performance.now();
      this.draw();
      if (this.drag && this.drag.kind === "boundary" && this.perf.pendingSince !== null) {
        // From the pointer's move to the end of the frame that shows it.
        this.perf.dragFrames.push(performance.now() - this.perf.pendingSince);
        this.perf.pendingSince = null;
        this.perf.dragDrawMs.push(performance.now() - started);
      }
    });
  }

  draw() {
    const w = this.width();
    const ratio = window.devicePixelRatio || 1;
    const c = this.canvas;
    if (c.width !== Math.round(w * ratio) || c.height !== Math.round(this.height * ratio)) {
      c.width = Math.round(w * ratio);
      c.height = Math.round(this.height * ratio);
      c.style.height = `${this.height}px`;
    }
    const g = c.getContext("2d", { willReadFrequently: true });
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    this.drawSignals(w, ratio);
    g.drawImage(this.layer, 0, 0, w, this.rows.phones.top);
    this.drawSelection(g);
    for (const tier of TIERS) this.drawTier(g, tier, w);
    this.drawBoundaryLines(g);
    this.drawAxis(g, w);
    this.drawLine(g, this.cursor, "#ffb347", 0, this.rows.axis.top);
    if (this.playhead !== null) this.drawLine(g, this.playhead, "#ff6b57", 0, this.rows.axis.top);
  }

  drawLine(g, t, colour, top, bottom) {
    if (t < this.t0 || t > this.t1) return;
    const x = Math.round(this.timeToX(t)) + 0.5;
    g.strokeStyle = colour;
    g.lineWidth = 1;
    g.beginPath();
    g.moveTo(x, top);
    g.lineTo(x, bottom);
    g.stroke();
  }

  drawSelection(g) {
    if (!this.selection) return;
    const x0 = this.timeToX(this.selection.a);
    const x1 = this.timeToX(this.selection.b);
    g.fillStyle = "rgba(255, 179, 71, 0.16)";
    g.fillRect(x0, 0, x1 - x0, this.rows.axis.top);
  }

  // Waveform and spectrogram of the visible window, into the cached layer.
  drawSignals(w, ratio) {
    const h = this.rows.phones.top;
    const key = `${this.t0}:${this.t1}:${w}:${ratio}:${Boolean(this.peaks)}:${Boolean(this.spectrogram)}`;
    if (key === this.layerKey) return;
    this.layerKey = key;
    const L = this.layer;
    if (L.width !== Math.round(w * ratio) || L.height !== Math.round(h * ratio)) {
      L.width = Math.round(w * ratio);
      L.height = Math.round(h * ratio);
    }
    const g = L.getContext("2d", { willReadFrequently: true });
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.fillStyle = "#1b1f23";
    g.fillRect(0, 0, w, h);
    if (this.peaks) this.drawWave(g, w);
    if (this.spectrogram) {
      const r = this.rows.spectrum;
      const img = this.spectrumImage(Math.round(w * ratio), Math.round(r.height * ratio));
      g.setTransform(1, 0, 0, 1, 0, 0);
      g.putImageData(img, 0, Math.round(r.top * ratio));
      g.setTransform(ratio, 0, 0, ratio, 0, 0);
      g.fillStyle = "#8b949e";
      g.font = "10px sans-serif";
      g.textAlign = "right";
      const top = (this.spectrogram.bins - 1) * this.spectrogram.binHz;
      g.fillText(`${Math.round(top)} Hz`, w - 4, r.top + 11);
      g.fillText("0 Hz", w - 4, r.top + r.height - 4);
      g.textAlign = "left";
    }
  }

  drawWave(g, w) {
    const r = this.rows.wave;
    const mid = r.top + r.height / 2;
    const scale = (r.height / 2) * 0.95 * this.waveScale;
    const { rate, levels } = this.peaks;
    const perPixel = ((this.t1 - this.t0) * rate) / w;
    g.strokeStyle = "#3a424b";
    g.beginPath();
    g.moveTo(0, mid + 0.5);
    g.lineTo(w, mid + 0.5);
    g.stroke();
    g.fillStyle = "#7fb2ff";
    g.strokeStyle = "#7fb2ff";
    const raw = this.peaks.raw;
    if (raw && perPixel < levels[0].spp) {
      // Zoomed in: the samples themselves.
      g.beginPath();
      const first = Math.max(0, Math.floor(this.t0 * rate));
      const last = Math.min(raw.length - 1, Math.ceil(this.t1 * rate));
      for (let k = first; k <= last; ++k) {
        const x = this.timeToX(k / rate);
        const y = mid - raw[k] * scale;
        if (k === first) g.moveTo(x, y);
        else g.lineTo(x, y);
      }
      g.stroke();
      return;
    }
    let level = levels[0];
    for (const l of levels) if (l.spp <= perPixel) level = l;
    for (let x = 0; x < w; ++x) {
      const a = Math.floor((this.xToTime(x) * rate) / level.spp);
      const b = Math.max(a + 1, Math.floor((this.xToTime(x + 1) * rate) / level.spp));
      let lo = 1;
      let hi = -1;
      for (let k = Math.max(0, a); k < Math.min(b, level.min.length); ++k) {
        if (level.min[k] < lo) lo = level.min[k];
        if (level.max[k] > hi) hi = level.max[k];
      }
      if (hi >= lo) g.fillRect(x, mid - hi * scale, 1, Math.max(1, (hi - lo) * scale));
    }
  }

  // The spectrogram of the visible window, one device pixel a column and row: each column the
  // loudest of up to 8 frames under it, rows interpolated between bins.
  spectrumImage(w, h) {
    const s = this.spectrogram;
    if (!this.image || this.image.width !== w || this.image.height !== h)
      this.image = new ImageData(w, h);
    const img = this.image;
    const px = new Uint32Array(img.data.buffer);
    const perCol = (this.t1 - this.t0) / w / s.hop;
    const col = new Uint8Array(s.bins);
    for (let x = 0; x < w; ++x) {
      // Frame f's window starts at f · hop: it is centred half a window later.
      const f0 = Math.floor((this.t0 + (x / w) * (this.t1 - this.t0) - s.window / 2) / s.hop);
      const n = Math.max(1, Math.min(8, Math.round(perCol)));
      const step = Math.max(1, perCol / n);
      col.fill(0);
      for (let j = 0; j < n; ++j) {
        const f = Math.floor(f0 + j * step);
        if (f < 0 || f >= s.frames) continue;
        const row = s.levels.subarray(f * s.bins, (f + 1) * s.bins);
        for (let b = 0; b < s.bins; ++b) if (row[b] > col[b]) col[b] = row[b];
      }
      for (let y = 0; y < h; ++y) {
        const fb = (1 - (y + 0.5) / h) * (s.bins - 1);
        const b = Math.floor(fb);
        const f = fb - b;
        const v = b + 1 < s.bins ? col[b] * (1 - f) + col[b + 1] * f : col[b];
        px[y * w + x] = RAMP[v | 0];
      }
    }
    return img;
  }

  drawTier(g, tier, w) {
    const r = this.rows[tier];
    g.fillStyle = tier === this.activeTier ? "#262c32" : "#1f2428";
    g.fillRect(0, r.top, w, r.height);
    g.fillStyle = "#323a41";
    g.fillRect(0, r.top, w, 1);
    if (!this.doc) return;
    const ivs = this.doc.tiers[tier];
    g.font = "13px system-ui, sans-serif";
    g.textAlign = "center";
    g.textBaseline = "middle";
    const sel = this.selected;
    for (
      let k = Math.max(0, this.firstVisible(ivs) - 1);
      k < ivs.length && ivs[k].start <= this.t1;
      ++k
    ) {
      const iv = ivs[k];
      const x0 = this.timeToX(iv.start);
      const x1 = this.timeToX(iv.end);
      if (sel && sel.tier === tier && sel.kind === "interval" && sel.index === k) {
        g.fillStyle = "#3d4a58";
        g.fillRect(x0, r.top + 1, x1 - x0, r.height - 1);
      } else if (typeof iv.confidence === "number" && iv.confidence < CONFIDENT) {
        // The aligner's doubt, shaded: the less sure, the redder.
        g.fillStyle = confidenceShade(iv.confidence);
        g.fillRect(x0, r.top + 1, x1 - x0, r.height - 1);
      }
      const label = iv.label;
      if (x1 - x0 > 10 && label) {
        g.fillStyle = label === "pau" ? "#8b949e" : "#dde3e8";
        const cx = Math.max(x0, 0) / 2 + Math.min(x1, w) / 2;
        g.fillText(label, cx, r.top + r.height / 2 + 1, Math.max(8, x1 - x0 - 4));
      }
    }
    // The boundaries in one path; the selected or dragged one on top, wider.
    const dragging =
      this.drag && this.drag.kind === "boundary" && this.drag.tier === tier ? this.drag.index : -1;
    const chosen = sel && sel.tier === tier && sel.kind === "boundary" ? sel.index : -1;
    g.beginPath();
    for (let i = this.firstVisible(ivs); i < ivs.length && ivs[i].start <= this.t1; ++i) {
      if (i !== dragging && i !== chosen)
        g.rect(Math.round(this.timeToX(ivs[i].start)), r.top + 1, 1, r.height - 1);
    }
    g.fillStyle = "#9aa6b2";
    g.fill();
    for (const i of [chosen, dragging]) {
      if (i < 1 || i >= ivs.length) continue;
      const t = i === dragging ? this.drag.t : ivs[i].start;
      const bad = i === dragging && (t <= ivs[i - 1].start || t >= ivs[i].end);
      g.fillStyle = bad ? "#ff6b57" : "#ffb347";
      g.fillRect(Math.round(this.timeToX(t)) - 1, r.top + 1, 3, r.height - 1);
    }
    g.textAlign = "left";
    g.fillStyle = "#8b949e";
    g.font = "10px sans-serif";
    g.textBaseline = "top";
    g.fillText(tier === this.activeTier ? `▸ ${tier}` : tier, 3, r.top + 3);
    g.textBaseline = "alphabetic";
  }

  // The index of the first boundary at or after the window's start (1 when none is before).
  firstVisible(ivs) {
    let lo = 1;
    let hi = ivs.length;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (ivs[mid].start < this.t0) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  }

  // The active tier's boundaries as faint lines through waveform and spectrogram, in one path.
  drawBoundaryLines(g) {
    if (!this.doc) return;
    const ivs = this.doc.tiers[this.activeTier];
    const bottom = this.rows.phones.top;
    const drag =
      this.drag && this.drag.kind === "boundary" && this.drag.tier === this.activeTier
        ? this.drag
        : null;
    g.beginPath();
    for (let i = this.firstVisible(ivs); i < ivs.length && ivs[i].start <= this.t1; ++i) {
      if (!drag || drag.index !== i) g.rect(Math.round(this.timeToX(ivs[i].start)), 0, 1, bottom);
    }
    g.fillStyle = "rgba(154, 166, 178, 0.35)";
    g.fill();
    if (drag) {
      g.fillStyle = "rgba(255, 179, 71, 0.9)";
      g.fillRect(Math.round(this.timeToX(drag.t)), 0, 1, bottom);
    }
  }

  drawAxis(g, w) {
    const r = this.rows.axis;
    g.fillStyle = "#16191c";
    g.fillRect(0, r.top, w, r.height);
    // The overview: the whole take, the visible window as a band.
    const d = this.duration || 1;
    g.fillStyle = "#2e353c";
    g.fillRect(0, r.top + 18, w, 10);
    g.fillStyle = "#56606a";
    g.fillRect((this.t0 / d) * w, r.top + 18, Math.max(2, ((this.t1 - this.t0) / d) * w), 10);
    g.fillStyle = "#ffb347";
    g.fillRect((this.cursor / d) * w, r.top + 18, 1, 10);
    // Ticks at a round step giving about 10 a window.
    const span = this.t1 - this.t0;
    const steps = [0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 60];
    const step = steps.find((s) => span / s <= 12) || 60;
    const digits = step < 0.01 ? 3 : step < 0.1 ? 2 : step < 1 ? 1 : 0;
    g.fillStyle = "#8b949e";
    g.font = "10px sans-serif";
    for (let t = Math.ceil(this.t0 / step) * step; t <= this.t1; t += step) {
      const x = this.timeToX(t);
      g.fillRect(Math.round(x), r.top, 1, 5);
      g.fillText(t.toFixed(digits), x + 2, r.top + 13);
    }
    g.textAlign = "right";
    g.fillText(`${span.toFixed(3)} s visible`, w - 4, r.top + 13);
    g.textAlign = "left";
  }
}
