// The Jobs view: the table of jobs with live progress, filters, cancel/retry, and the submit
// form (jobs_form.js). The table refreshes every second and a half while the view is open.

import { Get, Post } from './api.js';
import { MountSubmitForm } from './jobs_form.js';
import { kKinds, kStates, kTerminalStates, ListFrom, ReadJob } from './model.js';
import { FormatDuration, FormatPercent, FormatShortTime, FormatSteps, FormatTime, h } from './util.js';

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

export function JobRow(job, context, refresh) {
  const links = [h('a', { href: `#/job/${job.id}` }, 'view')];
  if (job.kind === 'ablation') links.push(h('a', { href: `#/compare?ablation=${job.id}` }, 'compare'));
  if (job.kind !== 'ablation' && job.state === 'succeeded') {
    links.push(h('a', { href: `#/replay/${job.id}` }, 'replay'));
  }
  return h('tr', { dataset: { jobId: String(job.id), state: job.state, kind: job.kind } },
           h('td', { class: 'num' }, h('a', { href: `#/job/${job.id}` }, `#${job.id}`),
             job.name ? h('div', { class: 'muted job-name', title: job.name }, job.name) : ''),
           h('td', {}, job.kind, job.parent ? h('span', { class: 'muted' }, ` in #${job.parent}`) : ''),
           h('td', {}, job.variant || '–'),
           h('td', { class: 'num' }, job.seed === '' ? '–' : job.seed),
           h('td', { title: job.error ? job.error.message || '' : undefined }, StateBadge(job.state),
             job.error && job.error.reason ? h('span', { class: 'muted reason' }, ` ${job.error.reason}`) : ''),
           h('td', { class: 'progress-cell' }, ProgressBar(job)),
           h('td', { class: 'num', dataset: { peak: String(job.peak_success ?? '') } },
             FormatPercent(job.peak_success)),
           h('td', { class: 'muted', title: FormatTime(job.created_at) }, FormatShortTime(job.created_at)),
           h('td', { class: 'actions' }, ...links, ...JobActions(job, context, refresh)));
}

// A table of job rows around `body` (a tbody).
export function JobTable(body, id) {
  return h('table', { class: 'jobs', id },
           h('thead', {}, h('tr', {}, ['id', 'kind', 'variant', 'seed', 'state', 'progress',
                                       'peak success', 'created', ''].map((t) => h('th', {}, t)))),
           body);
}

export function Mount(container, route, context) {
  let timer = null;
  let stopped = false;
  let limit = kPageSize;
  const state_filter = h('select', { id: 'filter-state', 'aria-label': 'state' },
                         h('option', { value: '' }, 'any state'),
                         kStates.map((s) => h('option', { value: s }, s)));
  const kind_filter = h('select', { id: 'filter-kind', 'aria-label': 'kind' },
                        h('option', { value: '' }, 'any kind'),
                        kKinds.map((k) => h('option', { value: k }, k)));
  state_filter.value = route.query.get('state') || '';
  kind_filter.value = route.query.get('kind') || '';
  const body = h('tbody');
  const count = h('span', { class: 'muted' });
  const table = JobTable(body, 'jobs-table');

  async function Refresh() {
    clearTimeout(timer);
    try {
      const answer = await Get('/jobs', {
        query: { state: state_filter.value, kind: kind_filter.value, limit },
      });
      const list = ListFrom(answer, 'jobs').map(ReadJob);
      if (stopped) return;
      body.replaceChildren(...list.map((j) => JobRow(j, context, Refresh)));
      if (!list.length) body.append(h('tr', {}, h('td', { colspan: '9', class: 'muted' }, 'no jobs')));
      const more = answer && answer.next_after !== undefined ? answer.next_after !== null : list.length >= limit;
      count.textContent = `${list.length}${more ? '+' : ''} job${list.length === 1 ? '' : 's'}`;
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

  const OnFilter = () => {
    const query = new URLSearchParams();
    if (state_filter.value) query.set('state', state_filter.value);
    if (kind_filter.value) query.set('kind', kind_filter.value);
    history.replaceState(null, '', `#/jobs${query.toString() ? `?${query}` : ''}`);
    Refresh();
  };
  state_filter.addEventListener('change', OnFilter);
  kind_filter.addEventListener('change', OnFilter);

  const form_box = h('section', { class: 'panel submit-panel' });
  container.append(h('div', { class: 'jobs-layout' },
                     h('section', { class: 'panel' },
                       h('div', { class: 'toolbar' }, h('h2', {}, 'Jobs'), state_filter, kind_filter, count),
                       h('div', { class: 'table-wrap' }, table), more_button),
                     form_box));
  MountSubmitForm(form_box, context, Refresh);
  Refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
  };
}
