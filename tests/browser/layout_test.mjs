// The views at a laptop's 1366×768 and a wide 1920×1080 while the daemon trains two jobs: the
// jobs table fits its panel (no row clipped, the ablation's "compare" link in view), and a
// screenshot set of each view goes to ARTIFACTS_DIR/screenshots (under build/, not committed).
// The dashboard's libraries come gzip-compressed from versioned URLs with a year's cache lifetime,
// its own files compressed and revalidated by ETag. It also reports the first view's load time:
// navigation start to the jobs table's first rows (the page's own performance mark); reported, not
// asserted.

import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';

import { BrowserSession } from './harness.mjs';

const kViewports = [
  ['laptop', 1366, 768],
  ['wide', 1920, 1080],
];
const session = BrowserSession();

session.Test('the views fit a laptop and a wide screen; the first view loads', async (t) => {
  const { page, api, url } = session;
  const jobs = await SeedTraining(api);
  const dir = path.join(
    process.env.ARTIFACTS_DIR || '/tmp/needlerl-browser-artifacts',
    'screenshots',
  );
  fs.mkdirSync(dir, { recursive: true });

  await CheckCaching(page, t, url, jobs.study.id);
  for (const [name, width, height] of kViewports) {
    await page.setViewportSize({ width, height });
    // A fresh load of the first view, with the browser's cache as a returning user has it.
    await page.goto(`${url}/#/jobs`);
    await page.reload();
    await page.locator(`#jobs-table tr[data-job-id="${jobs.study.id}"]`).waitFor();
    const load_ms = await page.evaluate(
      () => performance.getEntriesByName('jobs-table-rendered')[0]?.startTime,
    );
    t.diagnostic(
      `${name} ${width}×${height}: first view (navigation start to the jobs table) ${load_ms?.toFixed(0)} ms`,
    );
    await CheckJobsTableFits(page, name, jobs.study.id);
    await ScreenshotViews(page, url, path.join(dir, name), jobs);
  }
  t.diagnostic(`screenshots: ${dir}`);
  await api.Call('POST', `/jobs/${jobs.study.id}/cancel`);
  await api.Call('POST', `/jobs/${jobs.prior.id}/cancel`);
});

// Two jobs training (an ablation's own prior and a prior), the ablation waiting for its prior;
// returns the ablation (`study`) and the prior.
async function SeedTraining(api) {
  const study = await api.Post('/jobs', {
    kind: 'ablation',
    preset: 'smoke',
    name: 'layout study',
    variants: ['ours', 'her'],
    seeds: [0, 1],
  });
  const prior = await api.Post('/jobs', {
    kind: 'prior',
    preset: 'smoke',
    name: 'a prior with a longer name',
    seed: 7,
  });
  return { study, prior };
}

// Loading the jobs view (until job `study_id`'s row shows): the libraries come compressed, named
// with their version and cached for a year; the page's own files compressed and revalidated.
async function CheckCaching(page, t, url, study_id) {
  const responses = new Map();
  const Note = (response) => responses.set(new URL(response.url()).pathname, response);
  page.on('response', Note);
  await page.goto(`${url}/#/jobs`);
  await page.locator(`#jobs-table tr[data-job-id="${study_id}"]`).waitFor();
  page.off('response', Note);
  const uplot = [...responses.entries()].find(([p]) =>
    /node_modules\/uplot@[^/]+\/dist\/uPlot\.min\.css$/.test(p),
  );
  assert.ok(uplot, `uPlot was loaded from a versioned URL: ${[...responses.keys()].join(' ')}`);
  const lib = await uplot[1].allHeaders();
  assert.equal(lib['content-encoding'], 'gzip');
  assert.match(lib['cache-control'], /max-age=31536000.*immutable/);
  const app = await responses.get('/js/jobs.js').allHeaders();
  assert.equal(app['content-encoding'], 'gzip');
  assert.equal(app['cache-control'], 'no-cache');
  assert.ok(app.etag, "the app's files carry an ETag");
  t.diagnostic(
    `uPlot.min.css: ${lib['content-length']} bytes gzip; jobs.js: ${app['content-length']} bytes gzip`,
  );
}

// The jobs table fits its panel at viewport `name`: no sideways scroll in the table or the page,
// and job `id`'s "compare" link inside the panel.
async function CheckJobsTableFits(page, name, id) {
  const fit = await page.evaluate((id) => {
    const wrap = document.querySelector('#jobs-table').closest('.table-wrap');
    const link = document.querySelector(`#jobs-table tr[data-job-id="${id}"] a[href^="#/compare"]`);
    const panel = wrap.getBoundingClientRect();
    return {
      scroll: wrap.scrollWidth,
      client: wrap.clientWidth,
      link_right: link.getBoundingClientRect().right,
      panel_right: panel.right,
      page: document.documentElement.scrollWidth,
      viewport: innerWidth,
    };
  }, id);
  assert.ok(
    fit.scroll <= fit.client,
    `${name}: the jobs table is ${fit.scroll - fit.client} px too wide`,
  );
  assert.ok(
    fit.link_right <= fit.panel_right,
    `${name}: the compare link is clipped (${JSON.stringify(fit)})`,
  );
  assert.ok(
    fit.page <= fit.viewport,
    `${name}: the page scrolls sideways (${fit.page} > ${fit.viewport})`,
  );
}

// Screenshots of the jobs view, the prior's and the ablation's job pages and the ablation's compare
// view, each once it has drawn, to `prefix`-jobs.png, -job.png, -ablation.png, -compare.png.
async function ScreenshotViews(page, url, prefix, { study, prior }) {
  await page.screenshot({ path: `${prefix}-jobs.png` });
  await page.goto(`${url}/#/job/${prior.id}`);
  await page.locator('#job-live[data-status=open]').waitFor();
  await page.screenshot({ path: `${prefix}-job.png` });
  await page.goto(`${url}/#/job/${study.id}`);
  await page.locator('#job-runs tbody tr').first().waitFor();
  await page.screenshot({ path: `${prefix}-ablation.png` });
  await page.goto(`${url}/#/compare?ablation=${study.id}`);
  await page.locator('#compare-chart figure').waitFor();
  await page.screenshot({ path: `${prefix}-compare.png` });
}
