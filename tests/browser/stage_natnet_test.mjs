// Browser test of the stage page on OptiTrack NatNet: `efase serve --device replay:CAPTURE`
// plays Motive 2.1's recorded session (shared/data/natnet) through the NatNet receiver; the page
// shows the stream's protocol and version, the sending application, its models and its markers.
//   node tests/browser/stage_natnet_test.mjs EFASE_BINARY OUT_DIR CAPTURE.pcapng TAKE.trc

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { launch, serve, fail, check } from "./support.mjs";

const [efase, out, capture, trc] = process.argv.slice(2);
fs.rmSync(out, { recursive: true, force: true });
fs.mkdirSync(out, { recursive: true });
const db = path.join(out, "natnet.sqlite");
execFileSync(efase, ["ingest", "--db", db, trc], { stdio: "ignore" });

const server = await serve(efase, ["--db", db, "--device", `replay:${capture}`]);
const browser = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(server.url);
  // The capture's frames start 2.5 s in, as they did on the stage.
  await page.waitForFunction(
    () => document.getElementById("device-markers").textContent === "5",
    null,
    { timeout: 20000 },
  );
  check(
    (await page.textContent("#device-state")) === "streaming",
    `the replayed stream is streaming (${await page.textContent("#device-state")})`,
  );
  const protocol = await page.textContent("#device-protocol");
  check(
    protocol === "NatNet 3.0.0.0 from Motive 2.1.0.0",
    `the protocol, its version and the server are shown (${protocol})`,
  );
  const models = await page.textContent("#device-models");
  check(models === "RaceQuad (rigid body 2, 5 markers)", `Motive's models are shown (${models})`);
  const kind = await page.textContent("#device-kind");
  check(kind.startsWith("replay:"), `the source is named (${kind})`);
  await page.screenshot({ path: path.join(out, "stage_natnet.png") });
  check(errors.length === 0, `no page errors (${errors.join("; ")})`);
} catch (e) {
  fail(e.stack || String(e));
} finally {
  await browser.close();
  server.stop();
}
