// The dashboard shows each job as its kind's row in GET /api/v1/info's kind_table says, never by
// the kind's name (issue 30): every answer of the daemon is rewritten on its way to the page so
// that its kinds have other names (prior → pretrain, target → finetune, ablation → sweep, eval →
// assess), and one job is of a kind the table does not list (mystery). On synthetic jobs in the
// store: the study's compare link and page (its runs, no curves), the evaluation's success, replay
// and panel, the lineage and evaluate link of jobs that train, their curves (ε only for the one
// that learns from a prior), the compare view's pickers, the replay view's list; the unknown kind
// gets the generic page without an error. A view that compared names would miss each of these.

import assert from 'node:assert/strict';

import { BrowserSession } from './harness.mjs';
import { RunResult, Store } from './synthetic.mjs';

// The server's names and the names the page is shown instead.
const kRenamed = { prior: 'pretrain', target: 'finetune', ablation: 'sweep', eval: 'assess' };
const kUnknownKind = 'mystery';
const session = BrowserSession({ workers: 1 });

// Synthetic jobs: a prior with curves and a checkpoint, a target on it, a finished two-run study,
// an evaluation of the checkpoint with a recorded episode, and a prior shown as of kind `mystery`.
function Seed(daemon) {
  const store = new Store();
  const TrainedPrior = (name) => {
    const id = store.Job({
      kind: 'prior',
      state: 'succeeded',
      name,
      started: 300,
      finished: 200,
      steps: [4000, 4000],
      result: { peak_success: 0.9, final_success: 0.7 },
    });
    store.Metrics(
      id,
      'eval/success_rate',
      [1000, 2000, 3000, 4000].map((s, k) => [s, 0.3 * k]),
    );
    return id;
  };
  const prior = TrainedPrior('renamed prior');
  const checkpoint = store.Checkpoint(prior, 4000);
  const target = store.Job({
    kind: 'target',
    state: 'succeeded',
    name: 'renamed target',
    started: 200,
    finished: 100,
    steps: [3000, 3000],
    spec: { variant: 'ours', seed: 0, prior: { job: prior } },
    result: RunResult([[3000, 0.6]]),
  });
  store.Metrics(target, 'eval/success_rate', [[3000, 0.6]]);
  const study = store.FinishedStudy(prior, 'renamed study');
  const evaluation = store.Evaluation(checkpoint, {
    success: 0.75,
    episodes: 4,
    name: 'renamed eval',
  });
  const mystery = TrainedPrior('of no listed kind');
  store.Apply(daemon);
  return { prior, checkpoint, target, ...study, evaluation, mystery };
}

// `body` with every job kind renamed (kRenamed) wherever the API gives one: a job's and its
// spec's "kind", /info's kinds and kind_table names; job `mystery` of kind kUnknownKind.
// Checkpoint kinds (final, latest) are no job kind's name, so they stay.
function Renamed(body, mystery) {
  if (Array.isArray(body)) return body.map((item) => Renamed(item, mystery));
  if (!body || typeof body !== 'object') return body;
  const out = {};
  for (const [key, value] of Object.entries(body)) {
    if (key === 'kind' && kRenamed[value]) out[key] = kRenamed[value];
    else if (key === 'kinds' && Array.isArray(value)) out[key] = value.map((k) => kRenamed[k] ?? k);
    else out[key] = Renamed(value, mystery);
  }
  if (out.name && kRenamed[out.name] && out.inputs !== undefined) out.name = kRenamed[out.name];
  if (out.id === mystery && out.kind) out.kind = kUnknownKind;
  if (out.id === mystery && out.spec?.kind) out.spec.kind = kUnknownKind;
  return out;
}

// Rewrites the daemon's JSON answers to the page (Renamed), and the page's ?kind= back to the
// daemon's names. Streams pass untouched (their events name no kind).
async function RenameKinds(page, url, mystery) {
  const back = Object.fromEntries(Object.entries(kRenamed).map(([k, v]) => [v, k]));
  await page.route(
    (u) => u.href.startsWith(`${url}/api/v1/`) && !u.pathname.endsWith('/events'),
    async (route) => {
      const asked = new URL(route.request().url());
      const kind = asked.searchParams.get('kind');
      if (kind && back[kind]) asked.searchParams.set('kind', back[kind]);
      // The unknown kind's metrics come a second late, so its stream's state event comes while
      // the page's first load still waits for them: that event must not draw the header before
      // the load has shown the panels (OpenJob waits for the header).
      if (asked.pathname.endsWith(`/jobs/${mystery}/metrics`))
        await new Promise((resolve) => setTimeout(resolve, 1000));
      const answer = await route.fetch({ url: asked.href });
      if (!/json/.test(answer.headers()['content-type'] || ''))
        return route.fulfill({ response: answer });
      await route.fulfill({ response: answer, json: Renamed(await answer.json(), mystery) });
    },
  );
}

let jobs = null;

