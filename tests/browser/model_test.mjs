// The dashboard's pure logic under node: reading the daemon's JSON, merging live points, the
// mean and 95 % band over seeds, building the submitted spec and placing a server error.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import { ChartGroupOf, DurationOf, MergePoints, ReadEpisodes, ReadJob, ReadMetrics, ReadProgress,
         SuccessSeries, TimeSeconds } from '../../web/js/model.js';
import { BuildSpec, FieldFor, ParseSeeds } from '../../web/js/spec.js';
import { AlignSeries, MeanBand, MeanCi, T975, ValueAt } from '../../web/js/stats.js';

test('progress is read flat or nested and clamped to [0, 1]', () => {
  assert.deepEqual(ReadProgress({ progress: { steps_done: 50, steps_total: 200, eta_s: 3 } }),
                   { done: 50, total: 200, fraction: 0.25, eta_s: 3, children: null });
  assert.equal(ReadProgress({ steps_done: 300, steps_total: 200 }).fraction, 1);
  assert.equal(ReadProgress({}).fraction, null);
});

test('times are read as the API writes them, RFC 3339 strings, and durations from them', () => {
  assert.equal(TimeSeconds('2025-01-02T03:04:05.678Z'), 1735787045.678);
  assert.equal(TimeSeconds(null), null);
  assert.equal(TimeSeconds('yesterday'), null);
  const job = ReadJob({ id: 1, kind: 'prior', state: 'succeeded', created_at: '2025-01-02T03:04:00.000Z',
                        started_at: '2025-01-02T03:04:05.000Z', finished_at: '2025-01-02T03:05:35.500Z' });
  assert.equal(DurationOf(job), 90.5);
  const running = ReadJob({ id: 2, kind: 'prior', state: 'running', started_at: '2025-01-02T03:04:05.000Z' });
  assert.equal(DurationOf(running, TimeSeconds('2025-01-02T03:04:15.000Z')), 10);
  assert.equal(DurationOf(ReadJob({ id: 3, kind: 'prior', state: 'queued', started_at: null })), null);
});

test('a job row takes variant and seed from its spec, an ablation lists them', () => {
  const target = ReadJob({ id: 4, kind: 'target', state: 'running',
                           spec: { variant: 'her', seed: 2 }, result: { peak_success: 0.5 } });
  assert.equal(target.variant, 'her');
  assert.equal(target.seed, 2);
  assert.equal(target.peak_success, 0.5);
  const ablation = ReadJob({ id: 5, kind: 'ablation', spec: { variants: ['ours', 'her'], seeds: [0, 1] },
                             children: [{ id: 6 }, 7] });
  assert.equal(ablation.variant, 'ours, her');
  assert.equal(ablation.seed, '0, 1');
  assert.deepEqual(ablation.children, [6, 7]);
  const failed = ReadJob({ id: 8, state: 'failed', error_reason: 'diverged', error_message: 'nan at step 9' });
  assert.deepEqual(failed.error, { reason: 'diverged', message: 'nan at step 9' });
});

test('metrics are read from every documented shape, sorted, non-finite values dropped', () => {
  const expected = [[10, 20], [0.5, 0.75]];
  for (const body of [
    { series: { 'eval/success_rate': [[20, 0.75], [10, 0.5], [30, null]] } },
    { 'eval/success_rate': { steps: [10, 20], values: [0.5, 0.75] } },
    [{ name: 'eval/success_rate', points: [{ step: 10, value: 0.5 }, { step: 20, value: 0.75 }] }],
    [{ name: 'eval/success_rate', step: 20, value: 0.75 }, { name: 'eval/success_rate', step: 10, value: 0.5 }],
  ]) {
    assert.deepEqual(ReadMetrics(body).get('eval/success_rate'), expected, JSON.stringify(body));
  }
});

test('live points merge in step order and replace a repeated step', () => {
  const series = new Map([['a', [[10, 30], [1, 3]]]]);
  const touched = MergePoints(series, { points: [{ name: 'a', step: 20, value: 2 }, { name: 'a', step: 30, value: 4 },
                                                 { name: 'b', step: 5, value: 'x' }] });
  assert.deepEqual([...touched], ['a']);
  assert.deepEqual(series.get('a'), [[10, 20, 30], [1, 2, 4]]);
  MergePoints(series, { step: 40, values: { a: 5, c: 1 } });
  assert.deepEqual(series.get('a')[0], [10, 20, 30, 40]);
  assert.deepEqual(series.get('c'), [[40], [1]]);
});

