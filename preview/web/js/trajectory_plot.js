// One marker's coordinate over time, synthesized against captured (the paper's Figs. 10–11):
// each curve over its own seconds, phone boundaries of the synthesized phrase as faint lines.
// The canvas holds a title, a legend naming each curve, a time axis in seconds and a value axis
// in the series' unit, both ticked at round values; what was drawn is kept in `drawn` for
// tests and for people reading the page's state.

const INK = "#cfd6dd";
const DIM = "#8b949e";
const FRAME = "#3a434c";
const FONT = "11px system-ui, sans-serif";

// The round step (1, 2 or 5 × 10ⁿ) at least `raw`.
export function niceStep(raw) {
  if (!(raw > 0)) return 1;
  const p = 10 ** Math.floor(Math.log10(raw));
  const m = raw / p;
  return (m <= 1 + 1e-9 ? 1 : m <= 2 + 1e-9 ? 2 : m <= 5 + 1e-9 ? 5 : 10) * p;
}

// Multiples of `step` from `lo` to `hi`, as numbers and as labels with the decimals `step` needs.
export function ticks(lo, hi, step) {
  const decimals = Math.max(0, -Math.floor(Math.log10(step) + 1e-9));
  const out = [];
  for (let k = Math.ceil(lo / step - 1e-9); k * step <= hi + step * 1e-9; ++k) {
    const v = k * step;
    out.push({ value: v, label: (Math.abs(v) < step * 1e-6 ? 0 : v).toFixed(decimals) });
  }
  return out;
}

export class TrajectoryPlot {
  constructor(container) {
    this.canvas = document.createElement("canvas");
    this.canvas.className = "plot";
    this.canvas.setAttribute("role", "img");
    container.appendChild(this.canvas);
    this.series = []; // [{label, colour, rate, values}]
    this.boundaries = [];
    this.title = "";
    this.yLabel = "";
    this.drawn = null; // {title, legend, xLabel, yLabel, xTicks, yTicks}
    new ResizeObserver(() => this.draw()).observe(container);
  }

  // Marker `k`'s axis `axis` (0, 1, 2) of frames xyz (frames × markers × 3) at `rate`.
  static values(xyz, markers, k, axis) {
    const frames = xyz.length / (3 * markers);
    const out = new Float64Array(frames);
    for (let f = 0; f < frames; ++f) out[f] = xyz[(f * markers + k) * 3 + axis];
    return out;
  }

  // series: [{label, colour, rate (Hz), values, width}]; boundaries: seconds; yLabel: the
  // values' name and unit, e.g. "LLO_C y (mm)".
  set({ series, boundaries = [], title = "", yLabel = "" }) {
    this.series = series;
    this.boundaries = boundaries;
    this.title = title;
    this.yLabel = yLabel;
    this.draw();
  }

  draw() {
    const c = this.canvas;
    const ratio = window.devicePixelRatio || 1;
    const w = c.parentElement.clientWidth || 600;
    const h = 240;
    c.width = Math.round(w * ratio);
    c.height = Math.round(h * ratio);
    c.style.height = `${h}px`;
    const g = c.getContext("2d", { willReadFrequently: true });
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.fillStyle = "#14181c";
    g.fillRect(0, 0, w, h);
    g.font = FONT;
    g.textBaseline = "middle";
    const finite = this.series.flatMap((s) => Array.from(s.values).filter(Number.isFinite));
    const box = { left: 66, right: w - 12, top: 46, bottom: h - 36 };
    this.drawn = { title: this.title, legend: [], xLabel: "time (s)", yLabel: this.yLabel };
    this.drawn.legend = this.legend(g, box);
    g.fillStyle = INK;
    g.font = "bold 12px system-ui, sans-serif";
    g.fillText(this.title, box.left, 12);
    g.font = FONT;
    c.setAttribute("aria-label", `${this.title}; ${this.drawn.legend.join(", ")}`);
    if (!finite.length) return;
    const duration = Math.max(...this.series.map((s) => (s.values.length - 1) / s.rate), 1e-3);
    let lo = Math.min(...finite),
      hi = Math.max(...finite);
    if (hi - lo < 1e-6) [lo, hi] = [lo - 1, hi + 1];
    const pad = (hi - lo) * 0.08;
    [lo, hi] = [lo - pad, hi + pad];
    const X = (t) => box.left + (t / duration) * (box.right - box.left);
    const Y = (v) => box.top + ((hi - v) / (hi - lo)) * (box.bottom - box.top);
    this.axes(g, box, { duration, lo, hi, X, Y });
    for (const s of [...this.series].reverse()) this.curve(g, s, X, Y);
  }

  // The legend row under the title, right to left from the right edge; gives the labels drawn.
  legend(g, box) {
    let x = box.right;
    const labels = [];
    for (const s of [...this.series].reverse()) {
      x -= g.measureText(s.label).width + 30;
      g.fillStyle = s.colour;
      g.fillRect(x, 29, 18, 3);
      g.fillStyle = INK;
      g.fillText(s.label, x + 23, 31);
      labels.unshift(s.label);
    }
    return labels;
  }

  // The frame, the phone boundaries, both axes' ticks at round values and their labels.
  axes(g, box, { duration, lo, hi, X, Y }) {
    g.strokeStyle = "#2c333a";
    g.lineWidth = 1;
    for (const t of this.boundaries) {
      g.beginPath();
      g.moveTo(X(t), box.top);
      g.lineTo(X(t), box.bottom);
      g.stroke();
    }
    g.strokeStyle = FRAME;
    g.strokeRect(box.left, box.top, box.right - box.left, box.bottom - box.top);
    g.fillStyle = DIM;
    const most = Math.max(2, Math.floor((box.right - box.left) / 70));
    const xTicks = ticks(0, duration, niceStep(duration / most));
    g.textAlign = "center";
    for (const t of xTicks) {
      g.fillRect(X(t.value), box.bottom, 1, 4);
      g.fillText(t.label, X(t.value), box.bottom + 11);
    }
    g.fillText(this.drawn.xLabel, (box.left + box.right) / 2, box.bottom + 26);
    const yTicks = ticks(lo, hi, niceStep((hi - lo) / 4));
    g.textAlign = "right";
    for (const t of yTicks) {
      g.fillRect(box.left - 4, Y(t.value), 4, 1);
      g.fillText(t.label, box.left - 6, Y(t.value));
    }
    g.save();
    g.translate(12, (box.top + box.bottom) / 2);
    g.rotate(-Math.PI / 2);
    g.textAlign = "center";
    g.fillText(this.yLabel, 0, 0);
    g.restore();
    g.textAlign = "left";
    this.drawn.xTicks = xTicks.map((t) => t.value);
    this.drawn.yTicks = yTicks.map((t) => t.value);
  }

  curve(g, s, X, Y) {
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
  }
}
