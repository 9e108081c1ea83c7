// The Jobs view: the table of jobs with live progress, cancel/retry, and the submit form
// (jobs_form.js). The table refreshes every second and a half while the view is open. Its
// state and kind filters ask the server; the variant and preset filters, the search and the sort
// (a click on a column's heading) work on the rows shown. Ticked rows can be compared; the
// filters, search and sort are kept in the URL (#/jobs?state=&kind=&variant=&preset=&q=&sort=).

import { Get, Post } from './api.js';
import { MountSubmitForm } from './jobs_form.js';
import { DurationOf, HasEpisodes, kKinds, kStates, kTerminalStates, LineageOf, ListFrom,
         ReadJob } from './model.js';
import { FormatDuration, FormatPercent, FormatSteps, FormatTime, h } from './util.js';

const kRefreshMs = 1500;
const kPageSize = 100;
const kMaxLimit = 500;

// A progress bar with its percentage and ETA written out (not colour alone). An ablation's is
// over all its runs (the server sums them), with "k / N running" and how many are done.
export function ProgressBar(job) {
  const { fraction, done, total, eta_s, children } = job.progress;
  const finished = kTerminalStates.includes(job.state);
  const shown = job.state === 'succeeded' ? 1 : fraction ?? 0;
  let text = FormatPercent(shown, 0);
  if (children) {
    text += ` · ${children.running} / ${children.total} running`;
    if (children.finished) text += ` · ${children.finished} done`;
    if (children.failed) text += ` · ${children.failed} failed`;
  } else if (done !== null && total) {
    text += ` · ${FormatSteps(done)}/${FormatSteps(total)}`;
  }
  if (!finished && job.state === 'running' && eta_s !== null) text += ` · ETA ${FormatDuration(eta_s)}`;
  if (job.state === 'succeeded') text = children ? `done · ${children.total} runs` : 'done';
  return h('div', {
    class: `progress state-${job.state}`,
    role: 'progressbar',
    'aria-valuemin': '0',
    'aria-valuemax': '100',
    'aria-valuenow': String(Math.round(100 * shown)),
    dataset: { fraction: String(shown) },
  }, h('div', { class: 'progress-fill', style: `width: ${(100 * shown).toFixed(1)}%` }),
     h('span', { class: 'progress-text' }, text));
}

export function StateBadge(state) {
  const marks = { waiting: '…', queued: '◷', running: '▶', succeeded: '✓', failed: '✗',
                  cancelled: '⊘' };
  return h('span', { class: `badge state-${state}`, dataset: { state } },
           `${marks[state] || ''} ${state}`);
}

// Cancel and retry buttons for a job; `after` runs once the server has answered.
export function JobActions(job, context, after) {
  const Act = (verb) => async (event) => {
    event.target.disabled = true;
    try {
      await Post(`/jobs/${job.id}/${verb}`);
      context.banner('');
    } catch (error) {
      context.report(error);
    }
    after();
  };
  const actions = [];
  if (!kTerminalStates.includes(job.state)) {
    actions.push(h('button', { class: 'small', onclick: Act('cancel'), dataset: { action: 'cancel' } }, 'Cancel'));
  }
  if (job.state === 'failed' || job.state === 'cancelled') {
    actions.push(h('button', { class: 'small', onclick: Act('retry'), dataset: { action: 'retry' } }, 'Retry'));
  }
  return actions;
}

// The success a row shows: a training job's peak, an evaluation's success rate.
function SuccessOfRow(job) {
  return job.kind === 'eval' ? job.eval_success : job.peak_success;
}

// Lineage links under a row's kind: "← checkpoint 12 (step 4000) of #3" or "← prior #3".
function Lineage(job) {
  const steps = LineageOf(job);
  if (!steps.length) return '';
  return h('div', { class: 'muted lineage' }, '← ', steps.map((s) => [
    s.label === 'prior' ? '' : `${s.label}`,
    s.job !== null ? [s.label === 'prior' ? 'prior ' : ' of ',
                      h('a', { href: `#/job/${s.job}`, class: 'lineage-job', dataset: { jobId: String(s.job) } }, `#${s.job}`)] : '',
  ]));
}

// The row's links: view; an ablation's compare; replay where recorded episodes exist, else (a
// finished training job) a pointer to its checkpoints' evaluate buttons.
export function JobLinks(job) {
  const links = [h('a', { href: `#/job/${job.id}` }, 'view')];
  if (job.kind === 'ablation') links.push(h('a', { href: `#/compare?ablation=${job.id}` }, 'compare'));
  if (HasEpisodes(job)) links.push(h('a', { href: `#/replay/${job.id}`, class: 'replay-link' }, 'replay'));
  else if ((job.kind === 'prior' || job.kind === 'target') && job.state === 'succeeded') {
    links.push(h('a', { href: `#/job/${job.id}`, class: 'evaluate-link muted',
                        title: 'no recorded episodes yet: evaluate one of its checkpoints (on its page) to record some' },
                 'evaluate to record'));
  }
  return links;
}

