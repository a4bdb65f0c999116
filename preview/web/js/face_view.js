// The shared 3D face view: the markers as points over a shaded surface triangulated from the
// marker layout (a Delaunay triangulation of the rest pose seen from the front, long edges
// removed), orbit controls, and a hook called after every drawn picture.

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import Delaunator from "delaunator";

// The rest pose's principal axes: the face's front is along the axis of least spread.
function frontalProjection(points) {
  const n = points.length;
  const mean = [0, 0, 0];
  for (const p of points) for (let k = 0; k < 3; ++k) mean[k] += p[k] / n;
  const c = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
  for (const p of points) {
    for (let i = 0; i < 3; ++i) for (let j = 0; j < 3; ++j) c[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]);
  }
  // Power iteration for the two largest axes.
  const axis = (deflate) => {
    let v = [1, 0.5, 0.25];
    for (let it = 0; it < 100; ++it) {
      let w = [0, 1, 2].map((i) => c[i][0] * v[0] + c[i][1] * v[1] + c[i][2] * v[2]);
      if (deflate) {
        const d = w[0] * deflate[0] + w[1] * deflate[1] + w[2] * deflate[2];
        w = w.map((x, i) => x - d * deflate[i]);
      }
      const len = Math.hypot(...w) || 1;
      v = w.map((x) => x / len);
    }
    return v;
  };
  const u = axis(null);
  const v = axis(u);
  return { mean, u, v };
}

export class FaceView {
  constructor(container) {
    this.container = container;
    // No multisampling: a live view redraws up to the display's rate, on software GL too.
    this.renderer = new THREE.WebGLRenderer({ antialias: false, powerPreference: "high-performance" });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0x1e2226);
    this.camera = new THREE.PerspectiveCamera(35, 1, 1, 5000);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x404050, 1.6));
    const key = new THREE.DirectionalLight(0xffffff, 1.4);
    key.position.set(200, 300, 600);
    this.scene.add(key);
    this.points = null;
    this.surface = null;
    this.markers = 0;
    this.onDraw = null; // called after each drawn picture with the frame's tag
    this.pendingTag = null;
    this.dirty = true;
    new ResizeObserver(() => this.resize()).observe(container);
    this.resize();
    const loop = () => {
      this.draw();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  resize() {
    const w = this.container.clientWidth || 400;
    const h = this.container.clientHeight || 300;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.dirty = true;
  }

  // The marker layout and a rest frame (markers × 3, mm; null or NaN for missing samples).
  setLayout(names, rest) {
    for (const o of [this.points, this.surface]) if (o) this.scene.remove(o);
    this.markers = names.length;
    this.names = names;
    const seen = [];
    const index = [];
    for (let k = 0; k < this.markers; ++k) {
      const p = [rest[3 * k], rest[3 * k + 1], rest[3 * k + 2]];
      if (p.every((x) => x !== null && Number.isFinite(x))) {
        seen.push(p);
        index.push(k);
      }
    }
    const positions = new Float32Array(this.markers * 3);
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
    this.points = new THREE.Points(geometry, new THREE.PointsMaterial({ color: 0xffd54a, size: 4, sizeAttenuation: false }));
    this.points.frustumCulled = false;
    this.scene.add(this.points);
    if (seen.length >= 3) {
      const { mean, u, v } = frontalProjection(seen);
      const flat = seen.map((p) => {
        const d = [p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]];
        return [d[0] * u[0] + d[1] * u[1] + d[2] * u[2], d[0] * v[0] + d[1] * v[1] + d[2] * v[2]];
      });
      const del = Delaunator.from(flat);
      const edges = [];
      const len = (a, b) => Math.hypot(flat[a][0] - flat[b][0], flat[a][1] - flat[b][1]);
      for (let t = 0; t < del.triangles.length; t += 3) {
        const [a, b, c] = [del.triangles[t], del.triangles[t + 1], del.triangles[t + 2]];
        edges.push(Math.max(len(a, b), len(b, c), len(c, a)));
      }
      const sorted = [...edges].sort((x, y) => x - y);
      const limit = 2.2 * sorted[Math.floor(sorted.length / 2)];
      const triangles = [];
      for (let t = 0; t < del.triangles.length; t += 3) {
        if (edges[t / 3] > limit) continue;
        triangles.push(index[del.triangles[t]], index[del.triangles[t + 1]], index[del.triangles[t + 2]]);
      }
      const sg = new THREE.BufferGeometry();
      sg.setAttribute("position", geometry.getAttribute("position"));
      sg.setIndex(triangles);
      this.surface = new THREE.Mesh(
        sg,
        new THREE.MeshStandardMaterial({ color: 0xc99a82, roughness: 0.8, side: THREE.DoubleSide, flatShading: true }),
      );
      this.surface.frustumCulled = false;
      this.triangles = triangles.length / 3;
      this.scene.add(this.surface);
      // The camera looks at the face from its front (the side the nose tip is on), the forehead
      // up, at a distance that shows all of it; without those markers, along the least spread.
      let normal = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
      const at = (name) => {
        const k = names.indexOf(name);
        return k >= 0 && index.includes(k) ? [rest[3 * k] - mean[0], rest[3 * k + 1] - mean[1], rest[3 * k + 2] - mean[2]] : null;
      };
      const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
      const nose = at("NOSE_TIP");
      if (nose && dot(nose, normal) < 0) normal = normal.map((x) => -x);
      let up = v;
      const brow = at("FH_C");
      if (brow) {
        const inPlane = [0, 1, 2].map((i) => brow[i] - dot(brow, normal) * normal[i]);
        const l = Math.hypot(...inPlane);
        if (l > 0) up = inPlane.map((x) => x / l);
      }
      const radius = Math.max(...flat.map((p) => Math.hypot(p[0], p[1])));
      const distance = (radius / Math.tan((this.camera.fov * Math.PI) / 360)) * 1.3;
      this.camera.position.set(mean[0] + normal[0] * distance, mean[1] + normal[1] * distance, mean[2] + normal[2] * distance);
      this.camera.up.set(up[0], up[1], up[2]);
      this.controls.target.set(mean[0], mean[1], mean[2]);
      this.controls.update();
    }
    this.setFrame(rest);
  }

  // One frame (markers × 3 values); a missing sample keeps the marker where it last was.
  setFrame(xyz, tag = null) {
    if (!this.points) return;
    const positions = this.points.geometry.getAttribute("position");
    const a = positions.array;
    for (let i = 0; i < this.markers * 3; ++i) {
      const x = xyz[i];
      if (x !== null && Number.isFinite(x)) a[i] = x;
    }
    positions.needsUpdate = true; // flat shading needs no vertex normals
    this.pendingTag = tag;
    this.dirty = true;
  }

  draw() {
    if (this.controls.update()) this.dirty = true;
    if (!this.dirty) return;
    this.renderer.render(this.scene, this.camera);
    this.dirty = false;
    if (this.onDraw && this.pendingTag !== null) this.onDraw(this.pendingTag);
    this.pendingTag = null;
  }
}
