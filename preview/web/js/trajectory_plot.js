// One marker's coordinate over time, synthesized against captured (the paper's Figs. 10–11):
// each curve over its own seconds, phone boundaries of the synthesized phrase as faint lines.

export class TrajectoryPlot {
  constructor(container) {
    this.canvas = document.createElement("canvas");
    this.canvas.className = "plot";
    container.appendChild(this.canvas);
    this.series = []; // [{label, colour, rate, values}]
    this.boundaries = [];
    this.title = "";
    new ResizeObserver(() => this.draw()).observe(container);
  }

  // Marker `k`'s axis `axis` (0, 1, 2) of frames xyz (frames × markers × 3) at `rate`.
  static values(xyz, markers, k, axis) {
    const frames = xyz.length / (3 * markers);
    const out = new Float64Array(frames);
    for (let f = 0; f < frames; ++f) out[f] = xyz[(f * markers + k) * 3 + axis];
    return out;
  }

  set({ series, boundaries = [], title = "" }) {
    this.series = series;
    this.boundaries = boundaries;
    this.title = title;
    this.draw();
  }

  draw() {
    const c = this.canvas;
    const ratio = window.devicePixelRatio || 1;
    const w = c.parentElement.clientWidth || 600;
    const h = 200;
    c.width = Math.round(w * ratio);
    c.height = Math.round(h * ratio);
    c.style.height = `${h}px`;
    const g = c.getContext("2d", { willReadFrequently: true });
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.fillStyle = "#14181c";
    g.fillRect(0, 0, w, h);
    const finite = this.series.flatMap((s) => Array.from(s.values).filter(Number.isFinite));
    if (!finite.length) return;
    const left = 48,
      right = 8,
      top = 22,
      bottom = 22;
    const duration = Math.max(...this.series.map((s) => s.values.length / s.rate));
    let lo = Math.min(...finite),
      hi = Math.max(...finite);
    if (hi - lo < 1e-6) [lo, hi] = [lo - 1, hi + 1];
    const pad = (hi - lo) * 0.08;
    lo -= pad;
    hi += pad;
    const X = (t) => left + (t / duration) * (w - left - right);
    const Y = (v) => top + ((hi - v) / (hi - lo)) * (h - top - bottom);
    g.font = "11px system-ui, sans-serif";
    g.fillStyle = "#8b949e";
    g.fillText(this.title, left, 13);
    g.strokeStyle = "#2c333a";
    g.lineWidth = 1;
    for (const t of this.boundaries) {
      g.beginPath();
      g.moveTo(X(t), top);
      g.lineTo(X(t), h - bottom);
      g.stroke();
    }
    g.fillStyle = "#8b949e";
    for (const v of [lo + pad, (lo + hi) / 2, hi - pad]) g.fillText(`${v.toFixed(1)}`, 4, Y(v) + 4);
    const step = duration > 5 ? 1 : 0.5;
    for (let t = 0; t <= duration + 1e-9; t += step)
      g.fillText(`${t.toFixed(1)} s`, X(t) - 8, h - 6);
    let lx = w - right - 8;
    for (const s of [...this.series].reverse()) {
      g.strokeStyle = s.colour;
      g.lineWidth = s.width || 1.6;
      g.beginPath();
      let pen = false;
      s.values.forEach((v, f) => {
        if (!Number.isFinite(v)) {
          pen = false;
          return;
        }
        const x = X(f / s.rate),
          y = Y(v);
        if (pen) g.lineTo(x, y);
        else g.moveTo(x, y);
        pen = true;
      });
      g.stroke();
      const tw = g.measureText(s.label).width;
      lx -= tw + 26;
      g.fillStyle = s.colour;
      g.fillRect(lx, 8, 14, 3);
      g.fillStyle = "#cfd6dd";
      g.fillText(s.label, lx + 18, 13);
    }
  }
}
