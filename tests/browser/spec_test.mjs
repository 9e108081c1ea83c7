// The submit form's pure logic under node: the kinds it offers and the fields each shows (from the
// server's kind table, read here from the schemas the server reads), the spec it builds from its
// values, and where a server error is shown.

import assert from 'node:assert/strict';
import { readFileSync } from 'node:fs';
import { test } from 'node:test';

import { StringifyJson } from '../../web/js/api.js';
import {
  BuildSpec,
  DescribeSeeds,
  FieldFor,
  FormKinds,
  ParseSeeds,
  ShownFields,
} from '../../web/js/spec.js';

// A kind's row as GET /api/v1/info's kind_table gives it: its schema's fields and required ones.
function KindRow(kind) {
  const url = new URL(`../../schema/job.${kind}.schema.json`, import.meta.url);
  const schema = JSON.parse(readFileSync(url, 'utf8'));
  return { name: kind, fields: Object.keys(schema.properties), required: schema.required };
}
const kRows = Object.fromEntries(
  ['prior', 'target', 'ablation', 'eval'].map((k) => [k, KindRow(k)]),
);
const Build = (values) => BuildSpec(values, kRows[values.kind]);

test('the form offers the kinds whose schema it can fill, showing the fields each allows', () => {
  const offered = FormKinds(Object.values(kRows)).map((row) => row.name);
  assert.deepEqual(offered, ['prior', 'target', 'ablation']); // an eval needs a checkpoint
  assert.deepEqual(ShownFields(kRows.prior), ['kind', 'name', 'preset', 'seed', 'config']);
  assert.deepEqual(ShownFields(kRows.target), [
    'kind',
    'name',
    'preset',
    'seed',
    'variant',
    'prior',
    'config',
  ]);
  assert.deepEqual(ShownFields(kRows.ablation), [
    'kind',
    'name',
    'preset',
    'prior',
    'variants',
    'seeds',
    'config',
  ]);
  assert.deepEqual(FormKinds(undefined), []);
});

test('the form builds the spec per preset and leaves judging to the server', () => {
  assert.deepEqual(Build({ kind: 'prior', preset: 'smoke', seed: '3', name: ' a ' }).spec, {
    kind: 'prior',
    name: 'a',
    preset: 'smoke',
    seed: 3,
  });
  assert.deepEqual(
    Build({
      kind: 'target',
      preset: 'fast',
      seed: 'x',
      variant: 'her',
      prior: '12',
    }).spec,
    {
      kind: 'target',
      preset: 'fast',
      seed: 'x',
      variant: 'her',
      prior: { job: 12 },
    },
  );
  assert.deepEqual(
    Build({
      kind: 'ablation',
      preset: 'smoke',
      variants: ['ours', 'her'],
      seeds: '0, 1',
      prior: '',
    }).spec,
    {
      kind: 'ablation',
      preset: 'smoke',
      variants: ['ours', 'her'],
      seeds: [0, 1],
      prior: { train: { preset: 'smoke' } },
    },
  );
  assert.deepEqual(Build({ kind: 'ablation', variants: [], seeds: '2', prior: '4' }).spec.prior, {
    job: 4,
  });
  assert.deepEqual(ParseSeeds('0 1,-2 a'), [0, 1, -2, 'a']);
  // One rule, the API's (issue 31): "3" is a count, "3," a list; big seeds stay exact.
  assert.equal(ParseSeeds('3'), 3);
  assert.deepEqual(ParseSeeds('3,'), [3]);
  assert.equal(ParseSeeds(''), undefined);
  assert.equal(DescribeSeeds('3'), '3 seeds: 0, 1, 2');
  assert.deepEqual(ParseSeeds('9007199254740993, 1'), [9007199254740993n, 1]);
  const spec = Build({ kind: 'prior', seed: '9007199254740993' }).spec;
  assert.equal(StringifyJson(spec), '{"kind":"prior","seed":9007199254740993}');
  assert.equal(Build({ kind: 'prior', overrides: '[1]' }).error.field, 'config');
  assert.deepEqual(Build({ kind: 'prior', overrides: '{"eval_every": 5}' }).spec.config, {
    eval_every: 5,
  });
});

test('a server error field finds the form field that shows it', () => {
  const known = ['seed', 'seeds', 'config', 'prior'];
  assert.equal(FieldFor('seed', known), 'seed');
  assert.equal(FieldFor('config.batch_size', known), 'config');
  assert.equal(FieldFor('seeds[1]', known), 'seeds');
  assert.equal(FieldFor('/spec/prior', known), 'prior');
  assert.equal(FieldFor('priority', known), '');
  assert.equal(FieldFor('', known), '');
});
