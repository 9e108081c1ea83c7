// The study a paper needs (issue 31 items 1, 2, 6, 7, 8), on a synthetic copy of the paper's
// 35-run study in the store (7 variants × 5 seeds; two runs still going): the mean curve ends
// over every seed (seeds end at 30011 … 30096), no interval leaves 0–100 %, one ETA (the
// server's, from measured rates) on every page, the ablation's own page shows the report with its
// definitions and exports, the compare view plots any metric and exports its figure at print
// resolution under a name that says what it is, and a refresh of it makes a few requests.

import assert from 'node:assert/strict';
import fs from 'node:fs';

import { FormatDuration } from '../../web/js/util.js';
import { BrowserSession, WaitFor } from './harness.mjs';
import { kPaperVariants, Store, Study } from './synthetic.mjs';

// her: finals 0.2 0.4 0.3 0.5 0.1 (mean 0.3); her_bc: finals 0 1 1 0 1 (Student's t: [-8 %, 128 %]).
const kHerFinals = [0.2, 0.4, 0.3, 0.5, 0.1];
const kHerBcFinals = [0, 1, 1, 0, 1];
function Success(v, seed, k) {
  if (k < 3) return Math.min(1, 0.1 * (k + 1) + 0.01 * seed);
  if (v === 1) return kHerFinals[seed];
  if (v === 2) return kHerBcFinals[seed];
  return 0.5;
}
const session = BrowserSession({ workers: 1 });
let study = null;

session.Test(
  'the mean curve ends over every seed, at the 3-seed final the report gives',
  async () => {
    const { page, url, daemon } = session;
    const store = new Store();
    study = Study(store, {
      variants: kPaperVariants,
      seeds: 5,
      running: 2,
      run_s: 600,
      success: Success,
    });
    store.Apply(daemon);
    await page.goto(`${url}/#/compare?ablation=${study.id}`);
    await page.locator('#compare-chart figure[data-bands="7"]').waitFor();
    const bands = await page.locator('#compare-chart figure').evaluate((f) =>
      Object.fromEntries(
        f.chart.input.bands.map((b) => [
          b.label,
          {
            n: b.n.at(-1),
            mean: b.mean.at(-1),
            lower: b.lower.at(-1),
            upper: b.upper.at(-1),
            step: b.steps.at(-1),
          },
        ]),
      ),
    );
    const her = bands.her;
    assert.equal(
      her.n,
      5,
      `the last point of her's mean is over all 5 seeds: ${JSON.stringify(her)}`,
    );
    assert.ok(
      Math.abs(her.mean - 0.3) < 1e-9,
      `her's mean ends at the 5-seed final 30 %: ${her.mean}`,
    );
    assert.ok(
      her.lower < her.mean && her.upper > her.mean,
      'the band does not collapse at the end',
    );
    const ends = study.runs.filter((r) => r.variant === 'her').map((r) => r.curve.at(-1)[0]);
    assert.ok(
      Math.abs(her.step - ends.reduce((a, b) => a + b) / 5) < 1,
      `at the seeds' mean last step ${ends}`,
    );
    // ours has two seeds still going: its mean stops where they are, and the page says so.
    assert.equal(bands.ours.n, 5);
    assert.match(
      await page.locator('#compare-seeds').textContent(),
      /ours at [\d.]+k steps \(3 of 5 seeds go on, thin\)/,
    );
  },
);

