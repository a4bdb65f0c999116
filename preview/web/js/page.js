// What every page shares: finding its elements by id, and its status line (#message).

export const $ = (id) => document.getElementById(id);

// Shows `text` in the page's #message line ("" clears it), as `kind`: "bad" (the default),
// "ok" or "warn".
export function message(text, kind = "bad") {
  const m = $("message");
  m.textContent = text || "";
  m.className = `message ${kind}`;
}

// The page's #connection pill: whether its event stream is open (api.js subscribe's onOpen).
export function showConnection(open) {
  const pill = $("connection");
  pill.textContent = open ? "connected" : "reconnecting";
  pill.className = `pill ${open ? "on" : "off"}`;
}

// The shared 3D face view in #face, loaded on first need so that three.js holds up neither the
// page nor its first requests. Returns a function that loads it (once) and resolves to it;
// `setUp(face)` runs when it is made. A failure to load is shown in #message.
export function lazyFaceView(setUp = () => {}) {
  let ready = null;
  return () => {
    ready ??= import("./face_view.js").then(({ FaceView }) => {
      const face = new FaceView($("face"));
      setUp(face);
      return face;
    });
    ready.catch((e) => message(`the face view: ${e.message}`));
    return ready;
  };
}
