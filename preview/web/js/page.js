// What every page shares: finding its elements by id, and its status line (#message).

export const $ = (id) => document.getElementById(id);

// Shows `text` in the page's #message line ("" clears it), as `kind`: "bad" (the default),
// "ok" or "warn".
export function message(text, kind = "bad") {
  const m = $("message");
  m.textContent = text || "";
  m.className = `message ${kind}`;
}
