// Jobs a researcher can manage (issue 31 items 4, 5, 9, 11), on synthetic jobs in the store and a
// daemon with one worker: a failed job says why first; a spec that could only fail at run time is
// refused at submission; a retried job that fails again shows every attempt; delete from the page
// (saying what it does to a study); a waiting job names what it waits on; an evaluation shows its
// own results and network; the replay picker lists only recorded jobs; a log without evaluations
// lists them from the curves;
// the banner, a field's error and the 404 page each go or say it once; line names cover no point;
// a job waiting for storage (a full disk) says so.

import assert from 'node:assert/strict';

import { BrowserSession, WaitFor } from './harness.mjs';
import { Store } from './synthetic.mjs';

const session = BrowserSession({ workers: 1 });
let jobs = null;

// The synthetic jobs: a prior with evaluations (falling success) and a checkpoint, a target whose
// prior checkpoint is gone (failed), a target waiting on a running prior, a succeeded evaluation
// with a recording, an evaluation of a checkpoint whose file is missing (queued: it will fail), a
// finished two-run study.
function Seed(daemon) {
  const store = new Store(101);
  const { prior, checkpoint } = SeedPrior(store);
  const { failed, running, waiting } = SeedTargets(store, prior);
  const evaluation = store.Evaluation(checkpoint, { success: 0.4, episodes: 10 });
  const { study, runs } = store.FinishedStudy(prior);
  store.Apply(daemon);
  // Ids 1010 and up: "#101" must find the prior alone, not these too.
  const later = new Store(1010);
  const doomed = later.Job({
    kind: 'eval',
    state: 'queued',
    name: 'its checkpoint file is gone',
    spec: { checkpoint, episodes: 2, record_episodes: 0 },
  });
  later.Apply(daemon);
  return { prior, checkpoint, failed, running, waiting, evaluation, study, runs, doomed };
}

// The prior (the store's first job), its falling evaluation curve and its checkpoint.
function SeedPrior(store) {
  const prior = store.Job({
    kind: 'prior',
    state: 'succeeded',
    name: 'falling prior',
    started: 300,
    finished: 200,
    steps: [4000, 4000],
    spec: { config: { hidden_layers: 3, hidden_units: 128 } },
    result: { peak_success: 0.9 },
  });
  const curve = [1000, 2000, 3000, 4000].map((s, k) => [s, 0.9 - 0.2 * k]);
  store.Metrics(prior, 'eval/success_rate', curve);
  return { prior, checkpoint: store.Checkpoint(prior, 4000) };
}

// A failed target of `prior`, a running prior and a target waiting on it.
function SeedTargets(store, prior) {
  const failed = store.Job({
    kind: 'target',
    state: 'failed',
    spec: { variant: 'ours', seed: 0, prior: { job: prior } },
    started: 100,
    finished: 95,
    error: ['io_error', 'prior checkpoint 7: its file cannot be read'],
  });
  const running = store.Job({ kind: 'prior', state: 'running', started: 60, steps: [100, 4000] });
  const waiting = store.Job({
    kind: 'target',
    state: 'waiting',
    spec: { variant: 'her', seed: 1, prior: { job: running } },
    depends_on: [running],
  });
  return { failed, running, waiting };
}

