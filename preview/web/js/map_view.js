// A phoneme-Isomap on a canvas (paper Figs. 6–8): the server's density picture, every node's
// trajectory over it in its emotion's colour, and on top what the page marks — the point under
// the pointer, a selected node, highlighted nodes, recommendations coloured by cost, a
// trajectory being drawn. Pointer moves report map coordinates; a click selects the node
// nearest; in draw mode a drag draws a free-form trajectory. The canvas is CPU-backed (no GPU
// here): the picture and the trajectories are drawn once into a layer, each move redraws only
// the marks.

export const EMOTION_COLOURS = {
  neutral: "rgb(200, 204, 212)",
  happy: "rgb(255, 196, 40)",
  angry: "rgb(235, 60, 55)",
  sad: "rgb(60, 135, 245)",
};

// Cheap (0) to dear (1): green, yellow, red.
export function costColour(share) {
  const s = Math.max(0, Math.min(1, share));
  const hue = 120 * (1 - s);
  return `hsl(${hue}, 85%, 55%)`;
}

export class MapView {
  // `hover`: mark the point under the pointer (the Isomap browser's face follows it).
  constructor(
    container,
    { onHover = () => {}, onClick = () => {}, onDrawn = () => {}, hover = true } = {},
  ) {
    this.container = container;
    this.showHover = hover;
    this.onHover = onHover;
    this.onClick = onClick;
    this.onDrawn = onDrawn;
    this.canvas = document.createElement("canvas");
    this.canvas.className = "map-canvas";
    this.canvas.tabIndex = 0;
    container.appendChild(this.canvas);
    this.g = this.canvas.getContext("2d", { willReadFrequently: true });
    this.layer = document.createElement("canvas");
    this.map = null;
    this.image = null;
    this.hover = null; // {x, y} map coordinates
    this.selected = -1; // index into map.nodes
    this.highlight = new Set(); // node indices drawn bold
    this.hidden = new Set(); // node ids not drawn (deleted since the map was built)
    this.recommendations = []; // [{x, y, colour, ring, chosen, node}]
    this.drawMode = false;
    this.drawing = null; // [[x, y], ...] while drawing
    this.frame = null;
    this.attach();
    new ResizeObserver(() => this.resize()).observe(container);
  }

  // The map JSON of /api/db/maps/P and the URL of its picture; resolves once drawn with true,
  // or with false when a later call took its place meanwhile (the later map is shown).
  async setMap(map, imageUrl) {
    const load = (this.loads = (this.loads || 0) + 1);
    const image = new Image();
    image.src = imageUrl;
    await image.decode();
    if (load !== this.loads) return false;
    this.map = map;
    this.image = image;
    this.selected = -1;
    this.highlight = new Set();
    this.recommendations = [];
    this.resize();
    return true;
  }

  resize() {
    const w = this.container.clientWidth || 480;
    const aspect = this.map ? this.map.view.height / this.map.view.width : 1;
    const ratio = window.devicePixelRatio || 1;
    this.cssWidth = w;
    this.cssHeight = Math.round(w * aspect);
    for (const c of [this.canvas, this.layer]) {
      c.width = Math.round(w * ratio);
      c.height = Math.round(this.cssHeight * ratio);
    }
    this.canvas.style.height = `${this.cssHeight}px`;
    this.ratio = ratio;
    this.drawLayer();
    this.draw();
  }

  // Map coordinates ↔ canvas CSS pixels.
  toPixel(x, y) {
    const v = this.map.view;
    return [
      ((x - v.x0) / (v.x1 - v.x0)) * this.cssWidth,
      ((v.y1 - y) / (v.y1 - v.y0)) * this.cssHeight,
    ];
  }

  toMap(px, py) {
    const v = this.map.view;
    return [
      v.x0 + (px / this.cssWidth) * (v.x1 - v.x0),
      v.y1 - (py / this.cssHeight) * (v.y1 - v.y0),
    ];
  }

  // The node index nearest canvas point (px, py) within `radius` pixels, or -1.
  nodeAt(px, py, radius = 10) {
    if (!this.map) return -1;
    const m = this.map;
    let best = -1;
    let bestD = radius * radius;
    for (let i = 0; i < m.x.length; ++i) {
      const n = m.node[i];
      if (this.hidden.has(m.nodes[n].id)) continue;
      const [qx, qy] = this.toPixel(m.x[i], m.y[i]);
      const d = (qx - px) ** 2 + (qy - py) ** 2;
      if (d < bestD) {
        bestD = d;
        best = n;
      }
    }
    return best;
  }

  // A node's polyline: its points in time order.
  nodePath(g, n) {
    const node = this.map.nodes[n];
    g.beginPath();
    for (let k = 0; k < node.point_count; ++k) {
      const i = node.first_point + k;
      const [px, py] = this.toPixel(this.map.x[i], this.map.y[i]);
      if (k === 0) g.moveTo(px, py);
      else g.lineTo(px, py);
    }
  }

