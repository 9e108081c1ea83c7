// The job view follows a job live over SSE: opened while the job is still queued (behind
// another on a one-worker daemon, cancelled once the view follows), it draws the success curve
// from streamed points and shows the job finishing, without a reload.

import assert from 'node:assert/strict';

import { BrowserSession, WaitFor } from './harness.mjs';

const kJobTimeoutMs = 300000;
const session = BrowserSession({ workers: 1 });

// A job longer than any test: it holds the one worker until the test cancels it.
const kBlocker = { kind: 'prior', preset: 'smoke', config: { total_steps: 400000 } };
// A job long enough to be cut off from mid-run, short enough for the test (about 10 s here).
const kShortRun = {
  kind: 'prior',
  preset: 'smoke',
  config: { total_steps: 8000, eval_every: 4000 },
};

session.Test('the job view draws streamed points of a job it saw queued', async (t) => {
  const { page, api, url } = session;
  const blocker = await api.Post('/jobs', { ...kBlocker, seed: 1 });
  const job = await api.Post('/jobs', { ...kShortRun, seed: 2 });

  await page.goto(`${url}/#/job/${job.id}`);
  await page.locator('#job-live[data-status=open]').waitFor();
  await page.evaluate(() => (window.__not_reloaded = true));
  const state = (await api.Get(`/jobs/${job.id}`)).state;
  assert.equal(state, 'queued', 'the job must not have started before the view was following it');
  assert.equal(
    await page.locator('#job-charts [data-chart=success] figure').getAttribute('data-points'),
    '0',
  );
  const cancel = await api.Call('POST', `/jobs/${blocker.id}/cancel`);
  assert.ok(cancel.status < 300, `cancelling the blocker: ${JSON.stringify(cancel)}`);

  await page
    .locator('.job-header .badge[data-state=succeeded]')
    .waitFor({ timeout: kJobTimeoutMs });
  const chart = page.locator('#job-charts [data-chart=success] figure');
  await WaitFor(
    'the success chart to have points',
    async () => Number(await chart.getAttribute('data-points')) > 0,
    { timeout_ms: 20000 },
  );
  const metric_events = Number(await page.locator('#job-live').getAttribute('data-metric-events'));
  t.diagnostic(`metric events streamed: ${metric_events}`);
  assert.ok(metric_events > 0);
  assert.equal(await page.evaluate(() => window.__not_reloaded), true);
  assert.equal(await page.locator('.job-header .progress-text').textContent(), 'done');
  await page.locator('#job-checkpoints table').waitFor();
  await session.Shot('job-live');
});

// What chromium logs for a request that fails while it is offline or blocked by the test.
const kDropped = /ERR_INTERNET_DISCONNECTED|ERR_FAILED|ERR_NETWORK_CHANGED|net::|Failed to fetch/;

session.Test(
  'the job view recovers from a network drop across the finished event',
  async (t) => {
    const { page, api, url } = session;
    const job = await api.Post('/jobs', { ...kShortRun, seed: 3 });
    await page.goto(`${url}/#/job/${job.id}`);
    await page.locator('#job-live[data-status=open]').waitFor();
    await page
      .locator('.job-header .badge[data-state=running]')
      .waitFor({ timeout: kJobTimeoutMs });

    // Offline until the job has finished on the server; then the first reload of the job fails
    // too, as a flaky network would have it.
    await page.context().setOffline(true);
    await page.locator('#job-live[data-status=retrying]').waitFor();
    await WaitFor(
      `job ${job.id} to finish`,
      async () => (await api.Get(`/jobs/${job.id}`)).state === 'succeeded',
      { timeout_ms: kJobTimeoutMs, interval_ms: 500 },
    );
    let failed_reloads = 0;
    await page.route(`${url}/api/v1/jobs/${job.id}`, (route) => {
      if (failed_reloads++ === 0) return route.abort('failed');
      return route.continue();
    });
    await page.context().setOffline(false);

    await page.locator('.job-header .badge[data-state=succeeded]').waitFor({ timeout: 30000 });
    await page.locator('#job-live[data-status=closed]').waitFor();
    assert.ok(
      failed_reloads >= 2,
      `the job was reloaded after a failed reload (${failed_reloads} requests)`,
    );
    assert.equal(await page.locator('#job-live').textContent(), 'finished');
    assert.equal(await page.locator('.job-header .progress-text').textContent(), 'done');
    assert.equal(await page.locator('.job-header [data-action=cancel]').count(), 0);
    await page.locator('#job-checkpoints table').waitFor();
    await page.unroute(`${url}/api/v1/jobs/${job.id}`);
    t.diagnostic(`requests for the job after going online: ${failed_reloads}`);
  },
  { allow: kDropped },
);

