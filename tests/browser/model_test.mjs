// The dashboard's pure logic under node: reading the daemon's JSON, merging live points, the
// mean and 95 % band over seeds, building the submitted spec and placing a server error.

import assert from 'node:assert/strict';
import { test } from 'node:test';

import {
  AttemptsOf,
  ChartGroupOf,
  DurationOf,
  MergePoints,
  ReadEpisodes,
  ReadJob,
  ReadMetrics,
  ReadProgress,
  ReadStorageWait,
  StorageWaitText,
  SuccessSeries,
  TimeSeconds as ModelTimeSeconds,
} from '../../web/js/model.js';
import { MatchesSearch, SortJobs } from '../../web/js/jobs_table.js';
import {
  CellText,
  ReportCsv,
  ReportLatex,
  ReportRows,
  ReportTsv,
} from '../../web/js/report_table.js';
import { AlignSeries, ClipRate, MeanBand, MeanCi, T975, ValueAt } from '../../web/js/stats.js';
import { FormatSteps, TickLabels, TimeSeconds } from '../../web/js/util.js';

test('progress is read flat or nested and clamped to [0, 1]', () => {
  assert.deepEqual(ReadProgress({ progress: { steps_done: 50, steps_total: 200, eta_s: 3 } }), {
    done: 50,
    total: 200,
    fraction: 0.25,
    eta_s: 3,
    children: null,
  });
  assert.equal(ReadProgress({ steps_done: 300, steps_total: 200 }).fraction, 1);
  assert.equal(ReadProgress({}).fraction, null);
});

test('a job row takes variant and seed from its spec, an ablation lists them', () => {
  const target = ReadJob({
    id: 4,
    kind: 'target',
    state: 'running',
    spec: { variant: 'her', seed: 2 },
    result: { peak_success: 0.5 },
  });
  assert.equal(target.variant, 'her');
  assert.equal(target.seed, 2);
  assert.equal(target.peak_success, 0.5);
  const ablation = ReadJob({
    id: 5,
    kind: 'ablation',
    spec: { variants: ['ours', 'her'], seeds: [0, 1] },
    children: [{ id: 6 }, 7],
  });
  assert.equal(ablation.variant, 'ours, her');
  assert.equal(ablation.seed, '0, 1');
  assert.deepEqual(ablation.children, [6, 7]);
  const failed = ReadJob({
    id: 8,
    state: 'failed',
    error_reason: 'diverged',
    error_message: 'nan at step 9',
  });
  assert.deepEqual(failed.error, {
    reason: 'diverged',
    message: 'nan at step 9',
  });
});

test('metrics are read from every documented shape, sorted, non-finite values dropped', () => {
  const expected = [
    [10, 20],
    [0.5, 0.75],
  ];
  for (const body of [
    {
      series: {
        'eval/success_rate': [
          [20, 0.75],
          [10, 0.5],
          [30, null],
        ],
      },
    },
    { 'eval/success_rate': { steps: [10, 20], values: [0.5, 0.75] } },
    [
      {
        name: 'eval/success_rate',
        points: [
          { step: 10, value: 0.5 },
          { step: 20, value: 0.75 },
        ],
      },
    ],
    [
      { name: 'eval/success_rate', step: 20, value: 0.75 },
      { name: 'eval/success_rate', step: 10, value: 0.5 },
    ],
  ]) {
    assert.deepEqual(ReadMetrics(body).get('eval/success_rate'), expected, JSON.stringify(body));
  }
});

test('live points merge in step order and replace a repeated step', () => {
  const series = new Map([
    [
      'a',
      [
        [10, 30],
        [1, 3],
      ],
    ],
  ]);
  const touched = MergePoints(series, {
    points: [
      { name: 'a', step: 20, value: 2 },
      { name: 'a', step: 30, value: 4 },
      { name: 'b', step: 5, value: 'x' },
    ],
  });
  assert.deepEqual([...touched], ['a']);
  assert.deepEqual(series.get('a'), [
    [10, 20, 30],
    [1, 2, 4],
  ]);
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
  const series = new Map([
    ['train/success_rate', [[1], [0]]],
    ['eval/success_rate', [[1], [1]]],
  ]);
  assert.deepEqual(SuccessSeries(series), [[1], [1]]);
});

test('the 95 % interval uses Student t and is zero-width for one seed', () => {
  assert.equal(T975(1), 12.706);
  assert.equal(T975(100), 1.96);
  const { mean, half, n } = MeanCi([0.2, 0.4, 0.6]);
  assert.equal(n, 3);
  assert.ok(Math.abs(mean - 0.4) < 1e-12);
  assert.ok(Math.abs(half - (4.303 * 0.2) / Math.sqrt(3)) < 1e-12);
  assert.deepEqual(MeanCi([0.7]), { mean: 0.7, half: 0, n: 1 });
});

