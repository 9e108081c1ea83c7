// The dashboard in a real browser against a real daemon: the page loads cleanly, a smoke prior
// submitted from the form appears and runs to done with a success curve and a log with its
// evaluations and checkpoints, the compare view overlays that curve, the views fit a laptop
// screen and use a wide one, the target preset offers the prior, and a bad form value shows the
// server's own validation message at the field it names.

import assert from 'node:assert/strict';
import crypto from 'node:crypto';
import fs from 'node:fs';

import { BrowserSession, WaitFor } from './harness.mjs';

const kJobTimeoutMs = 240000;
const kShortConfig = { total_steps: 6000, eval_every: 2000, checkpoint_every: 2000 };
const session = BrowserSession();
let prior_id = null;

// The id of the job the form has just submitted, once its status links to it ("#12").
async function SubmittedId(page) {
  const link = page.locator('#submit-status a');
  await link.waitFor();
  return Number((await link.textContent()).replace('#', ''));
}

session.Test('the jobs page loads with no console errors', async () => {
  const { page, url } = session;
  await page.goto(`${url}/`);
  await page.waitForSelector('#jobs-table tbody tr');
  await page.waitForSelector('#submit-form #f-preset option', {
    state: 'attached',
  });
  assert.equal(
    await page.locator('#banner').isHidden(),
    true,
    await page.locator('#banner').textContent(),
  );
  assert.match(await page.locator('#server-info').textContent(), /needlerl/);
});

session.Test(
  'a smoke prior submitted from the form appears, runs to done and draws its curve',
  async (t) => {
    const { page, api, url } = session;
    await page.goto(`${url}/#/jobs`);
    await page.check('input[name=kind][value=prior]');
    await page.selectOption('#f-preset', 'smoke');
    await page.fill('#f-seed', '0');
    // A fifth of the preset's steps, evaluated and checkpointed on the way: the form's config.
    await page.fill('#f-config', JSON.stringify(kShortConfig));
    await page.click('#submit-job');
    prior_id = await SubmittedId(page);
    assert.ok(prior_id > 0);
    const job = await api.Get(`/jobs/${prior_id}`);
    assert.equal(job.kind ?? job.spec?.kind, 'prior');
    assert.equal(job.spec.config.total_steps, kShortConfig.total_steps);

    // The row appears; record every fraction its progress bar shows until the job is done.
    const row = page.locator(`#jobs-table tr[data-job-id="${prior_id}"]`);
    await row.waitFor();
    await RecordFractions(page, prior_id);
    await page
      .locator(`#jobs-table tr[data-job-id="${prior_id}"][data-state=succeeded]`)
      .waitFor({ timeout: kJobTimeoutMs });
    const fractions = await page.evaluate(() => window.__fractions);
    t.diagnostic(
      `progress fractions shown: ${[...new Set(fractions)].map((f) => f.toFixed(2)).join(' ')}`,
    );
    assert.ok(fractions.length >= 1);
    for (let i = 1; i < fractions.length; i++)
      assert.ok(fractions[i] >= fractions[i - 1], `${fractions}`);
    assert.equal(fractions[fractions.length - 1], 1);
    assert.equal(await row.locator('.progress-text').textContent(), 'done');
    await session.Shot('jobs');

    // Its job view draws the success curve with at least one point.
    await page.click(
      `#jobs-table tr[data-job-id="${prior_id}"] a[href="#/job/${prior_id}"] >> nth=0`,
    );
    const chart = page.locator('#job-charts [data-chart=success] figure');
    await WaitFor(
      'the success chart to have points',
      async () => Number(await chart.getAttribute('data-points')) > 0,
      { timeout_ms: 20000 },
    );
    await page.locator('#job-checkpoints table').waitFor();
    await session.Shot('job');

    await CheckLogOrder(page);
    await CheckCheckpointDownload(page, api, prior_id);
  },
);

// Records in window.__fractions every fraction the progress bar of job `id`'s row shows.
async function RecordFractions(page, id) {
  await page.evaluate((job) => {
    window.__fractions = [];
    const Record = () => {
      const bar = document.querySelector(`#jobs-table tr[data-job-id="${job}"] .progress`);
      if (bar) window.__fractions.push(Number(bar.dataset.fraction));
    };
    Record();
    new MutationObserver(Record).observe(document.getElementById('jobs-table'), {
      childList: true,
      subtree: true,
    });
  }, id);
}

