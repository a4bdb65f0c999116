// Browser test of the stage page (playwright-core driving Debian's Chromium, headless): a
// fresh database from a simulated session, `efase serve` on it with the simulated stage; the
// page shows live frames and the simulated reference camera, records a take that then appears
// in the list and reaches the database, and plays a take back with its audio and its video
// (each video frame the one timed to the marker frame shown). Saves a screenshot of the page.
//   node tests/browser/stage_test.mjs EFASE_BINARY OUT_DIR

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import { launch, serve, fail, check, freshDatabase } from "./support.mjs";

const [efase, out] = process.argv.slice(2);
const db = freshDatabase(efase, out, "stage", 2, 5);

const server = await serve(efase, ["--db", db, "--camera", "sim", "--trigger", "sim"]);
const browser = await launch();
try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 900 } });
  const errors = [];
  page.on("pageerror", (e) => errors.push(e.message));
  await page.goto(server.url);

  // Live frames from the simulated stage are drawn, none missing.
  await page.waitForFunction(() => window.efase && window.efase.live.drawn >= 60, null, {
    timeout: 20000,
  });
  const live = await page.evaluate(() => window.efase.live);
  check(live.gaps === 0, `live frames arrive without gaps (${live.gaps} gaps in ${live.received})`);
  await page.waitForFunction(
    () => document.getElementById("device-state").textContent === "streaming",
  );
  check(
    (await page.textContent("#device-markers")) === "102",
    "the device's 102 markers are shown",
  );
  // The camera, live, beside the face.
  await page.waitForFunction(
    () => {
      const img = document.querySelector("#video img");
      return !document.getElementById("video").hidden && img.complete && img.naturalWidth === 320;
    },
    null,
    { timeout: 10000 },
  );
  check(
    (await page.textContent("#camera-state")).startsWith(
      "simulated reference camera: MJPG 320×240",
    ),
    `the camera's state is shown (${await page.textContent("#camera-state")})`,
  );

  // Record a take with its tags.
  await page.fill("#take-id", "browser_take");
  // A sentence id is an identifier: one with markup in it is refused, and the page says why.
  await page.fill("#take-sentence", "s777 <i>tagged</i>");
  await page.waitForFunction(
    () => document.getElementById("message").textContent.includes("sentence"),
    null,
    { timeout: 5000 },
  );
  await page.fill("#take-sentence", "s777");
  await page.fill("#take-text", "Recorded from the <i>browser</i>.");
  await page.selectOption("#take-emotion", "angry");
  // The form's tags are armed for the record trigger (the simulated pedal here).
  await page.waitForFunction(
    () => document.getElementById("trigger-state").textContent.includes("next take browser_take"),
    null,
    { timeout: 5000 },
  );
  // When the start and stop requests left and were answered: the take holds the frames between.
  const at = {};
  const stamp = (what) => (r) => {
    const m = r.url().match(/\/api\/record\/(start|stop)$/);
    if (m) at[`${m[1]}${what}`] = Date.now();
  };
  page.on("request", stamp("Sent"));
  page.on("response", (r) => stamp("Done")(r.request()));
  await page.click("#record-start");
  await page.waitForFunction(
    () => document.getElementById("record-state").textContent.startsWith("recording browser_take"),
    null,
    { timeout: 5000 },
  );
  await page.waitForTimeout(2000);
  await page.click("#record-stop");
  await page.waitForSelector('tr[data-take="browser_take"] .tag.cleaned', { timeout: 60000 });
  const takes = await page.evaluate(async () => (await fetch("/api/takes")).json());
  const recorded = takes.find((t) => t.id === "browser_take");
  check(recorded && recorded.state === "clean", "the recorded take is in the database, cleaned");
  check(
    recorded &&
      recorded.emotion === "angry" &&
      recorded.sentence === "s777" &&
      recorded.text === "Recorded from the <i>browser</i>.",
    "with its tags",
  );
  // Tags are shown as text, never as markup.
  const cell = await page.textContent('tr[data-take="browser_take"] td:nth-child(2)');
  check(cell === "s777", `the sentence shows as typed (${cell})`);
  check((await page.$$("#takes i")).length === 0, "no markup from a tag in the take list");
  const shortest = (at.stopSent - at.startDone) / 1000;
  const longest = (at.stopDone - at.startSent) / 1000;
  const seconds = recorded ? recorded.frames / 120 : 0;
  check(
    seconds > shortest - 0.2 && seconds < longest + 0.2,
    `the frames between Record and Stop: ${seconds.toFixed(2)} s, between ${shortest.toFixed(2)} and ${longest.toFixed(2)} s`,
  );

  // Play the recorded take back with its audio (the simulated stage's microphone): the face
  // moves through its frames.
  await page.click('tr[data-take="browser_take"] button.play-take');
  await page.waitForFunction(() => window.efase.mode() === "browser_take", null, {
    timeout: 10000,
  });
  await page.waitForFunction(
    () => document.getElementById("mode").textContent.includes("with its audio and its video"),
    null,
    { timeout: 10000 },
  );
  await page.waitForFunction(() => window.efase.player.time > 0.05, null, { timeout: 5000 });
  const first = await page.evaluate(() => window.efase.player.lastFrame);
  await page.waitForTimeout(700);
  const later = await page.evaluate(() => window.efase.player.lastFrame);
  check(later > first + 30, `playback advances (frame ${first} -> ${later})`);
  // The video frame shown is the last one captured at or before the marker frame on screen.
  const shownVideo = await page.evaluate(() => {
    const v = window.efase.video;
    return {
      shown: v.shown,
      frame: window.efase.player.lastFrame,
      times: v.take.times,
      src: document.querySelector("#video img").src,
    };
  });
  const t = shownVideo.frame / 120;
  const n = shownVideo.shown;
  check(
    n >= 0 &&
      shownVideo.times[n] <= t + 1e-9 &&
      (n + 1 >= shownVideo.times.length || shownVideo.times[n + 1] > t),
    `video frame ${n} goes with marker frame ${shownVideo.frame} (${t.toFixed(3)} s)`,
  );
  check(
    shownVideo.src.endsWith(`/api/takes/browser_take/video/${n}.jpg`),
    `and is the picture shown (${shownVideo.src})`,
  );
  check(
    shownVideo.times.length > 45,
    `the take has its video (${shownVideo.times.length} frames in about 2 s)`,
  );
  await page.evaluate(() => window.scrollTo(0, 0));
  await page.screenshot({ path: path.join(out, "stage.png") });
  check(errors.length === 0, `no page errors (${errors.join("; ")})`);
} catch (e) {
  if (!process.exitCode) console.error(`FAIL: ${e.stack || e}`);
  process.exitCode = 1;
} finally {
  await browser.close();
  server.stop();
}
if (!process.exitCode) console.log(`stage page: ok (screenshot ${path.join(out, "stage.png")})`);