  drawLayer() {
    const g = this.layer.getContext("2d", { willReadFrequently: true });
    g.setTransform(this.ratio, 0, 0, this.ratio, 0, 0);
    g.fillStyle = "#0d1014";
    g.fillRect(0, 0, this.cssWidth, this.cssHeight);
    if (!this.map) return;
    g.drawImage(this.image, 0, 0, this.cssWidth, this.cssHeight);
    g.globalAlpha = 0.35;
    g.lineWidth = 1;
    this.map.nodes.forEach((node, n) => {
      if (this.hidden.has(node.id)) return;
      g.strokeStyle = EMOTION_COLOURS[node.emotion] || "#fff";
      this.nodePath(g, n);
      g.stroke();
    });
    g.globalAlpha = 1;
  }

  // Redraws the marks over the layer (once per animation frame at most).
  draw() {
    if (this.frame) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = null;
      this.paint();
    });
  }

  paint() {
    const g = this.g;
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.drawImage(this.layer, 0, 0);
    if (!this.map) return;
    g.setTransform(this.ratio, 0, 0, this.ratio, 0, 0);
    const bold = (n, colour, width) => {
      g.strokeStyle = colour;
      g.lineWidth = width;
      this.nodePath(g, n);
      g.stroke();
      const i = this.map.nodes[n].first_point;
      const [px, py] = this.toPixel(this.map.x[i], this.map.y[i]);
      g.fillStyle = colour;
      g.beginPath();
      g.arc(px, py, width + 1.5, 0, 2 * Math.PI);
      g.fill();
    };
    for (const n of this.highlight)
      bold(n, EMOTION_COLOURS[this.map.nodes[n].emotion] || "#fff", 2.5);
    if (this.selected >= 0) bold(this.selected, "#ffffff", 3);
    for (const r of this.recommendations) {
      if (r.x === null || r.y === null) continue;
      const [px, py] = this.toPixel(r.x, r.y);
      g.fillStyle = r.colour;
      g.beginPath();
      g.arc(px, py, r.chosen ? 7 : 5, 0, 2 * Math.PI);
      g.fill();
      if (r.ring || r.chosen) {
        g.strokeStyle = r.chosen ? "#ffffff" : "#101418";
        g.lineWidth = 2;
        g.stroke();
      }
    }
    if (this.hover) {
      const [px, py] = this.toPixel(this.hover.x, this.hover.y);
      g.strokeStyle = "#ffffff";
      g.lineWidth = 1.5;
      g.beginPath();
      g.arc(px, py, 6, 0, 2 * Math.PI);
      g.moveTo(px - 10, py);
      g.lineTo(px + 10, py);
      g.moveTo(px, py - 10);
      g.lineTo(px, py + 10);
      g.stroke();
    }
    if (this.drawing && this.drawing.length) {
      g.strokeStyle = "#7fffd4";
      g.lineWidth = 2.5;
      g.beginPath();
      this.drawing.forEach(([x, y], k) => {
        const [px, py] = this.toPixel(x, y);
        if (k === 0) g.moveTo(px, py);
        else g.lineTo(px, py);
      });
      g.stroke();
    }
  }

  // Nodes (ids) left out of the picture until the map is rebuilt.
  hide(ids) {
    this.hidden = new Set(ids);
    this.drawLayer();
    this.draw();
  }

  local(e) {
    const b = this.canvas.getBoundingClientRect();
    return [e.clientX - b.left, e.clientY - b.top];
  }

  attach() {
    const c = this.canvas;
    c.addEventListener("pointermove", (e) => {
      if (!this.map) return;
      const [px, py] = this.local(e);
      const [x, y] = this.toMap(px, py);
      if (this.drawing) {
        this.drawing.push([x, y]);
      } else if (this.showHover) {
        this.hover = { x, y };
        this.onHover(x, y, e);
      } else {
        return;
      }
      this.draw();
    });
    c.addEventListener("pointerleave", () => {
      this.hover = null;
      this.draw();
    });
    c.addEventListener("pointerdown", (e) => {
      if (!this.map) return;
      const [px, py] = this.local(e);
      const [x, y] = this.toMap(px, py);
      if (this.drawMode) {
        c.setPointerCapture(e.pointerId);
        this.drawing = [[x, y]];
        this.draw();
        return;
      }
      this.onClick({ x, y, px, py, node: this.nodeAt(px, py) }, e);
    });
    c.addEventListener("pointerup", () => {
      if (!this.drawing) return;
      const line = this.drawing;
      this.drawing = null;
      this.draw();
      this.onDrawn(line);
    });
  }
}
