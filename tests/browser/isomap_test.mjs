// Browser test of the phoneme-Isomap browser (playwright-core driving Debian's Chromium,
// headless): a fresh database from a simulated session, `efase serve` on it. Hovering over two
// points of a map shows two different faces, each the frame the server picks there; a node is
// selected and its clip plays; a node deleted from the page is gone from the map after the
// rebuild and from synthesis (not among the recommendations, refused as a constraint), and
// Undo brings it back; a trajectory drawn in draw mode becomes a node on the map. Saves a
// screenshot.
//   node tests/browser/isomap_test.mjs EFASE_BINARY OUT_DIR

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { launch, serve, check, freshDatabase, until } from "./support.mjs";

const [efase, out] = process.argv.slice(2);
const db = freshDatabase(efase, out, "isomap", 3, 7);

const server = await serve(efase, ["--db", db, "--device", "none"]);
const api = async (p, body) => {
  const r = await fetch(
    new URL(p, server.url),
    body === undefined
      ? {}
      : {
          method: "POST",
          headers: { "Content-Type": "application/json" },
          body: JSON.stringify(body),
        },
  );
  return { status: r.status, json: await r.json() };
};

// Page coordinates of map point (x, y).
const onCanvas = (page, x, y) =>
  page.evaluate(
    ([x, y]) => {
      const v = window.efase.mapView;
      const [px, py] = v.toPixel(x, y);
      const b = v.canvas.getBoundingClientRect();
      return { x: b.left + px, y: b.top + py };
    },
    [x, y],
  );
