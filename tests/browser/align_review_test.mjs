// Browser test of the automatic alignments in the alignment editor (playwright-core driving
// Debian's Chromium, headless): a simulated session delivered as a real stage does (markers,
// speech, text; no alignment) is ingested, so every take's revision 1 is the aligner's. The
// editor shades the phones the aligner doubts (the canvas is read back where the least confident
// phone lies, and where a confident one does), fills the words tier, lists the takes by their
// least confident phone (the order is checked against the database's revisions), opens a take
// there from the list, and aligns a take again on top of a linguist's import. Saves screenshots.
//   node tests/browser/align_review_test.mjs EFASE_BINARY OUT_DIR

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { launch, serve, check, until, freshDatabase } from "./support.mjs";

const [efase, out] = process.argv.slice(2);
const db = freshDatabase(efase, out, "review", 2, 9, { stageAlignment: false });
const efaseJson = (...args) =>
  JSON.parse(execFileSync(efase, [...args, "--json"], { encoding: "utf8" }));
const shown = (take) => efaseJson("align", "show", "--db", db, "--take", take);

// What the database says: each take's least confidence, from its revisions' intervals.
const takes = efaseJson("takes", "--db", db).map((t) => t.id);
check(takes.length === 8, `8 takes ingested, found ${takes.length}`);
const least = {};
for (const t of takes) {
  const s = shown(t);
  check(
    s.history[0].author === "efase align auto",
    `${t}: revision 1 is the aligner's (${s.history[0].author})`,
  );
  check(
    s.intervals.every((p) => typeof p.confidence === "number"),
    `${t}: every phone has a confidence`,
  );
  check(s.words && s.words.length > 2, `${t}: the words tier is filled`);
  least[t] = Math.min(...s.intervals.map((p) => p.confidence));
}