session.Test('no interval leaves 0–100 %, in the report table or the chart', async () => {
  const { page, api } = session;
  const report = await api.Get(`/jobs/${study.id}/report`);
  for (const [variant, row] of Object.entries(report.variants)) {
    for (const key of [
      'peak_of_mean_success',
      'final_success',
      'mean_of_seed_peak_success',
      'final_lift_rate',
    ]) {
      const [lo, hi] = row[key].ci95;
      assert.ok(lo >= 0 && hi <= 1, `${variant} ${key}: [${lo}, ${hi}] in the server's report`);
    }
  }
  await page.locator('#report-table').waitFor();
  const cells = await page.locator('#report-table td').allTextContents();
  const percents = cells.flatMap((c) => [...c.matchAll(/(-?\d+\.\d) %/g)].map((m) => Number(m[1])));
  assert.ok(percents.length > 50, `${percents.length} per cent figures`);
  assert.ok(
    percents.every((p) => p >= 0 && p <= 100),
    `every per cent in [0, 100]: ${percents.filter((p) => p < 0 || p > 100)}`,
  );
  const her_bc = page.locator('#report-table tr[data-variant=her_bc] td').nth(5);
  const final = await page.locator('#report-table tr[data-variant=her_bc]').textContent();
  assert.match(
    final,
    /60\.0 % \[0\.0 %, 100\.0 %\]/,
    `her_bc's final success: ${await her_bc.textContent()}`,
  );
  const band = page.locator('#compare-chart figure');
  assert.ok(
    Number(await band.getAttribute('data-band-min')) >= 0 &&
      Number(await band.getAttribute('data-band-max')) <= 1,
  );
});

session.Test('a refresh of the 35-run comparison makes a few requests', async (t) => {
  const { page, url } = session;
  await page.goto(`${url}/#/compare?ablation=${study.id}`);
  await page.locator('#compare-chart figure[data-bands="7"]').waitFor();
  const view = page.locator('#view');
  const first = Number(await view.getAttribute('data-refreshes'));
  const asked = [];
  const Note = (request) =>
    request.url().includes('/api/v1/') && asked.push(new URL(request.url()).pathname);
  // From the end of one refresh to the end of the next.
  await page.locator(`#view[data-refreshes="${first + 1}"]`).waitFor({ timeout: 30000 });
  page.on('request', Note);
  await page.locator(`#view[data-refreshes="${first + 2}"]`).waitFor({ timeout: 30000 });
  page.off('request', Note);
  t.diagnostic(`one refresh: ${asked.join(' ')}`);
  assert.ok(
    asked.length >= 1 && asked.length <= 4,
    `${asked.length} requests for one refresh of 35 runs: ${asked.join(' ')}`,
  );
  assert.ok(
    asked.some((p) => p.endsWith(`/jobs/${study.id}/curves`)),
    'the curves in one request',
  );
});

session.Test("one ETA, the server's, from measured rates, on every page", async () => {
  const { page, url, api, daemon } = session;
  // 33 runs took 600 s for 30k steps (0.02 s a step); the two running ones have 15k each to go,
  // side by side: 300 s. (Their own rates, 15k steps in 600 s, would say 600 s.)
  const eta = (await api.Get(`/jobs/${study.id}`)).progress.eta_s;
  assert.equal(eta, 300);
  const text = `ETA ${FormatDuration(eta)}`;
  await page.goto(`${url}/#/jobs`);
  const row = page.locator(`#jobs-table tr[data-job-id="${study.id}"] .progress-text`);
  await WaitFor('the ETA in the jobs table', async () => (await row.textContent()).includes(text), {
    timeout_ms: 20000,
  });
  await page.goto(`${url}/#/job/${study.id}`);
  const header = page.locator('.job-header .progress-text');
  await WaitFor("the study page's ETA", async () => (await header.textContent()).includes(text), {
    timeout_ms: 20000,
  });
  // A running run's page follows the server's ETA as the run reports steps.
  const run = study.runs.find((r) => r.state === 'running');
  await page.goto(`${url}/#/job/${run.id}`);
  await page.locator('#job-live[data-status=open]').waitFor();
  for (const done of [20000, 25000]) {
    const store = new Store();
    store.Steps(run.id, done);
    store.Apply(daemon);
    await WaitFor(
      `the run's ETA at ${done} steps`,
      async () => {
        const server = (await api.Get(`/jobs/${run.id}`)).progress.eta_s;
        return (await page.locator('.job-header .progress-text').textContent()).includes(
          `ETA ${FormatDuration(server)}`,
        );
      },
      { timeout_ms: 30000 },
    );
  }
});