session.Test(
  "a failed job says why first; a target's checkpoint as a prior is refused at submission",
  async () => {
    const { page, url, daemon } = session;
    jobs = Seed(daemon);
    await page.goto(`${url}/#/job/${jobs.failed}`);
    const error = page.locator('#job-error');
    await error.waitFor();
    assert.match(
      await error.textContent(),
      /io_error.*prior checkpoint 7: its file cannot be read/,
    );
    await page.locator('#job-no-curves:not([hidden])').waitFor();
    assert.equal(await page.locator('#job-charts').isHidden(), true, 'no empty charts');
    const below = await page.locator('#job-no-curves').boundingBox();
    assert.ok((await error.boundingBox()).y < below.y, 'the reason comes before the curves panel');
    // The runs table shows the message, not only the code.
    await page.goto(`${url}/#/jobs`);
    const reason = page.locator(`#jobs-table tr[data-job-id="${jobs.failed}"] .reason`);
    await reason.waitFor();
    assert.match(await reason.getAttribute('title'), /its file cannot be read/);
    // A target whose prior is a target's checkpoint: refused, naming the field.
    const target_checkpoint = await page.evaluate(async (prior) => {
      const body = { kind: 'target', preset: 'smoke', prior: { checkpoint: prior } };
      const answer = await fetch('api/v1/jobs', {
        method: 'POST',
        headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify(body),
      });
      return { status: answer.status, body: await answer.json() };
    }, jobs.checkpoint);
    assert.equal(target_checkpoint.status, 201, "a prior's checkpoint is taken");
    await session.api.Call('POST', `/jobs/${target_checkpoint.body.id}/cancel`);
    const store = new Store(2000);
    const other = store.Checkpoint(jobs.failed, 50, 'latest');
    store.Apply(daemon);
    const refused = await session.api.Call('POST', '/jobs', {
      kind: 'target',
      preset: 'smoke',
      prior: { checkpoint: other },
    });
    assert.equal(refused.status, 400);
    assert.equal(refused.body.error.field, 'prior.checkpoint');
    assert.match(refused.body.error.message, /target job's, expected a prior's checkpoint/);
  },
  { allow: /status of 400/ },
);

session.Test('a retried job that fails again shows every attempt', async () => {
  const { page, url, api } = session;
  await WaitFor(
    'the doomed evaluation to fail',
    async () => (await api.Get(`/jobs/${jobs.doomed}`)).state === 'failed',
    { timeout_ms: 120000, interval_ms: 300 },
  );
  await page.goto(`${url}/#/job/${jobs.doomed}`);
  await page.locator('.job-header .badge[data-state=failed]').waitFor();
  await page.locator('#job-attempts li').first().waitFor();
  const before = await page.locator('#job-attempts li').count();
  await page.click('.job-header [data-action=retry]');
  await WaitFor(
    'a second round of attempts on the page',
    async () => {
      const items = await page.locator('#job-attempts li').allTextContents();
      return (
        items.length > before && /^retry 1, attempt \d+: .* · failed/.test(items[items.length - 1])
      );
    },
    { timeout_ms: 120000 },
  );
  assert.match(await page.locator('#job-attempt').textContent(), /after 1 retry/);
  assert.ok(
    Number(await page.locator('#job-live').getAttribute('data-streams')) >= 2,
    'the stream was opened again',
  );
  await page.locator('.job-header .badge[data-state=failed]').waitFor();
});

session.Test(
  'delete from the page says what it does to the study',
  async () => {
    const { page, url, api } = session;
    await page.goto(`${url}/#/job/${jobs.runs[1]}`);
    await page.locator('.job-header [data-action=delete]').waitFor();
    let question = '';
    page.once('dialog', (dialog) => {
      question = dialog.message();
      dialog.accept();
    });
    await page.click('.job-header [data-action=delete]');
    await page.waitForURL(new RegExp(`#/job/${jobs.study}$`));
    assert.match(question, new RegExp(`run of study #${jobs.study}: the study's report shrinks`));
    assert.equal((await api.Call('GET', `/jobs/${jobs.runs[1]}`)).status, 404);
    await page.locator('#job-runs tbody tr').first().waitFor();
    assert.equal(await page.locator('#job-runs tbody tr[data-job-id]').count(), 1);
  },
  { allow: /404/ },
);

session.Test(
  'a waiting job names what it waits on; an evaluation shows its results and network',
  async () => {
    const { page, url } = session;
    await page.goto(`${url}/#/job/${jobs.waiting}`);
    await page.locator('#job-waits').waitFor();
    await WaitFor(
      "the dependency's state",
      async () =>
        (await page.locator('#job-waits').textContent()) ===
        `waiting for #${jobs.running} (running) to succeed`,
      { timeout_ms: 10000 },
    );
    await page.goto(`${url}/#/job/${jobs.evaluation}`);
    await page.locator('#eval-result').waitFor();
    assert.match(
      await page.locator('#eval-result tr[data-key=success_rate]').textContent(),
      /40\.0 %/,
    );
    assert.equal(
      await page.locator('#job-charts').isHidden(),
      true,
      'no training charts for an evaluation',
    );
    assert.match(
      await page.locator('#job-eval').textContent(),
      new RegExp(
        `checkpoint ${jobs.checkpoint} \\(step 4000\\) of #${jobs.prior} · network 3 × 128 units`,
      ),
    );
    assert.match(await page.locator('#job-network').textContent(), /3 × 128 units/);
  },
);

