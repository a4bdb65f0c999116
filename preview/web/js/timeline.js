// The shared timeline and player: a time ruler with labelled intervals (phones, words,
// emotions), a cursor, play / pause and scrubbing. It plays frames at their rate, driven by the
// audio clock when there is audio (so face and sound stay together) and by the wall clock
// otherwise, and calls `onFrame(index)` whenever the frame under the cursor changes.

export class Player {
  constructor(container, { onFrame }) {
    this.onFrame = onFrame;
    this.frames = 0;
    this.rate = 120;
    this.intervals = [];
    this.audio = new Audio();
    this.audio.preload = "auto";
    this.playing = false;
    this.time = 0;
    this.lastFrame = -1;
    container.classList.add("player");
    container.innerHTML = `
      <button type="button" class="play" disabled>Play</button>
      <canvas class="ruler" height="46"></canvas>
      <span class="clock">0.00 / 0.00 s</span>`;
    this.button = container.querySelector(".play");
    this.canvas = container.querySelector(".ruler");
    this.clock = container.querySelector(".clock");
    this.button.addEventListener("click", () => (this.playing ? this.pause() : this.play()));
    const seek = (e) => {
      const r = this.canvas.getBoundingClientRect();
      this.seek(((e.clientX - r.left) / r.width) * this.duration());
    };
    this.canvas.addEventListener("pointerdown", (e) => {
      seek(e);
      const move = (m) => seek(m);
      window.addEventListener("pointermove", move);
      window.addEventListener("pointerup", () => window.removeEventListener("pointermove", move), {
        once: true,
      });
    });
    this.audio.addEventListener("ended", () => this.pause());
    const loop = () => {
      this.tick();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  duration() {
    return this.frames / this.rate;
  }

  // A clip: `frames` at `rate`, optional audio URL, optional intervals [{start, end, label}].
  load({ frames, rate, audioUrl = null, intervals = [] }) {
    this.pause();
    this.frames = frames;
    this.rate = rate;
    this.intervals = intervals;
    this.hasAudio = Boolean(audioUrl);
    this.clip = (this.clip || 0) + 1;
    // The same sound again (another take of a phrase) is not loaded again.
    if (audioUrl && audioUrl !== this.audioUrl) this.audio.src = audioUrl;
    else if (!audioUrl) this.audio.removeAttribute("src");
    this.audioUrl = audioUrl;
    this.button.disabled = frames === 0;
    this.lastFrame = -1; // the new clip's first frame is shown even at the same index
    this.seek(0);
  }

  play() {
    if (this.frames === 0) return;
    if (this.time >= this.duration()) this.seek(0);
    this.playing = true;
    this.button.textContent = "Pause";
    this.started = performance.now() - this.time * 1000;
    this.audioSeen = performance.now();
    this.playedAt = this.audioSeen;
    this.audioTime = -1;
    if (this.hasAudio) {
      this.audio.currentTime = this.time;
      const clip = this.clip;
      this.audio.play().catch((e) => {
        // A pause or another clip interrupts a pending play (AbortError): nothing is wrong. Any
        // other refusal (no sound device, autoplay rules): this clip plays on the wall clock.
        if (e.name !== "AbortError" && clip === this.clip) this.hasAudio = false;
      });
    }
  }

  pause() {
    this.playing = false;
    this.button.textContent = "Play";
    if (this.hasAudio) this.audio.pause();
  }

  seek(t) {
    this.time = Math.max(0, Math.min(t, this.duration()));
    this.started = performance.now() - this.time * 1000;
    if (this.hasAudio) this.audio.currentTime = this.time;
    this.show();
  }

  tick() {
    if (this.playing) {
      const now = performance.now();
      let t = (now - this.started) / 1000;
      if (
        this.hasAudio &&
        !this.audio.paused &&
        this.audio.readyState < 3 &&
        now - this.playedAt < 1000
      ) {
        // The sound is still loading: face and sound start together (for up to a second).
        t = this.time;
        this.started = now - t * 1000;
        this.audioSeen = now;
      } else if (this.hasAudio && !this.audio.paused) {
        // The audio clock leads while it runs; when it stalls (no sound device) for a quarter
        // second the wall clock goes on, so the face never freezes.
        if (this.audio.currentTime !== this.audioTime) {
          this.audioTime = this.audio.currentTime;
          this.audioSeen = now;
        }
        if (now - (this.audioSeen ?? now) < 250) {
          t = this.audio.currentTime;
          this.started = now - t * 1000;
        }
      }
      this.time = Math.min(t, this.duration());
      if (this.time >= this.duration()) this.pause();
      this.show();
    }
  }

  show() {
    const frame = Math.min(this.frames - 1, Math.floor(this.time * this.rate));
    if (frame >= 0 && frame !== this.lastFrame) {
      this.lastFrame = frame;
      this.onFrame(frame);
    }
    this.clock.textContent = `${this.time.toFixed(2)} / ${this.duration().toFixed(2)} s`;
    this.drawRuler();
  }

  drawRuler() {
    const c = this.canvas;
    const w = (c.width = c.clientWidth || 600);
    const h = c.height;
    const g = c.getContext("2d");
    g.fillStyle = "#2a2f35";
    g.fillRect(0, 0, w, h);
    const d = this.duration() || 1;
    g.font = "11px sans-serif";
    for (const iv of this.intervals) {
      const x0 = (iv.start / d) * w;
      const x1 = (iv.end / d) * w;
      g.fillStyle = "#3a424b";
      g.fillRect(x0, 18, Math.max(1, x1 - x0 - 1), h - 18);
      g.fillStyle = "#cfd6dd";
      if (x1 - x0 > 14) g.fillText(iv.label, x0 + 2, h - 8);
    }
    g.fillStyle = "#8b949e";
    const step = d > 20 ? 5 : d > 5 ? 1 : 0.5;
    for (let t = 0; t <= d; t += step) {
      const x = (t / d) * w;
      g.fillRect(x, 0, 1, 8);
      g.fillText(t.toFixed(step < 1 ? 1 : 0), x + 2, 12);
    }
    g.fillStyle = "#ff6b57";
    g.fillRect((this.time / d) * w - 1, 0, 2, h);
  }
}
