// The compare view of a 2-variant ablation submitted from the form: once its children have run,
// the chart draws one mean curve with a 95 % band per variant and the report table has a row
// per variant.

import assert from 'node:assert/strict';
import { after, before, test } from 'node:test';

import { Api, OpenBrowser, StartDaemon, WaitSucceeded } from './harness.mjs';

const kStudyTimeoutMs = 600000;
let daemon;
let browser;
let api;

before(async () => {
  daemon = await StartDaemon();
  api = Api(daemon.url);
  browser = await OpenBrowser(daemon.url);
});

after(async () => {
  if (browser) await browser.Close();
  if (daemon) await daemon.Stop();
});

test('the compare view of a 2-variant ablation draws one band per variant', async () => {
  const { page, errors } = browser;
  await page.goto(`${daemon.url}/#/jobs`);
  await page.check('input[name=kind][value=ablation]');
  await page.selectOption('#f-preset', 'smoke');
  for (const box of await page.locator('.field[data-field=variants] input').all()) {
    const value = await box.getAttribute('value');
    if (value === 'ours' || value === 'her') await box.check();
    else await box.uncheck();
  }
  await page.fill('#f-seeds', '0, 1');
  await page.click('#submit-job');
  const link = page.locator('#submit-status a');
  await link.waitFor();
  const id = Number((await link.textContent()).replace('#', ''));
  await WaitSucceeded(api, id, kStudyTimeoutMs);

  await page.goto(`${daemon.url}/#/compare?ablation=${id}`);
  const chart = page.locator('#compare-chart figure');
  await page.locator('#compare-chart figure[data-bands]').waitFor();
  await page.locator('#report-table').waitFor();
  assert.equal(await chart.getAttribute('data-bands'), '2');
  assert.ok(Number(await chart.getAttribute('data-points')) > 0);
  const legend = await page.locator('#compare-chart .u-legend').textContent();
  assert.match(legend, /ours \(mean\)/);
  assert.match(legend, /her \(mean\)/);
  const variants = await page.locator('#report-table tbody tr').evaluateAll(
      (rows) => rows.map((r) => r.dataset.variant).sort());
  assert.deepEqual(variants, ['her', 'ours']);
  await browser.Shot('compare');
  assert.deepEqual(errors, []);
});
