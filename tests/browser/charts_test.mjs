// The chart toolbar a page's charts share (issue 18): on a finished prior's job page, hovering one
// chart moves every chart's cursor and reads each value in its own unit; a zoom in one chart
// zooms them all and survives a redraw; smoothing draws the EMA over a faint raw line; log y
// picks log10 for positive series and asinh for ones that cross 0; x as wall time puts the
// trainer's perf/wall_s on the axis. The compare view has the same toolbar, opens with the same
// settings, keeps line names inside the plot, zoomed or not, and exports its figure as SVG and PNG.
// Budgets are tiny (config overrides): the test is about the page, not what is learnt.

import assert from 'node:assert/strict';
import fs from 'node:fs';

import { Ema } from '../../web/js/stats.js';
import { BrowserSession, WaitFor, WaitSucceeded } from './harness.mjs';

const kJobTimeoutMs = 300000;
const kTiny = {
  total_steps: 4000,
  preload_steps: 1000,
  eval_every: 1000,
  eval_episodes: 2,
  checkpoint_every: 2000,
};
const session = BrowserSession();
let priors = [];

// The figure of chart `key` on the job page.
const Chart = (page, key) => page.locator(`#job-charts [data-chart=${key}] figure`);

// Drags across the middle of `figure`'s plot from `from` to `to` (shares of its width).
async function DragZoom(page, figure, from, to) {
  const box = await figure.locator('.u-over').boundingBox();
  const y = box.y + box.height / 2;
  await page.mouse.move(box.x + from * box.width, y);
  await page.mouse.down();
  await page.mouse.move(box.x + ((from + to) / 2) * box.width, y, { steps: 4 });
  await page.mouse.move(box.x + to * box.width, y, { steps: 4 });
  await page.mouse.up();
}

// Every chart figure's data attributes, by chart key.
function Charts(page) {
  return page
    .locator('#job-charts [data-chart] figure')
    .evaluateAll((figures) =>
      Object.fromEntries(
        figures.map((f) => [f.closest('[data-chart]').dataset.chart, { ...f.dataset }]),
      ),
    );
}

// The visible series of chart `key`'s legend, joined by " | ".
const Legend = async (page, key) =>
  (await Chart(page, key).locator('.u-legend .u-series:not([hidden])').allTextContents()).join(
    ' | ',
  );

session.Test(
  'the job page charts share a cursor, a zoom, smoothing, log y and wall time',
  async (t) => {
    const { page, api, url } = session;
    const done = await SeedPriors(api, t);
    const id = priors[0].id;

    await page.goto(`${url}/#/job/${id}`);
    for (const key of ['success', 'length', 'loss']) {
      await page
        .locator(`#job-charts [data-chart=${key}] figure:not([data-points="0"])[data-points]`)
        .waitFor();
    }
    const toolbar = page.locator('#chart-toolbar');
    assert.equal(await toolbar.getAttribute('data-x'), 'steps');

    await CheckSharedCursor(page);
    const zoom = await CheckSharedZoom(page);
    const drawn = await CheckSmoothing(page, zoom);
    await CheckLogY(page, drawn, zoom);
    await CheckWallTime(page, t, id, done[0].result.wall_s);
    await session.Shot('charts-job-wall');
  },
);

// Runs the two tiny priors (seeds 1 and 2) into `priors` and to success; returns the finished jobs.
async function SeedPriors(api, t) {
  const started = Date.now();
  priors = [
    await api.Post('/jobs', {
      kind: 'prior',
      preset: 'smoke',
      name: 'chart prior a',
      seed: 1,
      config: kTiny,
    }),
    await api.Post('/jobs', {
      kind: 'prior',
      preset: 'smoke',
      name: 'chart prior b',
      seed: 2,
      config: kTiny,
    }),
  ];
  const done = [];
  for (const p of priors) done.push(await WaitSucceeded(api, p.id, kJobTimeoutMs));
  t.diagnostic(`two tiny priors took ${((Date.now() - started) / 1000).toFixed(0)} s`);
  return done;
}