test('metric names go to their charts; the eval success series is preferred', () => {
  assert.equal(ChartGroupOf('eval/success_rate'), 'success');
  assert.equal(ChartGroupOf('eval/episode_length'), 'length');
  assert.equal(ChartGroupOf('train/critic_loss'), 'loss');
  assert.equal(ChartGroupOf('train/q_mean'), 'q');
  assert.equal(ChartGroupOf('train/epsilon'), 'epsilon');
  assert.equal(ChartGroupOf('perf/env_steps_per_s'), 'other');
  // Stage 2's own series.
  assert.equal(ChartGroupOf('train/mean_q'), 'q');
  assert.equal(ChartGroupOf('train/prior_q'), 'q');
  assert.equal(ChartGroupOf('train/q_filter_kept'), 'other');
  assert.equal(ChartGroupOf('train/bc_loss'), 'loss');
  assert.equal(ChartGroupOf('eval/lift_rate'), 'lift');
  assert.equal(ChartGroupOf('preload/lift_rate'), 'lift');
  const series = new Map([['train/success_rate', [[1], [0]]], ['eval/success_rate', [[1], [1]]]]);
  assert.deepEqual(SuccessSeries(series), [[1], [1]]);
});

test('the 95 % interval uses Student t and is zero-width for one seed', () => {
  assert.equal(T975(1), 12.706);
  assert.equal(T975(100), 1.96);
  const { mean, half, n } = MeanCi([0.2, 0.4, 0.6]);
  assert.equal(n, 3);
  assert.ok(Math.abs(mean - 0.4) < 1e-12);
  assert.ok(Math.abs(half - 4.303 * 0.2 / Math.sqrt(3)) < 1e-12);
  assert.deepEqual(MeanCi([0.7]), { mean: 0.7, half: 0, n: 1 });
});

test('the band over seeds interpolates curves evaluated at different steps', () => {
  assert.equal(ValueAt([[0, 10], [0, 1]], 5), 0.5);
  assert.equal(ValueAt([[0, 10], [0, 1]], 11), null);
  const band = MeanBand([[[0, 10], [0, 1]], [[0, 5, 10], [0, 1, 1]]]);
  assert.deepEqual(band.steps, [0, 5, 10]);
  assert.deepEqual(band.mean, [0, 0.75, 1]);
  assert.deepEqual(band.n, [2, 2, 2]);
  assert.ok(band.lower[1] < 0.75 && band.upper[1] > 0.75);
  assert.equal(band.lower[2], 1);
  assert.deepEqual(MeanBand([[[0], [1]], [[5], [1]]], 2).steps, []);
  assert.deepEqual(AlignSeries([[[1, 3], [10, 30]], [[2, 3], [20, 31]]]),
                   [[1, 2, 3], [10, null, 30], [null, 20, 31]]);
});

