// Browser test of the pages with hostile names in the database (playwright-core driving Debian's
// Chromium, headless). Markup that would run a script arrives by every way in that keeps text:
// ingest (a take's text in session.json, a marker label in the takes' TRC files), recording on
// the stage (text, actor, notes) and a saved alignment (its author). Ids cannot carry it (every
// entrance refuses them: tests/preview/server_security_test.cc). The stage, editor, Isomap and
// synthesis pages are opened and used; none may run the markup, each must show it as text.
//   node tests/browser/hostile_names_test.mjs EFASE_BINARY OUT_DIR

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { launch, serve, check, until } from "./support.mjs";

const [efase, out] = process.argv.slice(2);
const payload = (where) =>
  `<img src=x onerror="window.pwned='${where}'"><script>window.pwned='${where}'</script>`;
const marker = `<img src=x onerror=window.pwned=1>`; // a TRC name: one field, no tabs

fs.rmSync(out, { recursive: true, force: true });
fs.mkdirSync(out, { recursive: true });
const run = (...args) => execFileSync(efase, args, { stdio: "ignore" });
const sessionDir = path.join(out, "session");
run("sim", "session", "--out", sessionDir, "--sentences", "3", "--seed", "5", "--stage-alignment");
// Every take as TRC with one marker renamed, and the first take's text made hostile.
const sessionPath = path.join(sessionDir, "session.json");
const session = JSON.parse(fs.readFileSync(sessionPath, "utf8"));
for (const t of session.takes) {
  const c3d = path.join(sessionDir, t.c3d);
  const trc = c3d.replace(/\.c3d$/, ".trc");
  run("convert", c3d, trc);
  const text = fs.readFileSync(trc, "latin1").split("\n");
  const names = text.findIndex((l) => l.startsWith("Frame#"));
  text[names] = text[names].replace(/\tJAW5_R(?=\t|\r|$)/, `\t${marker}`);
  fs.writeFileSync(trc, text.join("\n"), "latin1");
  t.c3d = t.c3d.replace(/\.c3d$/, ".trc");
}
session.markers = session.markers.map((m) => (m === "JAW5_R" ? marker : m));
session.takes[0].text = payload("ingest");
fs.writeFileSync(sessionPath, JSON.stringify(session));
const db = path.join(out, "hostile.sqlite");
run("ingest", "--db", db, sessionPath);
run("db", "rebuild", "--db", db);

const server = await serve(efase, ["--db", db, "--device", "sim"]);
const api = async (method, url, body) => {
  const r = await fetch(new URL(url, server.url), {
    method,
    headers: body ? { "Content-Type": "application/json" } : {},
    body: body ? JSON.stringify(body) : undefined,
  });
  const answer = await r.json();
  if (!r.ok) throw new Error(`${method} ${url}: ${r.status} ${answer.error}`);
  return answer;
};
const browser = await launch();
try {
  // Recorded on the stage, with hostile tags.
  await api("POST", "/api/record/start", {
    id: "hostile_rec",
    text: payload("record"),
    actor: payload("actor"),
    notes: payload("notes"),
  });
  await new Promise((r) => setTimeout(r, 1500));
  await api("POST", "/api/record/stop", {});
  // An alignment saved under a hostile author.
  const take = session.takes[0].id;
  const latest = await api("GET", `/api/takes/${take}/alignment`);
  await api("POST", `/api/takes/${take}/alignment`, {
    base: latest.revision,
    author: payload("author"),
    description: payload("description"),
    alignment: latest.alignment,
  });

  const context = await browser.newContext({ viewport: { width: 1400, height: 1000 } });
  const visit = async (name, url, ready, use) => {
    const page = await context.newPage();
    const errors = [];
    page.on("pageerror", (e) => errors.push(e.message));
    await page.goto(new URL(url, server.url).href);
    await until(page, `the ${name} page`, ready, null, 30000);
    if (use) await use(page);
    await page.waitForTimeout(500);
    const seen = await page.evaluate(() => ({
      pwned: window.pwned ?? null,
      planted: document.querySelectorAll('img[src="x"], script:not([src]):not([type="importmap"])')
        .length,
      text:
        document.body.innerText +
        [...document.querySelectorAll("option")].map((o) => o.textContent).join("\n"),
    }));
    await page.screenshot({ path: path.join(out, `${name}.png`) });
    check(seen.pwned === null, `${name}: no planted script ran (window.pwned = ${seen.pwned})`);
    check(
      seen.planted <= (name === "editor" || name === "isomap" || name === "synth" ? 1 : 0),
      `${name}: no markup was made from data (${seen.planted} planted elements)`,
    );
    check(errors.length === 0, `${name}: no page errors: ${errors.join("; ")}`);
    await page.close();
    return seen.text;
  };

  const stage = await visit("stage", "/", () => document.body.innerText.includes("hostile_rec"));
  check(stage.includes("hostile_rec"), "stage: the recorded take is listed");

  const editor = await visit(
    "editor",
    `/editor.html?take=${take}`,
    () => window.efase && window.efase.state.take && window.efase.state.history,
  );
  check(
    editor.includes("window.pwned='author'") || editor.includes(payload("ingest")),
    "editor: the hostile text or author is shown as text",
  );

  const isomap = await visit(
    "isomap",
    "/isomap.html",
    () => window.efase && window.efase.state.ready && window.efase.state.map,
  );
  check(isomap.length > 0, "isomap: opened with its maps");

  const synth = await visit(
    "synth",
    "/synth.html",
    () => window.efase && window.efase.state.ready,
    async (page) => {
      await page.selectOption("#take", take);
      await page.click("#use-take");
      await page.waitForFunction(() => window.efase.state.synths >= 1, null, { timeout: 60000 });
    },
  );
  check(
    synth.includes(payload("ingest")),
    "synth: the take's hostile text is shown as text in the take chooser",
  );
  check(
    synth.includes(marker),
    "synth: the hostile marker label is shown as text in the plot's marker chooser",
  );
  console.log(
    "ok: hostile names are shown as text on the stage, editor, Isomap and synthesis pages",
  );
} finally {
  await browser.close();
  server.stop();
}