session.Test(
  "the ablation's own page is the study: report, definitions, CSV, LaTeX, copy",
  async () => {
    const { page, url } = session;
    await page.context().grantPermissions(['clipboard-read', 'clipboard-write'], { origin: url });
    await page.goto(`${url}/#/job/${study.id}`);
    await page.locator('#job-study #report-table').waitFor();
    await page.locator('#job-runs tbody tr >> nth=34').waitFor();
    assert.equal(await page.locator('#job-study #report-table tbody tr').count(), 7);
    assert.ok(
      (await page.locator('#report-definitions dt').count()) >= 8,
      "the report's definitions are shown",
    );
    assert.match(
      await page.locator('#report-definitions').textContent(),
      /peak average success rate/,
    );
    assert.equal(
      await page.locator('.job-header a.compare-link').getAttribute('href'),
      `#/compare?ablation=${study.id}`,
    );
    const Saved = async (format) => {
      const [download] = await Promise.all([
        page.waitForEvent('download'),
        page.click(`#job-study button[data-export=${format}]`),
      ]);
      return {
        name: download.suggestedFilename(),
        text: fs.readFileSync(await download.path(), 'utf8'),
      };
    };
    const csv = await Saved('csv');
    assert.equal(csv.name, `needlerl-study-${study.id}-report.csv`);
    const lines = csv.text.trim().split('\n');
    assert.equal(lines.length, 8);
    assert.match(lines[0], /^variant,/);
    assert.ok(
      lines.some((l) => l.startsWith('her_bc,') && l.includes('60.0 % [0.0 %, 100.0 %]')),
      csv.text,
    );
    const tex = await Saved('latex');
    assert.match(tex.name, /\.tex$/);
    assert.match(tex.text, /\\begin\{tabular\}/);
    assert.match(tex.text, /her\\_bc &/);
    await page.click('#job-study button[data-export=copy]');
    await page.locator('#report-export-status', { hasText: 'copied' }).waitFor();
    const copied = await page.evaluate(() => navigator.clipboard.readText());
    assert.equal(copied.trim().split('\n').length, 8);
    assert.match(copied.split('\n')[0], /^variant\t/);
  },
);

session.Test(
  'the compare view plots any metric and exports it at print resolution, named for it',
  async () => {
    const { page, url } = session;
    await page.goto(`${url}/#/compare?ablation=${study.id}`);
    await page.locator('#compare-chart figure[data-bands="7"]').waitFor();
    await page
      .locator('#compare-metric option[value="train/critic_loss"]')
      .waitFor({ state: 'attached' });
    await page.selectOption('#compare-metric', 'train/critic_loss');
    await page.locator('#compare-chart figure[data-bands="7"]').waitFor();
    assert.match(page.url(), /metric=train%2Fcritic_loss|metric=train\/critic_loss/);
    assert.match(
      await page.locator('#compare-chart figcaption').textContent(),
      /train critic loss: mean over seeds/,
    );
    const chart = page.locator('#compare-chart figure');
    const Saved = async (format) => {
      const [download] = await Promise.all([
        page.waitForEvent('download'),
        chart.locator(`button[data-export=${format}]`).click(),
      ]);
      return { name: download.suggestedFilename(), bytes: fs.readFileSync(await download.path()) };
    };
    const svg = await Saved('svg');
    assert.equal(svg.name, `needlerl-study-${study.id}-train-critic-loss.svg`);
    const svg_width = Number(/<svg[^>]* width="([\d.]+)"/.exec(svg.bytes.toString('utf8'))[1]);
    const png = await Saved('png');
    assert.equal(png.name, `needlerl-study-${study.id}-train-critic-loss.png`);
    assert.deepEqual([...png.bytes.subarray(1, 4)], [0x50, 0x4e, 0x47]);
    assert.ok(
      png.bytes.readUInt32BE(16) >= 2 * svg_width,
      `the PNG is ${png.bytes.readUInt32BE(16)} px for a ${svg_width} px figure`,
    );
  },
);