// The job view's log has the trainer's evaluations and checkpoints between its start and its
// end, each with its time; none is listed from the curves instead.
async function CheckLogOrder(page) {
  const log = await page.locator('#job-log li').allTextContents();
  const Index = (pattern) => log.findIndex((line) => pattern.test(line));
  const started = Index(/attempt 1 started/);
  const evaluation = Index(/info evaluation at step \d+: success \d+\.\d %, .*episode length/);
  const checkpoint = Index(/info checkpoint at step \d+ \(final\)/);
  const ended = Index(/info succeeded/);
  assert.ok(
    started >= 0 && started < evaluation && evaluation < checkpoint && checkpoint < ended,
    `the log in order: ${log.join(' | ')}`,
  );
  assert.match(log[evaluation], /^\S.* info evaluation/, 'a logged evaluation has its time');
  assert.equal(await page.locator('#job-log-evaluations').isVisible(), false);
}

// The job view's download link of job `id`'s final checkpoint hands over the stored file: same
// size and sha256.
async function CheckCheckpointDownload(page, api, id) {
  const listed = await api.Get(`/jobs/${id}/checkpoints`);
  const final = (listed.checkpoints ?? listed).find((c) => c.kind === 'final');
  assert.ok(final, 'the finished prior has a final checkpoint');
  const download_link = page.locator(
    `#job-checkpoints tr[data-checkpoint-id="${final.id}"] a.download`,
  );
  const [download] = await Promise.all([page.waitForEvent('download'), download_link.click()]);
  const bytes = fs.readFileSync(await download.path());
  assert.equal(bytes.length, final.bytes);
  assert.equal(crypto.createHash('sha256').update(bytes).digest('hex'), final.sha256);
}

session.Test("the compare view overlays a chosen job's success curve", async () => {
  const { page, url } = session;
  assert.ok(prior_id, 'needs the prior of the test before');
  await page.goto(`${url}/#/compare`);
  await page.check(`#compare-picker input[value="${prior_id}"]`);
  await page.click('#compare-picker button[type=submit]');
  const chart = page.locator('#compare-chart figure');
  await page.locator('#compare-chart figure[data-series]').waitFor();
  assert.equal(await chart.getAttribute('data-series'), '1');
  assert.equal(await chart.getAttribute('data-bands'), '0');
  assert.ok(Number(await chart.getAttribute('data-points')) > 0);
  assert.match(
    await page.locator('#compare-chart .u-legend').textContent(),
    new RegExp(`#${prior_id} prior`),
  );
  // The line is named on the plot itself, not by its colour alone.
  assert.equal(await chart.getAttribute('data-end-labels'), '1');
  await session.Shot('compare-overlay');
});

// How many of the job view's charts sit side by side in its first row.
async function ChartColumns(page) {
  return page
    .locator('#job-charts .chart-slot')
    .evaluateAll((slots) => slots.filter((s) => s.offsetTop === slots[0].offsetTop).length);
}

session.Test('the views fit a laptop screen and spread out on a wide one', async () => {
  const { page, url } = session;
  assert.ok(prior_id, 'needs the prior of the test before');
  const views = [
    ['jobs', '#/jobs', `#jobs-table tr[data-job-id="${prior_id}"]`],
    [
      'job',
      `#/job/${prior_id}`,
      '#job-charts [data-chart=success] figure:not([data-points="0"])[data-points]',
    ],
    ['compare', `#/compare?jobs=${prior_id}`, '#compare-chart figure[data-series="1"]'],
  ];
  const columns = {};
  try {
    for (const [screen, width, height] of [
      ['laptop', 1366, 768],
      ['wide', 2560, 1440],
    ]) {
      await page.setViewportSize({ width, height });
      for (const [view, route, ready] of views) {
        await page.goto(`${url}/${route}`);
        await page.locator(ready).waitFor();
        const sideways = await page.evaluate(
          () => document.documentElement.scrollWidth - document.documentElement.clientWidth,
        );
        assert.equal(sideways, 0, `the ${view} view at ${width}×${height} scrolls sideways`);
        if (view === 'job') columns[screen] = await ChartColumns(page);
        await session.Shot(`${view}-${screen}`);
      }
    }
  } finally {
    await page.setViewportSize({ width: 1440, height: 900 });
  }
  assert.ok(columns.laptop >= 2, `${columns.laptop} chart columns on a laptop`);
  assert.ok(
    columns.wide > columns.laptop,
    `${columns.wide} chart columns wide, ${columns.laptop} on a laptop`,
  );
});