// One row; with `select` ({ticked: Set of ids, onchange}), a checkbox first.
export function JobRow(job, context, refresh, select = null) {
  const duration = DurationOf(job);
  const success = SuccessOfRow(job);
  const cells = [];
  if (select) {
    const box = h('input', { type: 'checkbox', class: 'select-job', value: String(job.id), 'aria-label': `select #${job.id}`,
                             checked: select.ticked.has(job.id) });
    box.addEventListener('change', () => select.onchange(job.id, box.checked));
    cells.push(h('td', { class: 'select' }, box));
  }
  return h('tr', { dataset: { jobId: String(job.id), state: job.state, kind: job.kind } }, ...cells,
           h('td', { class: 'num', title: `created ${FormatTime(job.created_at)}` }, h('a', { href: `#/job/${job.id}` }, `#${job.id}`),
             job.name ? h('div', { class: 'muted job-name', title: job.name }, job.name) : ''),
           h('td', {}, job.kind, job.preset ? h('span', { class: 'muted preset' }, ` · ${job.preset}`) : '',
             job.parent ? h('span', { class: 'muted' }, ` in #${job.parent}`) : '', Lineage(job)),
           h('td', {}, job.variant || '–'),
           h('td', { class: 'num' }, job.seed === '' ? '–' : job.seed),
           h('td', { title: job.error ? job.error.message || '' : undefined }, StateBadge(job.state),
             job.error && job.error.reason ? h('span', { class: 'muted reason' }, ` ${job.error.reason}`) : ''),
           h('td', { class: 'progress-cell' }, ProgressBar(job)),
           h('td', { class: 'num success', dataset: { peak: String(job.peak_success ?? ''), success: String(success ?? '') },
                     title: job.kind === 'eval' ? 'success rate of the evaluation' : 'peak success rate of its evaluations' },
             FormatPercent(success)),
           h('td', { class: 'num duration', dataset: { durationS: duration === null ? '' : String(duration) } },
             FormatDuration(duration)),
           h('td', { class: 'actions' }, ...JobLinks(job), ...JobActions(job, context, refresh)));
}

// The columns: heading and, for the sortable ones, the key a row sorts by. (When a job was
// created is the id's tooltip: ids are in order of creation, and the table must fit a laptop.)
const kColumns = [
  ['id', (j) => j.id], ['kind', (j) => `${j.kind} ${j.preset}`], ['variant', (j) => j.variant],
  ['seed', (j) => (j.seed === '' ? null : Number(j.seed))], ['state', (j) => kStates.indexOf(j.state)],
  ['progress', (j) => (j.state === 'succeeded' ? 1 : j.progress.fraction)], ['success', SuccessOfRow],
  ['duration', (j) => DurationOf(j)], ['', null],
];

// Rows sorted by column `key` (ascending, or descending with `descending`), unknown values last.
export function SortJobs(jobs, key, descending) {
  const column = kColumns.find(([name]) => name === key);
  if (!column || !column[1]) return jobs;
  const Of = column[1];
  const sign = descending ? -1 : 1;
  return [...jobs].sort((a, b) => {
    const x = Of(a);
    const y = Of(b);
    const missing = (x === null || x === undefined || x === '') - (y === null || y === undefined || y === '');
    if (missing) return missing;
    if (x < y) return -sign;
    if (x > y) return sign;
    return b.id - a.id;
  });
}

// Whether a job matches the search text: every word in its id, name, kind, preset, variant,
// seed or state.
export function MatchesSearch(job, text) {
  const words = text.toLowerCase().split(/\s+/).filter(Boolean);
  if (!words.length) return true;
  const hay = [`#${job.id}`, job.name, job.kind, job.preset, job.variant, String(job.seed), job.state]
                  .join(' ').toLowerCase();
  return words.every((w) => hay.includes(w));
}

// A table of job rows around `body` (a tbody). With `sort` ({key, descending, onsort}), the
// headings of sortable columns are buttons; with `select`, a first column of checkboxes.
export function JobTable(body, id, { sort = null, select = false } = {}) {
  const headings = kColumns.map(([name, Of]) => {
    if (!sort || !Of) return h('th', {}, name);
    const active = sort.key === name;
    const button = h('button', { type: 'button', class: 'sort', dataset: { sort: name } }, name,
                     active ? (sort.descending ? ' ▼' : ' ▲') : '');
    button.addEventListener('click', () => sort.onsort(name));
    return h('th', { 'aria-sort': active ? (sort.descending ? 'descending' : 'ascending') : 'none' }, button);
  });
  if (select) headings.unshift(h('th', { class: 'select' }, ''));
  return h('table', { class: 'jobs', id }, h('thead', {}, h('tr', {}, headings)), body);
}

