// The runs table (issue 18) over a prior, a target trained on it and an evaluation of the prior's
// final checkpoint: lineage links (target → its prior checkpoint → the prior's job; eval → its
// checkpoint's job), replay only for the evaluation (the others point to "evaluate"), the
// evaluation's success and every run's duration, search, the variant and preset filters, sorting
// by a column heading both ways, and "compare selected" opening the compare view of the ticked rows.
// Budgets are tiny (config overrides): the test is about the page, not what is learnt.

import assert from 'node:assert/strict';

import { BrowserSession, WaitSucceeded } from './harness.mjs';

const kJobTimeoutMs = 300000;
const kTiny = {
  total_steps: 3000,
  preload_steps: 1000,
  eval_every: 1500,
  eval_episodes: 2,
  checkpoint_every: 1500,
};
const session = BrowserSession();

// The ids of the table's rows, top to bottom.
const RowIds = (page) =>
  page
    .locator('#jobs-table tbody tr[data-job-id]')
    .evaluateAll((rows) => rows.map((r) => Number(r.dataset.jobId)));

// The row of job `id` in the runs table.
const Row = (page, id) => page.locator(`#jobs-table tr[data-job-id="${id}"]`);

session.Test(
  'the runs table links lineage, searches, filters, sorts and compares the ticked rows',
  async (t) => {
    const { page, api, url } = session;
    const jobs = await SeedRuns(api, t);
    await page.goto(`${url}/#/jobs`);
    await Row(page, jobs.evaluation.id).locator('.badge[data-state=succeeded]').waitFor();
    await Row(page, jobs.target.id).locator('.badge[data-state=succeeded]').waitFor();

    await CheckLineage(page, jobs);
    await CheckReplayLinks(page, jobs);
    await CheckSuccessAndDurations(page, jobs);
    await CheckSearchAndFilters(page, api, jobs);
    await CheckSorting(page, jobs);
    await session.Shot('runs-table');
    await CheckCompareSelected(page, jobs);
  },
);

// Runs a prior, a target trained on it and an evaluation of the prior's final checkpoint to
// success; returns the three submitted jobs, the final checkpoint and the finished target and eval.
async function SeedRuns(api, t) {
  const started = Date.now();
  const prior = await api.Post('/jobs', {
    kind: 'prior',
    preset: 'smoke',
    name: 'runs prior',
    config: kTiny,
  });
  const target = await api.Post('/jobs', {
    kind: 'target',
    preset: 'smoke',
    name: 'runs target',
    prior: { job: prior.id },
    config: kTiny,
  });
  await WaitSucceeded(api, prior.id, kJobTimeoutMs);
  const listed = await api.Get(`/jobs/${prior.id}/checkpoints`);
  const final = (listed.checkpoints ?? listed).find((c) => c.kind === 'final');
  const evaluation = await api.Post('/jobs', {
    kind: 'eval',
    checkpoint: final.id,
    episodes: 2,
    record_episodes: 1,
  });
  const done = {
    target: await WaitSucceeded(api, target.id, kJobTimeoutMs),
    eval: await WaitSucceeded(api, evaluation.id, kJobTimeoutMs),
  };
  t.diagnostic(`prior, target and eval took ${((Date.now() - started) / 1000).toFixed(0)} s`);
  return { prior, target, evaluation, final, done };
}

// Lineage: the target and the eval both lead back to the prior's job, through a checkpoint.
async function CheckLineage(page, { prior, target, evaluation, final, done }) {
  const target_source = done.target.source_checkpoint;
  assert.equal(
    target_source.job_id,
    prior.id,
    `the target's source: ${JSON.stringify(target_source)}`,
  );
  assert.equal(
    await Row(page, target.id).locator('a.lineage-job').getAttribute('href'),
    `#/job/${prior.id}`,
  );
  assert.match(
    await Row(page, target.id).locator('.lineage').textContent(),
    new RegExp(`checkpoint ${target_source.id}\\b`),
  );
  assert.equal(
    await Row(page, evaluation.id).locator('a.lineage-job').getAttribute('href'),
    `#/job/${prior.id}`,
  );
  assert.match(
    await Row(page, evaluation.id).locator('.lineage').textContent(),
    new RegExp(`checkpoint ${final.id}\\b`),
  );
  assert.equal(await Row(page, prior.id).locator('.lineage').count(), 0);
}

