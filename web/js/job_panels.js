// The parts of a job's page, each built from the job as model.js reads it: the header (with why
// a failed job failed, first, and what a waiting one waits on), the result, an evaluation's own
// results, the checkpoints, the spec, the attempts and the log's lines.

import { Download, Post } from './api.js';
import { JobActions, JobLinks, ProgressBar, StateBadge } from './jobs_table.js';
import { AttemptsOf, EvaluationKinds, IsStudy, StorageWaitText, WaitsOn } from './model.js';
import { FormatNumber, FormatPercent, FormatTime, h } from './util.js';

// A result field's label and value: rates in per cent, "wall_s" as "wall time" in seconds,
// "steps_to_90pct_of_peak" as "steps to 90 % of peak" (none when negative).
export function ResultLabel(key) {
  if (/_s$/.test(key))
    return `${key.slice(0, -2).replace(/_/g, ' ')} time`.replace(/ time time$/, ' time');
  return key.replace(/(\d+)pct/g, '$1 %').replace(/_/g, ' ');
}

export function ResultValue(key, value) {
  if (typeof value !== 'number') return FormatNumber(value);
  if (/success|_rate$/.test(key)) return FormatPercent(value);
  if (/_s$/.test(key)) return `${value.toFixed(1)} s`;
  if (/^steps/.test(key) && value < 0) return '–';
  return FormatNumber(value);
}

// A result's scalar fields as a table; success and other rates in per cent.
export function KeyValues(object, id = undefined) {
  const rows = Object.entries(object || {}).filter(([, v]) => typeof v !== 'object' || v === null);
  if (!rows.length) return h('p', { class: 'muted' }, 'none yet');
  return h(
    'table',
    { class: 'kv', id },
    rows.map(([k, v]) =>
      h(
        'tr',
        { dataset: { key: k } },
        h('th', { scope: 'row' }, ResultLabel(k)),
        h('td', {}, ResultValue(k, v)),
      ),
    ),
  );
}

// What a checkpoint is: the trainer saves each periodic one as kind "latest", so only the newest
// of them is the latest; the others are "periodic".
export function CheckpointLabel(checkpoint, list) {
  if (checkpoint.kind !== 'latest') return checkpoint.kind ?? '';
  const newest = Math.max(...list.filter((c) => c.kind === 'latest').map((c) => c.step ?? -1));
  return (checkpoint.step ?? -1) === newest ? 'latest' : 'periodic';
}

// The button that submits an evaluation of checkpoint `c` (of the server's first kind that
// evaluates a checkpoint, model.js EvaluationKinds) and opens its page; none when no kind does.
function EvaluateButton(c, context) {
  const kind = EvaluationKinds()[0];
  if (!kind) return '';
  const evaluate = h(
    'button',
    {
      type: 'button',
      class: 'small',
      title: 'evaluate this checkpoint and record episodes for the replay view',
    },
    'evaluate',
  );
  evaluate.addEventListener('click', async () => {
    evaluate.disabled = true;
    try {
      const answer = await Post('/jobs', { kind, checkpoint: c.id, record_episodes: 3 });
      location.hash = `#/job/${(answer.job ?? answer).id}`;
    } catch (error) {
      context.report(error);
      evaluate.disabled = false;
    }
  });
  return evaluate;
}

function CheckpointRow(c, list, context) {
  const path = `/checkpoints/${c.id}`;
  // The server names the file (Content-Disposition); the link's own name is a fallback.
  const fallback = `needlerl-job${c.job_id ?? ''}-step${c.step ?? ''}-${c.kind ?? 'checkpoint'}.ckpt`;
  const link = h('a', { href: `api/v1${path}`, download: fallback, class: 'download' }, 'download');
  link.addEventListener('click', (event) => {
    event.preventDefault();
    Download(path, fallback)
      .then((name) => (link.dataset.savedAs = name))
      .catch(context.report);
  });
  const evaluate = EvaluateButton(c, context);
  const size = c.bytes !== undefined ? `${(c.bytes / 1024).toFixed(1)} KiB` : '–';
  return h(
    'tr',
    { dataset: { checkpointId: String(c.id) } },
    h('td', { class: 'num' }, c.id),
    h('td', { class: 'num' }, c.step ?? '–'),
    h('td', { class: 'checkpoint-kind' }, CheckpointLabel(c, list)),
    h('td', { class: 'num' }, size),
    h('td', { class: 'mono', title: c.sha256 || '' }, (c.sha256 || '').slice(0, 16)),
    h('td', { class: 'actions' }, link, evaluate),
  );
}

export function CheckpointTable(list, context) {
  if (!list.length) return h('p', { class: 'muted' }, 'no checkpoints yet');
  const headings = ['id', 'step', 'kind', 'size', 'sha256', 'actions'].map((t) =>
    h('th', { scope: 'col' }, t),
  );
  return h(
    'table',
    { class: 'checkpoints' },
    h('thead', {}, h('tr', {}, headings)),
    h(
      'tbody',
      {},
      list.map((c) => CheckpointRow(c, list, context)),
    ),
  );
}

// "attempt 2 (after 1 retry)": which attempt the job is on, counting retries.
function AttemptText(job, log) {
  if (job.attempts === null) return '';
  const rounds = AttemptsOf(log).filter((a) => a.round > 0).length
    ? Math.max(...AttemptsOf(log).map((a) => a.round))
    : 0;
  const all = AttemptsOf(log).length;
  return ` · attempt ${job.attempts}${rounds ? ` after ${rounds} retr${rounds === 1 ? 'y' : 'ies'}` : ''}${all > 1 ? ` · ${all} attempts in all` : ''}`;
}

