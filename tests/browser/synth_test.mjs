// Browser test of the synthesis page (playwright-core driving Debian's Chromium, headless): a
// fresh database from a simulated session, `efase serve` on it. A sentence of the session is
// typed (Festival speaks it) and synthesized; the emotion track is split and its second interval
// set to angry; an utterance is chosen and one of its recommended nodes (not the chosen one)
// clicked on the map: the result holds the constraint and the two emotions, its cost is the
// recommendation's, and it plays with the face moving; the trajectory plot shows the synthesized
// and the captured curve; the TRC export has the result's frames; a phoneme file and its audio
// loaded from files are synthesized with the page's own sound; pauses are searched among the
// captured ones, and a smile (a non-speech take of the session) is placed into a pause and held
// there. Saves a screenshot.
//   node tests/browser/synth_test.mjs EFASE_BINARY OUT_DIR

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { launch, serve, check, freshDatabase } from "./support.mjs";

const [efase, out] = process.argv.slice(2);
const db = freshDatabase(efase, out, "synth", 4, 11, { extra: ["--nonspeech"] });

const server = await serve(efase, ["--db", db, "--device", "none"]);
const browser = await launch();
const result = (page) => page.evaluate(() => window.efase.state.result);
try {
  const page = await (
    await browser.newContext({ viewport: { width: 1400, height: 1150 } })
  ).newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(new URL("/synth.html", server.url).href);
  await page.waitForFunction(() => window.efase && window.efase.state.ready, null, {
    timeout: 30000,
  });
  const takes = await page.evaluate(() => window.efase.state.takes);
  const sentence = takes.find((t) => t.emotion === "neutral" && t.text) || takes[0];

  // 1. Type a sentence: Festival speaks it, the page synthesizes it.
  await page.fill("#text", sentence.text);
  await page.click("#speak");
  await page.waitForFunction(() => window.efase.state.synths >= 1, null, { timeout: 60000 });
  const first = await result(page);
  check(
    first.text === sentence.text && first.audio_url,
    "the typed sentence is synthesized with Festival's speech",
  );
  const end = first.path[first.path.length - 1].end;

  // 2. Two emotion intervals: split at 45 % of the phrase, the second one angry.
  const split = end * 0.45;
  await page.evaluate((t) => window.efase.timeline.h.onSeek(t), split);
  await page.click("#emotion-split");
  await page.selectOption("#emotion-label", "angry");
  await page.waitForFunction(() => window.efase.state.synths >= 2, null, { timeout: 30000 });
  const second = await result(page);
  const target = (r) => r.path.map((p) => ((p.start + p.end) / 2 < split ? "neutral" : "angry"));
  check(
    second.path.every((p, i) => p.target_emotion === target(second)[i]),
    "the result follows the two emotion intervals",
  );

  // 3. Choose an utterance after the split and click a recommended node that is not chosen.
  const spoken = second.path.filter(
    (p) => p.node !== null && p.node_phone === p.phone && p.start > split,
  );
  const utterance = spoken[Math.floor(spoken.length / 2)];
  const onPhone = await page.evaluate(
    (t) => window.efase.timeline.pointAt("phones", t),
    (utterance.start + utterance.end) / 2,
  );
  await page.mouse.click(onPhone.x, onPhone.y);
  await page.waitForFunction(
    (i) =>
      window.efase.state.recs &&
      window.efase.state.recs.index === i &&
      window.efase.mapView.recommendations.length > 1,
    utterance.index,
    { timeout: 30000 },
  );
  const pick = await page.evaluate(() => {
    const v = window.efase.mapView;
    const r = v.recommendations.find(
      (q) =>
        !q.chosen &&
        q.x !== null &&
        v.recommendations.every(
          (o) =>
            o === q ||
            Math.hypot(...v.toPixel(o.x, o.y).map((c, k) => c - v.toPixel(q.x, q.y)[k])) > 14,
        ),
    );
    if (!r) return null;
    const [px, py] = v.toPixel(r.x, r.y);
    const b = v.canvas.getBoundingClientRect();
    return { x: b.left + px, y: b.top + py, node: r.node, cost: r.cost };
  });
  check(pick, "a recommended node apart from the others on the map");
  await page.mouse.click(pick.x, pick.y);
  await page.waitForFunction(() => window.efase.state.perf.constrain.length >= 1, null, {
    timeout: 30000,
  });
  const third = await result(page);
  const held = third.path[utterance.index];
  check(
    held.node === pick.node && held.constrained,
    `the utterance is constrained to the clicked node ${pick.node} (${held.node})`,
  );
  check(
    third.path.every((p, i) => p.target_emotion === target(third)[i]),
    "the constrained result keeps the two emotions",
  );
  check(
    Math.abs(third.cost.total - pick.cost) < 1e-3 * Math.max(1, pick.cost),
    `its cost is the recommendation's (${third.cost.total} vs ${pick.cost})`,
  );
  const perf = await page.evaluate(() => window.efase.state.perf.constrain[0]);
  console.log(
    `click on a recommended node to the updated face: ${perf.ms.toFixed(1)} ms (request ${perf.post_ms.toFixed(1)} ms, applied at ${perf.applied_ms.toFixed(1)} ms)`,
  );

  // 4. It plays: the clock runs and the face moves.
  await page.evaluate(() => {
    const f = window.efase.face;
    window.drawn = 0;
    const hook = f.onDraw;
    f.onDraw = (tag) => {
      window.drawn += 1;
      hook(tag);
    };
  });
  const before = await page.evaluate(() =>
    Array.from(window.efase.face.points.geometry.getAttribute("position").array),
  );
  await page.evaluate(() => window.efase.timeline.h.onSeek(0));
  await page.click("#player .play");
  await page.waitForFunction(() => window.efase.state && window.drawn > 10, null, {
    timeout: 20000,
  });
  const playing = await page.evaluate(() => ({
    time: document.querySelector("#player .clock").textContent,
    xyz: Array.from(window.efase.face.points.geometry.getAttribute("position").array),
  }));
  const moved = Math.max(...playing.xyz.map((v, k) => Math.abs(v - before[k])));
  check(moved > 0.3, `the face moves while it plays (${moved.toFixed(2)} mm; ${playing.time})`);

  // 5. The trajectory plot: synthesized against the captured take of the same sentence.
  const plotted = await page.evaluate(() => window.efase.state.plotted);
  const captured = plotted && plotted.series.find((s) => s.label.startsWith("captured"));
  check(
    plotted &&
      plotted.series.length === 2 &&
      captured &&
      plotted.series.every((s) => s.frames > 10),
    `the plot has both curves (${JSON.stringify(plotted)})`,
  );
  const same = takes.filter((t) => t.text === sentence.text).map((t) => t.id);
  check(
    same.some((id) => captured.label.endsWith(`(${id})`)),
    `the captured curve is a take of the same sentence (${captured.label})`,
  );
  // Its title, legend and axes: what was drawn, and the pixels of each curve's legend swatch.
  const drawn = plotted.drawn;
  const shown = `${plotted.marker} ${"xyz"[plotted.axis]}`;
  check(
    drawn.title.includes(shown) && drawn.title.includes(captured.label.match(/\((.*)\)$/)[1]),
    `the plot's title names the marker, the axis and the captured take (${drawn.title})`,
  );
  check(
    drawn.legend.length === 2 &&
      drawn.legend.every((l, i) => l === plotted.series[i].label && l.includes(shown)) &&
      drawn.legend.some((l) => l.startsWith("synthesized")),
    `the legend names both curves with the marker and axis (${drawn.legend.join(" | ")})`,
  );
  check(
    drawn.xLabel === "time (s)" && drawn.yLabel === `${shown} (mm)`,
    `the axes are labelled with their units (${drawn.xLabel}; ${drawn.yLabel})`,
  );
  const round = (values) => {
    const step = values[1] - values[0];
    return values.every((v) => Math.abs(v / step - Math.round(v / step)) < 1e-6);
  };
  check(
    drawn.xTicks.length >= 2 && drawn.xTicks[0] === 0 && round(drawn.xTicks),
    `the time ticks fall on round seconds (${drawn.xTicks.join(", ")})`,
  );
  check(
    drawn.yTicks.length >= 2 && round(drawn.yTicks),
    `the value ticks fall on round millimetres (${drawn.yTicks.join(", ")})`,
  );
  const swatches = await page.evaluate(() => {
    const c = document.querySelector("#plot canvas");
    const ratio = c.width / c.clientWidth;
    const px = c
      .getContext("2d")
      .getImageData(0, Math.round(22 * ratio), c.width, Math.round(16 * ratio)).data;
    const found = new Set();
    for (let i = 0; i < px.length; i += 4) found.add(`${px[i]},${px[i + 1]},${px[i + 2]}`);
    return { captured: found.has("154,163,171"), synthesized: found.has("255,107,87") };
  });
  check(
    swatches.captured && swatches.synthesized,
    `the legend row shows a swatch of each curve's colour (${JSON.stringify(swatches)})`,
  );

  // 6. Export as TRC: the result's frames.
  const href = await page.getAttribute("#export-trc", "href");
  const trc = await (await fetch(new URL(href, server.url))).text();
  const header = trc.split("\n")[2].split("\t");
  check(
    Number(header[2]) === third.frames,
    `the TRC export has the result's ${third.frames} frames (${header[2]})`,
  );

  await page.evaluate(() =>
    window.efase.timeline.h.onSeek(window.efase.state.result.path[4].start),
  );
  await page.waitForTimeout(400);
  await page.screenshot({ path: path.join(out, "synth.png"), fullPage: true });

  // 7. A phoneme file and its audio, loaded from files: the file's phones, the page's own sound.
  const lab = path.join(out, `${sentence.id}.lab`);
  execFileSync(
    efase,
    ["align", "export", "--db", db, "--take", sentence.id, "--out", lab, "--format", "festival"],
    { stdio: "ignore" },
  );
  const wav = path.join(out, `${sentence.id}.wav`);
  fs.writeFileSync(
    wav,
    Buffer.from(
      await (await fetch(new URL(`/api/takes/${sentence.id}/audio`, server.url))).arrayBuffer(),
    ),
  );
  const exported = JSON.parse(
    execFileSync(efase, ["align", "show", "--db", db, "--take", sentence.id, "--json"], {
      encoding: "utf8",
    }),
  );
  const count = await page.evaluate(() => window.efase.state.synths);
  await page.setInputFiles("#audio-file", wav);
  await page.setInputFiles("#phonemes-file", lab);
  await page.waitForFunction((n) => window.efase.state.synths > n, count, { timeout: 30000 });
  const fromFile = await result(page);
  const phones = exported.intervals.map((p) => p.phone);
  check(
    fromFile.path.map((p) => p.phone).join(" ") === phones.join(" "),
    "the phoneme file's phones are synthesized",
  );
  check(
    fromFile.audio_url === null &&
      (await page.evaluate(() => window.efase.state.audio.startsWith("blob:"))),
    "with the audio file loaded in the page",
  );

  // 8. Pauses searched among the captured ones: every pause takes a pause node.
  const synths = () => page.evaluate(() => window.efase.state.synths);
  let waited = await synths();
  await page.check("#pause-nodes");
  await page.waitForFunction((n) => window.efase.state.synths > n, waited, { timeout: 30000 });
  const searched = await result(page);
  const pauses = searched.path.filter((p) => p.phone === "pau");
  check(
    pauses.length > 0 && pauses.every((p) => p.node !== null && p.node < 0),
    `with the switch on, each of the ${pauses.length} pauses takes a captured pause`,
  );

  // 9. A smile placed into the last pause, like a constraint: held there.
  await page.waitForSelector("#nonspeech-box:not([hidden])", { timeout: 10000 });
  const smile = await page.evaluate(() =>
    window.efase.state.library.nonspeech.find((n) => n.phone === "ns_smile"),
  );
  check(smile, "the session's smile is offered");
  const last = pauses[pauses.length - 1];
  await page.selectOption("#nonspeech", String(smile.id));
  await page.selectOption("#nonspeech-pause", String(last.index));
  waited = await synths();
  await page.click("#place-nonspeech");
  await page.waitForFunction((n) => window.efase.state.synths > n, waited, { timeout: 30000 });
  const placed = (await result(page)).path[last.index];
  check(
    placed.phone === "ns_smile" && placed.node === smile.id && placed.constrained,
    `pause #${last.index} holds the smile (${JSON.stringify(placed).slice(0, 120)})`,
  );
  check(
    (await page.textContent("#constraints")).includes(String(smile.id)),
    "the placement is listed with the constraints",
  );
  check(errors.length === 0, `no page errors (${errors.join("; ")})`);
} catch (e) {
  if (!process.exitCode) console.error(`FAIL: ${e.stack || e}`);
  process.exitCode = 1;
} finally {
  await browser.close();
  server.stop();
}
if (!process.exitCode) console.log(`synthesis page: ok (screenshot in ${out})`);