export function Mount(container, route, context) {
  let timer = null;
  let stopped = false;
  let limit = kPageSize;
  let list = [];
  const ticked = new Set();
  const q = route.query;
  const sort = { key: q.get('sort')?.replace(/^-/, '') || 'id', descending: q.get('sort') ? q.get('sort').startsWith('-') : true };
  const Select = (id, label, options, value) => {
    const el = h('select', { id, 'aria-label': label }, h('option', { value: '' }, `any ${label}`),
                 options.map((o) => h('option', { value: o }, o)));
    el.value = value || '';
    return el;
  };
  const state_filter = Select('filter-state', 'state', kStates, q.get('state'));
  const kind_filter = Select('filter-kind', 'kind', kKinds, q.get('kind'));
  const info = context.info() || {};
  const variant_filter = Select('filter-variant', 'variant', info.variants || [], q.get('variant'));
  const preset_filter = Select('filter-preset', 'preset', info.presets || [], q.get('preset'));
  const search = h('input', { type: 'search', id: 'jobs-search', placeholder: 'search', 'aria-label': 'search jobs', value: q.get('q') || '' });
  const body = h('tbody');
  const count = h('span', { class: 'muted', id: 'jobs-count' });
  const compare_button = h('button', { type: 'button', class: 'small', id: 'compare-selected', disabled: true }, 'compare selected');
  compare_button.addEventListener('click', () => {
    location.hash = `#/compare?jobs=${[...ticked].sort((a, b) => a - b).join(',')}`;
  });
  // The table is built once (a test or a screen reader may hold on to it); a new sort redraws
  // only its headings.
  const Headings = () => JobTable(h('tbody'), undefined, { sort: { ...sort, onsort: OnSort }, select: true }).tHead;
  const table = JobTable(body, 'jobs-table', { sort: { ...sort, onsort: OnSort }, select: true });
  const table_wrap = h('div', { class: 'table-wrap' }, table);
  const select = {
    ticked,
    onchange(id, on) {
      if (on) ticked.add(id);
      else ticked.delete(id);
      NoteTicked();
    },
  };

  function NoteTicked() {
    compare_button.disabled = ticked.size < 1;
    compare_button.textContent = ticked.size ? `compare selected (${ticked.size})` : 'compare selected';
  }

  // The rows of the last answer that pass the client-side filters and the search, sorted.
  function Draw() {
    const shown = SortJobs(list.filter((j) => (!variant_filter.value || j.variant.split(', ').includes(variant_filter.value)) &&
                                             (!preset_filter.value || j.preset === preset_filter.value) &&
                                             MatchesSearch(j, search.value)), sort.key, sort.descending);
    body.replaceChildren(...shown.map((j) => JobRow(j, context, Refresh, select)));
    if (!shown.length) body.append(h('tr', {}, h('td', { colspan: String(kColumns.length + 1), class: 'muted' }, 'no jobs')));
    return shown.length;
  }

  function OnSort(key) {
    if (sort.key === key) sort.descending = !sort.descending;
    else Object.assign(sort, { key, descending: key !== 'variant' && key !== 'kind' });
    table.tHead.replaceWith(Headings());
    SaveRoute();
    Draw();
  }

  async function Refresh() {
    clearTimeout(timer);
    try {
      const answer = await Get('/jobs', {
        query: { state: state_filter.value, kind: kind_filter.value, limit },
      });
      if (stopped) return;
      list = ListFrom(answer, 'jobs').map(ReadJob);
      const shown = Draw();
      const more = answer && answer.next_after !== undefined ? answer.next_after !== null : list.length >= limit;
      count.textContent = `${shown}${shown !== list.length ? ` of ${list.length}` : ''}${more ? '+' : ''} job${list.length === 1 ? '' : 's'}`;
      more_button.hidden = !more || limit >= kMaxLimit;
      // The first view's load time, for anyone reading the Performance API (the browser test).
      if (!performance.getEntriesByName('jobs-table-rendered').length) performance.mark('jobs-table-rendered');
    } catch (error) {
      context.report(error);
    }
    if (!stopped) timer = setTimeout(Refresh, kRefreshMs);
  }

  const more_button = h('button', { class: 'small', hidden: true, onclick: () => {
    limit = Math.min(kMaxLimit, limit + kPageSize);
    Refresh();
  } }, 'show more');

  function SaveRoute() {
    const query = new URLSearchParams();
    for (const [key, el] of [['state', state_filter], ['kind', kind_filter], ['variant', variant_filter],
                             ['preset', preset_filter], ['q', search]]) {
      if (el.value) query.set(key, el.value);
    }
    if (sort.key !== 'id' || !sort.descending) query.set('sort', `${sort.descending ? '-' : ''}${sort.key}`);
    history.replaceState(null, '', `#/jobs${query.toString() ? `?${query}` : ''}`);
  }
  for (const el of [state_filter, kind_filter]) {
    el.addEventListener('change', () => {
      SaveRoute();
      Refresh();
    });
  }
  for (const el of [variant_filter, preset_filter]) {
    el.addEventListener('change', () => {
      SaveRoute();
      Draw();
    });
  }
  search.addEventListener('input', () => {
    SaveRoute();
    Draw();
  });

  const form_box = h('section', { class: 'panel submit-panel' });
  container.append(h('div', { class: 'jobs-layout' },
                     h('section', { class: 'panel' },
                       h('div', { class: 'toolbar' }, h('h2', {}, 'Jobs'), search, state_filter, kind_filter, variant_filter,
                         preset_filter, compare_button, count),
                       table_wrap, more_button),
                     form_box));
  MountSubmitForm(form_box, context, Refresh);
  Draw();
  Refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}
