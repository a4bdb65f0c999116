// What the browser tests share: Chromium through playwright-core (from preview/web's npm
// packages), `efase serve` started on a free port, and checks that end the test with a message.

import { spawn } from "node:child_process";

const playwright = await import(new URL("../../preview/web/node_modules/playwright-core/index.mjs", import.meta.url));

export { fail, check } from "./support-checks.mjs";

export async function launch() {
  return playwright.chromium.launch({
    executablePath: process.env.EFASE_CHROMIUM || "/usr/bin/chromium",
    args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--autoplay-policy=no-user-gesture-required"],
  });
}

// Starts `efase serve ARGS --port 0` and resolves with {url, stop} once it prints its URL.
export function serve(efase, args) {
  return new Promise((resolve, reject) => {
    const child = spawn(efase, ["serve", ...args, "--port", "0"], { stdio: ["ignore", "pipe", "pipe"] });
    let out = "";
    let err = "";
    const timer = setTimeout(() => reject(new Error(`efase serve did not start: ${err}`)), 30000);
    child.stdout.on("data", (d) => {
      out += d;
      const m = out.match(/at (http:\/\/\S+)/);
      if (m) {
        clearTimeout(timer);
        resolve({ url: m[1], stop: () => child.kill("SIGTERM"), child });
      }
    });
    child.stderr.on("data", (d) => (err += d));
    child.on("exit", (code) => reject(new Error(`efase serve exited (${code}): ${err}`)));
  });
}