// Replay only where episodes were recorded; the others point to "evaluate".
async function CheckReplayLinks(page, { prior, target, evaluation }) {
  assert.equal(
    await Row(page, evaluation.id).locator('a.replay-link').getAttribute('href'),
    `#/replay/${evaluation.id}`,
  );
  for (const id of [prior.id, target.id]) {
    assert.equal(
      await Row(page, id).locator('a.replay-link').count(),
      0,
      `#${id} has no episodes to replay`,
    );
    assert.equal(await Row(page, id).locator('a.evaluate-link').textContent(), 'evaluate');
  }
}

// The evaluation's success rate, and each run's duration.
async function CheckSuccessAndDurations(page, { prior, target, evaluation, done }) {
  const success = done.eval.result.success_rate;
  const cell = Row(page, evaluation.id).locator('td.success');
  assert.equal(Number(await cell.getAttribute('data-success')), success);
  assert.equal(await cell.textContent(), `${(100 * success).toFixed(1)} %`);
  for (const id of [prior.id, target.id, evaluation.id]) {
    const duration = Row(page, id).locator('td.duration');
    const seconds = Number(await duration.getAttribute('data-duration-s'));
    assert.ok(seconds > 0, `#${id} ran for ${seconds} s`);
    assert.match(await duration.textContent(), /\d s$/);
  }
}

// Search (every word must match), the preset filter and the variant filter.
async function CheckSearchAndFilters(page, api, { prior, target, evaluation, done }) {
  await page.fill('#jobs-search', 'runs target');
  assert.deepEqual(await RowIds(page), [target.id]);
  await page.fill('#jobs-search', 'eval');
  assert.deepEqual(await RowIds(page), [evaluation.id]);
  await page.fill('#jobs-search', '');

  // The preset filter: the jobs whose stored spec has that preset (the eval was submitted without
  // one, so it has the default).
  const smoke = [];
  for (const id of [prior.id, target.id, evaluation.id])
    if ((await api.Get(`/jobs/${id}`)).spec.preset === 'smoke') smoke.push(id);
  assert.ok(smoke.includes(prior.id) && smoke.includes(target.id));
  await page.selectOption('#filter-preset', 'smoke');
  assert.deepEqual((await RowIds(page)).sort(), smoke.sort());
  assert.match(page.url(), /preset=smoke/);
  await page.selectOption('#filter-preset', '');
  // The variant filter: the target's variant only.
  await page.selectOption('#filter-variant', done.target.spec.variant);
  assert.deepEqual(await RowIds(page), [target.id]);
  await page.selectOption('#filter-variant', '');
}

// Sorting by duration, longest first, then shortest first; a new column (id) sorts numbers
// largest first, and a second click turns it round.
async function CheckSorting(page, { prior, target, evaluation }) {
  const durations = async () =>
    page
      .locator('#jobs-table tbody tr[data-job-id] td.duration')
      .evaluateAll((cells) => cells.map((c) => Number(c.dataset.durationS)));
  await page.click('#jobs-table th button[data-sort=duration]');
  assert.equal(
    await page.locator('#jobs-table th:has(button[data-sort=duration])').getAttribute('aria-sort'),
    'descending',
  );
  let seen = await durations();
  assert.deepEqual(
    seen,
    [...seen].sort((a, b) => b - a),
    `longest first: ${seen}`,
  );
  await page.click('#jobs-table th button[data-sort=duration]');
  seen = await durations();
  assert.deepEqual(
    seen,
    [...seen].sort((a, b) => a - b),
    `shortest first: ${seen}`,
  );
  assert.match(page.url(), /sort=duration/);
  const by_id = [prior.id, target.id, evaluation.id].sort((a, b) => a - b);
  await page.click('#jobs-table th button[data-sort=id]');
  assert.deepEqual(await RowIds(page), [...by_id].reverse());
  await page.click('#jobs-table th button[data-sort=id]');
  assert.deepEqual(await RowIds(page), by_id);
}

// "compare selected" opens the compare view of the ticked rows.
async function CheckCompareSelected(page, { prior, target }) {
  await Row(page, prior.id).locator('input.select-job').check();
  await Row(page, target.id).locator('input.select-job').check();
  assert.equal(await page.locator('#compare-selected').textContent(), 'compare selected (2)');
  await page.click('#compare-selected');
  await page.locator('#compare-chart figure[data-series="2"]').waitFor();
  assert.match(
    page.url(),
    new RegExp(
      `#/compare\\?jobs=${Math.min(prior.id, target.id)},${Math.max(prior.id, target.id)}$`,
    ),
  );
}