test('the band over seeds aligns them by evaluation, as the report does (issue 31)', () => {
  // Seeds end at 30011, 30096 and 30040: aligned by step, the last points would average one or
  // two seeds; by evaluation, every point is over all three.
  const seeds = [
    [
      [10000, 20005, 30011],
      [0.2, 0.3, 0.3],
    ],
    [
      [10040, 20050, 30096],
      [0.1, 0.4, 0.4],
    ],
    [
      [10020, 20030, 30040],
      [0.3, 0.5, 0.3],
    ],
  ];
  const band = MeanBand(seeds, true);
  assert.deepEqual(band.n, [3, 3, 3]);
  assert.equal(band.steps.length, 3);
  assert.ok(Math.abs(band.steps[2] - (30011 + 30096 + 30040) / 3) < 1e-3);
  assert.ok(
    Math.abs(band.mean[2] - 1 / 3) < 1e-12,
    `the final mean is the 3-seed final: ${band.mean[2]}`,
  );
  assert.ok(
    band.lower[2] < band.mean[2] && band.upper[2] > band.mean[2],
    'a band, not a collapsed one',
  );
  // A seed that is behind shortens the mean: it never shows a point over fewer seeds.
  const behind = MeanBand([seeds[0], [[10040], [0.1]]]);
  assert.deepEqual(behind.n, [2]);
  assert.ok(
    ValueAt(
      [
        [0, 10],
        [0, 1],
      ],
      5,
    ) === 0.5,
  );
  assert.deepEqual(
    AlignSeries([
      [
        [1, 3],
        [10, 30],
      ],
      [
        [2, 3],
        [20, 31],
      ],
    ]),
    [
      [1, 2, 3],
      [10, null, 30],
      [null, 20, 31],
    ],
  );
});

test("a rate's interval is cut to [0, 1] by one rule", () => {
  const band = MeanBand(
    [
      [[0], [0]],
      [[0], [1]],
      [[0], [1]],
    ],
    true,
  );
  assert.ok(Math.abs(band.mean[0] - 2 / 3) < 1e-12);
  assert.deepEqual([band.lower[0], band.upper[0]], [0, 1]);
  assert.ok(
    MeanBand([
      [[0], [0]],
      [[0], [1]],
      [[0], [1]],
    ]).lower[0] < 0,
    'a length is not cut',
  );
  assert.deepEqual([ClipRate(-0.29), ClipRate(1.48), ClipRate(0.5)], [0, 1, 0.5]);
  // The report table: "33.3 % [-29.2 %, 95.8 %]" reads "33.3 % [0.0 %, 95.8 %]".
  const stat = { n: 3, mean: 1 / 3, ci95: [-0.292, 0.958] };
  assert.equal(CellText(stat, 'final_success'), '33.3 % [0.0 %, 95.8 %]');
  assert.equal(
    CellText({ n: 3, mean: 40, ci95: [-87, 167] }, 'mean_episode_length'),
    '40 [-87, 167]',
  );
});

test('the report table goes out as CSV, LaTeX and tab-separated text', () => {
  const body = {
    variants: {
      ours: { runs: 2, seeds: [1, 0], final_success: { n: 2, mean: 0.5, ci95: [-1, 2] } },
    },
    paper: { seeds: 5, results: [{ variant: 'ours', peak_average_success: 0.911 }] },
    finished: 2,
    total: 2,
  };
  const table = ReportRows(body);
  assert.deepEqual(table.columns.slice(0, 1), ['variant']);
  const csv = ReportCsv(table).split('\n');
  assert.match(csv[0], /^variant,runs,seeds/);
  assert.match(csv[1], /^ours,2,"0, 1",/);
  assert.match(csv[1], /50\.0 % \[0\.0 %, 100\.0 %\]/);
  const tex = ReportLatex(table);
  assert.match(tex, /\\begin\{tabular\}\{lrrrr\}/);
  assert.match(tex, /ours & 2 & 0, 1 & 50\.0 \\% \[0\.0 \\%, 100\.0 \\%\] & 91\.1 \\%/);
  assert.equal(ReportTsv(table).split('\n')[1].split('\t')[0], 'ours');
});

test('every attempt is read from the log, retries counted', () => {
  const log = [
    { message: 'submitted', time: 1 },
    { message: 'attempt 1 started by local:1:0', time: 2 },
    { message: 'failed: checkpoint 4: file gone', time: 3 },
    { message: 'retried', time: 4 },
    { message: 'attempt 1 started by local:1:1', time: 5 },
    { message: 'failed: checkpoint 4: file gone', time: 6 },
  ];
  const attempts = AttemptsOf(log);
  assert.equal(attempts.length, 2);
  assert.deepEqual(
    attempts.map((a) => [a.round, a.attempt, a.outcome]),
    [
      [0, 1, 'failed'],
      [1, 1, 'failed'],
    ],
  );
  assert.equal(attempts[1].message, 'checkpoint 4: file gone');
});