session.Test('the runs table shows each job as its kind row says', async () => {
  const { page, url, daemon } = session;
  jobs = Seed(daemon);
  await RenameKinds(page, url, jobs.mystery);
  await page.goto(`${url}/#/jobs`);
  const Row = (id) => page.locator(`#jobs-table tr[data-job-id="${id}"]`);
  await Row(jobs.mystery).waitFor();
  assert.equal(await Row(jobs.study).getAttribute('data-kind'), 'sweep', 'the kinds are renamed');

  // A study (inputs "children") links to its compare view. (The rows are drawn at once, so a
  // link missing from a drawn row is counted, not waited for.)
  const compare = Row(jobs.study).locator('a[href^="#/compare"]');
  assert.equal(await compare.count(), 1, 'the sweep row links to its compare view');
  assert.equal(await compare.getAttribute('href'), `#/compare?ablation=${jobs.study}`);
  // An EvalResult kind: its success rate in the success column, and a replay link.
  const success = Row(jobs.evaluation).locator('td.success');
  assert.equal(await success.getAttribute('data-success'), '0.75');
  assert.equal(await success.getAttribute('title'), 'success rate of the evaluation');
  const replay = Row(jobs.evaluation).locator('a.replay-link');
  assert.equal(await replay.count(), 1, 'the assess row links to its replay');
  assert.equal(await replay.getAttribute('href'), `#/replay/${jobs.evaluation}`);
  // Kinds that count steps: their peak, and "evaluate" once finished; inputs "prior": lineage.
  assert.equal(await Row(jobs.prior).locator('td.success').getAttribute('data-success'), '0.9');
  for (const id of [jobs.prior, jobs.target])
    assert.equal(await Row(id).locator('a.evaluate-link').count(), 1, `#${id} can be evaluated`);
  const lineage = Row(jobs.target).locator('a.lineage-job');
  assert.equal(await lineage.count(), 1, 'the finetune row links to its prior');
  assert.equal(await lineage.getAttribute('href'), `#/job/${jobs.prior}`);
  assert.match(await Row(jobs.target).locator('.lineage').textContent(), /prior #\d+/);
  // A kind the table does not list: a plain row, no links of any kind's.
  assert.equal(await Row(jobs.mystery).getAttribute('data-kind'), kUnknownKind);
  for (const link of ['a[href^="#/compare"]', 'a.replay-link', 'a.evaluate-link', '.lineage'])
    assert.equal(await Row(jobs.mystery).locator(link).count(), 0, `the mystery row's ${link}`);
});

// The job page's panels as shown: {eval, curves, runs} each visible or not.
async function Panels(page) {
  return {
    eval: await page.locator('#job-eval').isVisible(),
    curves: await page.locator('section[aria-label="learning curves"]').isVisible(),
    runs: await page.locator('section[aria-label="study"]').isVisible(),
  };
}

// Opens job `id`'s page and waits for its header (drawn with its panels) to name `kind`.
async function OpenJob(page, url, id, kind) {
  await page.goto(`${url}/#/job/${id}`);
  await page.locator('h1', { hasText: `#${id} ${kind}` }).waitFor();
}

session.Test('the job page shows the panels its kind row says', async () => {
  const { page, url } = session;
  assert.ok(jobs, 'needs the jobs of the test before');

  await OpenJob(page, url, jobs.study, 'sweep');
  assert.deepEqual(await Panels(page), { eval: false, curves: false, runs: true });
  await page.locator('#job-runs tbody tr[data-state=succeeded] >> nth=1').waitFor();
  assert.equal(await page.locator('#job-runs tbody tr').count(), 2);
  assert.equal(await page.locator('a.compare-link').count(), 1);

  await OpenJob(page, url, jobs.evaluation, 'assess');
  assert.deepEqual(await Panels(page), { eval: true, curves: false, runs: false });
  assert.match(await page.locator('#job-eval').textContent(), /75\.0 %/);

  // Kinds that count steps draw curves; ε waits for its points only where it learns from a prior.
  await OpenJob(page, url, jobs.prior, 'pretrain');
  await page.locator('#job-charts [data-chart=success] figure:not([data-points="0"])').waitFor();
  assert.deepEqual(await Panels(page), { eval: false, curves: true, runs: false });
  assert.equal(await page.locator('#job-charts [data-chart=epsilon]').count(), 0);
  // Its checkpoint is evaluated as the table's EvalResult kind (the button is there).
  await page.locator(`#job-checkpoints tr[data-checkpoint-id="${jobs.checkpoint}"]`).waitFor();
  assert.equal(await page.locator('#job-checkpoints button', { hasText: 'evaluate' }).count(), 1);
  await OpenJob(page, url, jobs.target, 'finetune');
  await page.locator('#job-charts [data-chart=success] figure:not([data-points="0"])').waitFor();
  assert.equal(await page.locator('#job-charts [data-chart=epsilon]').count(), 1);

  // An unknown kind: the generic page (header, spec, result), none of a kind's panels.
  await OpenJob(page, url, jobs.mystery, kUnknownKind);
  assert.deepEqual(await Panels(page), { eval: false, curves: false, runs: false });
  assert.match(await page.locator('#job-spec').textContent(), /"kind": "mystery"/);
});

session.Test('the compare and replay views pick jobs by their kind rows', async () => {
  const { page, url } = session;
  assert.ok(jobs, 'needs the jobs of the test before');
  await page.goto(`${url}/#/compare`);
  // The pickers are drawn at once: the overlay's first, then the studies' list is counted.
  const picker = page.locator('#compare-picker');
  await picker.locator(`label[data-job-id="${jobs.prior}"]`).waitFor();
  assert.equal(
    await page.locator(`#compare-ablations li[data-job-id="${jobs.study}"]`).count(),
    1,
    'the sweep is listed as a study',
  );
  assert.equal(await picker.locator(`label[data-job-id="${jobs.study}"]`).count(), 0);
  assert.equal(await picker.locator(`label[data-job-id="${jobs.prior}"]`).count(), 1);
  assert.equal(await page.locator(`#compare-ablations li[data-job-id="${jobs.prior}"]`).count(), 0);

  await page.goto(`${url}/#/replay`);
  await page.locator('#replay-job option').first().waitFor({ state: 'attached' });
  const option = page.locator(`#replay-job option[value="${jobs.evaluation}"]`);
  assert.equal(await option.count(), 1, 'the assess job is listed for replay');
  assert.match(await option.textContent(), new RegExp(`^#${jobs.evaluation} assess`));
  assert.equal(await page.locator('#replay-job option').count(), 2, 'the evaluation only');
});
