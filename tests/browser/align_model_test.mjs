// The alignment editor's edit model (preview/web/js/align_model.js), run in node: each edit on a
// small alignment with words, the refusals, undo and the saved mark, zero crossings.
//   node tests/browser/align_model_test.mjs

import {
  AlignmentDoc,
  EditError,
  History,
  MIN_INTERVAL_S,
  nearestZeroCrossing,
} from "../../preview/web/js/align_model.js";
import { check } from "./support-checks.mjs";

const phoneSet = new Set(["pau", "hh", "ay", "aa", "t", "d"]);
const json = {
  phones: [
    { phone: "pau", start: 0, end: 0.2 },
    { phone: "hh", start: 0.2, end: 0.3 },
    { phone: "ay", start: 0.3, end: 0.5 },
    { phone: "pau", start: 0.5, end: 1.0 },
  ],
  words: [{ word: "hi", start: 0.2, end: 0.5 }],
};
const doc = AlignmentDoc.fromJson(json, 1.2, phoneSet);
const refused = (f, text) => {
  try {
    f();
  } catch (e) {
    check(
      e instanceof EditError && e.message.includes(text),
      `refused with "${text}" (${e.message})`,
    );
    return;
  }
  check(false, `refused with "${text}" (it was not)`);
};
const times = (tier) => tier.map((iv) => `${iv.label}:${iv.start}-${iv.end}`).join(" ");

// Words become contiguous with silent gaps; back to JSON the gaps go.
check(
  times(doc.tiers.words) === ":0-0.2 hi:0.2-0.5 :0.5-1.2",
  `words filled (${times(doc.tiers.words)})`,
);
check(
  JSON.stringify(doc.toJson().words) === JSON.stringify(json.words),
  "and written back without the gaps",
);
check(
  AlignmentDoc.fromJson({ phones: json.phones }, 1.2, phoneSet).tiers.words.length === 1,
  "no words: one empty interval to add to",
);

// A phone boundary on a word boundary moves it too, and the other way round.
const moved = doc.moveBoundary("phones", 1, 0.25);
check(times(moved.tiers.phones).startsWith("pau:0-0.25 hh:0.25-0.3"), "the phone boundary moved");
check(
  times(moved.tiers.words) === ":0-0.25 hi:0.25-0.5 :0.5-1.2",
  `the word boundary with it (${times(moved.tiers.words)})`,
);
const byWord = doc.moveBoundary("words", 2, 0.45);
check(
  byWord.tiers.phones[2].end === 0.45 && byWord.tiers.phones[3].start === 0.45,
  "a word boundary moves its phone boundary",
);
check(times(doc.tiers.phones).startsWith("pau:0-0.2 hh:0.2-0.3"), "the old document is unchanged");
// Past a neighbour in either tier: refused.
refused(() => doc.moveBoundary("phones", 2, 0.2), "cannot pass its neighbour at 0.200 s");
refused(() => doc.moveBoundary("phones", 1, 0.35), "cannot pass its neighbour at 0.300 s");
refused(() => doc.moveBoundary("words", 1, 0.6), "cannot pass");
refused(() => doc.moveBoundary("phones", 4, 0.9), "no boundary 4");
// Nor closer to it than the shortest interval the server takes.
refused(
  () => doc.moveBoundary("phones", 2, 0.2 + MIN_INTERVAL_S / 2),
  "cannot pass its neighbour at 0.200 s",
);
check(
  doc.moveBoundary("phones", 2, 0.2 + 2 * MIN_INTERVAL_S).tiers.phones[1].end ===
    0.2 + 2 * MIN_INTERVAL_S,
  "10 µs from its neighbour is allowed",
);

// Adding, removing, relabelling, splitting and merging.
const added = doc.addBoundary("phones", 0.4);
check(
  times(added.tiers.phones).includes("ay:0.3-0.4 ay:0.4-0.5"),
  "a boundary cuts the phone; both parts keep it",
);
check(doc.addBoundary("words", 0.4).tiers.words[2].label === "", "a new word part is empty");
refused(() => doc.addBoundary("phones", 0.3), "a boundary at 0.300 s already");
refused(() => doc.addBoundary("phones", 1.1), "outside the phones tier");
check(
  doc.removeBoundary("phones", 2).tiers.phones[1].label === "hh",
  "removing keeps the left phone",
);
check(
  doc.removeBoundary("phones", 1).tiers.phones[0].label === "hh",
  "and the right one when the left is silence",
);
check(
  doc.relabel("phones", 2, " AA ").tiers.phones[2].label === "aa",
  "labels are trimmed and lower-cased",
);
refused(() => doc.relabel("phones", 2, "xq"), "not a phone");
refused(() => doc.relabel("words", 1, "two\nlines"), "one line");
refused(() => doc.relabel("phones", 1, "pau").relabel("phones", 2, "pau"), "only silence");
check(
  doc.split("phones", 2, 0.9).tiers.phones[2].end === 0.4,
  "a split outside the interval cuts its middle",
);
check(doc.merge("phones", 1).tiers.phones[1].end === 0.5, "merge joins with the next");
refused(() => doc.merge("phones", 3), "no next one");
refused(() => AlignmentDoc.fromJson(json, 0.8, phoneSet).checked(0.8), "after the take's");

// Undo, redo and the saved mark.
const h = new History(doc);
check(!h.dirty() && !h.canUndo(), "a fresh history is saved");
h.push(moved, "move");
check(h.dirty(), "an edit is unsaved");
const posted = h.current();
h.push(added, "add"); // made while the save was on its way
h.markSaved(posted);
check(h.dirty(), "an edit made during the save stays unsaved");
h.undo();
check(!h.dirty() && h.doc === moved, "undo back to the saved document");
h.undo();
check(h.dirty(), "undo past the save");
h.redo();
check(!h.dirty(), "redo to it");
h.undo();
h.push(added, "another");
check(h.dirty() && !h.canRedo(), "a new edit after undo drops the redo and the saved mark");
h.markSaved(posted);
check(h.dirty(), "a saved entry that was undone away marks nothing");

// Zero crossings: between samples, where the line through them crosses zero.
const rate = 1000;
const wave = Float32Array.from({ length: 100 }, (_, k) =>
  Math.sin((2 * Math.PI * (k + 0.25)) / 20),
);
const z = nearestZeroCrossing(wave, rate, 0.031);
check(Math.abs(z - 0.02975) < 2e-4, `the nearest crossing (${z})`);
check(
  nearestZeroCrossing(new Float32Array(100).fill(0.5), rate, 0.05) === 0.05,
  "none in reach: the time itself",
);

if (!process.exitCode) console.log("alignment edit model: ok");
