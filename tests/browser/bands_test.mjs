// The compare view of an ablation, on answers the test controls (the page's API requests for one
// made-up ablation are fulfilled by the test, so the values and the moment a run ends are known):
// a 3-seed band stays inside [0, 1] with each seed drawn thin and n on hover; a variant with fewer
// than 3 seeds is warned about; a line at 0 % is drawn clear of the axis; new points are added in
// place, so a zoom survives the refresh; the side list follows a run that ends.

import assert from 'node:assert/strict';

import { BrowserSession, WaitFor } from './harness.mjs';

const session = BrowserSession({ workers: 1 });

const kStudy = 9000;
// Three seeds of 'ours' at 0 %, 100 % and 100 % (Student's t puts the raw band far outside
// [0, 1]), and one seed of 'her' at 0 % throughout.
const kRuns = [
  { id: 9001, variant: 'ours', seed: 0, value: 0 },
  { id: 9002, variant: 'ours', seed: 1, value: 1 },
  { id: 9003, variant: 'ours', seed: 2, value: 1 },
  { id: 9004, variant: 'her', seed: 0, value: 0 },
];

function Job(id, kind, state, spec, extra = {}) {
  return {
    id,
    kind,
    name: '',
    state,
    priority: 0,
    parent_id: kind === 'ablation' ? null : kStudy,
    attempts: 1,
    interrupted: false,
    max_attempts: 3,
    cancel_requested: false,
    progress: { steps_done: 0, steps_total: 10000, fraction: 0, eta_s: null },
    spec,
    result: {},
    error: null,
    created_at: '2023-11-14T22:13:20.000Z',
    started_at: '2023-11-14T22:13:20.000Z',
    finished_at: null,
    updated_at: '2023-11-14T22:13:20.000Z',
    ...extra,
  };
}

// Fulfils the page's requests about the made-up study; each curves answer has one evaluation
// more than the last (every 1000 steps), and `world.ended` runs are reported succeeded.
async function FakeStudy(page, url, world) {
  const State = (run) => (world.ended.has(run.id) ? 'succeeded' : 'running');
  const RunJob = (run) =>
    Job(run.id, 'target', State(run), {
      kind: 'target',
      variant: run.variant,
      seed: run.seed,
    });
  const study = () =>
    Job(
      kStudy,
      'ablation',
      'running',
      { kind: 'ablation', variants: ['ours', 'her'], seeds: [0, 1, 2] },
      { children: kRuns.map((r) => r.id) },
    );
  await page.route(`${url}/api/v1/jobs**`, async (route) => {
    const path = new URL(route.request().url()).pathname.replace('/api/v1', '');
    const Json = (body) =>
      route.fulfill({
        status: 200,
        contentType: 'application/json',
        body: JSON.stringify(body),
      });
    if (path === '/jobs') return Json({ jobs: [study(), ...kRuns.map(RunJob)], next_cursor: null });
    if (path === `/jobs/${kStudy}`) return Json(study());
    if (path === `/jobs/${kStudy}/report`)
      return Json({
        job_id: kStudy,
        state: 'running',
        variants: {},
        finished: 0,
        total: 4,
        complete: false,
      });
    if (path === `/jobs/${kStudy}/curves`) return Json(CurvesAnswer(world, State));
    const match = /^\/jobs\/(\d+)(\/metrics)?$/.exec(path);
    const run = match && kRuns.find((r) => r.id === Number(match[1]));
    if (!run) return route.continue();
    return Json(match[2] ? MetricsAnswer(world, run) : RunJob(run));
  });
}

// Every run's curve in one answer (issue 31), one evaluation more each time.
function CurvesAnswer(world, State) {
  world.answers = (world.answers || 0) + 1;
  const points = (run) =>
    Array.from({ length: 2 + world.answers }, (_, i) => [1000 * (i + 1), run.value]);
  const runs = kRuns.map((run) => ({
    id: run.id,
    variant: run.variant,
    seed: run.seed,
    state: State(run),
    series: { 'eval/success_rate': points(run) },
  }));
  return { job_id: kStudy, names: ['eval/success_rate'], max_points: 1000, runs };
}

