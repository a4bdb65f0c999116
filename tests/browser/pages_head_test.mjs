// The four pages load the same modules the same way: one import map, one stylesheet, one icon,
// written in each page's <head>; a page whose copy drifts would load another three.js or none.
// And every page finds its elements and shows its messages through js/page.js.
//   node tests/browser/pages_head_test.mjs

import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { check } from "./support-checks.mjs";

const web = path.join(path.dirname(fileURLToPath(import.meta.url)), "../../preview/web");
const pages = ["index.html", "editor.html", "isomap.html", "synth.html"];
const part = (html, re, what, page) => {
  const m = html.match(re);
  check(m, `${page} has its ${what}`);
  return m[0];
};
const heads = pages.map((page) => {
  const html = fs.readFileSync(path.join(web, page), "utf8");
  return {
    page,
    importMap: part(html, /<script type="importmap">[\s\S]*?<\/script>/, "import map", page),
    style: part(html, /<link rel="stylesheet"[^>]*>/, "stylesheet", page),
    icon: part(html, /<link rel="icon"[^>]*>/, "icon", page),
  };
});
for (const h of heads.slice(1)) {
  for (const key of ["importMap", "style", "icon"]) {
    check(h[key] === heads[0][key], `${h.page}'s ${key} is index.html's`);
  }
}
for (const module of ["stage.js", "editor.js", "isomap.js", "synth.js"]) {
  const js = fs.readFileSync(path.join(web, "js", module), "utf8");
  check(js.includes('from "./page.js"'), `js/${module} uses js/page.js`);
  check(
    !/^const \$ = /m.test(js) && !/^(export )?function message\(/m.test(js),
    `js/${module} has no $ or message of its own`,
  );
}
console.log(
  `ok: ${pages.length} pages share their import map, stylesheet and icon, and js/page.js`,
);