test('search matches ids and seeds exactly; seeds sort with ablation rows present', () => {
  const Job = (id, seed, kind = 'target') => ({
    id,
    seed,
    kind,
    name: '',
    preset: 'smoke',
    variant: 'ours',
    state: 'succeeded',
    progress: {},
  });
  const jobs = [
    Job(1, 5),
    Job(12, 0),
    Job(21, '2, 0, 1', 'ablation'),
    Job(3, '9007199254740993'),
    Job(4, ''),
  ];
  assert.deepEqual(
    jobs.filter((j) => MatchesSearch(j, '#1')).map((j) => j.id),
    [1],
  );
  assert.deepEqual(
    jobs.filter((j) => MatchesSearch(j, '12')).map((j) => j.id),
    [12],
  );
  assert.deepEqual(
    jobs.filter((j) => MatchesSearch(j, '5 ours')).map((j) => j.id),
    [1],
  );
  assert.deepEqual(
    SortJobs(jobs, 'seed', false).map((j) => j.id),
    [12, 21, 1, 3, 4],
  );
  assert.deepEqual(
    SortJobs(jobs, 'seed', true).map((j) => j.id),
    [3, 1, 21, 12, 4],
  );
});

test('zoomed-in tick labels keep neighbouring ticks apart', () => {
  assert.deepEqual(TickLabels([29400, 29410, 29420], FormatSteps), ['29.40k', '29.41k', '29.42k']);
  assert.deepEqual(TickLabels([0, 10000, 20000], FormatSteps), ['0', '10k', '20k']);
});

test('recorded episodes are read whether wrapped, stringified or bare', () => {
  const recording = { task: 'NeedleReach', steps: [{ tip_pos: [0, 0, 0] }] };
  const episodes = ReadEpisodes({
    episodes: [{ id: 3, data: JSON.stringify(recording) }, recording, { id: 9 }],
  });
  assert.equal(episodes.length, 2);
  assert.equal(episodes[0].id, 3);
  assert.equal(episodes[0].task, 'NeedleReach');
  assert.equal(episodes[1].steps.length, 1);
});

test('JSON integers beyond 2^53 are kept exact as strings, everything else as JSON.parse reads it', async () => {
  const { ParseJson } = await import('../../web/js/api.js');
  const text =
    '{"seed":6840123409045651457,"small":12,"neg":-9223372036854775807,"f":1.5e300,' +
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
  assert.equal(
    DispositionFilename('attachment; filename="needlerl-job1-step3016-latest.ckpt"'),
    'needlerl-job1-step3016-latest.ckpt',
  );
  assert.equal(
    DispositionFilename('attachment; filename*=UTF-8\'\'a%20b.ckpt; filename="x"'),
    'a b.ckpt',
  );
  assert.equal(DispositionFilename('attachment; filename=plain.bin'), 'plain.bin');
  assert.equal(DispositionFilename(null), '');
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
  const clock = WallClock([
    [100, 200],
    [1, 3],
  ]);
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

test('times are read as the API writes them, RFC 3339 strings, and durations from them', () => {
  assert.equal(ModelTimeSeconds, TimeSeconds, 'one function reads every time');
  assert.equal(TimeSeconds('2023-11-14T22:13:20.250+00:00'), 1700000000.25);
  // Unix seconds, as the daemon wrote times before issue 28 (a page open across the upgrade).
  assert.equal(TimeSeconds(1700000000.5), 1700000000.5);
  assert.equal(
    DurationOf({ state: 'succeeded', started_at: '2023-11-14T22:13:20Z', finished_at: 1700000090 }),
    90,
  );
  assert.equal(TimeSeconds('2025-01-02T03:04:05.678Z'), 1735787045.678);
  assert.equal(TimeSeconds(null), null);
  assert.equal(TimeSeconds('yesterday'), null);
  const job = ReadJob({
    id: 1,
    kind: 'prior',
    state: 'succeeded',
    created_at: '2025-01-02T03:04:00.000Z',
    started_at: '2025-01-02T03:04:05.000Z',
    finished_at: '2025-01-02T03:05:35.500Z',
  });
  assert.equal(DurationOf(job), 90.5);
  const running = ReadJob({
    id: 2,
    kind: 'prior',
    state: 'running',
    started_at: '2025-01-02T03:04:05.000Z',
  });
  assert.equal(DurationOf(running, TimeSeconds('2025-01-02T03:04:15.000Z')), 10);
  assert.equal(
    DurationOf(ReadJob({ id: 3, kind: 'prior', state: 'queued', started_at: null })),
    null,
  );
});

test('what a job waits for while the disk cannot take writes is read and said', () => {
  const raw = {
    id: 4,
    kind: 'prior',
    state: 'running',
    waiting_for_storage: {
      code: 'storage_unwritable',
      message: 'attempt a readonly database',
      since: '2025-01-02T03:04:05.000Z',
    },
  };
  const wait = ReadJob(raw).storage_wait;
  assert.deepEqual(wait, { ...raw.waiting_for_storage });
  assert.equal(
    StorageWaitText(wait),
    'the data directory is read-only (attempt a readonly database)',
  );
  assert.equal(
    StorageWaitText(ReadStorageWait({ code: 'storage_full', message: '' })),
    'the data directory is full',
  );
  assert.equal(ReadJob({ ...raw, waiting_for_storage: null }).storage_wait, null);
  assert.equal(ReadJob({ id: 5, kind: 'prior', state: 'running' }).storage_wait, null);
});
