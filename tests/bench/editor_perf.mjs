// Speed of the alignment editor, measured in the browser (headless Chromium through
// playwright-core): four simulated takes of about a minute (a paragraph of sentences each),
// `efase serve` on them; opening a take (from the request of its description to the first
// picture with waveform, spectrogram and tiers, and the answers' times): as the first page of a
// freshly started browser, as a new page of the running browser, and in the open editor a take
// the server has not analysed yet and one it has; then boundary drags at two zooms (a 2 s window, and the whole take
// with all its boundaries): for every frame drawn during a drag the time from the pointer move
// to the end of its drawing, the drawing's own time, and the intervals between the browser's
// animation frames meanwhile.
//   node tests/bench/editor_perf.mjs EFASE_BINARY [SENTENCES_PER_TAKE] [MOVES]

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { launch, serve } from "../browser/support.mjs";

const [efase, perTakeArg, movesArg] = process.argv.slice(2);
const perTake = Number(perTakeArg || 20);
const moves = Number(movesArg || 200);
const dir = fs.mkdtempSync(path.join(os.tmpdir(), "efase_editor_"));
const db = path.join(dir, "editor.sqlite");
execFileSync(efase, ["sim", "session", "--out", path.join(dir, "session"), "--sentences", "4", "--sentences-per-take", String(perTake), "--emotions", "neutral", "--stage-alignment"], { stdio: "ignore" });
execFileSync(efase, ["ingest", "--db", db, path.join(dir, "session", "session.json")], { stdio: "ignore" });
const [TAKE, OTHER, THIRD, FOURTH] = ["s001_neutral", "s002_neutral", "s003_neutral", "s004_neutral"];
const server = await serve(efase, ["--db", db, "--device", "none"]);
const browser = await launch();
const stats = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  const q = (f) => (s.length ? s[Math.min(s.length - 1, Math.floor(f * s.length))] : NaN);
  return { n: s.length, median: q(0.5), p95: q(0.95), max: s.length ? s[s.length - 1] : NaN };
};
const ms = (x) => `${x.toFixed(1)} ms`;
try {
  let page = await browser.newPage({ viewport: { width: 1400, height: 950 } });
  const report = () =>
    page.evaluate(() => {
      const res = (name) => performance.getEntriesByType("resource").filter((e) => e.name.includes(`${window.efase.state.perf.take}/${name}`)).pop();
      const p = window.efase.state.perf;
      return {
        openMs: p.openMs,
        fetchedMs: p.fetchedMs,
        drawMs: p.drawMs,
        sinceNavigation: p.openedAt,
        waveform: res("waveform").duration,
        spectrogram: res("spectrogram?hop_ms=8").duration,
        fine: (res("spectrogram?hop_ms=2") || { duration: NaN }).duration,
        seconds: window.efase.state.take.duration,
        phones: window.efase.state.history.doc.tiers.phones.length,
        spectrum: `${window.efase.view.spectrogram.frames} x ${window.efase.view.spectrogram.bins}`,
      };
    });
  const opened = (take) => page.waitForFunction((t) => window.efase && window.efase.state.perf.take === t && window.efase.state.ready, take, { timeout: 30000 });
  // A fresh page straight onto the take (the server has not analysed its audio yet).
  await page.goto(new URL(`/editor.html?take=${TAKE}`, server.url).href);
  await opened(TAKE);
  const page0 = await report();
  // In the open editor: another take, then this one again (from the server's cache), then
  // a take the server has not seen (cold).
  const choose = async (take) => {
    await page.selectOption("#take", take);
    await opened(take);
    return report();
  };
  await choose(OTHER);
  const again = await choose(TAKE);
  const cold = await choose(THIRD);
  // A new page of the running browser, as a linguist opens the editor's link.
  const first = page;
  page = await browser.newPage({ viewport: { width: 1400, height: 950 } });
  await page.goto(new URL(`/editor.html?take=${FOURTH}`, server.url).href);
  await opened(FOURTH);
  const newPage = await report();
  await page.close();
  page = first;
  console.log(`take: ${again.seconds.toFixed(1)} s, ${again.phones} phones, spectrogram ${again.spectrum} (frames x bins)`);
  const cases = [
    ["the browser's first page, take not analysed yet", page0],
    ["a new page of the running browser, take not analysed yet", newPage],
    ["in the editor, take not analysed yet", cold],
    ["in the editor, analysed before", again],
  ];
  for (const [name, o] of cases) {
    console.log(`open (${name}): ${ms(o.openMs)} to the first picture (answers in ${ms(o.fetchedMs)}, drawing ${ms(o.drawMs)}` +
                `${name.includes("page") ? `; ${ms(o.sinceNavigation)} from navigation` : ""}); ` +
                `waveform answer ${ms(o.waveform)}, spectrogram answers ${ms(o.spectrogram)} (8 ms hop), ${ms(o.fine)} (2 ms, after the picture)`);
  }
  await page.selectOption("#take", TAKE);
  await opened(TAKE);

  for (const [label, span] of [["2 s window", 2], ["whole take", 0]]) {
    const setup = await page.evaluate((span) => {
      const v = window.efase.view;
      const P = window.efase.state.history.doc.tiers.phones;
      const mid = Math.floor(P.length / 2);
      if (span > 0) v.setWindow(P[mid].start - span / 2, P[mid].start + span / 2);
      else v.showAll();
      v.draw();
      const b = v.canvas.getBoundingClientRect();
      const y = b.top + v.rows.phones.top + v.rows.phones.height / 2;
      // Drag inside the two neighbouring phones, as far as they reach on screen.
      const x0 = b.left + v.timeToX(P[mid].start);
      const lo = b.left + v.timeToX(P[mid - 1].start) + 2;
      const hi = b.left + v.timeToX(P[mid].end) - 2;
      // Animation frames from the press of the button to its release.
      window.__frames = [];
      let last = 0;
      const loop = (t) => {
        if (last) window.__frames.push(t - last);
        last = t;
        if (window.__recording) requestAnimationFrame(loop);
      };
      v.canvas.addEventListener(
        "pointerdown",
        () => {
          window.__recording = true;
          requestAnimationFrame(loop);
        },
        { once: true },
      );
      return { x0, lo, hi, y };
    }, span);
    await page.waitForTimeout(500); // as a person would, after zooming
    await page.mouse.move(setup.x0, setup.y);
    await page.mouse.down();
    for (let k = 1; k <= moves; ++k) {
      const f = Math.sin((k / moves) * Math.PI * 4);
      const x = f >= 0 ? setup.x0 + f * (setup.hi - setup.x0) : setup.x0 + -f * (setup.lo - setup.x0);
      await page.mouse.move(x, setup.y);
    }
    await page.mouse.up();
    const r = await page.evaluate(() => {
      window.__recording = false;
      const v = window.efase.view;
      return { latency: v.perf.dragFrames, draw: v.perf.dragDrawMs, frames: window.__frames };
    });
    const [l, d, f] = [stats(r.latency), stats(r.draw), stats(r.frames)];
    const worst = (xs) => xs.map((x, i) => [x, i]).sort((a, b) => b[0] - a[0]).slice(0, 3).map(([x, i]) => `${x.toFixed(1)} (#${i})`).join(", ");
    console.log(`drag, ${label}: ${l.n} frames drawn for ${moves} moves; move to drawn median ${ms(l.median)}, ` +
                `p95 ${ms(l.p95)}, max ${ms(l.max)}; drawing median ${ms(d.median)}, max ${ms(d.max)}; ` +
                `animation frame intervals median ${ms(f.median)}, p95 ${ms(f.p95)}, max ${ms(f.max)}`);
    console.log(`  slowest move to drawn: ${worst(r.latency)} of ${l.n}; longest frame intervals: ${worst(r.frames)} of ${f.n}`);
    await page.keyboard.press("Control+z");
  }
} finally {
  await browser.close();
  server.stop();
  fs.rmSync(dir, { recursive: true, force: true });
}