// Hovering the success chart: every chart's cursor follows; each legend reads its own unit.
async function CheckSharedCursor(page) {
  const success_box = await Chart(page, 'success').locator('.u-over').boundingBox();
  await page.mouse.move(
    success_box.x + success_box.width - 2,
    success_box.y + success_box.height / 2,
  );
  await WaitFor(
    'the cursors of the other charts',
    async () => {
      const charts = await Charts(page);
      return (
        charts['length'].cursorIdx !== undefined &&
        charts['length'].cursorIdx !== '' &&
        charts.loss.cursorIdx !== ''
      );
    },
    { timeout_ms: 5000 },
  );
  assert.match(await Legend(page, 'success'), /\d+\.\d %/, 'success reads in per cent');
  assert.match(await Legend(page, 'length'), /\d steps/, 'episode length reads in steps');
  await page.mouse.move(0, 0);
}

// A zoom in the losses chart zooms every chart to the same steps; returns that zoom [min, max].
async function CheckSharedZoom(page) {
  await DragZoom(page, Chart(page, 'loss'), 0.15, 0.7);
  const charts = await Charts(page);
  for (const key of ['success', 'length', 'loss']) {
    assert.equal(charts[key].zoomed, 'true', `${key} zoomed: ${JSON.stringify(charts[key])}`);
    assert.equal(charts[key].xMin, charts.loss.xMin);
    assert.equal(charts[key].xMax, charts.loss.xMax);
  }
  return [charts.loss.xMin, charts.loss.xMax];
}

// Smoothing: the EMA over a faint raw line; the zoom survives the redraw. Returns the losses
// chart's drawn data.
async function CheckSmoothing(page, zoom) {
  await page.locator('#chart-smooth').fill('0.6');
  await WaitFor('the raw lines', async () => (await Charts(page)).loss.rawLines !== '0', {
    timeout_ms: 5000,
  });
  const charts = await Charts(page);
  assert.deepEqual([charts.loss.xMin, charts.loss.xMax], zoom, 'the zoom survives smoothing');
  assert.equal(charts.loss.rawLines, charts.loss.series);
  const drawn = await Chart(page, 'loss').evaluate((f) => f.chart.plot.data.map((c) => [...c]));
  // Series 1 is the first line's raw copy, series 2 the line itself: EMA(raw, 0.6).
  const raw = drawn[1].filter((v) => v !== null);
  const smooth = drawn[2].filter((v) => v !== null);
  assert.ok(raw.length >= 2, `points in the losses chart: ${raw}`);
  Ema(raw, 0.6).forEach((v, i) =>
    assert.ok(Math.abs(v - smooth[i]) < 1e-9, `EMA at ${i}: ${v} vs ${smooth[i]}`),
  );
  assert.ok(
    raw.some((v, i) => Math.abs(v - smooth[i]) > 1e-12),
    'smoothing changed the line',
  );
  return drawn;
}

// Log y: log10 for the (positive) episode lengths; the losses (`drawn`) may cross 0 (asinh) or not.
async function CheckLogY(page, drawn, zoom) {
  await page.check('#chart-log');
  await WaitFor('log scales', async () => (await Charts(page)).length.yDistr === '3', {
    timeout_ms: 5000,
  });
  const charts = await Charts(page);
  const losses = drawn
    .slice(1)
    .flat()
    .filter((v) => v !== null);
  assert.equal(charts.loss.yDistr, losses.every((v) => v > 0) ? '3' : '4');
  assert.deepEqual([charts.loss.xMin, charts.loss.xMax], zoom, 'the zoom survives log y');
  await page.uncheck('#chart-log');
}