// One run's metrics, an evaluation more every kRuns answers.
function MetricsAnswer(world, run) {
  world.answers = (world.answers || 0) + 1;
  const evaluations = 3 + Math.floor(world.answers / kRuns.length);
  const points = Array.from({ length: evaluations }, (_, i) => [1000 * (i + 1), run.value]);
  return {
    job_id: run.id,
    downsampled: false,
    max_points: 1000,
    series: { 'eval/success_rate': points },
  };
}

session.Test(
  'a 3-seed band is drawn inside [0, 1] with each seed thin and n on hover',
  async () => {
    const { page, url } = session;
    await FakeStudy(page, url, { ended: new Set() });
    await page.goto(`${url}/#/compare?ablation=${kStudy}`);
    const chart = page.locator('#compare-chart figure[data-bands="2"]');
    await chart.waitFor();
    assert.ok(Number(await chart.getAttribute('data-band-min')) >= 0, 'the band stays above 0 %');
    assert.ok(Number(await chart.getAttribute('data-band-max')) <= 1, 'the band stays below 100 %');
    assert.equal(await chart.getAttribute('data-seed-lines'), '4');
    assert.match(
      await page.locator('#compare-warning').textContent(),
      /Fewer than 3 seeds \(her\)/,
    );
    assert.match(await page.locator('#compare-seeds').textContent(), /ours: 3 seeds · her: 1 seed/);
    // The y scale reaches below 0, so her line at 0 % is drawn above the x axis.
    assert.ok(
      Number(await chart.getAttribute('data-y-min')) < 0,
      'a line at 0 % is not hidden on the axis',
    );

    // Hovering the plot reads the mean of 'ours' with its band and n.
    const over = chart.locator('.u-over');
    const box = await over.boundingBox();
    await page.mouse.move(box.x + box.width * 0.5, box.y + box.height * 0.5);
    const legend = await chart.locator('.u-legend').textContent();
    assert.match(legend, /ours \(mean\)\s*66\.7 % \[0\.0 %, 100\.0 %\] · n = 3/);
    assert.match(legend, /her \(mean\)\s*0\.0 % \[0\.0 %, 0\.0 %\] · n = 1/);
    assert.doesNotMatch(legend, /--/, 'no "--" in the legend');
    await session.Shot('compare-bands');
    await page.unroute(`${url}/api/v1/jobs**`);
  },
);

session.Test('a zoom survives the refresh, and the side list follows a run that ends', async () => {
  const { page, url } = session;
  const world = { ended: new Set() };
  await FakeStudy(page, url, world);
  await page.goto(`${url}/#/compare?ablation=${kStudy}`);
  const chart = page.locator('#compare-chart figure[data-bands="2"]');
  await chart.waitFor();
  const over = chart.locator('.u-over');
  const box = await over.boundingBox();
  await page.mouse.move(box.x + box.width * 0.3, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.6, box.y + box.height / 2, {
    steps: 5,
  });
  await page.mouse.up();
  await page.locator('#compare-chart figure[data-zoomed=true]').waitFor();
  const zoom = [await chart.getAttribute('data-x-min'), await chart.getAttribute('data-x-max')];
  const points = Number(await chart.getAttribute('data-points'));
  await page.evaluate(
    () => (window.__same_chart = document.querySelector('#compare-chart canvas')),
  );

  world.ended.add(9001);
  await WaitFor(
    'a refresh with more points',
    async () => Number(await chart.getAttribute('data-points')) > points,
    { timeout_ms: 30000 },
  );
  assert.deepEqual(
    [await chart.getAttribute('data-x-min'), await chart.getAttribute('data-x-max')],
    zoom,
  );
  assert.equal(await chart.getAttribute('data-zoomed'), 'true');
  assert.ok(
    await page.evaluate(
      () => window.__same_chart === document.querySelector('#compare-chart canvas'),
    ),
    'the chart was updated, not drawn anew',
  );
  await page
    .locator('#compare-picker [data-job-id="9001"] [data-job-state=succeeded]')
    .waitFor({ timeout: 30000 });
  assert.equal(
    await page
      .locator('#compare-picker [data-job-id="9002"] [data-job-state]')
      .getAttribute('data-job-state'),
    'running',
  );
  await page.unroute(`${url}/api/v1/jobs**`);
});