session.Test("a running job's header keeps keyboard focus while its progress moves", async () => {
  const { page, url, daemon } = session;
  await page.goto(`${url}/#/job/${jobs.running}`);
  await page.locator('#job-live[data-status=open]').waitFor();
  const cancel = page.locator('.job-header [data-action=cancel]');
  await cancel.focus();
  const text = page.locator('.job-header .progress-text');
  for (const done of [1000, 2000]) {
    const store = new Store();
    store.Steps(jobs.running, done);
    store.Apply(daemon);
    await WaitFor(
      `the header at ${done} steps`,
      async () => (await text.textContent()).includes(`${done / 1000}k/4k`),
      { timeout_ms: 30000 },
    );
  }
  assert.equal(
    await page.evaluate(() => document.activeElement?.dataset.action),
    'cancel',
    'the focused button is the one the header had',
  );
});

// The daemon's answers with the store degraded (a full disk), as the API says it then: every
// unfinished job has waiting_for_storage {code, message, since}. (The daemon's side is
// tests/e2e/storage_faults_e2e.sh, on a real full tmpfs; here the page's side of it.)
async function DiskFull(page, url, job) {
  const wait = {
    code: 'storage_full',
    message: 'database or disk is full',
    since: '2025-01-02T03:04:05.000Z',
  };
  const Waiting = (j) =>
    ['succeeded', 'failed', 'cancelled'].includes(j.state)
      ? j
      : { ...j, waiting_for_storage: wait };
  const Rewrite = (Change) => async (route) => {
    const answer = await route.fetch();
    await route.fulfill({ response: answer, json: Change(await answer.json()) });
  };
  const routes = [
    [`${url}/api/v1/jobs/${job}`, Rewrite(Waiting)],
    [`${url}/api/v1/jobs?*`, Rewrite((body) => ({ ...body, jobs: body.jobs.map(Waiting) }))],
    // No stream meanwhile: its state events would say what the real daemon says.
    [`${url}/api/v1/jobs/${job}/events*`, (route) => route.abort('failed')],
  ];
  for (const [pattern, handler] of routes) await page.route(pattern, handler);
  return async () => {
    for (const [pattern, handler] of routes) await page.unroute(pattern, handler);
  };
}

session.Test(
  'a job waiting for storage says so, on its page and in the runs table, until it goes on',
  async () => {
    const { page, url } = session;
    const healthy = await DiskFull(page, url, jobs.running);
    await page.goto(`${url}/#/jobs`);
    const bar = page.locator(`#jobs-table tr[data-job-id="${jobs.running}"] .progress`);
    await page
      .locator(`#jobs-table tr[data-job-id="${jobs.running}"] .progress[data-storage]`)
      .waitFor();
    assert.equal(await bar.getAttribute('data-storage'), 'storage_full');
    assert.match(await bar.textContent(), /waiting for storage \(disk full\)/);
    assert.match(
      await bar.getAttribute('title'),
      /the data directory is full \(database or disk is full\)/,
    );
    const finished = page.locator(`#jobs-table tr[data-job-id="${jobs.prior}"] .progress`);
    assert.doesNotMatch(
      await finished.textContent(),
      /storage/,
      'a finished job waits for nothing',
    );
    await page.goto(`${url}/#/job/${jobs.running}`);
    const box = page.locator('#job-storage-wait');
    await box.waitFor();
    const since = await page.evaluate(() => new Date('2025-01-02T03:04:05.000Z').toLocaleString());
    assert.equal(
      await box.textContent(),
      `Waiting for storage since ${since}: the data directory is full (database or disk is full); ` +
        'the job goes on by itself once the disk takes writes again.',
    );
    await session.Accessible('the page of a job waiting for storage');
    // The disk takes writes again: the stream comes back, and with it the daemon's word.
    await healthy();
    await box.waitFor({ state: 'detached', timeout: 30000 });
    await page.locator('#job-live[data-status=open]').waitFor({ timeout: 30000 });
  },
  { allow: /ERR_FAILED|Failed to fetch/ },
);

