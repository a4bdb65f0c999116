// The alignment editor's link to the database: saving a revision with a note, the conflict when
// someone else saved first (both versions shown; reload theirs or save mine on top), the
// revision history with restore, TextGrid import and export, and the background rebuild of the
// take's motion nodes after a save, shown until the database has caught up.

import { getJson, postJson, postForText } from "./api.js";
import { AlignmentDoc } from "./align_model.js";

const $ = (id) => document.getElementById(id);

function cell(tr, text) {
  const td = document.createElement("td");
  td.textContent = text;
  tr.appendChild(td);
  return td;
}

// Rows of the phones of `doc`, those that differ from `other` marked.
function fillVersion(table, doc, other) {
  table.replaceChildren();
  const head = document.createElement("tr");
  for (const h of ["phone", "start", "end"])
    head.appendChild(document.createElement("th")).textContent = h;
  table.appendChild(head);
  const theirs = new Set(
    other.tiers.phones.map((iv) => `${iv.label}|${iv.start.toFixed(4)}|${iv.end.toFixed(4)}`),
  );
  for (const iv of doc.tiers.phones) {
    const tr = document.createElement("tr");
    cell(tr, iv.label);
    cell(tr, iv.start.toFixed(3));
    cell(tr, iv.end.toFixed(3));
    if (!theirs.has(`${iv.label}|${iv.start.toFixed(4)}|${iv.end.toFixed(4)}`))
      tr.classList.add("differs");
    table.appendChild(tr);
  }
}

// A text file's bytes as text: UTF-16 (as Praat often writes) by its byte-order mark, else UTF-8.
function decodeText(bytes) {
  const b = new Uint8Array(bytes);
  const encoding =
    b[0] === 0xff && b[1] === 0xfe
      ? "utf-16le"
      : b[0] === 0xfe && b[1] === 0xff
        ? "utf-16be"
        : "utf-8";
  return new TextDecoder(encoding).decode(bytes);
}

function download(name, text) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([text], { type: "text/plain;charset=utf-8" }));
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 10000);
}

export class Saving {
  constructor(editor) {
    this.e = editor;
    this.job = null; // {id, revision, take} of the rebuild after the last save
    this.conflict = null; // the latest revision a refused save met
    $("author").value = localStorage.getItem("efase.author") || "";
    $("author").addEventListener("change", () =>
      localStorage.setItem("efase.author", $("author").value.trim()),
    );
    $("save-form").addEventListener("submit", (ev) => {
      ev.preventDefault();
      this.save();
    });
    $("conflict-reload").addEventListener("click", () => this.reloadTheirs());
    $("conflict-save").addEventListener("click", () => this.saveOnTop());
    $("conflict-cancel").addEventListener("click", () => $("conflict").close());
    $("history-toggle").addEventListener("click", () => {
      $("history").hidden = !$("history").hidden;
      if (!$("history").hidden) this.showHistory();
    });
    $("import").addEventListener("change", () => this.importFile());
    $("export").addEventListener("click", () => this.exportTextGrid());
  }

  takeUrl(rest = "") {
    return `/api/takes/${encodeURIComponent(this.e.state.take.id)}${rest}`;
  }

  openTake() {
    const info = this.e.state.take.info;
    this.dbState(
      info.nodes_stale
        ? "the take's motion nodes are not rebuilt from its latest alignment yet"
        : "the take's motion nodes are up to date",
      info.nodes_stale ? "stale" : "good",
    );
    if (!$("history").hidden) this.showHistory();
  }

  dbState(text, kind = "") {
    const p = $("db-state");
    p.textContent = text;
    p.className = `db-state ${kind}`;
  }

  author() {
    return $("author").value.trim();
  }

  // Saves the shown alignment on top of revision `base`.
  async save(base = this.e.state.base) {
    const { state, message } = this.e;
    if (!state.history || this.posting) return;
    const author = this.author();
    const note = $("note").value.trim();
    if (!author || !note) {
      message(
        !author
          ? "give your name as the author before saving"
          : "say in the note what you corrected",
      );
      $(!author ? "author" : "note").focus();
      return;
    }
    localStorage.setItem("efase.author", author);
    // What is posted: edits made while the request is on its way stay unsaved.
    const entry = state.history.current();
    this.posting = true;
    $("save").disabled = true;
    try {
      const r = await postJson(this.takeUrl("/alignment"), {
        base,
        author,
        description: note,
        alignment: entry.doc.toJson(),
      });
      this.saved(r, `saved revision ${r.revision}`, entry);
      $("note").value = "";
    } catch (err) {
      if (err.status === 409 && err.body && err.body.latest) {
        this.showConflict(err.body.latest, err.message, (latest) => this.save(latest.revision));
      } else if (err.status === 422 && err.body && err.body.problems) {
        message(`not saved: ${err.body.problems.map((p) => p.message).join("; ")}`);
      } else message(`not saved: ${err.message}`);
    } finally {
      this.posting = false;
      $("save").disabled = false;
    }
  }

