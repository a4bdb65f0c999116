// Checks that end a node test with a message, for tests that need no browser.

export function fail(message) {
  console.error(`FAIL: ${message}`);
  process.exitCode = 1;
  throw new Error(message);
}

export function check(condition, what) {
  if (!condition) fail(what);
}
