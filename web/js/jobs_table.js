// The runs table the Jobs view and an ablation's page share: one dense row per job (its id and
// name, kind and lineage, variant, seed, state with the reason a job failed, progress with the
// server's ETA, success, duration, actions), sortable headings, search. Rows are updated in place
// (RowSet): a refresh rewrites only the cells whose content changed, so keyboard focus, a text
// selection and a sort made from the keyboard survive it.

import { Delete, Post } from './api.js';
import {
  DurationOf,
  HasEpisodes,
  IsEvaluation,
  IsStudy,
  kStates,
  kTerminalStates,
  LineageOf,
  StorageWaitText,
  Trains,
  WaitsOn,
} from './model.js';
import { FormatDuration, FormatPercent, FormatSteps, FormatTime, h } from './util.js';

// The progress text: per cent, what an unfinished job waits for while the disk cannot take
// writes, steps or an ablation's runs, the server's ETA, what a waiting job waits on.
export function ProgressText(job) {
  const { fraction, done, total, eta_s, children } = job.progress;
  if (job.state === 'succeeded') return children ? `done · ${children.total} runs` : 'done';
  let text = FormatPercent(job.state === 'succeeded' ? 1 : (fraction ?? 0), 0);
  if (job.storage_wait) {
    const disk = { storage_full: 'disk full', storage_unwritable: 'disk read-only' };
    text += ` · waiting for storage (${disk[job.storage_wait.code] ?? 'disk'})`;
  }
  if (children) {
    text += ` · ${children.running} / ${children.total} running`;
    if (children.finished) text += ` · ${children.finished} done`;
    if (children.failed) text += ` · ${children.failed} failed`;
  } else if (done !== null && total) {
    text += ` · ${FormatSteps(done)}/${FormatSteps(total)}`;
  }
  if (job.state === 'running' && eta_s !== null) text += ` · ETA ${FormatDuration(eta_s)}`;
  const waits = job.state === 'waiting' && !children ? WaitsOn(job) : [];
  if (waits.length) text += ` · waiting for ${waits.map((id) => `#${id}`).join(', ')}`;
  return text;
}

// A progress bar with its percentage and ETA written out (not colour alone), named for its job.
export function ProgressBar(job) {
  const shown = job.state === 'succeeded' ? 1 : (job.progress.fraction ?? 0);
  const text = ProgressText(job);
  return h(
    'div',
    {
      class: `progress state-${job.state}`,
      role: 'progressbar',
      'aria-label': `progress of #${job.id}`,
      'aria-valuemin': '0',
      'aria-valuemax': '100',
      'aria-valuenow': String(Math.round(100 * shown)),
      'aria-valuetext': text,
      title: job.storage_wait ? `${text}: ${StorageWaitText(job.storage_wait)}` : text,
      dataset: { fraction: String(shown), storage: job.storage_wait?.code },
    },
    h('div', { class: 'progress-fill', style: `width: ${(100 * shown).toFixed(1)}%` }),
    h('span', { class: 'progress-text' }, text),
  );
}

export function StateBadge(state) {
  const marks = {
    waiting: '…',
    queued: '◷',
    running: '▶',
    succeeded: '✓',
    failed: '✗',
    cancelled: '⊘',
  };
  return h(
    'span',
    { class: `badge state-${state}`, dataset: { state } },
    `${marks[state] || ''} ${state}`,
  );
}

// What deleting `job` does besides, for the question asked first: a study's run leaves its
// study's report with one run fewer.
export function DeleteQuestion(job, study_runs = null) {
  let text = `Delete #${job.id} (${job.kind}) with its metrics, checkpoints and episodes?`;
  if (job.parent) {
    const runs = study_runs ? ` from ${study_runs} runs to ${study_runs - 1}` : ' by one run';
    text += ` It is a run of study #${job.parent}: the study's report shrinks${runs}.`;
  }
  return text;
}