test('the form builds the spec per preset and leaves judging to the server', () => {
  assert.deepEqual(BuildSpec({ kind: 'prior', preset: 'smoke', seed: '3', name: ' a ' }).spec,
                   { kind: 'prior', name: 'a', preset: 'smoke', seed: 3 });
  assert.deepEqual(BuildSpec({ kind: 'target', preset: 'fast', seed: 'x', variant: 'her', prior: '12' }).spec,
                   { kind: 'target', preset: 'fast', seed: 'x', variant: 'her', prior: { job: 12 } });
  assert.deepEqual(BuildSpec({ kind: 'ablation', preset: 'smoke', variants: ['ours', 'her'], seeds: '0, 1', prior: '' }).spec,
                   { kind: 'ablation', preset: 'smoke', variants: ['ours', 'her'], seeds: [0, 1],
                     prior: { train: { preset: 'smoke' } } });
  assert.deepEqual(BuildSpec({ kind: 'ablation', variants: [], seeds: '2', prior: '4' }).spec.prior, { job: 4 });
  assert.deepEqual(ParseSeeds('0 1,-2 a'), [0, 1, -2, 'a']);
  assert.equal(BuildSpec({ kind: 'prior', overrides: '[1]' }).error.field, 'config');
  assert.deepEqual(BuildSpec({ kind: 'prior', overrides: '{"eval_every": 5}' }).spec.config, { eval_every: 5 });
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

test('recorded episodes are read whether wrapped, stringified or bare', () => {
  const recording = { task: 'NeedleReach', steps: [{ tip_pos: [0, 0, 0] }] };
  const episodes = ReadEpisodes({ episodes: [{ id: 3, data: JSON.stringify(recording) }, recording, { id: 9 }] });
  assert.equal(episodes.length, 2);
  assert.equal(episodes[0].id, 3);
  assert.equal(episodes[0].task, 'NeedleReach');
  assert.equal(episodes[1].steps.length, 1);
});

test('JSON integers beyond 2^53 are kept exact as strings, everything else as JSON.parse reads it', async () => {
  const { ParseJson } = await import('../../web/js/api.js');
  const text = '{"seed":6840123409045651457,"small":12,"neg":-9223372036854775807,"f":1.5e300,' +
               '"s":"x 6840123409045651457 \\" 1234567890123456789","list":[9007199254740993,1]}';
  const parsed = ParseJson(text);
  assert.equal(parsed.seed, '6840123409045651457');
  assert.equal(parsed.neg, '-9223372036854775807');
  assert.equal(parsed.small, 12);
  assert.equal(parsed.f, 1.5e300);
  assert.equal(parsed.s, 'x 6840123409045651457 " 1234567890123456789');
  assert.deepEqual(parsed.list, ['9007199254740993', 1]);
  assert.deepEqual(ParseJson('{"a":[1,2]}'), { a: [1, 2] });
});

test("a download's file name is read from Content-Disposition", async () => {
  const { DispositionFilename } = await import('../../web/js/api.js');
  assert.equal(DispositionFilename('attachment; filename="needlerl-job1-step3016-latest.ckpt"'),
               'needlerl-job1-step3016-latest.ckpt');
  assert.equal(DispositionFilename("attachment; filename*=UTF-8''a%20b.ckpt; filename=\"x\""), 'a b.ckpt');
  assert.equal(DispositionFilename('attachment; filename=plain.bin'), 'plain.bin');
  assert.equal(DispositionFilename(null), '');
});

test('a success band is clamped to [0, 1]', () => {
  const band = MeanBand([[[0], [0]], [[0], [1]], [[0], [1]]], 1, [0, 1]);
  assert.ok(Math.abs(band.mean[0] - 2 / 3) < 1e-12);
  assert.deepEqual([band.lower[0], band.upper[0]], [0, 1]);
  assert.ok(MeanBand([[[0], [0]], [[0], [1]], [[0], [1]]]).lower[0] < 0, 'unclamped it leaves [0, 1]');
});

test('smoothing is a debiased EMA that skips gaps; weight 0 leaves the values', async () => {
  const { Ema } = await import('../../web/js/stats.js');
  assert.deepEqual(Ema([1, 2, 3], 0), [1, 2, 3]);
  const out = Ema([1, 2, null, 3], 0.5);
  assert.equal(out[0], 1);
  assert.ok(Math.abs(out[1] - (0.25 + 1) / 0.75) < 1e-12);
  assert.equal(out[2], null);
  assert.ok(Math.abs(out[3] - (0.5 * (0.25 + 1) + 1.5) / 0.875) < 1e-12);
});

test('wall time is interpolated from perf/wall_s, from 0 before it and at its last rate after', async () => {
  const { WallClock } = await import('../../web/js/stats.js');
  assert.equal(WallClock([[], []]), null);
  const clock = WallClock([[100, 200], [1, 3]]);
  assert.equal(clock(0), 0);
  assert.equal(clock(50), 0.5);
  assert.equal(clock(150), 2);
  assert.equal(clock(300), 5);
});

test('metric values read in their own unit', async () => {
  const { UnitOf } = await import('../../web/js/model.js');
  const { FormatValue } = await import('../../web/js/util.js');
  assert.equal(UnitOf('eval/success_rate'), 'percent');
  assert.equal(UnitOf('eval/mean_episode_length'), 'steps');
  assert.equal(UnitOf('perf/wall_s'), 'seconds');
  assert.equal(UnitOf('perf/env_steps_per_s'), 'per_second');
  assert.equal(UnitOf('perf/sample_us'), 'microseconds');
  assert.equal(UnitOf('train/critic_loss'), 'number');
  assert.equal(FormatValue('percent', 1), '100.0 %');
  assert.equal(FormatValue('seconds', 37.281), '37 s');
  assert.equal(FormatValue('steps', 12.5), '12.5 steps');
  assert.equal(FormatValue('number', null), '–');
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
