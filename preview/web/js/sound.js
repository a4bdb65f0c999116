// Playing parts of a take's audio with Web Audio: the file decoded once at its own sample rate
// (so the samples are the file's, for zero crossings too), a time range played from memory, and
// a clock that says where the sound is. When the audio clock does not run (no sound device),
// the wall clock stands in, so the play head and the face still move.

export class Sound {
  constructor() {
    this.context = null;
    this.buffer = null;
    this.source = null;
    this.playing = null; // {a, b, startedAt (context time), wallAt}
    this.onEnd = null;
  }

  // Nothing to play until the next load.
  forget() {
    this.stop();
    this.buffer = null;
  }

  // Decodes the WAV at `url`; `rate` is its sample rate (the server's X-Efase-Rate). When
  // `wanted()` is false once it is decoded (another take was asked for meanwhile), it is dropped.
  async load(url, rate, wanted = () => true) {
    this.forget();
    if (!this.context || this.context.sampleRate !== rate) {
      if (this.context) this.context.close();
      this.context = new AudioContext({ sampleRate: rate });
    }
    const response = await fetch(url, { credentials: "same-origin" });
    if (!response.ok) throw new Error(`the take's audio: HTTP ${response.status}`);
    const buffer = await this.context.decodeAudioData(await response.arrayBuffer());
    if (!wanted()) return null;
    this.buffer = buffer;
    return buffer.getChannelData(0);
  }

  // Plays [a, b) seconds; `onEnd` is called when it ends or is stopped.
  play(a, b, onEnd = null) {
    this.stop();
    if (!this.buffer || !(b > a)) return;
    this.context.resume();
    const source = this.context.createBufferSource();
    source.buffer = this.buffer;
    source.connect(this.context.destination);
    source.start(0, a, b - a);
    this.source = source;
    this.playing = { a, b, startedAt: this.context.currentTime, wallAt: performance.now() };
    this.onEnd = onEnd;
    source.onended = () => {
      if (this.source === source) this.finish();
    };
  }

  stop() {
    if (!this.source) return;
    const source = this.source;
    this.source = null;
    try {
      source.stop();
    } catch {
      // already ended
    }
    this.finish();
  }

  finish() {
    this.source = null;
    this.playing = null;
    const onEnd = this.onEnd;
    this.onEnd = null;
    if (onEnd) onEnd();
  }

  // Where the sound is now (seconds into the take), or null when nothing plays.
  time() {
    const p = this.playing;
    if (!p) return null;
    const audio = this.context.currentTime - p.startedAt;
    const wall = (performance.now() - p.wallAt) / 1000;
    // The audio clock leads; a clock that has not started a quarter second in does not run.
    const t = p.a + (audio > 0 || wall < 0.25 ? audio : wall);
    if (t >= p.b) {
      if (audio <= 0) this.stop();
      return p.b;
    }
    return t;
  }
}
