// The job view follows a job live over SSE: opened while the job is still queued (behind
// another on a one-worker daemon), it draws the success curve from streamed points and shows
// the job finishing, without a reload.

import assert from 'node:assert/strict';

import { BrowserSession, WaitFor } from './harness.mjs';

const kJobTimeoutMs = 300000;
const session = BrowserSession({ workers: 1 });

session.Test('the job view draws streamed points of a job it saw queued', async (t) => {
  const { page, api, url } = session;
  await api.Post('/jobs', { kind: 'prior', preset: 'smoke', seed: 1 });
  const job = await api.Post('/jobs', { kind: 'prior', preset: 'smoke', seed: 2 });

  await page.goto(`${url}/#/job/${job.id}`);
  await page.locator('#job-live[data-status=open]').waitFor();
  await page.evaluate(() => (window.__not_reloaded = true));
  const state = (await api.Get(`/jobs/${job.id}`)).state;
  assert.equal(state, 'queued', 'the job must not have started before the view was following it');
  assert.equal(await page.locator('#job-charts [data-chart=success] figure').getAttribute('data-points'), '0');

  await page.locator('.job-header .badge[data-state=succeeded]').waitFor({ timeout: kJobTimeoutMs });
  const chart = page.locator('#job-charts [data-chart=success] figure');
  await WaitFor('the success chart to have points', async () => Number(await chart.getAttribute('data-points')) > 0,
                { timeout_ms: 20000 });
  const metric_events = Number(await page.locator('#job-live').getAttribute('data-metric-events'));
  t.diagnostic(`metric events streamed: ${metric_events}`);
  assert.ok(metric_events > 0);
  assert.equal(await page.evaluate(() => window.__not_reloaded), true);
  assert.equal(await page.locator('.job-header .progress-text').textContent(), 'done');
  await page.locator('#job-checkpoints table').waitFor();
  await session.Shot('job-live');
});