const server = await serve(efase, ["--db", db, "--device", "none"]);
const browser = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(e.message));
  // The review list: least confident first, as the database has it.
  await page.goto(new URL("/editor.html", server.url).href);
  await until(
    page,
    "the editor to open a take",
    () => window.efase && window.efase.state.ready,
    null,
    30000,
  );
  await page.click("#review-toggle");
  await until(
    page,
    "the review list",
    () => document.querySelectorAll("#review tbody tr[data-take]").length === 8,
  );
  const rows = await page.$$eval("#review tbody tr[data-take]", (trs) =>
    trs.map((tr) => ({ take: tr.dataset.take, confidence: Number(tr.children[3].textContent) })),
  );
  const order = [...takes].sort((a, b) => least[a] - least[b]);
  check(
    rows.map((r) => r.take).join() === order.join(),
    `review order ${rows.map((r) => r.take)} vs ${order}`,
  );
  for (const r of rows)
    check(
      Math.abs(r.confidence - least[r.take]) < 0.006,
      `${r.take}: confidence ${r.confidence} vs ${least[r.take]}`,
    );

  // A row opens its take with that phone selected and in view.
  const first = rows[0].take;
  await page.click(`#review tbody tr[data-take="${first}"]`);
  await until(
    page,
    `take ${first} open`,
    (id) => window.efase.state.ready && window.efase.state.take.id === id,
    first,
    30000,
  );
  await until(
    page,
    "the phone selected",
    () => window.efase.view.selected && window.efase.view.selected.tier === "phones",
  );
  const where = await page.textContent("#where");
  check(
    where.includes("aligner's confidence"),
    `the selected phone shows its confidence: ${where}`,
  );

  // The phones tier shades the doubted phone red and leaves a confident one alone.
  const shade = await page.evaluate(() => {
    const v = window.efase.view;
    const phones = window.efase.state.history.doc.tiers.phones;
    v.selected = null;
    v.setWindow(0, v.duration);
    v.draw();
    const g = v.canvas.getContext("2d");
    const r = v.rows.phones;
    const dpr = v.canvas.width / v.canvas.getBoundingClientRect().width;
    const at = (iv) => {
      const x = Math.round(((v.timeToX(iv.start) + v.timeToX(iv.end)) / 2) * dpr);
      const d = g.getImageData(x, Math.round((r.top + 4) * dpr), 1, 1).data;
      return [d[0], d[1], d[2]];
    };
    const worst = phones.reduce((a, b) => (b.confidence < a.confidence ? b : a));
    const best = phones
      .filter((p) => p.label !== "pau")
      .reduce((a, b) => (b.confidence > a.confidence ? b : a));
    return {
      worst: at(worst),
      best: at(best),
      worstConfidence: worst.confidence,
      bestConfidence: best.confidence,
    };
  });
  check(
    shade.worstConfidence < 0.8 && shade.worst[0] > shade.worst[2] + 40,
    `the doubted phone (${shade.worstConfidence.toFixed(2)}) is shaded red: ${shade.worst}`,
  );
  check(
    Math.abs(shade.best[0] - shade.best[2]) < 20,
    `a confident phone (${shade.bestConfidence.toFixed(2)}) is not shaded: ${shade.best}`,
  );
  await page.screenshot({ path: path.join(out, "review.png"), fullPage: true });

  // Align again: the same speech gives the same alignment (nothing saved) ...
  await page.click("#align-again");
  await until(
    page,
    "the aligner's answer",
    () =>
      /nothing saved|aligned again|not aligned/.test(
        document.querySelector("#message").textContent,
      ),
    null,
    30000,
  );
  check(
    (await page.textContent("#message")).includes("nothing saved"),
    `align again, unchanged: ${await page.textContent("#message")}`,
  );
  // ... and on top of a linguist's revision, a new revision by the aligner.
  const truth = path.join(out, "session", "truth", `${first}.lab`);
  execFileSync(efase, ["align", "import", "--db", db, "--take", first, truth, "--author", "ana"], {
    stdio: "ignore",
  });
  await page.reload();
  await until(
    page,
    `take ${first} open again`,
    (id) => window.efase.state.ready && window.efase.state.take.id === id,
    first,
    30000,
  );
  await page.click("#align-again");
  await until(
    page,
    "the new revision",
    () => /revision 3 by efase align auto/.test(document.querySelector("#revision").textContent),
    null,
    30000,
  );
  const after = shown(first);
  check(
    after.history.length === 3 &&
      after.history[2].author === "efase align auto" &&
      after.history[2].parent === 2,
    `revision 3 by the aligner on top of ana's: ${JSON.stringify(after.history.map((h) => [h.revision, h.author, h.parent]))}`,
  );
  await page.screenshot({ path: path.join(out, "aligned_again.png"), fullPage: true });

  // The synthesis page takes a recorded line and its text: a voice that is neither the
  // database's nor Festival's (flite's awb), at 16 kHz; the phones come back on its clock.
  const line = path.join(out, "line.wav");
  // One of the session's sentences (the small database has its phones), in another voice.
  const sessionTakes = JSON.parse(
    fs.readFileSync(path.join(out, "session", "session.json"), "utf8"),
  ).takes;
  const lineText = sessionTakes[0].text;
  const otherText = sessionTakes.find((t) => t.text !== lineText).text;
  const flite = execFileSync("flite", ["-voice", "awb", "-psdur", "-t", lineText, "-o", line], {
    encoding: "utf8",
  })
    .trim()
    .split(/\s+/)
    .map((f) => ({ phone: f.split(":")[0], end: Number(f.split(":")[1]) }));
  const synth = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  synth.on("pageerror", (e) => errors.push(e.message));
  await synth.goto(new URL("/synth.html", server.url).href);
  await until(
    synth,
    "the synthesis page",
    () => document.querySelector("#take").options.length > 0,
    null,
    30000,
  );
  await synth.setInputFiles("#line-file", line);
  await synth.fill("#line-text", lineText);
  check(
    !(await synth.isDisabled("#use-line")),
    "the recorded line can be used once it has its text",
  );
  const answer = synth.waitForResponse(
    (r) => r.url().includes("/api/synth") && r.request().method() === "POST",
    { timeout: 60000 },
  );
  await synth.click("#use-line");
  const response = await answer;
  check(
    response.status() === 200,
    `POST /api/synth with a recording: ${response.status()} ${await response.text()}`,
  );
  await until(
    synth,
    "the synthesized line",
    () => /: done/.test(document.querySelector("#message").textContent),
    null,
    60000,
  );
  const report = await synth.evaluate(
    () => window.efase && window.efase.state && window.efase.state.result,
  );
  check(
    report && report.path && report.path.length > 10,
    `a synthesized path: ${report && report.path && report.path.length}`,
  );
  const end = report.path[report.path.length - 1].end;
  check(
    Math.abs(end - flite[flite.length - 1].end) < 0.05,
    `the phones end with the recording: ${end} vs ${flite[flite.length - 1].end}`,
  );
  check(
    report.text === lineText && report.audio_url,
    `the result has the line's text and speech: ${report.text} ${report.audio_url}`,
  );
  const speech = await synth.evaluate(
    async (u) => (await fetch(u)).arrayBuffer().then((b) => b.byteLength),
    report.audio_url,
  );
  check(
    speech > 44 + 2 * 16000 * (end - 0.1),
    `the recording is the result's speech (${speech} bytes)`,
  );
  // The wrong text for the recording: refused with the aligner's reason, nothing synthesized.
  await synth.fill("#line-text", otherText);
  await synth.click("#use-line");
  await until(
    synth,
    "the refusal",
    () => /does not match the text/.test(document.querySelector("#message").textContent),
    null,
    60000,
  );
  await synth.screenshot({ path: path.join(out, "recorded_line.png"), fullPage: true });
  check(errors.length === 0, `page errors: ${errors.join("; ")}`);
} finally {
  await browser.close();
  server.stop();
}
if (!process.exitCode)
  console.log(`automatic alignments in the editor: ok (screenshots in ${out})`);
