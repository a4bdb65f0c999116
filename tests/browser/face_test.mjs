// Browser test of face models in the preview (playwright-core driving Debian's Chromium,
// headless): a fresh database from a simulated session with the simulator's face added as a
// model (`efase face add`, fitted to the database's neutral face), `efase serve` on it. The
// Isomap page's face view shows the model, deforms it by a clean take's frames the same way the
// server does (every vertex of frame k equals frame k of the take's glTF export, which three.js's
// GLTFLoader reads: a morph target a frame and a weights animation as long as the take); the
// chooser switches to the marker surface and back; the Live Link Face export has its columns.
// Saves screenshots.
//   node tests/browser/face_test.mjs EFASE_BINARY OUT_DIR

import { execFileSync } from "node:child_process";
import path from "node:path";
import { launch, serve, check, freshDatabase, until } from "./support.mjs";

const [efase, out] = process.argv.slice(2);
const db = freshDatabase(efase, out, "face", 2, 5);
const face = path.join(out, "session", "face");
const added = JSON.parse(
  execFileSync(
    efase,
    [
      "face",
      "add",
      "--db",
      db,
      "--name",
      "sim",
      "--mesh",
      path.join(face, "face.glb"),
      "--guide",
      path.join(face, "face.correspondence.json"),
      "--json",
    ],
    { encoding: "utf8" },
  ),
);
check(
  added.fitted && added.fit.rms_mm < 0.5 && added.blendshapes === 23,
  `the simulator's face fits the database (${JSON.stringify(added)})`,
);

const server = await serve(efase, ["--db", db, "--device", "none"]);

