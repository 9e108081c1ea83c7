// An ablation's own page and the jobs list while its runs go: the progress over all its runs
// (the server's) only grows and reaches 100 %, the study reads "k / N running" with an ETA while
// they run, and "done" at the end. Budgets are tiny (config overrides): this is about the page.

import assert from 'node:assert/strict';

import { BrowserSession, WaitSucceeded } from './harness.mjs';

const kStudyTimeoutMs = 300000;
const kTiny = {
  total_steps: 4000,
  preload_steps: 1000,
  eval_every: 2000,
  eval_episodes: 2,
  checkpoint_every: 2000,
};
const session = BrowserSession();

// Records, in the page, every progress bar of `selector` as it is drawn: [fraction, text].
function Record(page, selector) {
  return page.evaluate((selector) => {
    window.__progress = [];
    const Note = () => {
      const bar = document.querySelector(selector);
      if (!bar) return;
      const entry = [Number(bar.dataset.fraction), bar.textContent];
      const last = window.__progress[window.__progress.length - 1];
      if (!last || last[0] !== entry[0] || last[1] !== entry[1]) window.__progress.push(entry);
    };
    new MutationObserver(Note).observe(document.body, {
      subtree: true,
      childList: true,
      characterData: true,
    });
    Note();
  }, selector);
}

session.Test("an ablation's progress over its runs is monotone and reaches 100 %", async (t) => {
  const { page, api, url } = session;
  const prior = await api.Post('/jobs', {
    kind: 'prior',
    preset: 'smoke',
    config: kTiny,
  });
  await WaitSucceeded(api, prior.id, kStudyTimeoutMs);
  const study = await api.Post('/jobs', {
    kind: 'ablation',
    preset: 'smoke',
    prior: { job: prior.id },
    variants: ['ours'],
    seeds: [0, 1, 2],
    config: kTiny,
  });
  // The job page of the study, and the jobs list in a second tab.
  const list = await page.context().newPage();
  await list.goto(`${url}/#/jobs`);
  await list.locator(`#jobs-table tr[data-job-id="${study.id}"]`).waitFor();
  await Record(list, `#jobs-table tr[data-job-id="${study.id}"] .progress`);
  await page.goto(`${url}/#/job/${study.id}`);
  await page.locator('.job-header .progress').waitFor();
  await Record(page, '.job-header .progress');

  await WaitSucceeded(api, study.id, kStudyTimeoutMs);
  await page.locator('.job-header .badge[data-state=succeeded]').waitFor();
  await list.locator(`#jobs-table tr[data-job-id="${study.id}"][data-state=succeeded]`).waitFor();
  for (const [name, tab] of [
    ['job page', page],
    ['jobs list', list],
  ]) {
    const seen = await tab.evaluate(() => window.__progress);
    t.diagnostic(
      `${name}: ${seen.map(([f, text]) => `${(100 * f).toFixed(0)}% "${text}"`).join(' → ')}`,
    );
    const fractions = seen.map(([f]) => f);
    for (let i = 1; i < fractions.length; i++) {
      assert.ok(
        fractions[i] >= fractions[i - 1],
        `${name}: progress went back: ${fractions.join(', ')}`,
      );
    }
    assert.equal(fractions[fractions.length - 1], 1, `${name}: ends at 100 %`);
    assert.ok(
      seen.some(([f, text]) => f > 0 && f < 1 && /\d \/ 3 running/.test(text)),
      `${name}: "k / 3 running" while the runs go: ${seen.map((s) => s[1]).join(' | ')}`,
    );
    assert.match(seen[seen.length - 1][1], /done · 3 runs/);
  }
  const list_texts = (await list.evaluate(() => window.__progress)).map((s) => s[1]);
  assert.ok(
    list_texts.some((text) => /ETA \d/.test(text)),
    `an ETA in the list: ${list_texts.join(' | ')}`,
  );
  await list.close();
});
