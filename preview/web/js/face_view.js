// The shared 3D face view: the markers as points over a shaded surface triangulated from the
// marker layout (a Delaunay triangulation of the rest pose seen from the front, long edges
// removed), or a face model of the database deformed by the markers (its mesh from the
// server's glTF, its deformation weights solved by the server: each vertex moves by its
// weighted sum of the markers' displacements from the neutral face, turned into the mesh's
// frame), orbit controls, a model chooser, and a hook called after every drawn picture.

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import Delaunator from "delaunator";

const kModelKey = "efase.faceModel"; // the chosen model, remembered across pages
const kMarkersKey = "efase.faceMarkers";

// A face model ready to deform: its mesh (in the head frame through `group`'s matrix), the
// weights and the neutral face.
async function loadModel(name) {
  const rig = await fetch(`/api/face/models/${encodeURIComponent(name)}/rig`).then((r) => {
    if (!r.ok) throw new Error(`face model ${name}: ${r.status}`);
    return r.json();
  });
  const [gltf, weights] = await Promise.all([
    new GLTFLoader().loadAsync(rig.mesh_url),
    fetch(rig.weights_url).then(async (r) => {
      if (!r.ok) throw new Error(`face model ${name}: its weights: ${r.status}`);
      return new Float32Array(await r.arrayBuffer());
    }),
  ]);
  let source = null;
  gltf.scene.traverse((o) => {
    if (!source && o.isMesh) source = o;
  });
  if (!source) throw new Error(`face model ${name}: its glTF has no mesh`);
  const rest = source.geometry.getAttribute("position");
  const vertices = rest.count;
  if (vertices !== rig.vertices || weights.length !== vertices * rig.markers.length) {
    throw new Error(`face model ${name}: mesh and weights do not agree`);
  }
  const neutralMesh = new Float32Array(vertices * 3);
  for (let i = 0; i < vertices * 3; ++i) neutralMesh[i] = rest.array[i] * 1000; // metres to mm
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute("position", new THREE.BufferAttribute(neutralMesh.slice(), 3));
  geometry.setIndex(source.geometry.getIndex());
  geometry.computeVertexNormals();
  const mesh = new THREE.Mesh(
    geometry,
    new THREE.MeshStandardMaterial({ color: 0xd8ab93, roughness: 0.7, side: THREE.DoubleSide }),
  );
  mesh.frustumCulled = false;
  // Head frame -> mesh is p' = s R p + t; the mesh goes into the head frame by its inverse.
  const { scale, rotation: r, translation: t } = rig.transform;
  const to = new THREE.Matrix4().set(
    scale * r[0],
    scale * r[1],
    scale * r[2],
    t[0],
    scale * r[3],
    scale * r[4],
    scale * r[5],
    t[1],
    scale * r[6],
    scale * r[7],
    scale * r[8],
    t[2],
    0,
    0,
    0,
    1,
  );
  const group = new THREE.Group();
  group.matrixAutoUpdate = false;
  group.matrix.copy(to).invert();
  group.add(mesh);
  return {
    name,
    rig,
    weights,
    vertices,
    neutralMesh,
    mesh,
    group,
    geometry,
    points: rig.markers.length,
    index: null,
    displacement: new Float32Array(rig.markers.length * 3),
  };
}

