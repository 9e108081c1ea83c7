// The compare view of a 2-variant ablation submitted from the form on a prior picked from the
// finished priors: once its runs have finished, the chart draws one mean curve with a 95 % band
// per variant, each named on the plot, and the report table has a row per variant with the paper's
// number beside ours; a guided run's job view draws its ε and lift-rate curves.
// Budgets are tiny (config overrides): the test is about the pipeline, not what is learnt.

import assert from 'node:assert/strict';

import { BrowserSession, WaitSucceeded } from './harness.mjs';

const kStudyTimeoutMs = 600000;
const kTiny = {
  total_steps: 3000,
  preload_steps: 1000,
  eval_every: 1500,
  eval_episodes: 3,
  checkpoint_every: 1500,
};
const session = BrowserSession();

session.Test('the compare view of a 2-variant ablation draws one band per variant', async (t) => {
  const { page, api, url } = session;
  const prior = await api.Post('/jobs', {
    kind: 'prior',
    preset: 'smoke',
    name: 'tiny prior',
    config: kTiny,
  });
  await WaitSucceeded(api, prior.id, kStudyTimeoutMs);

  await page.goto(`${url}/#/jobs`);
  const study = await SubmitAblationFromForm(page, api, prior.id);
  const id = study.id;
  const started = Date.now();
  await WaitSucceeded(api, id, kStudyTimeoutMs);
  t.diagnostic(`the study's 4 runs took ${((Date.now() - started) / 1000).toFixed(0)} s`);

  await page.goto(`${url}/#/compare?ablation=${id}`);
  await CheckBandsPerVariant(page);
  await CheckReportTable(page);
  await session.Shot('compare');

  // The job view of the study lists its four runs, each done.
  await page.goto(`${url}/#/job/${id}`);
  await page.locator('#job-runs tbody tr[data-state=succeeded] >> nth=3').waitFor();
  assert.equal(await page.locator('#job-runs tbody tr').count(), 4);
  await session.Shot('job-ablation');

  // A guided run ('ours') draws its ε and lift-rate curves beside the success rate.
  const runs = await Promise.all(study.children.map((c) => api.Get(`/jobs/${c.id ?? c}`)));
  const ours = runs.find((r) => r.spec.variant === 'ours');
  await page.goto(`${url}/#/job/${ours.id}`);
  for (const key of ['success', 'epsilon', 'lift']) {
    await page
      .locator(`#job-charts [data-chart=${key}] figure:not([data-points="0"])[data-points]`)
      .waitFor();
  }
  await session.Shot('job-target');
});

// Submits from the jobs view's form an ablation of 'ours' and 'her' over seeds 0 and 1 on prior
// `prior_id`, at the smoke preset and tiny budgets; checks the stored study (an ablation on that
// prior with 4 runs) and returns it.
async function SubmitAblationFromForm(page, api, prior_id) {
  await page.check('input[name=kind][value=ablation]');
  await page.locator(`#f-prior option[value="${prior_id}"]`).waitFor({ state: 'attached' });
  await page.selectOption('#f-prior', String(prior_id));
  await page.selectOption('#f-preset', 'smoke');
  for (const box of await page.locator('.field[data-field=variants] input').all()) {
    const value = await box.getAttribute('value');
    if (value === 'ours' || value === 'her') await box.check();
    else await box.uncheck();
  }
  await page.fill('#f-seeds', '0, 1');
  await page.fill('#f-config', JSON.stringify(kTiny));
  await page.click('#submit-job');
  const link = page.locator('#submit-status a');
  await link.waitFor();
  const id = Number((await link.textContent()).replace('#', ''));
  const study = await api.Get(`/jobs/${id}`);
  assert.equal(study.kind, 'ablation');
  assert.deepEqual(study.spec.prior, { job: prior_id });
  assert.equal(study.children.length, 4);
  return study;
}

// The compare chart draws one mean curve with its band per variant, each named on the plot and in
// the legend, with the seeds per variant listed.
async function CheckBandsPerVariant(page) {
  const chart = page.locator('#compare-chart figure');
  await page.locator('#compare-chart figure[data-bands]').waitFor();
  await page.locator('#report-table').waitFor();
  assert.equal(await chart.getAttribute('data-bands'), '2');
  assert.equal(await chart.getAttribute('data-series'), '2');
  assert.equal(await chart.getAttribute('data-end-labels'), '2');
  assert.ok(Number(await chart.getAttribute('data-points')) > 0);
  const legend = await page.locator('#compare-chart .u-legend').textContent();
  assert.match(legend, /ours \(mean\)/);
  assert.match(legend, /her \(mean\)/);
  assert.match(
    await page.locator('#compare-seeds').textContent(),
    /ours: 2 seeds · her: 2 seeds|her: 2 seeds · ours: 2 seeds/,
  );
}

// The report table: a row per variant, each with its seeds in order and success as a mean with
// its 95 % interval, all 4 runs finished, and the paper's peak average success (Fig. 4) in the
// column right beside our peak of the mean curve.
async function CheckReportTable(page) {
  const variants = await page
    .locator('#report-table tbody tr')
    .evaluateAll((rows) => rows.map((r) => r.dataset.variant).sort());
  assert.deepEqual(variants, ['her', 'ours']);
  for (const row of await page.locator('#report-table tbody tr').all()) {
    const cells = await row.locator('td').allTextContents();
    assert.ok(cells.includes('0, 1'), `seeds in ${cells}`);
    assert.ok(
      cells.some((c) => /^\d+\.\d % \[\d+\.\d %, \d+\.\d %\]$/.test(c)),
      `mean [CI] in ${cells}`,
    );
  }
  assert.match(await page.locator('#report-table caption').textContent(), /4 of 4 runs finished/);
  const paper = await page
    .locator('#report-table tbody tr')
    .evaluateAll((rows) =>
      Object.fromEntries(
        rows.map((r) => [r.dataset.variant, r.querySelector('td.paper').textContent]),
      ),
    );
  assert.deepEqual(paper, { her: '0.0 %', ours: '91.1 %' });
  const headings = await page
    .locator('#report-table thead th')
    .evaluateAll((ths) => ths.map((th) => th.dataset.column));
  assert.equal(
    headings[headings.indexOf('peak_of_mean_success') + 1],
    'paper',
    `columns: ${headings}`,
  );
}