// Cancel, retry and delete buttons for a job; `after(verb)` runs once the server has answered.
export function JobActions(job, context, after) {
  const Act = (verb, Call) => async (event) => {
    if (verb === 'delete' && !confirm(DeleteQuestion(job))) return;
    event.target.disabled = true;
    try {
      await Call();
      context.banner('');
    } catch (error) {
      context.report(error);
    }
    after(verb);
  };
  const Button = (verb, label, Call) =>
    h(
      'button',
      {
        type: 'button',
        class: 'small',
        onclick: Act(verb, Call),
        dataset: { action: verb },
        'aria-label': `${label} #${job.id}`,
      },
      label,
    );
  const actions = [];
  if (!kTerminalStates.includes(job.state))
    actions.push(Button('cancel', 'Cancel', () => Post(`/jobs/${job.id}/cancel`)));
  if (job.state === 'failed' || job.state === 'cancelled')
    actions.push(Button('retry', 'Retry', () => Post(`/jobs/${job.id}/retry`)));
  if (kTerminalStates.includes(job.state))
    actions.push(Button('delete', 'Delete', () => Delete(`/jobs/${job.id}`)));
  return actions;
}

// The success a row shows: an evaluation's success rate, any other job's peak.
function SuccessOfRow(job) {
  return IsEvaluation(job) ? job.eval_success : job.peak_success;
}

// Lineage links after a row's kind: "← checkpoint 12 (step 4000) of #3" or "← prior #3".
function Lineage(job) {
  const steps = LineageOf(job);
  if (!steps.length) return '';
  return h(
    'span',
    { class: 'muted lineage' },
    ' ← ',
    steps.map((s) => [
      s.label === 'prior' ? '' : `${s.label}`,
      s.job !== null
        ? [
            s.label === 'prior' ? 'prior ' : ' of ',
            h(
              'a',
              { href: `#/job/${s.job}`, class: 'lineage-job', dataset: { jobId: String(s.job) } },
              `#${s.job}`,
            ),
          ]
        : '',
    ]),
  );
}

// The row's links: a study's compare; replay where recorded episodes exist, else (a finished job
// that trains) a pointer to its checkpoints' evaluate buttons.
export function JobLinks(job) {
  const links = [];
  if (IsStudy(job)) links.push(h('a', { href: `#/compare?ablation=${job.id}` }, 'compare'));
  if (HasEpisodes(job))
    links.push(h('a', { href: `#/replay/${job.id}`, class: 'replay-link' }, 'replay'));
  else if (Trains(job) && job.state === 'succeeded') {
    links.push(
      h(
        'a',
        {
          href: `#/job/${job.id}`,
          class: 'evaluate-link muted',
          title:
            'no recorded episodes yet: evaluate one of its checkpoints (on its page) to record some',
        },
        'evaluate',
      ),
    );
  }
  return links;
}

// Why a job failed, in the row: its reason and message, cut to the cell (all of it on hover).
function Reason(job) {
  if (!job.error) return '';
  const text = [job.error.reason, job.error.message].filter(Boolean).join(': ');
  return h('span', { class: 'reason cut', title: text }, text);
}

// The checkbox cell of a row.
function SelectCell(job, select) {
  const box = h('input', {
    type: 'checkbox',
    class: 'select-job',
    value: String(job.id),
    'aria-label': `select #${job.id}`,
    checked: select.ticked.has(job.id),
  });
  box.addEventListener('change', () => select.onchange(job.id, box.checked));
  return h('td', { class: 'select' }, box);
}

// A row's kind, preset, study and lineage, cut to the cell (all of it in its tooltip).
function KindText(job) {
  const study = job.parent
    ? h(
        'span',
        { class: 'muted' },
        ' in ',
        h('a', { href: `#/job/${job.parent}` }, `#${job.parent}`),
      )
    : '';
  const span = h(
    'span',
    { class: 'cut' },
    `${job.kind}${job.preset ? ` · ${job.preset}` : ''}`,
    study,
    Lineage(job),
  );
  span.title = span.textContent;
  return span;
}

// Text cut to its cell's width, whole in its tooltip.
const Cut = (text) => h('span', { class: 'cut', title: text }, text);