// Why the job failed, at the top of its page.
function ErrorBox(job) {
  if (!job.error) return '';
  return h(
    'div',
    { class: 'error-box', id: 'job-error', role: 'alert' },
    h(
      'strong',
      {},
      `${job.state === 'failed' ? 'Failed' : 'Error'}: ${job.error.reason || 'error'}`,
    ),
    ' ',
    job.error.message || '',
  );
}

// What the job waits for while the daemon's disk cannot take writes (it goes on by itself once
// the disk can: nothing is lost meanwhile).
function StorageBox(job) {
  const wait = job.storage_wait;
  if (!wait) return '';
  return h(
    'div',
    { class: 'error-box storage-wait', id: 'job-storage-wait', role: 'status' },
    h('strong', {}, `Waiting for storage since ${FormatTime(wait.since)}:`),
    ' ',
    `${StorageWaitText(wait)}; the job goes on by itself once the disk takes writes again.`,
  );
}

// What a waiting job waits on, with each job's state as last read (`waits`: id -> state).
function WaitsBox(job, waits) {
  if (job.state !== 'waiting' || IsStudy(job)) return '';
  const ids = WaitsOn(job);
  if (!ids.length)
    return h('p', { class: 'waits', id: 'job-waits' }, 'waiting for its dependencies');
  const items = ids.map((id) => [
    h('a', { href: `#/job/${id}` }, `#${id}`),
    waits.has(id) ? ` (${waits.get(id)})` : '',
  ]);
  return h(
    'p',
    { class: 'waits', id: 'job-waits' },
    'waiting for ',
    items.map((item, i) => [i ? ', ' : '', item]),
    ' to succeed',
  );
}

// The header: title, state, lineage, why it failed, what it waits on, progress and actions.
export function Header(job, page) {
  const links = JobLinks(job).filter((a) => !a.classList.contains('evaluate-link'));
  if (IsStudy(job))
    links.splice(
      0,
      links.length,
      h(
        'a',
        { href: `#/compare?ablation=${job.id}`, class: 'compare-link' },
        'compare the curves of every run',
      ),
    );
  const meta = h(
    'div',
    { class: 'job-meta' },
    h('span', {}, `variant ${job.variant || '–'} · seed ${job.seed === '' ? '–' : job.seed}`),
    h('span', { id: 'job-attempt' }, AttemptText(job, page.log.lines)),
    h('span', { class: 'muted' }, ` · created ${FormatTime(job.created_at)}`),
    job.parent
      ? h('span', {}, ' · part of ', h('a', { href: `#/job/${job.parent}` }, `#${job.parent}`))
      : '',
  );
  return [
    h(
      'h1',
      {},
      `#${job.id} ${job.kind}`,
      job.name ? ` · ${job.name}` : '',
      ' ',
      StateBadge(job.state),
    ),
    ErrorBox(job),
    StorageBox(job),
    WaitsBox(job, page.waits),
    meta,
    h('div', { class: 'job-progress' }, ProgressBar(job)),
    h(
      'div',
      { class: 'actions' },
      ...links,
      ...JobActions(job, page.context, (verb) => page.AfterAction(verb)),
    ),
  ];
}

// An evaluation's own results: its success rate over its episodes and the rest of its result,
// the checkpoint it evaluated (with the network that made it).
export function EvalPanel(job) {
  const r = job.result || {};
  const source = job.source_checkpoint;
  const rows = Object.fromEntries(
    Object.entries(r).filter(
      ([k, v]) => k !== 'checkpoint_spec' && (typeof v !== 'object' || v === null),
    ),
  );
  return h(
    'div',
    { id: 'job-eval' },
    job.state === 'succeeded'
      ? KeyValues(rows, 'eval-result')
      : h('p', { class: 'muted' }, `no results yet: the evaluation is ${job.state}`),
    source
      ? h(
          'p',
          {},
          'Of checkpoint ',
          h('strong', {}, `${source.id}`),
          source.step !== undefined ? ` (step ${source.step})` : '',
          source.job_id !== undefined
            ? [' of ', h('a', { href: `#/job/${source.job_id}` }, `#${source.job_id}`)]
            : '',
          NetworkText(job) ? ` · network ${NetworkText(job)}` : '',
        )
      : '',
  );
}

// The evaluated checkpoint's network: "2 × 64 units, bf16", from the job that made it.
export function NetworkText(job) {
  const network = job.source_checkpoint?.network ?? job.result?.checkpoint_spec?.config;
  if (!network || network.hidden_layers === undefined) return '';
  return `${network.hidden_layers} × ${network.hidden_units} units${network.precision ? `, ${network.precision}` : ''}`;
}

// Every attempt, oldest first: when it started and how it ended.
export function AttemptsList(log) {
  const attempts = AttemptsOf(log);
  if (!attempts.length) return h('p', { class: 'muted' }, 'not started yet');
  return h(
    'ol',
    { class: 'attempts', id: 'job-attempts' },
    attempts.map((a) =>
      h(
        'li',
        { dataset: { outcome: a.outcome || 'running' } },
        `${a.round ? `retry ${a.round}, ` : ''}attempt ${a.attempt}: started ${FormatTime(a.started)}`,
        a.outcome ? ` · ${a.outcome}${a.message ? `: ${a.message}` : ''}` : ' · running',
      ),
    ),
  );
}