session.Test('the target preset offers finished priors and submits the chosen one', async () => {
  const { page, api, url } = session;
  assert.ok(prior_id, 'needs the prior of the test before');
  await page.goto(`${url}/#/jobs`);
  await page.check('input[name=kind][value=target]');
  await page.locator(`#f-prior option[value="${prior_id}"]`).waitFor({ state: 'attached' });
  await page.selectOption('#f-prior', String(prior_id));
  await page.selectOption('#f-preset', 'smoke');
  await page.selectOption('#f-variant', 'her');
  await page.click('#submit-job');
  const target_id = await SubmittedId(page);
  const target = await api.Get(`/jobs/${target_id}`);
  await api.Call('POST', `/jobs/${target_id}/cancel`);
  assert.equal(target.kind, 'target');
  assert.deepEqual(target.spec.prior, { job: prior_id });
  assert.equal(target.spec.variant, 'her');
});

session.Test(
  'an invalid form value shows the server message at its field',
  async () => {
    const { page, api, url } = session;
    await page.goto(`${url}/#/jobs`);
    await page.check('input[name=kind][value=prior]');
    await page.selectOption('#f-preset', 'smoke');
    await page.fill('#f-seed', '-3');
    const spec = JSON.parse(await page.locator('#spec-preview').textContent());
    const direct = await api.Call('POST', '/jobs', spec);
    assert.equal(direct.status, 400);
    assert.equal(direct.body.error.field, 'seed');

    await page.click('#submit-job');
    const slot = page.locator('.field[data-field=seed] .field-error');
    await WaitFor('the seed error', async () => (await slot.textContent()) !== '', {
      timeout_ms: 10000,
    });
    assert.equal(await slot.textContent(), direct.body.error.message);
    assert.equal(
      await page.locator('.field[data-field=seed]').getAttribute('class'),
      'field invalid',
    );
    // Assistive technology hears it too: the field is marked invalid and names its message.
    assert.equal(await page.locator('#f-seed').getAttribute('aria-invalid'), 'true');
    assert.equal(await page.locator('#f-seed').getAttribute('aria-describedby'), 'error-seed');
    assert.equal(await page.locator('#submit-status a').count(), 0);
    await session.Shot('jobs-invalid');
    await page.fill('#f-seed', '5');
    await page.click('#submit-job');
    await api.Call('POST', `/jobs/${await SubmittedId(page)}/cancel`);
    assert.equal(
      await page.locator('#f-seed').getAttribute('aria-invalid'),
      null,
      'cleared once valid',
    );
  },
  { allow: /status of 400/ },
);

session.Test(
  'the form names kind and preset as the API does, and remembers the preset',
  async () => {
    const { page, api, url } = session;
    await page.goto(`${url}/#/jobs`);
    assert.equal(
      await page.locator('.field[data-field=kind] > .field-label').textContent(),
      'Kind',
    );
    assert.equal(
      await page.locator('.field[data-field=preset] > .field-label').textContent(),
      'Preset',
    );
    await page.check('input[name=kind][value=prior]');
    await page.selectOption('#f-preset', 'smoke');
    await page.fill('#f-seed', '11');
    await page.click('#submit-job');
    const job = await api.Get(`/jobs/${await SubmittedId(page)}`);
    assert.equal(job.spec.preset, 'smoke');
    await api.Call('POST', `/jobs/${job.id}/cancel`);
    await page.reload();
    await page.locator('#f-preset option').first().waitFor({ state: 'attached' });
    assert.equal(
      await page.locator('#f-preset').inputValue(),
      'smoke',
      'the preset last submitted is the default',
    );
  },
);