// The cells of one row; with `select` ({ticked: Set of ids, onchange}), a checkbox first.
function Cells(job, context, refresh, select) {
  const duration = DurationOf(job);
  const success = SuccessOfRow(job);
  const cells = select ? [SelectCell(job, select)] : [];
  cells.push(
    h(
      'td',
      { class: 'num id', title: `created ${FormatTime(job.created_at)}` },
      h('a', { href: `#/job/${job.id}` }, `#${job.id}`),
      job.name ? h('span', { class: 'muted job-name cut', title: job.name }, ` ${job.name}`) : '',
    ),
    h('td', { class: 'kind' }, KindText(job)),
    h('td', { class: 'variant' }, Cut(job.variant || '–')),
    h('td', { class: 'num seed' }, Cut(job.seed === '' ? '–' : String(job.seed))),
    h('td', { class: 'state' }, StateBadge(job.state)),
    // A failed job's progress is why it failed.
    h('td', { class: 'progress-cell' }, job.error ? Reason(job) : ProgressBar(job)),
    h(
      'td',
      {
        class: 'num success',
        dataset: { peak: String(job.peak_success ?? ''), success: String(success ?? '') },
        title: IsEvaluation(job)
          ? 'success rate of the evaluation'
          : 'peak success rate of its evaluations',
      },
      FormatPercent(success),
    ),
    h(
      'td',
      { class: 'num duration', dataset: { durationS: duration === null ? '' : String(duration) } },
      FormatDuration(duration),
    ),
    h('td', { class: 'actions' }, ...JobLinks(job), ...JobActions(job, context, refresh)),
  );
  return cells;
}

// One row, built whole.
export function JobRow(job, context, refresh, select = null) {
  return h(
    'tr',
    { dataset: { jobId: String(job.id), state: job.state, kind: job.kind } },
    ...Cells(job, context, refresh, select),
  );
}

// Rewrites `cell` as `fresh` when what was built for it last differs, keeping the element (and
// what has focus inside it when it did not change). What was built is compared, not the live
// cell, which a script or the browser may have marked.
function Patch(cell, fresh) {
  const built = fresh.outerHTML;
  if (cell.built === built) return;
  cell.built = built;
  for (const { name } of [...cell.attributes])
    if (!fresh.hasAttribute(name)) cell.removeAttribute(name);
  for (const { name, value } of [...fresh.attributes])
    if (cell.getAttribute(name) !== value) cell.setAttribute(name, value);
  cell.replaceChildren(...fresh.childNodes);
}

// The rows of a table body, kept by job id and updated in place.
export class RowSet {
  constructor(body, context, refresh, select = null) {
    Object.assign(this, { body, context, refresh, select, rows: new Map(), empty: null });
  }

  // Shows `jobs` in this order: new rows are made, changed cells rewritten, rows moved only
  // where the order changed, rows of jobs no longer shown removed. `empty_text` fills an empty
  // table.
  Show(jobs, empty_text = 'no jobs') {
    const shown = new Set(jobs.map((j) => j.id));
    for (const [id, row] of this.rows) if (!shown.has(id)) (row.remove(), this.rows.delete(id));
    jobs.forEach((job, i) => {
      let row = this.rows.get(job.id);
      const cells = Cells(job, this.context, this.refresh, this.select);
      if (!row) {
        row = h('tr', {}, ...cells);
        cells.forEach((cell) => (cell.built = cell.outerHTML));
        this.rows.set(job.id, row);
      } else {
        cells.forEach((cell, k) => Patch(row.cells[k], cell));
      }
      Object.assign(row.dataset, { jobId: String(job.id), state: job.state, kind: job.kind });
      if (this.body.children[i] !== row) this.body.insertBefore(row, this.body.children[i] || null);
    });
    this.ShowEmpty(jobs.length ? '' : empty_text);
  }

  ShowEmpty(text) {
    if (this.empty) this.empty.remove();
    this.empty = null;
    if (!text) return;
    this.empty = h(
      'tr',
      { class: 'empty' },
      h('td', { colspan: String(kColumns.length + (this.select ? 1 : 0)), class: 'muted' }, text),
    );
    this.body.append(this.empty);
  }
}

