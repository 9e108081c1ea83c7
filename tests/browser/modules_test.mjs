// The dashboard's modules as files: their import graph has no cycle, and the import map pins the
// lockfile's library versions.

import assert from 'node:assert/strict';
import { test } from 'node:test';

test("no two of the page's modules import each other, directly or not", async () => {
  const fs = await import('node:fs');
  const dir = new URL('../../web/js/', import.meta.url);
  const graph = new Map();
  for (const file of fs.readdirSync(dir).filter((f) => f.endsWith('.js'))) {
    const text = fs.readFileSync(new URL(file, dir), 'utf8');
    graph.set(
      file,
      [...text.matchAll(/^(?:import|export)[^;]*?from '\.\/([\w.]+)'/gms)].map((m) => m[1]),
    );
  }
  const Reach = (from, seen = new Set()) => {
    for (const to of graph.get(from) || []) if (!seen.has(to)) (seen.add(to), Reach(to, seen));
    return seen;
  };
  for (const file of graph.keys())
    assert.ok(
      !Reach(file).has(file),
      `${file} imports itself through ${[...Reach(file)].join(', ')}`,
    );
  assert.ok(
    graph.get('charts.js').includes('chart_export.js') &&
      !Reach('chart_export.js').has('charts.js'),
  );
});

test("the import map's library versions are the lockfile's (the daemon serves no other)", async () => {
  const fs = await import('node:fs');
  const web = new URL('../../web/', import.meta.url);
  const html = fs.readFileSync(new URL('index.html', web), 'utf8');
  const lock = JSON.parse(fs.readFileSync(new URL('package-lock.json', web), 'utf8'));
  const named = [...html.matchAll(/node_modules\/([a-z0-9._-]+)@([0-9][^/"]*)\//g)];
  assert.ok(named.length >= 3, `versioned library URLs in index.html: ${named.length}`);
  for (const [, name, version] of named) {
    assert.equal(version, lock.packages[`node_modules/${name}`]?.version, `${name} in index.html`);
  }
  assert.doesNotMatch(html, /node_modules\/[a-z0-9._-]+\//, 'every library URL names its version');
});
