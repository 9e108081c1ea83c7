// The runs table holds still and fits a laptop (issue 31 item 3), and the form's seeds follow the
// API's one rule exactly (item 10), on a synthetic 35-run study in the store: at 1366×768 the
// table fits its panel with one-line rows; its refreshes (every 1.5 s) keep keyboard focus, a
// text selection and a keyboard sort; seeds beyond 2^53 go out as typed, "3" is a count, and the
// default is three seeds.

import assert from 'node:assert/strict';

import { BrowserSession } from './harness.mjs';
import { kPaperVariants, Store, Study } from './synthetic.mjs';

const session = BrowserSession({ workers: 1 });
let study = null;

// Waits for `n` more refreshes of the jobs table than it has had so far.
async function Refreshes(page, n) {
  const table = page.locator('#jobs-table');
  const now = Number(await table.getAttribute('data-refreshes'));
  await page.locator(`#jobs-table[data-refreshes="${now + n}"]`).waitFor({ timeout: 30000 });
}

session.Test('at 1366×768 the runs table fits with one-line rows', async () => {
  const { page, url, daemon } = session;
  const store = new Store();
  study = Study(store, {
    variants: kPaperVariants,
    seeds: 5,
    running: 2,
    success: (v, seed, k) => 0.2 * k,
  });
  const failed = store.Job({
    kind: 'target',
    state: 'failed',
    name: 'a target with a long name that says a lot',
    spec: { variant: 'her_demo_bc', seed: 4, prior: { job: study.prior } },
    started: 50,
    finished: 40,
    error: [
      'io_error',
      'prior checkpoint 7: file checkpoints/7/final.ckpt cannot be read (No such file or directory)',
    ],
  });
  store.Apply(daemon);
  await page.setViewportSize({ width: 1366, height: 768 });
  try {
    await page.goto(`${url}/#/jobs`);
    await page.locator(`#jobs-table tr[data-job-id="${study.id}"]`).waitFor();
    await page.locator(`#jobs-table tr[data-job-id="${failed}"]`).waitFor();
    const fit = await page.evaluate(() => {
      const wrap = document.querySelector('#jobs-table').closest('.table-wrap');
      const rows = [...document.querySelectorAll('#jobs-table tbody tr[data-job-id]')].map(
        (r) => r.getBoundingClientRect().height,
      );
      const actions = [...document.querySelectorAll('#jobs-table td.actions')].map(
        (c) => c.getBoundingClientRect().right,
      );
      return {
        over: wrap.scrollWidth - wrap.clientWidth,
        right: wrap.getBoundingClientRect().right,
        rows,
        actions,
        page: document.documentElement.scrollWidth - innerWidth,
      };
    });
    assert.ok(fit.over <= 0, `the table is ${fit.over} px too wide for its panel`);
    assert.equal(fit.page, 0, 'the page does not scroll sideways');
    assert.ok(Math.max(...fit.actions) <= fit.right, 'the actions column is in view');
    assert.equal(fit.rows.length, 38); // the study, its prior, its 35 runs and the failed target
    assert.ok(
      Math.max(...fit.rows) <= 34,
      `rows are one line: the tallest is ${Math.max(...fit.rows)} px`,
    );
  } finally {
    await page.setViewportSize({ width: 1440, height: 900 });
  }
});

session.Test('refreshes keep focus, a selection and a keyboard sort', async () => {
  const { page, url } = session;
  await page.goto(`${url}/#/jobs`);
  const row = page.locator(`#jobs-table tr[data-job-id="${study.runs[5].id}"]`);
  await row.waitFor();
  // Focus on a row's link; it stays there through two refreshes.
  await row.locator('td.id a').focus();
  await page.evaluate(() => (document.activeElement.dataset.marked = 'focused'));
  await Refreshes(page, 2);
  assert.equal(
    await page.evaluate(() => document.activeElement?.dataset?.marked),
    'focused',
    'focus stays on the link',
  );
  // A selection of a cell's text survives too.
  await page.evaluate((id) => {
    const cell = document.querySelector(`#jobs-table tr[data-job-id="${id}"] td.variant`);
    getSelection().selectAllChildren(cell);
  }, study.runs[5].id);
  const selected = await page.evaluate(() => getSelection().toString());
  assert.equal(selected, study.runs[5].variant);
  await Refreshes(page, 2);
  assert.equal(
    await page.evaluate(() => getSelection().toString()),
    selected,
    'the selection is kept',
  );
  // A sort from the keyboard: Enter on the seed heading, twice, focus kept between.
  await page.locator('#jobs-table th button[data-sort=seed]').focus();
  await page.keyboard.press('Enter');
  await Refreshes(page, 1);
  assert.equal(
    await page.evaluate(() => document.activeElement?.dataset?.sort),
    'seed',
    'focus stays on the heading',
  );
  const Seeds = () =>
    page
      .locator('#jobs-table tbody tr[data-job-id] td.seed')
      .evaluateAll((cells) => cells.map((c) => c.textContent));
  const descending = await Seeds();
  await page.keyboard.press('Enter');
  const ascending = await Seeds();
  const First = (s) => (s === '–' ? null : Number(s.split(',')[0]));
  const known = ascending.map(First).filter((s) => s !== null);
  assert.deepEqual(
    known,
    [...known].sort((a, b) => a - b),
    `seeds ascending, the study's "0, 1, 2, 3, 4" among them: ${ascending}`,
  );
  assert.ok(ascending.includes('0, 1, 2, 3, 4') && descending[0] !== ascending[0]);
  assert.equal(
    await page.locator('#jobs-table th:has(button[data-sort=seed])').getAttribute('aria-sort'),
    'ascending',
  );
});

session.Test('seeds go out as the API reads them: exactly, a count, three by default', async () => {
  const { page, url, api } = session;
  await page.goto(`${url}/#/jobs`);
  await page.check('input[name=kind][value=ablation]');
  assert.equal(await page.locator('#f-seeds').inputValue(), '0, 1, 2', 'three seeds by default');
  await page.selectOption('#f-preset', 'smoke');
  await page.fill('#f-seeds', '3');
  assert.match(await page.locator('#hint-seeds').textContent(), /^3 seeds: 0, 1, 2$/);
  assert.match(await page.locator('#spec-preview').textContent(), /"seeds": 3\b/);
  await page.fill('#f-seeds', '9007199254740993, 1');
  assert.match(await page.locator('#spec-preview').textContent(), /9007199254740993,\s+1/);
  let sent = '';
  await page.route(`${url}/api/v1/jobs`, (route) => {
    if (route.request().method() === 'POST') sent = route.request().postData();
    return route.continue();
  });
  await page.click('#submit-job');
  const link = page.locator('#submit-status a');
  await link.waitFor();
  await page.unroute(`${url}/api/v1/jobs`);
  assert.match(sent, /"seeds":\[9007199254740993,1\]/);
  const id = (await link.textContent()).replace('#', '');
  await api.Call('POST', `/jobs/${id}/cancel`);
  const stored = await (await fetch(`${url}/api/v1/jobs/${id}`)).text();
  assert.match(stored, /"seeds":\[9007199254740993,1\]/, 'stored as typed');
});
