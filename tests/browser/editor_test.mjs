// Browser test of the alignment editor (playwright-core driving Debian's Chromium, headless): a
// fresh database from a simulated session, `efase serve` on it; a take is opened, a boundary
// dragged, one added and one removed by keyboard, an interval relabelled, an edit undone, and
// the alignment saved. The database (read by `efase align show`) then holds a new revision with
// exactly those edits, made again here by the editor's own model on the old revision. A second
// browser that opened the old revision gets the conflict and saves on top; export, import,
// refused edits, playback with the face and restore are checked too. Saves screenshots.
//   node tests/browser/editor_test.mjs EFASE_BINARY OUT_DIR

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { AlignmentDoc } from "../../preview/web/js/align_model.js";
import { launch, serve, check, freshDatabase } from "./support.mjs";

const [efase, out] = process.argv.slice(2);
const db = freshDatabase(efase, out, "editor", 2, 5);
const TAKE = "s001_neutral";

const efaseJson = (...args) =>
  JSON.parse(execFileSync(efase, [...args, "--json"], { encoding: "utf8" }));
// A revision as the database holds it: {revision, phones, words, history}.
const stored = (revision = 0) => {
  const r = efaseJson(
    "align",
    "show",
    "--db",
    db,
    "--take",
    TAKE,
    ...(revision ? ["--revision", String(revision)] : []),
  );
  return { ...r, phones: r.intervals };
};
const near = (a, b, eps = 1e-6) => Math.abs(a - b) <= eps;
const samePhones = (a, b) =>
  a.length === b.length &&
  a.every((p, i) => p.phone === b[i].phone && near(p.start, b[i].start) && near(p.end, b[i].end));

// The edits as plain array operations on {phone, start, end} lists, independent of the page's
// own edit model.
const copy = (phones) => phones.map((p) => ({ ...p }));
const moveAt = (phones, i, t) => {
  const out = copy(phones);
  out[i - 1].end = t;
  out[i].start = t;
  return out;
};
const splitAt = (phones, t) => {
  const out = copy(phones);
  const k = out.findIndex((p) => p.start < t && t < p.end);
  out.splice(k, 1, { ...out[k], end: t }, { ...out[k], start: t });
  return out;
};
const joinAt = (phones, i) => {
  const out = copy(phones);
  const label =
    out[i - 1].phone === "pau" && out[i].phone !== "pau" ? out[i].phone : out[i - 1].phone;
  out.splice(i - 1, 2, { phone: label, start: out[i - 1].start, end: out[i].end });
  return out;
};
const relabelAt = (phones, k, phone) => {
  const out = copy(phones);
  out[k].phone = phone;
  return out;
};

// The page's view geometry: canvas position of time t on a row.
async function pointAt(page, t, row) {
  return page.evaluate(
    ([t, row]) => {
      const v = window.efase.view;
      const b = v.canvas.getBoundingClientRect();
      const r = v.rows[row];
      return { x: b.left + v.timeToX(t), y: b.top + r.top + r.height / 2 };
    },
    [t, row],
  );
}
const doc = (page) => page.evaluate(() => window.efase.state.history.doc.toJson());
const messageText = (page) => page.textContent("#message");

async function openEditor(context, server) {
  const page = await context.newPage();
  page.errors = [];
  page.on("pageerror", (e) => page.errors.push(e.message));
  await page.goto(new URL(`/editor.html?take=${TAKE}`, server.url).href);
  await page.waitForFunction(() => window.efase && window.efase.state.ready, null, {
    timeout: 20000,
  });
  return page;
}

async function drag(page, from, to, row = "phones", steps = 12) {
  const a = await pointAt(page, from, row);
  const b = await pointAt(page, to, row);
  await page.mouse.move(a.x, a.y);
  await page.mouse.down();
  for (let k = 1; k <= steps; ++k) await page.mouse.move(a.x + ((b.x - a.x) * k) / steps, a.y);
  await page.mouse.up();
}