// The mesh for a frame of the page's layout (index: the model's markers in it).
function deformModel(model, xyz) {
  const { rig, weights, vertices, points, displacement: d } = model;
  const { scale, rotation: r } = rig.transform;
  for (let p = 0; p < points; ++p) {
    const k = model.index[p];
    const x = k >= 0 ? [xyz[3 * k], xyz[3 * k + 1], xyz[3 * k + 2]] : null;
    if (!x || !x.every((v) => v !== null && Number.isFinite(v))) {
      d[3 * p] = d[3 * p + 1] = d[3 * p + 2] = 0;
      continue;
    }
    const e = [
      x[0] - rig.neutral[3 * p],
      x[1] - rig.neutral[3 * p + 1],
      x[2] - rig.neutral[3 * p + 2],
    ];
    for (let c = 0; c < 3; ++c)
      d[3 * p + c] = scale * (r[3 * c] * e[0] + r[3 * c + 1] * e[1] + r[3 * c + 2] * e[2]);
  }
  const position = model.geometry.getAttribute("position");
  const out = position.array;
  const base = model.neutralMesh;
  for (let v = 0; v < vertices; ++v) {
    let x = 0,
      y = 0,
      z = 0;
    const row = v * points;
    for (let p = 0; p < points; ++p) {
      const w = weights[row + p];
      if (w === 0) continue;
      x += w * d[3 * p];
      y += w * d[3 * p + 1];
      z += w * d[3 * p + 2];
    }
    out[3 * v] = base[3 * v] + x;
    out[3 * v + 1] = base[3 * v + 1] + y;
    out[3 * v + 2] = base[3 * v + 2] + z;
  }
  position.needsUpdate = true;
  model.geometry.computeVertexNormals();
}

