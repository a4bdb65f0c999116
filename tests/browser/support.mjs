// What the browser tests share: Chromium through playwright-core (from preview/web's npm
// packages), `efase serve` started on a free port, and checks that end the test with a message.

import { execFileSync, spawn } from "node:child_process";
import fs from "node:fs";
import path from "node:path";

const playwright = await import(
  new URL("../../preview/web/node_modules/playwright-core/index.mjs", import.meta.url)
);

export { fail, check } from "./support-checks.mjs";

// page.waitForFunction that says what it waited for when it times out.
export async function until(page, what, fn, arg, timeout = 15000) {
  try {
    await page.waitForFunction(fn, arg, { timeout });
  } catch (e) {
    throw new Error(`waiting for ${what}: ${e.message.split("\n")[0]}`);
  }
}

export async function launch() {
  return playwright.chromium.launch({
    executablePath: process.env.EFASE_CHROMIUM || "/usr/bin/chromium",
    args: [
      "--no-sandbox",
      "--use-angle=swiftshader",
      "--enable-unsafe-swiftshader",
      "--autoplay-policy=no-user-gesture-required",
    ],
  });
}

// Starts `efase serve ARGS --port 0` and resolves with {url, stop} once it prints its URL.
export function serve(efase, args) {
  return new Promise((resolve, reject) => {
    const child = spawn(efase, ["serve", ...args, "--port", "0"], {
      stdio: ["ignore", "pipe", "pipe"],
    });
    let out = "";
    let err = "";
    const timer = setTimeout(() => reject(new Error(`efase serve did not start: ${err}`)), 30000);
    child.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/at (http:\/\/\S+)/);
      if (m) {
        clearTimeout(timer);
        resolve({ url: m[1], stop: () => child.kill("SIGTERM"), child });
      }
    });
    child.stderr.on("data", (d) => (err += d));
    child.on("exit", (code) => reject(new Error(`efase serve exited (${code}): ${err}`)));
  });
}

// An emptied `out` folder with a fresh database in it (`name`.sqlite): a simulated session of
// `sentences` sentences (seed `seed`) ingested and rebuilt. Its takes come with the stage's
// alignments unless `stageAlignment` is false (then ingest aligns their speech itself).
// Returns the database's path.
export function freshDatabase(
  efase,
  out,
  name,
  sentences,
  seed,
  { stageAlignment = true, extra = [] } = {},
) {
  fs.rmSync(out, { recursive: true, force: true });
  fs.mkdirSync(out, { recursive: true });
  const db = path.join(out, `${name}.sqlite`);
  const run = (...args) => execFileSync(efase, args, { stdio: "ignore" });
  run(
    "sim",
    "session",
    "--out",
    path.join(out, "session"),
    "--sentences",
    String(sentences),
    "--seed",
    String(seed),
    ...(stageAlignment ? ["--stage-alignment"] : []),
    ...extra,
  );
  run("ingest", "--db", db, path.join(out, "session", "session.json"));
  run("db", "rebuild", "--db", db);
  return db;
}