session.Test(
  'the replay picker lists only recorded jobs; the log has the evaluations',
  async () => {
    const { page, url } = session;
    await page.goto(`${url}/#/replay`);
    await page
      .locator(`#replay-job option[value="${jobs.evaluation}"]`)
      .waitFor({ state: 'attached' });
    const offered = await page
      .locator('#replay-job option')
      .evaluateAll((os) => os.map((o) => o.value).filter(Boolean));
    assert.deepEqual(offered, [String(jobs.evaluation)]);
    // A job whose log has no evaluations (run before the daemon logged them): they are listed
    // from its curves, under the log.
    await page.goto(`${url}/#/job/${jobs.prior}`);
    await page.locator('#job-log-evaluations li >> nth=3').waitFor();
    assert.match(
      await page.locator('#job-log-evaluations').textContent(),
      /evaluation at step 4k: success 30\.0 %/,
    );
    assert.equal(await page.locator('#job-log-evaluations').isVisible(), true);
    const steps = await page
      .locator('#job-log-evaluations li')
      .evaluateAll((items) => items.map((li) => Number(li.dataset.step)));
    assert.deepEqual(steps, [1000, 2000, 3000, 4000], 'in step order, each once');
  },
);

session.Test(
  'the banner goes when the daemon answers again; a field error when the field is edited',
  async () => {
    const { page, url } = session;
    await page.goto(`${url}/#/jobs`);
    await page.locator(`#jobs-table tr[data-job-id="${jobs.prior}"]`).waitFor();
    await page.route(`${url}/api/v1/jobs?*`, (route) => route.abort('failed'));
    await page.locator('#banner:not([hidden])').waitFor();
    assert.match(await page.locator('#banner').textContent(), /does not answer/);
    await page.unroute(`${url}/api/v1/jobs?*`);
    await page.locator('#banner[hidden]').waitFor({ state: 'attached', timeout: 20000 });
    await page.check('input[name=kind][value=prior]');
    await page.fill('#f-seed', '-3');
    await page.click('#submit-job');
    const slot = page.locator('#error-seed');
    await WaitFor('the seed error', async () => (await slot.textContent()) !== '', {
      timeout_ms: 20000,
    });
    await page.fill('#f-seed', '4');
    assert.equal(await slot.textContent(), '', 'the message goes with the edit');
    assert.equal(await page.locator('#f-seed').getAttribute('aria-invalid'), null);
  },
  { allow: /ERR_FAILED|Failed to fetch|status of 400/ },
);

session.Test(
  'the 404 page says it once; search finds ids exactly; names cover no point; ticks differ',
  async () => {
    const { page, url } = session;
    await page.goto(`${url}/#/job/987654`);
    await page.locator('#job-not-found').waitFor();
    assert.equal(await page.locator('#banner').isHidden(), true, 'not in the banner too');
    const text = await page.locator('#view').textContent();
    assert.equal(text.split('does not exist').length - 1, 1, `said once: ${text}`);
    await page.goto(`${url}/#/jobs?q=%23101`);
    await page.locator(`#jobs-table tr[data-job-id="${jobs.prior}"]`).waitFor();
    const ids = await page
      .locator('#jobs-table tbody tr[data-job-id]')
      .evaluateAll((rows) => rows.map((r) => Number(r.dataset.jobId)));
    assert.deepEqual(ids, [101]);
    await page.goto(`${url}/#/compare?jobs=${jobs.prior}`);
    const chart = page.locator('#compare-chart figure[data-end-labels="1"]');
    await chart.waitFor();
    assert.equal(
      await chart.getAttribute('data-end-labels-covering'),
      '0',
      "the falling line's name covers none of its points",
    );
    const labels = await chart.evaluate((f) =>
      f.chart.plot.axes[0].values(f.chart.plot, [29400, 29410, 29420]),
    );
    assert.equal(new Set(labels).size, 3, `zoomed-in ticks: ${labels}`);
  },
  { allow: /404/ },
);