const server = await serve(efase, ["--db", db, "--device", "none"]);
const browser = await launch();
try {
  const phoneSet = new Set((await (await fetch(new URL("/api/phones", server.url))).json()).phones);
  const original = stored();
  check(original.revision === 1, `the take starts at revision 1 (${original.revision})`);
  const ctxA = await browser.newContext({
    viewport: { width: 1400, height: 950 },
    acceptDownloads: true,
  });
  const ctxB = await browser.newContext({ viewport: { width: 1400, height: 950 } });
  const page = await openEditor(ctxA, server);
  const other = await openEditor(ctxB, server); // opened at revision 1 too
  const start = await doc(page);
  check(samePhones(start.phones, original.phones), "the editor shows the stored alignment");
  const shown = await page.evaluate(() => ({
    frames: window.efase.view.spectrogram.frames,
    peaks: window.efase.view.peaks.levels.length,
  }));
  check(
    shown.frames > 100 && shown.peaks === 8,
    `waveform and spectrogram loaded (${shown.frames} frames, ${shown.peaks} levels)`,
  );

  // Zoom to the middle of the take, so that boundaries are far apart on screen.
  const P = start.phones;
  const mid = Math.floor(P.length / 2);
  await page.evaluate(
    ([a, b]) => window.efase.view.setWindow(a, b),
    [P[mid - 3].start, P[mid + 3].end],
  );
  let expected = start.phones;

  // 1. Drag boundary `mid` (between phones mid-1 and mid) a third of the way into phone mid.
  const target = P[mid].start + (P[mid].end - P[mid].start) / 3;
  await drag(page, P[mid].start, target);
  let now = await doc(page);
  const moved = now.phones[mid].start;
  const pixel = await page.evaluate(
    () => (window.efase.view.t1 - window.efase.view.t0) / window.efase.view.width(),
  );
  check(
    Math.abs(moved - target) <= 2 * pixel,
    `the dragged boundary is where it was dropped (${moved.toFixed(4)} s, aimed at ${target.toFixed(4)} s)`,
  );
  const frameAt = await page.evaluate(() => window.efase.state.faceFrame);
  check(
    frameAt === Math.floor(moved * 120),
    `the face shows the frame at the boundary (${frameAt})`,
  );
  expected = moveAt(expected, mid, moved);
  check(samePhones(now.phones, expected), "only the dragged boundary moved");

  // A boundary dragged past its neighbour is refused with a message; nothing changes.
  const before = await doc(page);
  await drag(page, now.phones[mid + 1].start, now.phones[mid + 2].end + 0.01);
  check(
    (await messageText(page)).includes("cannot pass its neighbour"),
    `a drag past the neighbour is refused (${await messageText(page)})`,
  );
  check(samePhones((await doc(page)).phones, before.phones), "and changes nothing");

  // 2. Add a boundary by keyboard: click inside phone mid+2 on the phones tier, Enter.
  const addAt = (now.phones[mid + 2].start * 2 + now.phones[mid + 2].end) / 3;
  let p = await pointAt(page, addAt, "phones");
  await page.mouse.click(p.x, p.y);
  const cursor = await page.evaluate(() => window.efase.view.cursor);
  await page.keyboard.press("Enter");
  expected = splitAt(expected, cursor);
  now = await doc(page);
  check(samePhones(now.phones, expected), `Enter added a boundary at ${cursor.toFixed(4)} s`);

  // 3. Remove a boundary by keyboard: click on boundary mid-2, Alt+Backspace.
  p = await pointAt(page, now.phones[mid - 2].start, "phones");
  await page.mouse.click(p.x, p.y);
  await page.keyboard.press("Alt+Backspace");
  expected = joinAt(expected, mid - 2);
  now = await doc(page);
  check(samePhones(now.phones, expected), "Alt+Backspace removed the boundary clicked");

  // 4. Relabel by typing: select interval mid (now mid-1 after the removal), type "aa", Enter.
  const k = mid - 1;
  p = await pointAt(page, (now.phones[k].start + now.phones[k].end) / 2, "phones");
  await page.mouse.click(p.x, p.y);
  const newLabel = now.phones[k].phone === "aa" ? "iy" : "aa";
  await page.keyboard.type(newLabel);
  await page.keyboard.press("Enter");
  expected = relabelAt(expected, k, newLabel);
  check(
    (await doc(page)).phones[k].phone === newLabel,
    `typing relabelled the interval as ${newLabel}`,
  );

  // An unknown phone is refused with a message.
  await page.mouse.click(p.x, p.y);
  await page.keyboard.type("xq");
  await page.keyboard.press("Enter");
  check(
    (await messageText(page)).includes("not a phone"),
    `an unknown phone is refused (${await messageText(page)})`,
  );
  check((await doc(page)).phones[k].phone === newLabel, "and the label stays");

  // 5. Undo: one more relabel, undone with Ctrl+Z; redo and undo again.
  const j = k + 2;
  p = await pointAt(
    page,
    ((await doc(page)).phones[j].start + (await doc(page)).phones[j].end) / 2,
    "phones",
  );
  await page.mouse.click(p.x, p.y);
  await page.keyboard.type("uw");
  await page.keyboard.press("Enter");
  check((await doc(page)).phones[j].phone === "uw", "a second relabel");
  await page.keyboard.press("Control+z");
  check(samePhones((await doc(page)).phones, expected), "Ctrl+Z undid it");
  await page.keyboard.press("Control+y");
  check((await doc(page)).phones[j].phone === "uw", "Ctrl+Y redid it");
  await page.keyboard.press("Control+z");

  // Playing from the cursor (Tab without a selection) moves the play head and the face with it.
  p = await pointAt(page, P[mid - 3].start + 0.01, "wave");
  await page.mouse.click(p.x, p.y);
  const from = await page.evaluate(() => window.efase.view.cursor);
  await page.keyboard.press("Tab");
  await page.waitForFunction(() => window.efase.view.playhead !== null, null, { timeout: 3000 });
  await page.waitForFunction((t) => window.efase.view.playhead > t + 0.15, from, { timeout: 3000 });
  const playing = await page.evaluate(() => ({
    t: window.efase.view.playhead,
    f: window.efase.state.faceFrame,
  }));
  check(
    Math.abs(playing.f - Math.floor(playing.t * 120)) <= 3,
    `the face follows the sound (frame ${playing.f} at ${playing.t.toFixed(3)} s)`,
  );
  await page.keyboard.press("Escape");

  // 6. Save with a note; the database catches up.
  await page.fill("#author", "ana");
  await page.fill("#note", "moved, added, removed, relabelled");
  await page.click("#save");
  await page.waitForFunction(() => window.efase.state.caughtUp, null, { timeout: 120000 });
  check(
    !(await page.evaluate(() => window.efase.state.caughtUp.stale)),
    "the take's nodes were rebuilt after the save",
  );
  check(
    (await page.textContent("#db-state")).includes("caught up"),
    "the page says the database has caught up",
  );
  p = await pointAt(page, (now.phones[k].start + now.phones[k].end) / 2, "phones");
  await page.mouse.click(p.x, p.y);
  await page.click("#history-toggle");
  await page.click(".keys summary");
  await page.waitForSelector('#history tr[data-revision="2"]');
  await page.screenshot({ path: path.join(out, "editor.png"), fullPage: true });
  const saved = stored();
  check(saved.revision === 2, `the database holds revision 2 (${saved.revision})`);
  check(samePhones(saved.phones, expected), "revision 2 holds exactly the edits made");
  // The page's own edit model, run here, makes the same revision from revision 1.
  const model = AlignmentDoc.fromJson(start, 0, phoneSet)
    .moveBoundary("phones", mid, moved)
    .addBoundary("phones", cursor)
    .removeBoundary("phones", mid - 2)
    .relabel("phones", k, newLabel);
  check(samePhones(model.toJson().phones, saved.phones), "as the page's edit model makes it");
  const history = await (await fetch(new URL(`/api/takes/${TAKE}/alignments`, server.url))).json();
  const r2 = history.revisions.find((r) => r.revision === 2);
  check(
    r2 &&
      r2.parent === 1 &&
      r2.author === "ana" &&
      r2.description === "moved, added, removed, relabelled",
    "with its parent, author and note",
  );

  // 7. The second browser, still at revision 1, saves an edit: conflict, both versions shown.
  await other.evaluate(([a, b]) => window.efase.view.setWindow(a, b), [0, P[4].end]);
  p = await pointAt(other, (P[1].start + P[1].end) / 2, "phones");
  await other.mouse.click(p.x, p.y);
  const otherLabel = P[1].phone === "m" ? "n" : "m";
  await other.keyboard.type(otherLabel);
  await other.keyboard.press("Enter");
  await other.fill("#author", "ben");
  await other.fill("#note", "relabelled phone 1");
  await other.click("#save");
  await other.waitForSelector("#conflict[open]", { timeout: 5000 });
  check(
    (await other.textContent("#conflict-theirs-title")).includes("revision 2 by ana"),
    "the conflict names the other save",
  );
  check(
    (await other.$$("#conflict-theirs tr.differs")).length > 0 &&
      (await other.$$("#conflict-mine tr.differs")).length > 0,
    "and shows how both versions differ",
  );
  await other.screenshot({ path: path.join(out, "conflict.png") });
  await other.click("#conflict-save");
  await other.waitForFunction(() => window.efase.state.base === 3, null, { timeout: 5000 });
  const r3 = stored();
  check(
    r3.revision === 3 && samePhones(r3.phones, relabelAt(start.phones, 1, otherLabel)),
    "saved on top: revision 3 is the second browser's version",
  );
  const r3about = await (
    await fetch(new URL(`/api/takes/${TAKE}/alignments/3`, server.url))
  ).json();
  check(r3about.parent === 2 && r3about.author === "ben", "on top of revision 2, by ben");

  // The first browser, at revision 2, saves too: the conflict; it reloads theirs (revision 3).
  p = await pointAt(page, (now.phones[k].start + now.phones[k].end) / 2, "phones");
  await page.mouse.click(p.x, p.y);
  await page.keyboard.type("ey");
  await page.keyboard.press("Enter");
  await page.fill("#note", "another relabel");
  await page.click("#save");
  await page.waitForSelector("#conflict[open]", { timeout: 5000 });
  check(
    (await page.textContent("#conflict-theirs-title")).includes("revision 3 by ben"),
    "the first browser meets revision 3",
  );
  await page.click("#conflict-reload");
  check(
    samePhones((await doc(page)).phones, r3.phones) &&
      (await page.evaluate(() => window.efase.state.base)) === 3,
    "Reload theirs shows revision 3",
  );
  check(stored().revision === 3, "and saves nothing");

  // Shift while dragging: the boundary lands on a zero crossing of the waveform.
  const cur = await doc(page);
  const q = mid + 1;
  const aim = cur.phones[q].start + (cur.phones[q].end - cur.phones[q].start) * 0.4;
  await page.keyboard.down("Shift");
  await drag(page, cur.phones[q].start, aim);
  await page.keyboard.up("Shift");
  const snapped = (await doc(page)).phones[q].start;
  const crossing = await page.evaluate((t) => {
    const s = window.efase.state.samples;
    const k = Math.floor(t * window.efase.state.take.rate);
    return [s[k], s[k + 1]];
  }, snapped);
  check(
    snapped !== cur.phones[q].start && crossing[0] < 0 !== crossing[1] < 0,
    `Shift snapped the boundary to a zero crossing (${snapped.toFixed(5)} s: ${crossing.map((x) => x.toFixed(4))})`,
  );
  await page.keyboard.press("Control+z");
  check(samePhones((await doc(page)).phones, r3.phones), "and undo puts it back");

  // 8. Export as TextGrid, then import it back changed.
  const downloading = page.waitForEvent("download");
  await page.click("#export");
  const file = path.join(out, `${TAKE}.TextGrid`);
  await (await downloading).saveAs(file);
  const exported = efaseJson("align", "check", file);
  check(
    exported.format === "textgrid" && samePhones(exported.phones, (await doc(page)).phones),
    "the exported TextGrid holds the editor's alignment",
  );
  const changedFile = path.join(out, "changed.TextGrid");
  const text = fs.readFileSync(file, "utf8");
  const firstSpeech = exported.phones.findIndex((q) => q.phone !== "pau");
  fs.writeFileSync(
    changedFile,
    text.replace(`text = "${exported.phones[firstSpeech].phone}"`, 'text = "zh"'),
  );
  await page.setInputFiles("#import", changedFile);
  await page.waitForFunction(
    (i) => window.efase.state.history.doc.tiers.phones[i].label === "zh",
    firstSpeech,
    { timeout: 5000 },
  );
  await page.keyboard.press("Control+z");
  check((await doc(page)).phones[firstSpeech].phone !== "zh", "an import is an edit that undoes");

  // 9. Restore revision 1 from the history: a new revision equal to it.
  await page.reload();
  await page.waitForFunction(() => window.efase && window.efase.state.ready, null, {
    timeout: 20000,
  });
  await page.click("#history-toggle");
  await page.click('#history tr[data-revision="1"] button.restore');
  await page.waitForFunction(() => window.efase.state.base === 4, null, { timeout: 5000 });
  const r4 = stored();
  check(
    r4.revision === 4 && samePhones(r4.phones, original.phones),
    "restoring revision 1 made revision 4 equal to it",
  );
  const r4about = r4.history.find((h) => h.revision === 4);
  check(
    r4about && r4about.parent === 3 && r4about.description.startsWith("restored revision 1"),
    "on top of revision 3, saying what it restored",
  );

  for (const pg of [page, other])
    check(pg.errors.length === 0, `no page errors (${pg.errors.join("; ")})`);
} catch (e) {
  if (!process.exitCode) console.error(`FAIL: ${e.stack || e}`);
  process.exitCode = 1;
} finally {
  await browser.close();
  server.stop();
}
if (!process.exitCode) console.log(`alignment editor: ok (screenshots in ${out})`);
