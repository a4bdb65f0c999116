// The alignment being edited: a phones tier and a words tier of contiguous labelled intervals,
// and the edits a linguist makes on them. Every edit returns a new document (the old one stays
// as it was, for undo) or throws an EditError whose message says why it was refused. The rules
// are the alignment module's (align/corrections.h): each interval lasts 10 µs or more,
// phones are Festival's US English set, and at least one phone is not silence. A phone
// boundary and a word boundary at the same time move together.

export const SILENCE = "pau";
const SAME_TIME_S = 1e-9;
// The shortest interval the server takes (align/alignment.h kMinIntervalSeconds).
export const MIN_INTERVAL_S = 1e-5;

export class EditError extends Error {}

const fmt = (t) => `${t.toFixed(3)} s`;

function copyTier(tier) {
  return tier.map((iv) => ({ ...iv }));
}

// The words tier as contiguous intervals over [0, duration]: gaps between words become
// intervals labelled "" (silence), as in a Praat TextGrid.
function fillWords(words, duration) {
  const out = [];
  let t = 0;
  for (const w of words) {
    if (w.start > t + SAME_TIME_S) out.push({ label: "", start: t, end: w.start });
    out.push({ label: w.word, start: w.start, end: w.end });
    t = w.end;
  }
  if (duration > t + SAME_TIME_S) out.push({ label: "", start: t, end: duration });
  return out;
}

export class AlignmentDoc {
  // `tiers`: {phones: [{label, start, end}], words: [...]}; `phoneSet`: a Set of known phones.
  constructor(tiers, phoneSet) {
    this.tiers = tiers;
    this.phoneSet = phoneSet;
  }

  // From the server's alignment JSON ({phones: [{phone, start, end, confidence?}], words:
  // [{word, ...}]}).
  static fromJson(alignment, duration, phoneSet) {
    // A phone keeps the automatic aligner's confidence until a person edits it.
    const phones = alignment.phones.map((p) =>
      typeof p.confidence === "number"
        ? { label: p.phone, start: p.start, end: p.end, confidence: p.confidence }
        : { label: p.phone, start: p.start, end: p.end },
    );
    const end = Math.max(duration, phones.length ? phones[phones.length - 1].end : 0);
    // Without words, one empty interval: word boundaries can be added to it.
    const words = fillWords(alignment.words || [], end);
    return new AlignmentDoc({ phones, words }, phoneSet);
  }

  // The server's alignment JSON: silent word intervals are left out.
  toJson() {
    const phones = this.tiers.phones.map((iv) =>
      typeof iv.confidence === "number"
        ? { phone: iv.label, start: iv.start, end: iv.end, confidence: iv.confidence }
        : { phone: iv.label, start: iv.start, end: iv.end },
    );
    const words = this.tiers.words
      .filter((iv) => iv.label.trim() !== "")
      .map((iv) => ({ word: iv.label, start: iv.start, end: iv.end }));
    return words.length ? { phones, words } : { phones };
  }

  tier(name) {
    const t = this.tiers[name];
    if (!t) throw new EditError(`no tier "${name}"`);
    return t;
  }

  // The index of the interval of `tier` holding time t (start <= t < end), or -1.
  intervalAt(name, t) {
    const tier = this.tier(name);
    let lo = 0;
    let hi = tier.length - 1;
    while (lo <= hi) {
      const mid = (lo + hi) >> 1;
      if (t < tier[mid].start) hi = mid - 1;
      else if (t >= tier[mid].end) lo = mid + 1;
      else return mid;
    }
    return -1;
  }

  // Boundary times of a tier: boundary i (1..n-1) lies between intervals i-1 and i.
  boundaryTime(name, i) {
    return this.tier(name)[i].start;
  }

  // The label as stored: phones go to lower case and must be in the phone set.
  checkLabel(name, label) {
    const text = label.trim();
    if (/[\r\n\t]/.test(label)) throw new EditError("a label is one line");
    if (name !== "phones") return text;
    const phone = text.toLowerCase();
    if (!this.phoneSet.has(phone)) {
      throw new EditError(
        `"${text}" is not a phone of Festival's US English set (${[...this.phoneSet].join(" ")})`,
      );
    }
    return phone;
  }

  // This document when it fits a take of `duration` seconds (a read file may not), else an
  // EditError.
  checked(duration) {
    const last = this.tiers.phones[this.tiers.phones.length - 1];
    if (last && last.end > duration + 1 / 120) {
      throw new EditError(`it ends at ${fmt(last.end)}, after the take's ${fmt(duration)}`);
    }
    return this.with({});
  }

  with(changes) {
    const tiers = { ...this.tiers, ...changes };
    const doc = new AlignmentDoc(tiers, this.phoneSet);
    if (!tiers.phones.some((iv) => iv.label !== SILENCE)) {
      throw new EditError("the alignment would hold only silence");
    }
    return doc;
  }

