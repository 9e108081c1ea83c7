// Every file the dashboard loads, followed from web/index.html: its stylesheets and scripts,
// the import map, and each ES module's static and dynamic imports, transitively (into the npm
// libraries too). Prints the node_modules files reached; exits 1 naming any that is missing.
// The install (cmake/InstallWebLibs.cmake) ships exactly those files of the libraries, and the
// package test (tests/package/deb_test.sh) checks the package has each of them.
//   node web_imports.mjs WEB_DIR
import { existsSync, readFileSync } from 'node:fs';
import { dirname, join, normalize, relative } from 'node:path';

const root = process.argv[2];
const html = readFileSync(join(root, 'index.html'), 'utf8');
const importMap = JSON.parse(html.match(/<script type="importmap">([\s\S]*?)<\/script>/)[1]).imports;

// A bare specifier through the import map (an exact entry, else the longest "prefix/" entry).
function mapBare(specifier) {
  if (importMap[specifier]) return importMap[specifier];
  const prefix = Object.keys(importMap)
    .filter((key) => key.endsWith('/') && specifier.startsWith(key))
    .sort((a, b) => b.length - a.length)[0];
  return prefix ? importMap[prefix] + specifier.slice(prefix.length) : null;
}

// The web-root-relative path a module specifier (or, with `url`, an HTML attribute's relative
// URL) names, seen from the file `from` ('' for index.html).
function resolve(specifier, from, url = false) {
  if (/^(data:|https?:|#)/.test(specifier)) return null;
  let target = specifier;
  if (!url && !specifier.startsWith('.') && !specifier.startsWith('/')) {
    target = mapBare(specifier);
    if (!target) throw new Error(`${from || 'index.html'}: '${specifier}' is not in the import map`);
    from = '';
  }
  return normalize(target.startsWith('/') ? target.slice(1) : join(dirname(from), target));
}

const importPatterns = [
  /\bimport\s*(?:[\w$*{}\s,]+?\s*from\s*)?['"]([^'"\n]+)['"]/g,
  /\bexport\s*[\w$*{}\s,]*?\s*from\s*['"]([^'"\n]+)['"]/g,
  /\bimport\(\s*['"]([^'"\n]+)['"]\s*\)/g,
];

// A library's URL carries its version (node_modules/NAME@VERSION/...); the daemon serves it from
// node_modules/NAME/ when NAME's package.json has that version (server/http/static_files.cc), so the
// file is looked for there and the package.json must say that version.
function onDisk(path, from) {
  const m = path.match(/^node_modules\/([^@/][^@/]*)@([^/]+)\/(.*)$/);
  if (!m) return path;
  const [, name, version, rest] = m;
  const manifest = join(root, 'node_modules', name, 'package.json');
  const found = existsSync(manifest) ? JSON.parse(readFileSync(manifest, 'utf8')).version : null;
  if (found !== version) {
    missing.push(`node_modules/${name}/package.json at version ${version} (found ${found}; for ${from})`);
  }
  return join('node_modules', name, rest);
}

const seen = new Set();
const missing = [];
const queue = [];
function visit(path, from) {
  if (path === null || seen.has(path)) return;
  seen.add(path);
  if (!existsSync(join(root, onDisk(path, from)))) {
    missing.push(`${path} (imported by ${from})`);
    return;
  }
  if (path.endsWith('.js') || path.endsWith('.mjs')) queue.push(path);
}

for (const [, , value] of html.matchAll(/<(?:script|link)\b[^>]*?\b(src|href)="([^"]+)"/g)) {
  visit(resolve(value, '', true), 'index.html');
}
while (queue.length) {
  const file = queue.shift();
  const text = readFileSync(join(root, onDisk(file, file)), 'utf8');
  for (const pattern of importPatterns) {
    for (const [, specifier] of text.matchAll(pattern)) visit(resolve(specifier, file), file);
  }
}

const libraries = [...seen].filter((p) => p.startsWith('node_modules/')).sort();
for (const path of libraries) console.log(path);
if (missing.length) {
  console.error(`missing under ${relative(process.cwd(), root) || root}:\n  ${missing.join('\n  ')}`);
  process.exit(1);
}
if (!libraries.length) {
  console.error('the dashboard imports no library: web_imports.mjs no longer reads index.html right');
  process.exit(1);
}
