// Live latency of the stage page, measured in the browser (headless Chromium through
// playwright-core): `efase serve` with the simulated stage at 120 Hz, the stage page open for
// a fixed time (60 s by default); for every picture drawn, the time from the frame's arrival at
// the server (the wall clock the server stamps on it) to the end of the draw that showed it.
// Also: frames the page received against the device's rate, gaps in their indices (frames the
// server did not deliver), and what the device adapter lost.
//   node tests/bench/live_latency.mjs EFASE_BINARY [SECONDS]

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { launch, serve } from "../browser/support.mjs";

const [efase, secondsArg] = process.argv.slice(2);
const seconds = Number(secondsArg || 60);
const dir = fs.mkdtempSync(path.join(os.tmpdir(), "efase_latency_"));
const db = path.join(dir, "stage.sqlite");
execFileSync(efase, ["sim", "session", "--out", path.join(dir, "session"), "--sentences", "1"], { stdio: "ignore" });
execFileSync(efase, ["ingest", "--db", db, path.join(dir, "session", "session.json")], { stdio: "ignore" });
const server = await serve(efase, ["--db", db]);
const browser = await launch();
const quantile = (sorted, q) => sorted[Math.min(sorted.length - 1, Math.floor(q * sorted.length))];
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  await page.goto(server.url);
  await page.waitForFunction(() => window.efase && window.efase.live.drawn > 10, null, { timeout: 20000 });
  await page.evaluate(() => {
    const l = window.efase.live;
    l.latencies.length = 0;
    l.received = 0;
    l.gaps = 0;
    l.drawn = 0;
    l.first = l.last;
  });
  const before = await (await fetch(new URL("/api/status", server.url))).json();
  await page.waitForTimeout(seconds * 1000);
  const live = await page.evaluate(() => ({ ...window.efase.live, latencies: [...window.efase.live.latencies] }));
  const after = await (await fetch(new URL("/api/status", server.url))).json();
  const sorted = live.latencies.sort((a, b) => a - b);
  const indices = live.last - live.first;
  console.log(`live latency over ${seconds} s at ${after.device.nominal_rate_hz} Hz, ${sorted.length} pictures drawn (${(sorted.length / seconds).toFixed(1)}/s):`);
  console.log(`  arrival -> drawn: p50 ${quantile(sorted, 0.5).toFixed(1)} ms, p95 ${quantile(sorted, 0.95).toFixed(1)} ms, ` +
              `p99 ${quantile(sorted, 0.99).toFixed(1)} ms, max ${sorted[sorted.length - 1].toFixed(1)} ms (target p99 < 50 ms)`);
  console.log(`  frames received by the page ${live.received} of ${indices} sent (${(live.received / seconds).toFixed(1)} Hz), ` +
              `${live.gaps} gaps; server dropped ${after.events.dropped - before.events.dropped} events, ` +
              `device adapter lost ${after.device.frames_lost - before.device.frames_lost} frames`);
} finally {
  await browser.close();
  server.stop();
  fs.rmSync(dir, { recursive: true, force: true });
}
