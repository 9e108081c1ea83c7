// Every page of the dashboard over a synthetic store (tests/browser/synthetic.mjs: the paper's
// 35-run study with two runs still going, a failed run, an evaluation with a recorded episode, a
// run waiting for its prior): axe-core finds no accessibility violation on any of them (issue 31
// item 12), and the screenshot set of every page at 1366×768 and 1920×1080 goes to
// ARTIFACTS_DIR/screenshots (the build's artifacts, not committed).

import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';

import { BrowserSession } from './harness.mjs';
import { kPaperVariants, Store, Study } from './synthetic.mjs';

const kViewports = [
  ['1366x768', 1366, 768],
  ['1920x1080', 1920, 1080],
];
const session = BrowserSession({ workers: 1 });

// A recorded episode as sim/env.h writes one: five steps of the tip moving over the pad.
function Recording() {
  const steps = Array.from({ length: 5 }, (_, k) => ({
    tip_pos: [0.01 * k, 0, 0.02],
    tip_yaw: 0,
    jaw_angle: 0.3,
    needle_pos: [0, 0.02, 0.001],
    needle_quat: [1, 0, 0, 0],
    reward: -1,
    success: false,
  }));
  return {
    task: 'NeedlePickAndPlace',
    grasp: 'binding',
    seed: 7,
    dt_s: 0.1,
    goal_needle: [0, 0.02, 0.001],
    goal_place: [0.02, 0.03, 0.01],
    steps,
  };
}

// The synthetic store's jobs: {study, prior, failed, evaluation, waiting}.
function Seed(daemon) {
  const store = new Store();
  const study = Study(store, {
    variants: kPaperVariants,
    seeds: 5,
    running: 2,
    success: (v, seed, k) => (v % 2 ? 0 : Math.min(1, 0.25 * k + 0.05 * seed)),
  });
  const failed = store.Job({
    kind: 'target',
    state: 'failed',
    name: 'a failed target',
    spec: { variant: 'ours', seed: 3, prior: { job: study.prior } },
    started: 100,
    finished: 90,
    error: ['io_error', 'prior checkpoint 7: file checkpoints/7/final.ckpt cannot be read'],
  });
  store.Event(failed, 'info', 'attempt 1 started by local:1:0', 100);
  store.Event(
    failed,
    'error',
    'failed: prior checkpoint 7: file checkpoints/7/final.ckpt cannot be read',
    90,
  );
  const checkpoint = store.Checkpoint(study.prior, 3000, 'latest');
  const evaluation = store.Job({
    kind: 'eval',
    state: 'succeeded',
    spec: { checkpoint, episodes: 10, record_episodes: 1 },
    started: 50,
    finished: 40,
    result: {
      success_rate: 0.4,
      mean_episode_length: 31.5,
      mean_return: -20.1,
      episodes: 10,
      checkpoint_step: 3000,
      seed_range: 'test',
    },
  });
  store.Recording(evaluation, Recording());
  const waiting = store.Job({
    kind: 'target',
    state: 'waiting',
    name: 'waits for its prior',
    spec: { variant: 'her', seed: 1, prior: { job: failed } },
    depends_on: [failed],
  });
  store.Apply(daemon);
  return {
    study: study.id,
    prior: study.prior,
    failed,
    evaluation,
    waiting,
    run: study.runs[0].id,
  };
}

// Each page: [name, route, what to wait for].
function Pages(jobs) {
  return [
    ['jobs', '#/jobs', `#jobs-table tr[data-job-id="${jobs.study}"]`],
    [
      'job-run',
      `#/job/${jobs.run}`,
      '#job-charts [data-chart=success] figure:not([data-points="0"])[data-points]',
    ],
    ['job-failed', `#/job/${jobs.failed}`, '#job-error'],
    ['job-waiting', `#/job/${jobs.waiting}`, '#job-waits'],
    ['study', `#/job/${jobs.study}`, '#job-runs tbody tr >> nth=34'],
    ['job-eval', `#/job/${jobs.evaluation}`, '#eval-result'],
    ['job-missing', '#/job/987654', '#job-not-found'],
    ['compare-study', `#/compare?ablation=${jobs.study}`, '#compare-chart figure[data-bands="7"]'],
    [
      'compare-jobs',
      `#/compare?jobs=${jobs.run},${jobs.prior}`,
      '#compare-chart figure[data-series="2"]',
    ],
    ['compare-pick', '#/compare', '#compare-picker'],
    ['replay', `#/replay/${jobs.evaluation}`, '#replay-stage[data-ready=true] canvas'],
  ];
}

session.Test(
  'every page has no accessibility violation and is photographed at both sizes',
  async (t) => {
    const { page, url, daemon } = session;
    const jobs = Seed(daemon);
    const dir = path.join(
      process.env.ARTIFACTS_DIR || '/tmp/needlerl-browser-artifacts',
      'screenshots',
    );
    fs.mkdirSync(dir, { recursive: true });
    const shots = [];
    try {
      for (const [size, width, height] of kViewports) {
        await page.setViewportSize({ width, height });
        for (const [name, route, ready] of Pages(jobs)) {
          await page.goto(`${url}/${route}`);
          await page.locator(ready).first().waitFor();
          if (size === kViewports[0][0]) await session.Accessible(`the ${name} page`);
          const sideways = await page.evaluate(
            () => document.documentElement.scrollWidth - document.documentElement.clientWidth,
          );
          assert.equal(sideways, 0, `the ${name} page at ${size} scrolls sideways`);
          const file = path.join(dir, `${size}-${name}.png`);
          await page.screenshot({ path: file, fullPage: true });
          shots.push(file);
        }
      }
    } finally {
      await page.setViewportSize({ width: 1440, height: 900 });
    }
    t.diagnostic(`${shots.length} screenshots in ${dir}`);
    assert.equal(shots.length, 2 * Pages(jobs).length);
  },
  { allow: /404/ },
);
