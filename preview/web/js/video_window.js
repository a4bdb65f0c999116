// The reference camera's window beside the face (the paper's video window). Live, it shows the
// camera's latest picture a few times a second; playing a take, the take's video frame that
// goes with the marker frame on screen, found from the video's frame times (seconds from the
// take's frame 0, measured when the take was recorded).

// The last video frame captured at or before `t` seconds; -1 before the first.
export function videoFrameAt(times, t) {
  let lo = 0;
  let hi = times.length - 1;
  if (hi < 0 || t < times[0]) return -1;
  while (lo < hi) {
    const mid = (lo + hi + 1) >> 1;
    if (times[mid] <= t) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

export class VideoWindow {
  constructor(root) {
    this.root = root;
    this.img = root.querySelector("img");
    this.caption = root.querySelector(".caption");
    this.take = null; // {id, times, url(n), endedAt, ended}
    this.shown = -1;
    this.liveTimer = 0;
    this.request = 0;
  }

  // Live pictures while `on` (the stage has a camera and nothing is playing).
  live(on) {
    if (on === Boolean(this.liveTimer)) return;
    clearInterval(this.liveTimer);
    this.liveTimer = 0;
    if (!on) return;
    this.take = null;
    this.root.hidden = false;
    this.caption.textContent = "camera, live";
    const refresh = () => {
      // A picture still loading is not asked for again.
      if (this.img.dataset.loading === "1") return;
      this.img.dataset.loading = "1";
      this.img.onload = this.img.onerror = () => (this.img.dataset.loading = "0");
      this.img.src = `/api/stage/camera.jpg?t=${Date.now()}`;
    };
    refresh();
    this.liveTimer = setInterval(refresh, 200);
  }

  // The take's video; false (and the window hidden) when it has none.
  async load(id) {
    const request = ++this.request;
    this.live(false);
    this.take = null;
    this.shown = -1;
    this.lost = false;
    let v;
    try {
      const r = await fetch(`/api/takes/${encodeURIComponent(id)}/video`);
      if (!r.ok) throw new Error(`${r.status}`);
      v = await r.json();
    } catch {
      if (request === this.request) this.root.hidden = true;
      return false;
    }
    if (request !== this.request) return false;
    const url = (n) => v.frame_url.replace("{n}", String(n));
    this.take = { id, times: v.time_s, url, ended: v.ended, endedAt: v.ended_at_s };
    this.preloaded = new Map();
    this.preloadFrom(0);
    this.root.hidden = false;
    this.caption.textContent = `${id}: ${v.frames} video frames`;
    return true;
  }

  // Asks for the pictures of the next second or so from video frame `n` on, so that playback
  // finds them loaded (a few at a time, not the whole take at once).
  preloadFrom(n) {
    const t = this.take;
    for (let j = Math.max(0, n); j < Math.min(t.times.length, n + 32); ++j) {
      if (this.preloaded.has(j)) continue;
      const im = new Image();
      im.src = t.url(j);
      this.preloaded.set(j, im);
    }
    if (this.preloaded.size > 256) {
      for (const j of this.preloaded.keys()) if (j < n - 8) this.preloaded.delete(j);
    }
  }

  // Shows the video frame of marker frame `k` at `rate` Hz.
  showFrame(k, rate) {
    if (!this.take) return;
    const t = k / rate;
    const n = videoFrameAt(this.take.times, t);
    const lost = Boolean(this.take.ended) && t > this.take.endedAt;
    if (n === this.shown && lost === this.lost) return;
    this.shown = n;
    this.lost = lost;
    if (n < 0) {
      this.caption.textContent = `${this.take.id}: before the first video frame`;
      return;
    }
    this.preloadFrom(n + 1);
    this.img.src = this.take.url(n);
    this.caption.textContent = lost
      ? `${this.take.id}: no video after ${this.take.endedAt.toFixed(2)} s (${this.take.ended})`
      : `${this.take.id}: video frame ${n}`;
  }

  hide() {
    this.live(false);
    ++this.request;
    this.take = null;
    this.root.hidden = true;
  }
}