  // Moves boundary i of tier `name` to time t; a boundary of the other tier at the same time
  // moves with it.
  moveBoundary(name, i, t) {
    const tier = this.tier(name);
    if (!(i >= 1 && i < tier.length)) throw new EditError(`no boundary ${i} on the ${name} tier`);
    const old = tier[i].start;
    const changes = {};
    for (const [tname, other] of Object.entries(this.tiers)) {
      const k =
        tname === name
          ? i
          : other.findIndex((iv, j) => j > 0 && Math.abs(iv.start - old) <= SAME_TIME_S);
      if (k < 1) continue;
      const prev = other[k - 1];
      const next = other[k];
      if (t < prev.start + MIN_INTERVAL_S) {
        throw new EditError(
          `the boundary cannot pass its neighbour at ${fmt(prev.start)} (${tname} "${prev.label}" would vanish)`,
        );
      }
      if (t > next.end - MIN_INTERVAL_S) {
        throw new EditError(
          `the boundary cannot pass its neighbour at ${fmt(next.end)} (${tname} "${next.label}" would vanish)`,
        );
      }
      const copy = copyTier(other);
      copy[k - 1].end = t;
      copy[k].start = t;
      delete copy[k - 1].confidence; // a person placed it: no longer the aligner's guess
      delete copy[k].confidence;
      changes[tname] = copy;
    }
    return this.with(changes);
  }

  // Adds a boundary at time t on tier `name`: the interval holding t is cut in two; the right
  // part gets `label` (by default the same phone, or no word).
  addBoundary(name, t, label = null) {
    const tier = this.tier(name);
    const k = this.intervalAt(name, t);
    if (k < 0) throw new EditError(`${fmt(t)} is outside the ${name} tier`);
    const iv = tier[k];
    if (t - iv.start < 1e-4 || iv.end - t < 1e-4)
      throw new EditError(`there is a boundary at ${fmt(t)} already`);
    const right =
      label === null ? (name === "phones" ? iv.label : "") : this.checkLabel(name, label);
    const copy = copyTier(tier);
    copy.splice(
      k,
      1,
      { label: iv.label, start: iv.start, end: t },
      { label: right, start: t, end: iv.end },
    );
    return this.with({ [name]: copy });
  }

  // Removes boundary i: intervals i-1 and i become one, with the left one's label (or the
  // right one's when the left is silence).
  removeBoundary(name, i) {
    const tier = this.tier(name);
    if (!(i >= 1 && i < tier.length)) throw new EditError(`no boundary ${i} on the ${name} tier`);
    const left = tier[i - 1];
    const right = tier[i];
    const silent = (l) => l === "" || l === SILENCE;
    const label = silent(left.label) && !silent(right.label) ? right.label : left.label;
    const copy = copyTier(tier);
    copy.splice(i - 1, 2, { label, start: left.start, end: right.end });
    return this.with({ [name]: copy });
  }

  relabel(name, k, label) {
    const tier = this.tier(name);
    if (!(k >= 0 && k < tier.length)) throw new EditError(`no interval ${k} on the ${name} tier`);
    const copy = copyTier(tier);
    copy[k].label = this.checkLabel(name, label);
    delete copy[k].confidence;
    return this.with({ [name]: copy });
  }

  // Splits interval k at time t (its middle when t is not strictly inside it).
  split(name, k, t) {
    const iv = this.tier(name)[k];
    if (!iv) throw new EditError(`no interval ${k} on the ${name} tier`);
    const at = t > iv.start + 1e-4 && t < iv.end - 1e-4 ? t : (iv.start + iv.end) / 2;
    return this.addBoundary(name, at);
  }

  // Merges interval k with the next one.
  merge(name, k) {
    if (k + 1 >= this.tier(name).length)
      throw new EditError(`the last ${name} interval has no next one to merge with`);
    return this.removeBoundary(name, k + 1);
  }
}

// The time of the zero crossing of `samples` (at `rate`) nearest to t, within `reach_s`; t when
// there is none.
export function nearestZeroCrossing(samples, rate, t, reach_s = 0.01) {
  const at = Math.round(t * rate);
  const reach = Math.round(reach_s * rate);
  for (let d = 0; d <= reach; ++d) {
    for (const k of [at - d, at + d]) {
      if (k < 1 || k >= samples.length) continue;
      const a = samples[k - 1];
      const b = samples[k];
      if ((a < 0 && b >= 0) || (a >= 0 && b < 0)) {
        // Between the two samples, where the line through them crosses zero.
        return (k - 1 + a / (a - b)) / rate;
      }
    }
  }
  return t;
}

// Undo and redo: the documents before and after each edit, with what the edit was, and which
// of them is the saved one (undo may go back past a save: the edits are then unsaved again).
export class History {
  constructor(doc) {
    this.done = [{ doc, what: "opened" }];
    this.undone = [];
    this.savedAt = 0; // index into `done` of the saved document; -1 when it was undone away
  }
  get doc() {
    return this.done[this.done.length - 1].doc;
  }
  push(doc, what) {
    if (this.savedAt >= this.done.length) this.savedAt = -1;
    this.done.push({ doc, what });
    this.undone = [];
  }
  canUndo() {
    return this.done.length > 1;
  }
  canRedo() {
    return this.undone.length > 0;
  }
  undo() {
    if (!this.canUndo()) return null;
    const e = this.done.pop();
    this.undone.push(e);
    return e.what;
  }
  redo() {
    if (!this.canRedo()) return null;
    const e = this.undone.pop();
    this.done.push(e);
    return e.what;
  }
  // Whether the shown document differs from the saved one.
  dirty() {
    return this.savedAt !== this.done.length - 1;
  }
  // The entry shown now.
  current() {
    return this.done[this.done.length - 1];
  }
  // `entry` (the shown one by default) is now the saved one; when it is no longer among the
  // done edits (undone meanwhile), nothing shown is saved.
  markSaved(entry = this.current()) {
    this.savedAt = this.done.indexOf(entry);
  }
}