const browser = await launch();
try {
  const page = await (
    await browser.newContext({ viewport: { width: 1400, height: 950 } })
  ).newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(new URL("/isomap.html", server.url).href);
  await until(
    page,
    "the page and its face view",
    () => window.efase && window.efase.state.ready && window.efase.face,
    null,
    30000,
  );
  await until(
    page,
    "the face model loaded",
    () => window.efase.face.model && window.efase.face.model.name === "sim",
  );
  // The page's face shows its first picked frame: pick the middle of the map.
  const map = await page.evaluate(() => {
    const v = window.efase.mapView;
    const b = v.canvas.getBoundingClientRect();
    return { x: b.left + b.width / 2, y: b.top + b.height / 2 };
  });
  await page.mouse.move(map.x, map.y);
  await page.mouse.move(map.x + 3, map.y + 2);
  await until(page, "the face model on screen", () => window.efase.face.meshShown);
  const chooser = await page.evaluate(() => {
    const s = window.efase.face.chooser.select;
    return {
      options: Array.from(s.options).map((o) => o.value),
      value: s.value,
      hidden: window.efase.face.chooser.box.hidden,
    };
  });
  check(
    !chooser.hidden && chooser.value === "sim" && chooser.options.join() === ",sim",
    `the chooser offers the marker surface and the model (${JSON.stringify(chooser)})`,
  );

  // A clean take's frames through the page's face view against the take's glTF export.
  const takes = await (await fetch(new URL("/api/takes", server.url))).json();
  const take = (takes.takes || takes).find((t) => t.state === "clean").id;
  const compared = await page.evaluate(async (id) => {
    const { GLTFLoader } = await import("three/examples/jsm/loaders/GLTFLoader.js");
    const r = await fetch(`/api/takes/${id}/frames?stage=clean`);
    const markers = Number(r.headers.get("X-Efase-Markers"));
    const frames = Number(r.headers.get("X-Efase-Frames"));
    const rate = Number(r.headers.get("X-Efase-Rate"));
    const xyz = new Float32Array(await r.arrayBuffer());
    const glbAnswer = await fetch(`/api/takes/${id}/face?model=sim&format=glb`);
    const disposition = glbAnswer.headers.get("Content-Disposition");
    const gltf = await new GLTFLoader().parseAsync(await glbAnswer.arrayBuffer(), "");
    let mesh = null;
    gltf.scene.traverse((o) => {
      if (!mesh && o.isMesh) mesh = o;
    });
    const base = mesh.geometry.getAttribute("position").array;
    const morphs = mesh.geometry.morphAttributes.position;
    const view = window.efase.face;
    let worst = 0;
    let moved = 0;
    for (const k of [0, Math.floor(frames / 3), Math.floor(frames / 2), frames - 1]) {
      view.setFrame(xyz.subarray(k * markers * 3, (k + 1) * markers * 3));
      const shown = view.model.geometry.getAttribute("position").array;
      const delta = morphs[k].array;
      for (let i = 0; i < shown.length; ++i) {
        const exported = (base[i] + delta[i]) * 1000; // metres to mm
        worst = Math.max(worst, Math.abs(shown[i] - exported));
        moved = Math.max(moved, Math.abs(shown[i] - view.model.neutralMesh[i]));
      }
    }
    // The page's per-frame cost (for the record, not a bound): deforming and drawing.
    const t0 = performance.now();
    for (let k = 0; k < 60; ++k)
      view.setFrame(xyz.subarray((k % frames) * markers * 3, ((k % frames) + 1) * markers * 3));
    const deformMs = (performance.now() - t0) / 60;
    const clip = gltf.animations[0];
    return {
      deformMs,
      frames,
      rate,
      morphs: morphs.length,
      duration: clip ? clip.duration : -1,
      tracks: clip ? clip.tracks.length : 0,
      worst,
      moved,
      disposition,
    };
  }, take);
  check(
    compared.morphs === compared.frames,
    `the glTF has a morph target a frame (${compared.morphs} for ${compared.frames})`,
  );
  check(
    Math.abs(compared.duration - (compared.frames - 1) / compared.rate) < 1e-3 &&
      compared.tracks === 1,
    `its animation lasts the take (${compared.duration} s)`,
  );
  check(
    compared.moved > 2,
    `the mesh moves with the take (${compared.moved.toFixed(2)} mm at most)`,
  );
  check(
    compared.worst < 0.01,
    `the page deforms the mesh as the export does (${compared.worst.toFixed(4)} mm apart at most)`,
  );
  check(/\.glb"$/.test(compared.disposition || ""), "the export is an attachment");
  console.log(
    `the page deforms the ${added.vertices}-vertex mesh in ${compared.deformMs.toFixed(2)} ms a frame`,
  );
  await page.locator("#face").screenshot({ path: path.join(out, "face_mesh.png") });

  // The chooser: the marker surface, then the model again.
  await page.selectOption(".face-model select", "");
  await until(
    page,
    "the marker surface",
    () => !window.efase.face.meshShown && window.efase.face.surface.visible,
  );
  await page.selectOption(".face-model select", "sim");
  await until(
    page,
    "the mesh again",
    () => window.efase.face.meshShown && !window.efase.face.surface.visible,
  );
  await page.uncheck(".face-model input[type=checkbox]");
  check(
    await page.evaluate(() => !window.efase.face.points.visible),
    "the markers can be hidden over the mesh",
  );

  // Live Link Face.
  const csv = await (
    await fetch(new URL(`/api/takes/${take}/face?model=sim&format=livelink`, server.url))
  ).text();
  const [header, ...rows] = csv.trim().split("\n");
  const columns = header.split(",");
  check(
    columns[0] === "Timecode" &&
      columns[1] === "BlendShapeCount" &&
      columns[2] === "EyeBlinkLeft" &&
      columns.includes("JawOpen") &&
      columns.includes("HeadYaw"),
    "the CSV has Live Link Face's columns",
  );
  check(
    rows.length === compared.frames && rows.every((r) => r.split(",").length === columns.length),
    "a full row a frame",
  );
  // A synthesis result on the model: synthesized from the take's alignment, read by GLTFLoader.
  const synth = await page.evaluate(async (id) => {
    const { GLTFLoader } = await import("three/examples/jsm/loaders/GLTFLoader.js");
    const r = await (
      await fetch("/api/synth", {
        method: "POST",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ take: id }),
      })
    ).json();
    const frames = await fetch(r.frames_url);
    const count = Number(frames.headers.get("X-Efase-Frames"));
    const glb = await fetch(`/api/synth/${r.id}/face?model=sim&format=glb&rate=30`);
    const gltf = await new GLTFLoader().parseAsync(await glb.arrayBuffer(), "");
    let mesh = null;
    gltf.scene.traverse((o) => {
      if (!mesh && o.isMesh) mesh = o;
    });
    const missing = await fetch(`/api/synth/${r.id}/face?model=nobody&format=glb`);
    return {
      count,
      rate: r.rate || 120,
      morphs: mesh.geometry.morphAttributes.position.length,
      missing: missing.status,
    };
  }, take);
  check(
    synth.morphs === Math.floor((synth.count * 30) / 120 + 1e-9),
    `the synthesized line exports at 30 Hz (${synth.morphs} targets for ${synth.count} frames)`,
  );
  check(synth.missing === 404, "an unknown model is 404");
  await page.screenshot({ path: path.join(out, "face_page.png") });
  check(errors.length === 0, `no page errors (${errors.join("; ")})`);
} finally {
  await browser.close();
  server.stop();
}
if (!process.exitCode) console.log(`face browser: ok (screenshots in ${out})`);
