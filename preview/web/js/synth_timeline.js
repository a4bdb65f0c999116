// The synthesis page's timeline: a time ruler with the play head, the phrase's phones (the one
// chosen for recommendations and the constrained ones marked) and its emotion track, whose
// boundaries are dragged and whose intervals are selected and labelled. CPU-backed canvas.

import { EMOTION_COLOURS } from "./map_view.js";

const ROWS = {
  ruler: { top: 0, height: 18 },
  phones: { top: 20, height: 34 },
  emotions: { top: 58, height: 26 },
};
const HEIGHT = 86;

export class SynthTimeline {
  // onSeek(t), onChoosePhone(index, relativeTime), onMoveBoundary(k, t, done), onSelectEmotion(k)
  constructor(container, handlers) {
    this.h = handlers;
    this.canvas = document.createElement("canvas");
    this.canvas.className = "synth-timeline";
    this.canvas.tabIndex = 0;
    container.appendChild(this.canvas);
    this.g = this.canvas.getContext("2d", { willReadFrequently: true });
    this.path = []; // the result's path: [{index, phone, start, end, node, constrained}]
    this.track = null; // EmotionTrack
    this.duration = 1;
    this.time = 0;
    this.chosen = -1; // input phone index whose recommendations are shown
    this.selectedEmotion = -1;
    this.drag = null;
    this.frame = null;
    this.attach();
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
  }

  set({ path, track, duration }) {
    if (path) this.path = path;
    if (track) this.track = track;
    if (duration) this.duration = duration;
    this.draw();
  }

  resize() {
    const ratio = window.devicePixelRatio || 1;
    this.width = this.canvas.parentElement.clientWidth || 600;
    this.canvas.width = Math.round(this.width * ratio);
    this.canvas.height = Math.round(HEIGHT * ratio);
    this.canvas.style.height = `${HEIGHT}px`;
    this.ratio = ratio;
    this.draw();
  }

  x(t) {
    return (t / this.duration) * this.width;
  }

  t(x) {
    return Math.max(0, Math.min(this.duration, (x / this.width) * this.duration));
  }

  // Canvas-local x, y of an event.
  local(e) {
    const b = this.canvas.getBoundingClientRect();
    return [e.clientX - b.left, e.clientY - b.top];
  }

  row(y) {
    for (const [name, r] of Object.entries(ROWS))
      if (y >= r.top && y < r.top + r.height + 2) return name;
    return null;
  }

  // The emotion boundary within 5 px of x (its index k: between intervals k − 1 and k), or -1.
  boundaryAt(x) {
    if (!this.track) return -1;
    const ivs = this.track.intervals;
    for (let k = 1; k < ivs.length; ++k) if (Math.abs(this.x(ivs[k].start) - x) <= 5) return k;
    return -1;
  }

  // The centre of a row and the x of time t, in page coordinates (for tests).
  pointAt(rowName, t) {
    const b = this.canvas.getBoundingClientRect();
    const r = ROWS[rowName];
    return { x: b.left + this.x(t), y: b.top + r.top + r.height / 2 };
  }

  attach() {
    const c = this.canvas;
    c.addEventListener("pointerdown", (e) => {
      const [x, y] = this.local(e);
      const row = this.row(y);
      const t = this.t(x);
      if (row === "emotions") {
        const k = this.boundaryAt(x);
        if (k > 0) {
          c.setPointerCapture(e.pointerId);
          this.drag = { k };
          return;
        }
        this.selectedEmotion = this.track ? this.track.indexAt(t) : -1;
        this.h.onSelectEmotion(this.selectedEmotion);
        this.h.onSeek(t);
      } else if (row === "phones") {
        const p = this.path.find((q) => t >= q.start && t < q.end);
        if (p && p.node !== null) this.h.onChoosePhone(p.index, (t - p.start) / (p.end - p.start));
        else this.h.onSeek(t);
      } else {
        c.setPointerCapture(e.pointerId);
        this.drag = { seek: true };
        this.h.onSeek(t);
      }
      this.draw();
    });
    c.addEventListener("pointermove", (e) => {
      const [x, y] = this.local(e);
      if (!this.drag) {
        c.style.cursor =
          this.row(y) === "emotions" && this.boundaryAt(x) > 0 ? "ew-resize" : "pointer";
        return;
      }
      if (this.drag.seek) this.h.onSeek(this.t(x));
      else this.h.onMoveBoundary(this.drag.k, this.t(x), false);
    });
    c.addEventListener("pointerup", (e) => {
      if (this.drag && !this.drag.seek)
        this.h.onMoveBoundary(this.drag.k, this.t(this.local(e)[0]), true);
      this.drag = null;
    });
  }

  draw() {
    if (this.frame) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = null;
      this.paint();
    });
  }

  paint() {
    const g = this.g;
    g.setTransform(this.ratio, 0, 0, this.ratio, 0, 0);
    g.fillStyle = "#1b1f23";
    g.fillRect(0, 0, this.width, HEIGHT);
    g.font = "11px system-ui, sans-serif";
    g.textBaseline = "middle";
    const d = this.duration;
    const step = d > 20 ? 5 : d > 5 ? 1 : d > 2 ? 0.5 : 0.25;
    g.fillStyle = "#8b949e";
    for (let t = 0; t <= d + 1e-9; t += step) {
      g.fillRect(this.x(t), 0, 1, 6);
      g.fillText(t.toFixed(step < 1 ? 2 : 0), this.x(t) + 2, 11);
    }
    const pr = ROWS.phones;
    for (const p of this.path) {
      const x0 = this.x(p.start);
      const w = Math.max(1, this.x(p.end) - x0 - 1);
      const pause = p.node === null;
      g.fillStyle = p.index === this.chosen ? "#4b5f75" : pause ? "#23282d" : "#323a42";
      g.fillRect(x0, pr.top, w, pr.height);
      if (p.constrained) {
        g.fillStyle = "#ffb347";
        g.fillRect(x0, pr.top + pr.height - 3, w, 3);
      }
      if (w > 12) {
        g.fillStyle = pause ? "#6b737b" : "#e6ebf0";
        g.fillText(p.phone, x0 + 2, pr.top + 10);
        if (!pause && w > 30) {
          g.fillStyle = "#8b949e";
          g.fillText(String(p.node), x0 + 2, pr.top + 25);
        }
      }
    }
    const er = ROWS.emotions;
    if (this.track) {
      this.track.intervals.forEach((iv, k) => {
        const x0 = this.x(iv.start);
        const w = Math.max(1, this.x(Math.min(iv.end, d)) - x0);
        g.fillStyle = EMOTION_COLOURS[iv.label] || "#888";
        g.globalAlpha = k === this.selectedEmotion ? 0.95 : 0.6;
        g.fillRect(x0, er.top, w, er.height);
        g.globalAlpha = 1;
        g.fillStyle = "#101418";
        if (w > 40) g.fillText(iv.label, x0 + 4, er.top + er.height / 2);
        if (k > 0) {
          g.fillStyle = "#ffffff";
          g.fillRect(x0 - 1, er.top - 2, 2, er.height + 4);
        }
      });
    }
    g.fillStyle = "#ff6b57";
    g.fillRect(this.x(this.time) - 1, 0, 2, HEIGHT);
  }
}
