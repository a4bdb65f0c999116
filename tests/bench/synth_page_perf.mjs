// The synthesis page's latency, measured in the browser (headless Chromium, software GL): from
// a click on a recommended node on the utterance's map to the face showing the constrained
// result (the page's own measure: pointer event → the face view's first picture of the new
// result), for the paper's Table 2 phrases on a database (by default the paper-sized one that
// scripts/bench-rebuild builds). Prints per phrase the median, 95th percentile and maximum, and
// the parts: the synthesis request (with its frames), of it the time in the server (its
// Server-Timing) and the synthesis itself (its report), and the page applying them.
//   node tests/bench/synth_page_perf.mjs EFASE_BINARY [DB] [CLICKS]

import path from "node:path";
import { launch, serve } from "../browser/support.mjs";

const [efase, dbArg, clicksArg] = process.argv.slice(2);
const db = dbArg || path.join(path.dirname(efase), "..", "bench-rebuild", "stage.sqlite");
const clicks = Number(clicksArg || 20);
const PHRASES = [
  "I know you meant it",
  "And so you just abandoned them?",
  "Please go on, because Jeff's father has no idea",
  "It is a fact that long words are difficult to articulate unless you concentrate",
];

const quantile = (xs, q) => {
  const s = [...xs].sort((a, b) => a - b);
  return s[Math.min(s.length - 1, Math.floor(q * s.length))];
};
const median = (xs) => quantile(xs, 0.5);

const server = await serve(efase, ["--db", db, "--device", "none"]);
const browser = await launch();
try {
  const page = await (await browser.newContext({ viewport: { width: 1400, height: 1100 } })).newPage();
  page.on("pageerror", (e) => console.error(`page error: ${e.message}`));
  await page.goto(new URL("/synth.html", server.url).href);
  await page.waitForFunction(() => window.efase && window.efase.state.ready, null, { timeout: 60000 });
  console.log(`database ${db}; ${clicks} clicks per phrase`);
  console.log("phrase | phones | candidates | first ms | then median ms | p95 ms | max ms | request and frames | headers came | in the server | of it synthesis | applied");
  for (const phrase of PHRASES) {
    const synths = await page.evaluate(() => window.efase.state.synths);
    await page.fill("#text", phrase);
    await page.click("#speak");
    await page.waitForFunction((n) => window.efase.state.synths > n, synths, { timeout: 120000 });
    const r = await page.evaluate(() => window.efase.state.result);
    const spoken = r.path.filter((p) => p.node !== null && p.node_phone === p.phone);
    const utterance = spoken[Math.floor(spoken.length / 2)];
    const at = await page.evaluate((t) => window.efase.timeline.pointAt("phones", t), (utterance.start + utterance.end) / 2);
    await page.mouse.click(at.x, at.y);
    await page.waitForFunction((i) => window.efase.state.recs && window.efase.state.recs.index === i && window.efase.face && window.efase.face.points, utterance.index, { timeout: 60000 });
    const before = await page.evaluate(() => window.efase.state.perf.constrain.length);
    for (let k = 0; k < clicks; ++k) {
      // The k-th recommendation on the map that is not the one in use now.
      const target = await page.evaluate((k) => {
        const v = window.efase.mapView;
        const shown = v.recommendations.filter((q) => q.x !== null && !q.chosen);
        const q = shown[k % shown.length];
        const [px, py] = v.toPixel(q.x, q.y);
        const b = v.canvas.getBoundingClientRect();
        return { x: b.left + px, y: b.top + py, result: window.efase.state.result.id };
      }, k);
      await page.mouse.click(target.x, target.y);
      await page.waitForFunction((n) => window.efase.state.perf.constrain.length > n, before + k, { timeout: 30000 });
      // The recommendations of the new result are shown before the next click.
      await page.waitForFunction((id) => window.efase.state.result.id !== id && window.efase.state.recsFor === window.efase.state.result.id, target.result, { timeout: 30000 });
      // ... and drawn: an animator looks at them before the next click (no one clicks within a
      // quarter second).
      await page.waitForTimeout(250);
    }
    const perf = (await page.evaluate(() => window.efase.state.perf.constrain)).slice(before);
    // The first click on a phrase's map apart: its map was just loaded and drawn.
    const ms = perf.slice(1).map((p) => p.ms);
    const part = (name) => median(perf.map((p) => p[name])).toFixed(1);
    const candidates = (await page.evaluate(() => window.efase.state.result)).candidates;
    console.log(
      `${phrase} | ${r.path.length} | ${candidates} | ${perf[0].ms.toFixed(1)} | ${median(ms).toFixed(1)} | ${quantile(ms, 0.95).toFixed(1)} | ${Math.max(...ms).toFixed(1)} | ${part("post_ms")} | ${part("headers_ms")} | ${part("handler_ms")} | ${part("server_ms")} | ${part("applied_ms")}`,
    );
  }
} finally {
  await browser.close();
  server.stop();
}