// The rest pose's principal axes: the face's front is along the axis of least spread.
function frontalProjection(points) {
  const n = points.length;
  const mean = [0, 0, 0];
  for (const p of points) for (let k = 0; k < 3; ++k) mean[k] += p[k] / n;
  const c = [
    [0, 0, 0],
    [0, 0, 0],
    [0, 0, 0],
  ];
  for (const p of points) {
    for (let i = 0; i < 3; ++i)
      for (let j = 0; j < 3; ++j) c[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]);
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
    this.renderer = new THREE.WebGLRenderer({
      antialias: false,
      powerPreference: "high-performance",
    });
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
    this.onModel = null; // called with the model's name ("" for none) when the choice is made
    this.pendingTag = null;
    this.dirty = true;
    this.model = null; // the face model shown, when one is chosen and the frames allow it
    this.headFrame = false;
    this.lastFrame = null;
    this.meshShown = false;
    this.addChooser();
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

  // The model chooser over the view: the marker surface or one of the database's face models,
  // and whether the markers show on the mesh.
  addChooser() {
    const box = document.createElement("div");
    box.className = "face-model";
    const select = document.createElement("select");
    select.title = "what the face view shows";
    select.setAttribute("aria-label", "face model");
    const markers = document.createElement("label");
    const check = document.createElement("input");
    check.type = "checkbox";
    check.checked = localStorage.getItem(kMarkersKey) !== "0";
    markers.append(check, " markers");
    const note = document.createElement("span");
    note.className = "face-model-note";
    box.append(select, markers, note);
    box.hidden = true;
    this.container.appendChild(box);
    this.chooser = { box, select, check, note };
    // Models added since the page loaded show up when the chooser is opened.
    select.addEventListener("focus", () => this.refreshModels(false));
    select.addEventListener("change", () => {
      localStorage.setItem(kModelKey, select.value);
      this.useModel(select.value);
    });
    check.addEventListener("change", () => {
      localStorage.setItem(kMarkersKey, check.checked ? "1" : "0");
      this.showParts();
    });
    this.modelsReady = this.refreshModels();
  }

  // The database's face models into the chooser; the one chosen last (or the first) shown
  // (`show` false: the list only).
  async refreshModels(show = true) {
    const { select } = this.chooser;
    let models = [];
    try {
      const r = await fetch("/api/face/models");
      if (r.ok) models = await r.json();
    } catch {
      models = [];
    }
    const current = select.value;
    select.replaceChildren(new Option("marker surface", ""));
    for (const m of models) select.append(new Option(`face: ${m.name}`, m.name));
    this.chooser.box.hidden = models.length === 0;
    if (!show) {
      select.value = models.some((m) => m.name === current) ? current : "";
      return;
    }
    const wanted = localStorage.getItem(kModelKey);
    const initial = wanted !== null ? wanted : models.length ? models[0].name : "";
    select.value = models.some((m) => m.name === initial) ? initial : "";
    await this.useModel(select.value);
  }

  // Shows face model `name` ("" for the marker surface).
  async useModel(name) {
    const token = (this.loadToken = (this.loadToken || 0) + 1);
    if (this.model && this.model.name !== name) {
      this.scene.remove(this.model.group);
      this.model = null;
    }
    if (name && !this.model) {
      try {
        const model = await loadModel(name);
        if (token !== this.loadToken) return; // another choice was made meanwhile
        if (this.model) this.scene.remove(this.model.group);
        this.model = model;
        this.scene.add(model.group);
        this.chooser.note.textContent = "";
      } catch (e) {
        this.chooser.note.textContent = e.message;
      }
    }
    this.bindModel();
    this.showParts();
    if (this.lastFrame) this.setFrame(this.lastFrame, this.pendingTag);
    if (this.onModel) this.onModel(this.model ? this.model.name : "");
  }

  // The model's markers in the page's layout.
  bindModel() {
    if (!this.model || !this.names) return;
    this.model.index = this.model.rig.markers.map((n) => this.names.indexOf(n));
  }

  // What is drawn: the mesh when a model is chosen and the frames are in the head frame (a live
  // stream or a raw take carries head motion a mesh cannot show), else the marker surface.
  showParts() {
    const onMesh =
      !!this.model && this.headFrame && !!this.model.index && this.model.index.some((k) => k >= 0);
    if (this.model) this.model.group.visible = onMesh;
    if (this.surface) this.surface.visible = !onMesh;
    if (this.points) this.points.visible = !onMesh || this.chooser.check.checked;
    this.chooser.check.parentElement.hidden = !onMesh;
    const why = "the mesh needs clean (head-motion-free) frames";
    if (this.model && this.names && !this.headFrame) this.chooser.note.textContent = why;
    else if (this.chooser.note.textContent === why) this.chooser.note.textContent = "";
    this.meshShown = onMesh;
    this.dirty = true;
  }

  // The marker layout and a rest frame (markers × 3, mm; null or NaN for missing samples).
  // options.headFrame: the frames are head-motion-free (clean takes, maps, synthesis), so a
  // face model can show them.
  setLayout(names, rest, options = {}) {
    this.headFrame = options.headFrame !== false;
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
    this.points = new THREE.Points(
      geometry,
      new THREE.PointsMaterial({ color: 0xffd54a, size: 4, sizeAttenuation: false }),
    );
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
        triangles.push(
          index[del.triangles[t]],
          index[del.triangles[t + 1]],
          index[del.triangles[t + 2]],
        );
      }
      const sg = new THREE.BufferGeometry();
      sg.setAttribute("position", geometry.getAttribute("position"));
      sg.setIndex(triangles);
      this.surface = new THREE.Mesh(
        sg,
        new THREE.MeshStandardMaterial({
          color: 0xc99a82,
          roughness: 0.8,
          side: THREE.DoubleSide,
          flatShading: true,
        }),
      );
      this.surface.frustumCulled = false;
      this.triangles = triangles.length / 3;
      this.scene.add(this.surface);
      // The camera looks at the face from its front (the side the nose tip is on), the forehead
      // up, at a distance that shows all of it; without those markers, along the least spread.
      let normal = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
      ];
      const at = (name) => {
        const k = names.indexOf(name);
        return k >= 0 && index.includes(k)
          ? [rest[3 * k] - mean[0], rest[3 * k + 1] - mean[1], rest[3 * k + 2] - mean[2]]
          : null;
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
      this.camera.position.set(
        mean[0] + normal[0] * distance,
        mean[1] + normal[1] * distance,
        mean[2] + normal[2] * distance,
      );
      this.camera.up.set(up[0], up[1], up[2]);
      this.controls.target.set(mean[0], mean[1], mean[2]);
      this.controls.update();
    }
    this.bindModel();
    this.showParts();
    this.setFrame(rest);
  }

  // One frame (markers × 3 values); a missing sample keeps the marker where it last was.
  setFrame(xyz, tag = null) {
    if (!this.points) return;
    this.lastFrame = xyz;
    if (this.meshShown) deformModel(this.model, xyz);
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
