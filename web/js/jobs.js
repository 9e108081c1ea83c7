// The Jobs view: the runs table (jobs_table.js) with live progress, cancel, retry and delete, and
// the submit form (jobs_form.js). The table refreshes every second and a half while the view is
// open, in place. Its state and kind filters ask the server; the variant and preset filters, the
// search and the sort (a click on a column's heading) work on the rows shown. Ticked rows can be
// compared; the filters, search and sort are kept in the URL
// (#/jobs?state=&kind=&variant=&preset=&q=&sort=).

import { Get } from './api.js';
import { JobTable, MatchesSearch, RowSet, SetHeadings, SortJobs } from './jobs_table.js';
import { MountSubmitForm } from './jobs_form.js';
import { kStates, ListFrom, ReadJob } from './model.js';
import { h } from './util.js';

// What other views use from the table.
export { JobActions, JobLinks, JobRow, JobTable, ProgressBar, StateBadge } from './jobs_table.js';

const kRefreshMs = 1500;
const kPageSize = 100;
const kMaxLimit = 500;

// A filter's select, "any <label>" first, set to `value`.
function Select(id, label, options, value) {
  const el = h(
    'select',
    { id, 'aria-label': label },
    h('option', { value: '' }, `any ${label}`),
    options.map((o) => h('option', { value: o }, o)),
  );
  el.value = value || '';
  return el;
}

// The toolbar's controls, set from the route's query.
function Controls(query, info) {
  return {
    state: Select('filter-state', 'state', kStates, query.get('state')),
    kind: Select('filter-kind', 'kind', info.kinds || [], query.get('kind')),
    variant: Select('filter-variant', 'variant', info.variants || [], query.get('variant')),
    preset: Select('filter-preset', 'preset', info.presets || [], query.get('preset')),
    q: h('input', {
      type: 'search',
      id: 'jobs-search',
      placeholder: 'search',
      'aria-label': 'search jobs',
      value: query.get('q') || '',
    }),
  };
}

// The page's state: what the server sent, what is ticked, the sort, the timer.
class JobsPage {
  constructor(container, route, context) {
    const q = route.query;
    this.context = context;
    this.controls = Controls(q, context.info() || {});
    this.sort = {
      key: q.get('sort')?.replace(/^-/, '') || 'id',
      descending: q.get('sort') ? q.get('sort').startsWith('-') : true,
      onsort: (key) => this.OnSort(key),
    };
    Object.assign(this, {
      list: [],
      limit: kPageSize,
      timer: null,
      stopped: false,
      ticked: new Set(),
    });
    this.count = h('span', { class: 'muted', id: 'jobs-count' });
    this.compare = h(
      'button',
      {
        type: 'button',
        class: 'small',
        id: 'compare-selected',
        disabled: true,
        onclick: () => this.Compare(),
      },
      'compare selected',
    );
    this.more = h(
      'button',
      { type: 'button', class: 'small', hidden: true, onclick: () => this.More() },
      'show more',
    );
    const body = h('tbody');
    this.table = JobTable(body, 'jobs-table', { sort: this.sort, select: true });
    const select = { ticked: this.ticked, onchange: (id, on) => this.Tick(id, on) };
    this.rows = new RowSet(body, context, () => this.Refresh(), select);
    this.form_box = h('section', { class: 'panel submit-panel', 'aria-label': 'submit a job' });
    container.append(this.Layout());
    this.Listen();
  }

  Layout() {
    const c = this.controls;
    const tools = h(
      'div',
      { class: 'toolbar' },
      h('h1', {}, 'Jobs'),
      c.q,
      c.state,
      c.kind,
      c.variant,
      c.preset,
      this.compare,
      this.count,
    );
    return h(
      'div',
      { class: 'jobs-layout' },
      h(
        'section',
        { class: 'panel', 'aria-label': 'jobs' },
        tools,
        h(
          'div',
          { class: 'table-wrap', tabindex: '0', role: 'region', 'aria-label': 'the jobs table' },
          this.table,
        ),
        this.more,
      ),
      this.form_box,
    );
  }

  Listen() {
    const c = this.controls;
    for (const el of [c.state, c.kind])
      el.addEventListener('change', () => (this.SaveRoute(), this.Refresh()));
    for (const el of [c.variant, c.preset])
      el.addEventListener('change', () => (this.SaveRoute(), this.Draw()));
    c.q.addEventListener('input', () => (this.SaveRoute(), this.Draw()));
  }

  Tick(id, on) {
    if (on) this.ticked.add(id);
    else this.ticked.delete(id);
    this.compare.disabled = this.ticked.size < 1;
    this.compare.textContent = this.ticked.size
      ? `compare selected (${this.ticked.size})`
      : 'compare selected';
  }

  Compare() {
    location.hash = `#/compare?jobs=${[...this.ticked].sort((a, b) => a - b).join(',')}`;
  }

  More() {
    this.limit = Math.min(kMaxLimit, this.limit + kPageSize);
    this.Refresh();
  }

  // The rows of the last answer that pass the client-side filters and the search, sorted.
  Draw() {
    const c = this.controls;
    const passes = (j) =>
      (!c.variant.value || j.variant.split(', ').includes(c.variant.value)) &&
      (!c.preset.value || j.preset === c.preset.value) &&
      MatchesSearch(j, c.q.value);
    const shown = SortJobs(this.list.filter(passes), this.sort.key, this.sort.descending);
    this.rows.Show(shown);
    return shown.length;
  }

  OnSort(key) {
    if (this.sort.key === key) this.sort.descending = !this.sort.descending;
    else Object.assign(this.sort, { key, descending: key !== 'variant' && key !== 'kind' });
    SetHeadings(this.table, this.sort, true);
    this.SaveRoute();
    this.Draw();
  }

  async Refresh() {
    clearTimeout(this.timer);
    try {
      const c = this.controls;
      const answer = await Get('/jobs', {
        query: { state: c.state.value, kind: c.kind.value, limit: this.limit },
      });
      if (this.stopped) return;
      this.list = ListFrom(answer, 'jobs').map(ReadJob);
      const shown = this.Draw();
      const more =
        answer && answer.next_after !== undefined
          ? answer.next_after !== null
          : this.list.length >= this.limit;
      const n = this.list.length;
      this.count.textContent = `${shown}${shown !== n ? ` of ${n}` : ''}${more ? '+' : ''} job${n === 1 ? '' : 's'}`;
      this.more.hidden = !more || this.limit >= kMaxLimit;
      // The first view's load time, for anyone reading the Performance API (the browser test).
      if (!performance.getEntriesByName('jobs-table-rendered').length)
        performance.mark('jobs-table-rendered');
      this.table.dataset.refreshes = String(Number(this.table.dataset.refreshes || 0) + 1);
    } catch (error) {
      this.context.report(error);
    }
    if (!this.stopped) this.timer = setTimeout(() => this.Refresh(), kRefreshMs);
  }

  SaveRoute() {
    const query = new URLSearchParams();
    for (const [key, el] of Object.entries(this.controls)) if (el.value) query.set(key, el.value);
    if (this.sort.key !== 'id' || !this.sort.descending)
      query.set('sort', `${this.sort.descending ? '-' : ''}${this.sort.key}`);
    history.replaceState(null, '', `#/jobs${query.toString() ? `?${query}` : ''}`);
  }

  Stop() {
    this.stopped = true;
    clearTimeout(this.timer);
  }
}

export function Mount(container, route, context) {
  const page = new JobsPage(container, route, context);
  MountSubmitForm(page.form_box, context, () => page.Refresh());
  page.Draw();
  page.Refresh();
  return () => page.Stop();
}