session.Test('a retried job stays live on its page', async () => {
  const { page, api, url } = session;
  const job = await api.Post('/jobs', { ...kShortRun, seed: 4 });
  await page.goto(`${url}/#/job/${job.id}`);
  await page.locator('.job-header .badge[data-state=running]').waitFor({ timeout: kJobTimeoutMs });
  await page.click('.job-header [data-action=cancel]');
  await page.locator('.job-header .badge[data-state=cancelled]').waitFor();
  await page.locator('#job-live[data-status=closed]').waitFor();
  const metric_events = Number(
    (await page.locator('#job-live').getAttribute('data-metric-events')) || 0,
  );

  await page.click('.job-header [data-action=retry]');
  await page.locator('#job-live[data-status=open]').waitFor();
  await page
    .locator('.job-header .badge[data-state=succeeded]')
    .waitFor({ timeout: kJobTimeoutMs });
  await page.locator('#job-live[data-status=closed]').waitFor();
  const log = await page.locator('#job-log li').allTextContents();
  // A line is its text and the daemon's time: two events can read the same within a second.
  const entries = await page
    .locator('#job-log li')
    .evaluateAll((items) => items.map((li) => `${li.dataset.time} ${li.textContent}`));
  const cancelled = log.findIndex((l) => /cancel/.test(l));
  assert.ok(cancelled >= 0, `the log has the cancellation: ${log.join(' | ')}`);
  assert.ok(
    log.slice(cancelled + 1).some((l) => /succeeded/.test(l)),
    `the log goes on after the cancellation to the end: ${log.join(' | ')}`,
  );
  assert.equal(new Set(entries).size, entries.length, `no log line twice: ${entries.join(' | ')}`);
  assert.ok(
    Number(await page.locator('#job-live').getAttribute('data-metric-events')) > metric_events,
    'points of the rerun arrive over the stream',
  );
});

session.Test(
  'an unknown job is reported once, not polled, and its banner goes with the page',
  async () => {
    const { page, url } = session;
    await page.goto(`${url}/#/jobs`);
    await page.locator('#jobs-table').waitFor();
    const asked = [];
    const Count = (request) =>
      request.url().includes('/api/v1/jobs/987654') && asked.push(request.url());
    page.on('request', Count);
    await page.evaluate(() => (location.hash = '#/job/987654'));
    await page.locator('#job-not-found').waitFor();
    // Said once, on the page (issue 31: not in the banner too).
    assert.ok(await page.locator('#banner').isHidden(), 'the 404 is not repeated in the banner');
    // The old page polled every 3 s: four seconds see at most the first load and the stream.
    await page.waitForTimeout(4000);
    page.off('request', Count);
    assert.ok(asked.length <= 2, `requests for the unknown job: ${asked.join(', ')}`);
    await page.click('nav a[data-nav=jobs]');
    await page.locator('#jobs-table').waitFor();
    assert.equal(
      await page.locator('#banner').isHidden(),
      true,
      'the banner is cleared on navigation',
    );
  },
  { allow: /404/ },
);