// A seed's sort key: the first of a list ("0, 1, 2"), exactly (a BigInt beyond 2^53); null when
// it has none.
function SeedKey(job) {
  const first = String(job.seed ?? '').split(/[,\s]+/)[0];
  if (!/^\d+$/.test(first)) return null;
  const n = Number(first);
  return Number.isSafeInteger(n) ? n : BigInt(first);
}

// The columns: heading and, for the sortable ones, the key a row sorts by. (When a job was
// created is the id's tooltip: ids are in order of creation, and the table must fit a laptop.)
export const kColumns = [
  ['id', (j) => j.id],
  ['kind', (j) => `${j.kind} ${j.preset}`],
  ['variant', (j) => j.variant],
  ['seed', SeedKey],
  ['state', (j) => kStates.indexOf(j.state)],
  ['progress', (j) => (j.state === 'succeeded' ? 1 : j.progress.fraction)],
  ['success', SuccessOfRow],
  ['duration', (j) => DurationOf(j)],
  ['', null],
];

// Rows sorted by column `key` (ascending, or descending with `descending`), unknown values last.
export function SortJobs(jobs, key, descending) {
  const column = kColumns.find(([name]) => name === key);
  if (!column || !column[1]) return jobs;
  const Of = column[1];
  const sign = descending ? -1 : 1;
  const Missing = (v) => v === null || v === undefined || v === '' || Number.isNaN(v);
  return [...jobs].sort((a, b) => {
    const x = Of(a);
    const y = Of(b);
    const missing = Missing(x) - Missing(y);
    if (missing) return missing;
    if (x < y) return -sign;
    if (x > y) return sign;
    return b.id - a.id;
  });
}

// Whether a job matches the search text: every word must. A number ("12" or "#12") is a job's id
// or a seed, exactly; other words are found in its name, kind, preset, variant or state.
export function MatchesSearch(job, text) {
  const words = text.toLowerCase().split(/\s+/).filter(Boolean);
  const hay = [job.name, job.kind, job.preset, job.variant, job.state].join(' ').toLowerCase();
  const seeds = String(job.seed ?? '').split(/[,\s]+/);
  return words.every((w) => {
    const number = /^#?(\d+)$/.exec(w);
    if (!number) return hay.includes(w);
    return String(job.id) === number[1] || (!w.startsWith('#') && seeds.includes(number[1]));
  });
}

// A table of job rows around `body` (a tbody). With `sort` ({key, descending, onsort}), the
// headings of sortable columns are buttons; with `select`, a first column of checkboxes.
export function JobTable(body, id, { sort = null, select = false } = {}) {
  const table = h('table', { class: 'jobs', id }, h('thead', {}, h('tr')), body);
  SetHeadings(table, sort, select);
  return table;
}

// The headings of a JobTable: sortable ones are buttons that read as headings.
function Headings(sort, select) {
  const headings = kColumns.map(([name, Of]) => {
    if (!sort || !Of)
      return h('th', { scope: 'col' }, name || h('span', { class: 'visually-hidden' }, 'actions'));
    return h(
      'th',
      { scope: 'col' },
      h(
        'button',
        {
          type: 'button',
          class: 'sort',
          dataset: { sort: name },
          onclick: () => sort.onsort(name),
        },
        name,
      ),
    );
  });
  if (select)
    headings.unshift(
      h('th', { class: 'select', scope: 'col' }, h('span', { class: 'visually-hidden' }, 'select')),
    );
  return headings;
}

// Writes the sort a JobTable shows into its headings, in place: a sort made from the keyboard
// keeps its focus.
export function SetHeadings(table, sort, select) {
  const row = table.tHead.rows[0];
  if (!row.children.length) row.append(...Headings(sort, select));
  if (!sort) return;
  for (const button of row.querySelectorAll('button.sort')) {
    const active = sort.key === button.dataset.sort;
    button.textContent = `${button.dataset.sort}${active ? (sort.descending ? ' ▼' : ' ▲') : ''}`;
    button.parentElement.setAttribute(
      'aria-sort',
      active ? (sort.descending ? 'descending' : 'ascending') : 'none',
    );
  }
}
