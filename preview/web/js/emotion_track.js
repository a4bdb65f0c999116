// The emotion modifiers of a phrase (paper Table 1, right) as the synthesis page edits them:
// intervals that follow one another from 0 to the phrase's end, each with one of the four
// emotions. Every operation returns a new track or throws an Error that says why nothing changed;
// `text()` is the "end_time emotion" file the server reads.

export const EMOTIONS = ["neutral", "happy", "angry", "sad"];
// The shortest interval an edit may leave, seconds.
export const MIN_INTERVAL = 0.02;

export class EmotionTrack {
  constructor(intervals) {
    this.intervals = intervals.map((iv) => ({ ...iv }));
  }

  // One emotion over [0, end].
  static whole(end, label = "neutral") {
    return new EmotionTrack([{ start: 0, end, label }]);
  }

  end() {
    return this.intervals.length ? this.intervals[this.intervals.length - 1].end : 0;
  }

  indexAt(t) {
    const k = this.intervals.findIndex((iv) => t < iv.end);
    return k < 0 ? this.intervals.length - 1 : k;
  }

  // Splits the interval holding t at t (both halves keep its emotion).
  split(t) {
    const k = this.indexAt(t);
    const iv = this.intervals[k];
    if (!(t - iv.start >= MIN_INTERVAL && iv.end - t >= MIN_INTERVAL)) {
      throw new Error(
        `a split at ${t.toFixed(3)} s would leave an interval shorter than ${MIN_INTERVAL * 1000} ms`,
      );
    }
    const out = this.intervals.map((x) => ({ ...x }));
    out.splice(k, 1, { ...iv, end: t }, { ...iv, start: t });
    return new EmotionTrack(out);
  }

  // Moves the boundary between intervals k − 1 and k to t, within its neighbours.
  moveBoundary(k, t) {
    if (k < 1 || k >= this.intervals.length) throw new Error(`no boundary ${k}`);
    const lo = this.intervals[k - 1].start + MIN_INTERVAL;
    const hi = this.intervals[k].end - MIN_INTERVAL;
    if (!(t >= lo && t <= hi)) {
      throw new Error(
        `the boundary cannot pass its neighbours (${lo.toFixed(3)}–${hi.toFixed(3)} s)`,
      );
    }
    const out = this.intervals.map((x) => ({ ...x }));
    out[k - 1].end = t;
    out[k].start = t;
    return new EmotionTrack(out);
  }

  // The interval `k` with emotion `label`.
  label(k, label) {
    if (!EMOTIONS.includes(label))
      throw new Error(`"${label}" is not one of ${EMOTIONS.join(", ")}`);
    const out = this.intervals.map((x) => ({ ...x }));
    out[k].label = label;
    return new EmotionTrack(out);
  }

  // Interval k joined with the next (the joined one keeps k's emotion).
  mergeNext(k) {
    if (k < 0 || k + 1 >= this.intervals.length)
      throw new Error("the last interval has nothing after it to merge with");
    const out = this.intervals.map((x) => ({ ...x }));
    out.splice(k, 2, { ...out[k], end: out[k + 1].end });
    return new EmotionTrack(out);
  }

  // The same intervals stretched to end at `end` (another phrase length).
  fitTo(end) {
    const scale = this.end() > 0 ? end / this.end() : 1;
    return new EmotionTrack(
      this.intervals.map((iv) => ({ ...iv, start: iv.start * scale, end: iv.end * scale })),
    );
  }

  // The modifiers file: "end_time emotion" lines (the last one past the phrase's end a little,
  // so rounding never leaves the last phone uncovered).
  text() {
    return (
      this.intervals
        .map(
          (iv, k) =>
            `${(k === this.intervals.length - 1 ? iv.end + 0.05 : iv.end).toFixed(4)} ${iv.label}`,
        )
        .join("\n") + "\n"
    );
  }
}