const facePositions = (page) =>
  page.evaluate(() => Array.from(window.efase.face.points.geometry.getAttribute("position").array));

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
  const map = await page.evaluate(() => window.efase.state.map);
  const phone = map.phone;
  check(map.points > 50, `the biggest map is shown (/${phone}/, ${map.points} frames)`);

  // 1. Two points of two different nodes: two faces, each the one the server picks there.
  const a = 0;
  const b = map.x.findIndex(
    (x, i) =>
      map.node[i] !== map.node[a] &&
      Math.hypot(x - map.x[a], map.y[i] - map.y[a]) > (map.view.x1 - map.view.x0) * 0.3,
  );
  check(b > 0, "a second point far from the first");
  const faces = [];
  for (const i of [a, b]) {
    const picks = await page.evaluate(() => window.efase.state.picks);
    const at = await onCanvas(page, map.x[i], map.y[i]);
    await page.mouse.move(at.x, at.y);
    await until(
      page,
      "the face of the hovered point",
      (n) => window.efase.state.picks > n && !window.efase.state.picking,
      picks,
      10000,
    );
    const shown = await facePositions(page);
    const last = await page.evaluate(() => ({
      x: window.efase.state.lastPick.x,
      y: window.efase.state.lastPick.y,
      xyz: Array.from(window.efase.state.lastPick.xyz),
    }));
    const served = new Float32Array(
      await (
        await fetch(new URL(`/api/db/maps/${phone}/pick?x=${last.x}&y=${last.y}`, server.url))
      ).arrayBuffer(),
    );
    check(served.length === shown.length, "the face has the picked frame's markers");
    const off = Math.max(...shown.map((v, k) => Math.abs(v - served[k])));
    check(
      off < 1e-3,
      `the face shows the frame the server picks at (${last.x.toFixed(2)}, ${last.y.toFixed(2)}) (off by ${off} mm)`,
    );
    faces.push(shown);
  }
  const moved = Math.max(...faces[0].map((v, k) => Math.abs(v - faces[1][k])));
  check(moved > 0.5, `the face changes from one point to the other (${moved.toFixed(2)} mm)`);

  // 2. Select a node and play its clip.
  const target = map.nodes[map.node[b]];
  let at = await onCanvas(page, map.x[b], map.y[b]);
  await page.mouse.click(at.x, at.y);
  await until(
    page,
    "the clicked node to be selected",
    (id) => window.efase.state.selected && window.efase.state.selected.id === id,
    target.id,
    5000,
  );
  await page.click("#node-play");
  await until(
    page,
    "the node's clip",
    (id) => window.efase.state.clip && window.efase.state.clip.node === id,
    target.id,
    10000,
  );
  check(
    (await page.evaluate(() => window.efase.state.clip.frames)) === target.frames,
    "the clip has the node's frames",
  );

  // 3. Delete it: gone from the map after the rebuild, and from synthesis; then undo.
  await page.fill("#author", "ana");
  const loads = await page.evaluate(() => window.efase.state.mapsLoaded);
  await page.click("#node-delete");
  await until(
    page,
    "the map without the deleted node after the rebuild",
    ([id, n]) =>
      window.efase.state.mapsLoaded > n &&
      window.efase.state.map.nodes.every((x) => x.id !== id) &&
      /up to date/.test(document.querySelector("#db-state").textContent),
    [target.id, loads],
    60000,
  );
  const after = await page.evaluate(() => window.efase.state.map);
  check(
    after.points === map.points - target.point_count,
    `the map lost the node's ${target.point_count} frames (${map.points} → ${after.points})`,
  );
  const synth = await api("/api/synth", { take: target.take });
  check(synth.status === 200, "the node's take still synthesizes");
  const utterance = synth.json.path.find((p) => p.phone === phone);
  const recs = await api(`/api/synth/${synth.json.id}/recommend`, { index: utterance.index });
  check(
    recs.status === 200 &&
      recs.json.nodes.length > 0 &&
      recs.json.nodes.every((n) => n.node !== target.id),
    "the deleted node is not a candidate of synthesis (the others are)",
  );
  const refused = await api("/api/synth", {
    from: synth.json.id,
    constraints: `${utterance.index} ${target.id}`,
  });
  check(
    refused.status === 400 && /deleted/.test(refused.json.error),
    `a constraint on the deleted node is refused (${refused.json.error})`,
  );
  await page.click("#undo");
  await until(
    page,
    "the restored node back on the map",
    (id) =>
      window.efase.state.map.nodes.some((x) => x.id === id) &&
      /up to date/.test(document.querySelector("#db-state").textContent),
    target.id,
    60000,
  );
  check((await api(`/api/db/nodes/${target.id}`)).json.deleted === false, "undo restored the node");

  // 4. Draw a node: a drag across the map in draw mode.
  await page.click("#mode-draw");
  await page.selectOption("#draw-emotion", "happy");
  const from = await onCanvas(page, map.x[a], map.y[a]);
  const to = await onCanvas(page, map.x[b], map.y[b]);
  await page.mouse.move(from.x, from.y);
  await page.mouse.down();
  for (let k = 1; k <= 15; ++k)
    await page.mouse.move(
      from.x + ((to.x - from.x) * k) / 15,
      from.y + ((to.y - from.y) * k) / 15 + 20 * Math.sin((Math.PI * k) / 15),
    );
  await page.mouse.up();
  await until(page, "the drawn node", () => window.efase.state.drawn, null, 10000);
  const drawn = await page.evaluate(() => window.efase.state.drawn);
  check(
    drawn.origin === "drawn" && drawn.emotion === "happy" && drawn.phoneme === phone,
    "the drawn node has the map's phone and the chosen emotion",
  );
  await until(
    page,
    "the drawn node on the map after the rebuild",
    (id) => window.efase.state.map.nodes.some((x) => x.id === id),
    drawn.id,
    60000,
  );
  await page.click("#mode-browse");
  // The drawn node selected (on the map as rebuilt: the points may have moved a little).
  const now = await page.evaluate(() => window.efase.state.map);
  const mine = now.nodes.find((n) => n.id === drawn.id);
  const middle = mine.first_point + Math.floor(mine.point_count / 2);
  at = await onCanvas(page, now.x[middle], now.y[middle]);
  await page.mouse.click(at.x, at.y);
  await until(page, "the drawn node to be selected", () => window.efase.state.selected, null, 5000);
  await page.waitForTimeout(500);
  await page.screenshot({ path: path.join(out, "isomap.png") });

  // The pauses' map: the pause nodes the library makes (negative ids), viewed, not drawn on.
  const before = await page.evaluate(() => window.efase.state.mapsLoaded);
  await page.selectOption("#phone", "pau");
  await page.waitForFunction(
    (n) => window.efase.state.mapsLoaded > n && window.efase.state.phone === "pau",
    before,
    { timeout: 30000 },
  );
  const pauses = await page.evaluate(() => window.efase.state.map);
  check(
    pauses.points > 50 && pauses.nodes.every((n) => n.id < 0 && n.phoneme === "pau"),
    `the pauses' map shows ${pauses.points} frames of ${pauses.nodes.length} pause nodes`,
  );
  check(await page.isDisabled("#mode-draw"), "no node is drawn on the pauses' map");
  check(errors.length === 0, `no page errors (${errors.join("; ")})`);
} catch (e) {
  if (!process.exitCode) console.error(`FAIL: ${e.stack || e}`);
  process.exitCode = 1;
} finally {
  await browser.close();
  server.stop();
}
if (!process.exitCode) console.log(`isomap browser: ok (screenshot in ${out})`);