// x as wall time: the zoom (in steps) is dropped, the axis ends near the job's wall time `wall_s`;
// the cursor's x reads in seconds.
async function CheckWallTime(page, t, id, wall_s) {
  await page.selectOption('#chart-x', 'wall');
  await WaitFor('wall-time x', async () => (await Charts(page)).success.xUnit === 'wall', {
    timeout_ms: 5000,
  });
  const charts = await Charts(page);
  t.diagnostic(
    `job ${id}: wall_s ${wall_s}, the success chart's x ends at ${charts.success.xMax} s`,
  );
  for (const key of ['success', 'length', 'loss']) {
    assert.equal(charts[key].zoomed, 'false');
    assert.ok(
      Number(charts[key].xMax) > 0 && Number(charts[key].xMax) <= 1.5 * wall_s,
      `${key}: x max ${charts[key].xMax} s against a wall time of ${wall_s} s`,
    );
  }
  const box = await Chart(page, 'success').locator('.u-over').boundingBox();
  await page.mouse.move(box.x + box.width - 2, box.y + box.height / 2);
  await WaitFor(
    'a wall time in the legend',
    async () => /\d s/.test(await Legend(page, 'success')),
    { timeout_ms: 5000 },
  );
  await page.mouse.move(0, 0);
}

session.Test(
  'the compare view shares the toolbar and keeps line names inside the plot',
  async () => {
    const { page, url } = session;
    assert.equal(priors.length, 2, 'needs the priors of the test before');
    await page.goto(`${url}/#/compare?jobs=${priors.map((p) => p.id).join(',')}`);
    const chart = page.locator('#compare-chart figure');
    await page.locator('#compare-chart figure[data-series="2"]:not([data-points="0"])').waitFor();
    // The settings the job page left: wall time, smoothing 0.6.
    assert.equal(await page.locator('#chart-toolbar').getAttribute('data-x'), 'wall');
    assert.equal(await chart.getAttribute('data-x-unit'), 'wall');
    assert.equal(await chart.getAttribute('data-raw-lines'), '2');
    await page.selectOption('#chart-x', 'steps');
    await page.locator('#chart-smooth').fill('0');
    await page.locator('#compare-chart figure[data-x-unit=steps][data-raw-lines="0"]').waitFor();
    assert.equal(await chart.getAttribute('data-end-labels'), '2');
    assert.equal(
      await chart.getAttribute('data-end-labels-outside'),
      '0',
      'names inside the plot area',
    );
    // Zoomed to the middle, both lines are still named, inside the plot.
    await DragZoom(page, chart, 0.3, 0.7);
    await page.locator('#compare-chart figure[data-zoomed=true]').waitFor();
    assert.equal(await chart.getAttribute('data-end-labels'), '2');
    assert.equal(
      await chart.getAttribute('data-end-labels-outside'),
      '0',
      'names inside the zoomed plot',
    );
    await page.click('#chart-reset');
    await page.locator('#compare-chart figure[data-zoomed=false]').waitFor();
    await session.Shot('charts-compare');

    await CheckExports(page, chart);
  },
);

// The chart's exports: an SVG with both priors' lines as vector paths and their names; a PNG of
// the drawn chart, at least as wide as it.
async function CheckExports(page, chart) {
  const Saved = async (format) => {
    const [download] = await Promise.all([
      page.waitForEvent('download'),
      chart.locator(`button[data-export=${format}]`).click(),
    ]);
    return {
      name: download.suggestedFilename(),
      bytes: fs.readFileSync(await download.path()),
    };
  };
  const svg = await Saved('svg');
  fs.writeFileSync(`${process.env.ARTIFACTS_DIR || '/tmp'}/compare-export.svg`, svg.bytes);
  assert.match(svg.name, /^needlerl-.*\.svg$/);
  const text = svg.bytes.toString('utf8');
  assert.match(text, /^<svg xmlns="http:\/\/www\.w3\.org\/2000\/svg"/);
  for (const p of priors) {
    assert.ok(text.includes(`data-label="#${p.id} prior`), `the SVG has the line of #${p.id}`);
    assert.ok(text.includes(`>#${p.id} prior`), `the SVG names the line of #${p.id}`);
  }
  assert.equal((text.match(/<path class="series"/g) || []).length, 2);
  assert.match(text, /environment steps/);
  const png = await Saved('png');
  assert.match(png.name, /^needlerl-.*\.png$/);
  assert.deepEqual([...png.bytes.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]);
  const png_width = png.bytes.readUInt32BE(16);
  const box = await chart.locator('canvas').boundingBox();
  assert.ok(
    png_width >= Math.floor(box.width),
    `the PNG is ${png_width} px wide, the chart ${box.width}`,
  );
}
