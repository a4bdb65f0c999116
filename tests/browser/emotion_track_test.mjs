// The synthesis page's emotion track (preview/web/js/emotion_track.js), run in node: splits,
// boundary moves, labels and merges, their refusals, and the modifiers file's text (the server
// reads it in the synthesis page's browser test).
//   node tests/browser/emotion_track_test.mjs

import { EmotionTrack, MIN_INTERVAL } from "../../preview/web/js/emotion_track.js";
import { check } from "./support-checks.mjs";

const refused = (f, text) => {
  try {
    f();
  } catch (e) {
    check(e.message.includes(text), `refused with "${text}" (${e.message})`);
    return;
  }
  check(false, `refused with "${text}" (it was not)`);
};
const shape = (t) =>
  t.intervals.map((iv) => `${iv.label}:${iv.start.toFixed(2)}-${iv.end.toFixed(2)}`).join(" ");

const whole = EmotionTrack.whole(2, "happy");
check(shape(whole) === "happy:0.00-2.00", "one emotion over the phrase");
const two = whole.split(0.8).label(1, "angry");
check(shape(two) === "happy:0.00-0.80 angry:0.80-2.00", `split and labelled (${shape(two)})`);
check(shape(whole) === "happy:0.00-2.00", "edits leave the old track as it was");
check(
  two.indexAt(0.79) === 0 && two.indexAt(0.8) === 1 && two.indexAt(5) === 1,
  "the interval at a time",
);
const moved = two.moveBoundary(1, 1.1);
check(shape(moved) === "happy:0.00-1.10 angry:1.10-2.00", `boundary moved (${shape(moved)})`);
refused(() => two.moveBoundary(1, 2.5), "cannot pass its neighbours");
refused(() => two.moveBoundary(1, MIN_INTERVAL / 2), "cannot pass its neighbours");
refused(() => two.moveBoundary(0, 1), "no boundary 0");
refused(() => two.split(0.805), "shorter than");
refused(() => two.label(0, "bored"), "is not one of");
refused(() => two.mergeNext(1), "nothing after it");
const three = two.split(1.5).label(2, "sad");
check(
  shape(three.mergeNext(0)) === "happy:0.00-1.50 sad:1.50-2.00",
  `merged with the next (${shape(three.mergeNext(0))})`,
);
check(shape(two.fitTo(4)) === "happy:0.00-1.60 angry:1.60-4.00", "stretched to another length");
// The file: end times in order, the last a little past the phrase's end.
check(
  three.text() === "0.8000 happy\n1.5000 angry\n2.0500 sad\n",
  `the modifiers file (${JSON.stringify(three.text())})`,
);
if (!process.exitCode) console.log("emotion track: ok");