  // After a save or restore: the new revision is the editor's base, the rebuild is followed.
  saved(r, what, entry = this.e.state.history.current()) {
    const { state, message } = this.e;
    state.base = r.revision;
    state.history.markSaved(entry);
    const about = { author: this.author(), created: "now", description: what };
    $("revision").textContent = `revision ${r.revision} by ${about.author} (${what})`;
    this.job = { id: r.job, revision: r.revision, take: state.take.id };
    this.dbState(`revision ${r.revision} saved; rebuilding the take's motion nodes…`, "busy");
    // The job may have finished before its id was known here.
    getJson("/api/jobs")
      .then((jobs) => {
        const j = jobs.find((x) => x.id === r.job);
        if (j && (j.state === "done" || j.state === "failed")) this.onJob(j);
      })
      .catch(() => {});
    message(what, "ok");
    this.e.showDoc();
    if (!$("history").hidden) this.showHistory();
  }

  // `retry(latest)` is what "save mine on top" does: the save or restore that met the conflict,
  // again on top of the latest revision.
  showConflict(latest, why, retry) {
    const { state } = this.e;
    this.conflict = { latest, retry };
    const theirs = AlignmentDoc.fromJson(latest.alignment, state.take.duration, state.phoneSet);
    const mine = state.history.doc;
    $("conflict-what").textContent = why;
    $("conflict-theirs-title").textContent =
      `Theirs: revision ${latest.revision} by ${latest.author}, ${latest.created} — ${latest.description}`;
    fillVersion($("conflict-theirs"), theirs, mine);
    fillVersion($("conflict-mine"), mine, theirs);
    $("conflict").showModal();
  }

  reloadTheirs() {
    const { latest } = this.conflict;
    $("conflict").close();
    const { state, startDoc, message } = this.e;
    startDoc(
      AlignmentDoc.fromJson(latest.alignment, state.take.duration, state.phoneSet),
      latest.revision,
      latest,
    );
    message(
      `reloaded revision ${latest.revision} by ${latest.author}; your edits were dropped`,
      "ok",
    );
  }

  async saveOnTop() {
    const { latest, retry } = this.conflict;
    $("conflict").close();
    await retry(latest);
  }

  async showHistory() {
    const { message } = this.e;
    try {
      const h = await getJson(this.takeUrl("/alignments"));
      const body = $("history").querySelector("tbody");
      body.replaceChildren();
      for (const r of [...h.revisions].reverse()) {
        const tr = document.createElement("tr");
        tr.dataset.revision = r.revision;
        cell(tr, r.revision === h.latest ? `${r.revision} (latest)` : String(r.revision));
        cell(tr, r.parent === null ? "–" : String(r.parent));
        cell(tr, r.author);
        cell(tr, r.created);
        cell(tr, r.description);
        const b = document.createElement("button");
        b.type = "button";
        b.className = "restore";
        b.textContent = "Restore";
        b.disabled = r.revision === h.latest;
        b.addEventListener("click", () => this.restore(r.revision));
        cell(tr, "").appendChild(b);
        body.appendChild(tr);
      }
      this.refreshHistoryButtons();
    } catch (err) {
      message(err.message);
    }
  }

  // Restoring replaces the alignment: not while there are unsaved edits.
  refreshHistoryButtons() {
    const h = this.e.state.history;
    const dirty = Boolean(h && h.dirty());
    for (const b of document.querySelectorAll("#history button.restore")) {
      const latest = b.closest("tr").firstChild.textContent.includes("latest");
      b.disabled = dirty || latest;
      b.title = dirty ? "save or undo your edits first" : "";
    }
  }

  async restore(revision, base = this.e.state.base) {
    const { state, startDoc, message } = this.e;
    const author = this.author();
    if (!author) {
      message("give your name as the author before restoring");
      return;
    }
    try {
      const r = await postJson(this.takeUrl(`/alignments/${revision}/restore`), { base, author });
      startDoc(
        AlignmentDoc.fromJson(r.alignment, state.take.duration, state.phoneSet),
        r.revision,
        null,
      );
      this.saved(r, `restored revision ${revision} as revision ${r.revision}`);
    } catch (err) {
      if (err.status === 409 && err.body && err.body.latest) {
        this.showConflict(err.body.latest, err.message, (latest) =>
          this.restore(revision, latest.revision),
        );
      } else message(`not restored: ${err.message}`);
    }
  }

  // "Align again": the automatic aligner's revision of the take's speech and text, on top of the
  // one shown (someone else's save since is a conflict, as for a save).
  async alignAgain(base = this.e.state.base) {
    const { state, startDoc, message } = this.e;
    if (!state.history || this.posting) return;
    if (state.history.dirty()) {
      message("save or undo your edits first: aligning again replaces what is shown");
      return;
    }
    this.posting = true;
    $("align-again").disabled = true;
    message("aligning the take's speech to its text…", "warn");
    try {
      const r = await postJson(this.takeUrl("/align"), { base });
      if (r.unchanged) {
        message(`the aligner finds what revision ${r.revision} holds; nothing saved`, "ok");
        return;
      }
      startDoc(
        AlignmentDoc.fromJson(r.alignment, state.take.duration, state.phoneSet),
        r.revision,
        null,
      );
      this.saved(r, `aligned again as revision ${r.revision}`);
      $("revision").textContent = `revision ${r.revision} by efase align auto (aligned again)`;
    } catch (err) {
      if (err.status === 409 && err.body && err.body.latest) {
        this.showConflict(err.body.latest, err.message, (latest) =>
          this.alignAgain(latest.revision),
        );
      } else message(`not aligned: ${err.message}`);
    } finally {
      this.posting = false;
      $("align-again").disabled = false;
    }
  }

  async importFile() {
    const { state, edit, message } = this.e;
    const file = $("import").files[0];
    $("import").value = "";
    if (!file || !state.history) return;
    try {
      const r = await postJson("/api/align/parse", {
        name: file.name,
        text: decodeText(await file.arrayBuffer()),
      });
      if (r.problems.length) {
        const shown = r.problems
          .slice(0, 3)
          .map((p) => (p.line ? `line ${p.line}: ${p.message}` : p.message));
        message(
          `not imported: ${file.name} has ${r.problems.length} problem(s): ${shown.join("; ")}`,
        );
        return;
      }
      const doc = AlignmentDoc.fromJson(r.alignment, state.take.duration, state.phoneSet);
      this.e.view.canvas.focus(); // the editor's keys (undo) act on the import at once
      edit(
        () => doc.checked(state.take.duration),
        `imported ${file.name} (${r.format}, ${doc.tiers.phones.length} phones)`,
      );
    } catch (err) {
      message(`not imported: ${err.message}`);
    }
  }

  async exportTextGrid() {
    const { state, message } = this.e;
    if (!state.history) return;
    try {
      const text = await postForText("/api/align/write", {
        alignment: state.history.doc.toJson(),
        format: "textgrid",
      });
      download(`${state.take.id}.TextGrid`, text);
      message(`exported ${state.take.id}.TextGrid`, "ok");
    } catch (err) {
      message(`not exported: ${err.message}`);
    }
  }

  onJob(j) {
    const job = this.job;
    if (!job || j.id !== job.id) return;
    const p = j.progress || {};
    if (j.state === "failed") {
      this.dbState(`the rebuild after revision ${job.revision} failed: ${j.message}`, "bad");
    } else if (j.state === "done") {
      this.confirmCaughtUp(job);
    } else {
      const step = p.total > 0 ? ` (${p.stage} ${p.done}/${p.total})` : "";
      this.dbState(
        `revision ${job.revision} saved; rebuilding the take's motion nodes${step}…`,
        "busy",
      );
    }
  }

  // The job is done: the take's nodes are fresh when the database says so.
  async confirmCaughtUp(job) {
    try {
      const info = await getJson(`/api/takes/${encodeURIComponent(job.take)}`);
      if (this.e.state.take.id !== job.take) return;
      if (!info.nodes_stale && info.alignment_revision === job.revision) {
        this.dbState(
          `the database has caught up: the take's motion nodes are rebuilt from revision ${job.revision}`,
          "good",
        );
      } else if (info.alignment_revision !== job.revision) {
        this.dbState(
          `the database holds revision ${info.alignment_revision} now (saved after yours)`,
          "stale",
        );
      } else {
        this.dbState(
          "the rebuild finished but the take's nodes are still stale; rebuild again from the stage",
          "stale",
        );
      }
      this.e.state.caughtUp = { revision: job.revision, stale: info.nodes_stale };
    } catch (err) {
      this.dbState(err.message, "bad");
    }
  }

  // Someone saved this take meanwhile: a save now would meet a conflict.
  onAlignment(a) {
    const { state, message } = this.e;
    if (this.posting || !state.take || a.take !== state.take.id || a.revision <= state.base) return;
    if (this.job && this.job.revision === a.revision) return;
    message(
      `revision ${a.revision} was just saved by ${a.author} (${a.description}); saving now will show both versions`,
      "warn",
    );
  }
}
