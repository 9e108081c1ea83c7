// The Compare view. Two modes, chosen by the route:
//   #/compare?jobs=3,4,9   the curves of the chosen jobs overlaid, one line each;
//   #/compare?ablation=7   for an ablation, one curve per variant: the mean over its seeds with a
//                          95 % band (the paper's Fig. 4), and the report table of /jobs/7/report.
// `&metric=name` picks the metric (any the runs record; default the evaluation success rate).
// Without a choice it shows pickers for both. An ablation's runs and curves come in one request
// (/jobs/7/curves), so a refresh of a 35-run study asks four things: the study, its curves, its
// report and the side list.

import { ApiError, Get } from './api.js';
import { ChartGroup } from './chart_group.js';
import { LineChart } from './charts.js';
import { IsStudy, kTerminalStates, ListFrom, ReadJob, ReadMetrics, UnitOf } from './model.js';
import { ReportSection } from './report_table.js';
import { MeanBand, WallClock } from './stats.js';
import { FormatPercent, FormatSteps, h } from './util.js';

const kMaxPoints = 1000;
const kRefreshMs = 5000;
const kWall = 'perf/wall_s';
export const kDefaultMetric = 'eval/success_rate';

// "eval/success_rate" -> "eval success rate".
export const MetricLabel = (name) => name.replace(/[/_]+/g, ' ');

function JobLabel(job) {
  const parts = [`#${job.id}`, job.kind];
  if (job.variant) parts.push(job.variant);
  if (job.seed !== '') parts.push(`seed ${job.seed}`);
  return parts.join(' ');
}

// An ablation's runs grouped by variant into bands: per variant the mean of `metric` over the
// seeds that have it (aligned by evaluation, stats.js MeanBand), each seed's own curve, and a
// note when seeds run past the mean's end. Failed and cancelled runs are left out, as the report
// leaves them out.
export function StudyBands(runs, metric) {
  const by_variant = new Map();
  for (const run of runs) {
    if (run.state === 'failed' || run.state === 'cancelled') continue;
    const series = ReadMetrics({ series: run.series });
    const curve = series.get(metric);
    if (!curve || !curve[0].length) continue;
    if (!by_variant.has(run.variant)) by_variant.set(run.variant, { curves: [], clocks: [] });
    by_variant.get(run.variant).curves.push(curve);
    by_variant.get(run.variant).clocks.push(WallClock(series.get(kWall)));
  }
  const rate = UnitOf(metric) === 'percent';
  return [...by_variant].map(([variant, { curves, clocks }]) => {
    const band = MeanBand(curves, rate);
    const longer = curves.filter((c) => c[0].length > band.steps.length).length;
    return {
      label: variant || 'default',
      ...band,
      seeds: curves,
      clocks,
      rate,
      unit: UnitOf(metric),
      longer,
    };
  });
}

async function AblationData(id, metric) {
  const names = [...new Set([metric, kWall])].join(',');
  const [ablation, curves, report] = await Promise.all([
    Get(`/jobs/${id}`).then(ReadJob),
    Get(`/jobs/${id}/curves`, { query: { names, max_points: kMaxPoints } }),
    Get(`/jobs/${id}/report`).catch((error) => error),
  ]);
  return {
    title: `Ablation #${ablation.id}${ablation.name ? ` · ${ablation.name}` : ''}`,
    id: ablation.id,
    bands: StudyBands(ListFrom(curves, 'runs'), metric),
    lines: [],
    names: ListFrom(curves, 'names'),
    report,
    finished: kTerminalStates.includes(ablation.state),
  };
}

async function JobsData(ids, metric) {
  const names = [...new Set([metric, kWall])].join(',');
  const jobs = await Promise.all(ids.map(async (id) => ReadJob(await Get(`/jobs/${id}`))));
  const series = await Promise.all(
    jobs.map(async (j) =>
      ReadMetrics(await Get(`/jobs/${j.id}/metrics`, { query: { names, max_points: kMaxPoints } })),
    ),
  );
  return {
    title: `${MetricLabel(metric)} of the chosen jobs`,
    jobs,
    bands: [],
    lines: jobs.map((j, i) => ({
      label: JobLabel(j),
      data: series[i].get(metric) || [[], []],
      clock: WallClock(series[i].get(kWall)),
      unit: UnitOf(metric),
    })),
    finished: jobs.every((j) => kTerminalStates.includes(j.state)),
  };
}

// What the seeds note says: the count per variant, and where a mean stops short of its seeds.
function SeedsText(bands) {
  if (!bands.length) return 'no evaluated runs yet';
  const counts = bands
    .map((b) => `${b.label}: ${b.seeds.length} seed${b.seeds.length === 1 ? '' : 's'}`)
    .join(' · ');
  const short = bands.filter((b) => b.longer);
  if (!short.length) return counts;
  const ends = short.map(
    (b) =>
      `${b.label} at ${FormatSteps(b.steps[b.steps.length - 1])} steps (${b.longer} of ${b.seeds.length} seeds go on, thin)`,
  );
  return `${counts}. Each mean is over all its seeds, so it ends where its slowest seed is: ${ends.join('; ')}.`;
}

// The metric picker: the names offered, the chosen one kept.
function MetricPicker(names, metric, on_change) {
  const select = h('select', { id: 'compare-metric', 'aria-label': 'metric' });
  const Fill = (list) => {
    const all = [...new Set([metric, ...list])].sort();
    select.replaceChildren(...all.map((n) => h('option', { value: n }, MetricLabel(n))));
    select.value = metric;
  };
  Fill(names);
  select.addEventListener('change', () => on_change(select.value));
  return { select, Fill };
}

// The comparison's page, built once; Update() swaps in new data, so the chart keeps its zoom and
// hover while the jobs run.
class ComparePanel {
  constructor(box, mode, on_metric) {
    this.mode = mode;
    this.heading = h('h1', {});
    this.seeds = h('p', { class: 'muted', id: 'compare-seeds' });
    this.warning = h('p', { class: 'warning', id: 'compare-warning', hidden: true });
    this.picker = MetricPicker(mode.names, mode.metric, on_metric);
    const slot = h('div', { class: 'chart-slot wide', id: 'compare-chart' });
    this.group = new ChartGroup();
    this.report = h('div', { id: 'report' });
    this.summary = h('table', { class: 'kv', id: 'compare-jobs' });
    const ablation = Boolean(mode.ablation);
    box.replaceChildren(
      this.heading,
      ...(ablation ? [this.seeds, this.warning] : []),
      h(
        'div',
        { class: 'toolbar' },
        h('label', {}, 'metric ', this.picker.select),
        this.group.toolbar,
      ),
      slot,
      ...(ablation ? [h('h2', {}, 'Report'), this.report] : [this.summary]),
    );
    this.chart = new LineChart(slot, {
      height: 320,
      end_labels: true,
      group: this.group,
      export: true,
      ...this.ChartOptions(),
    });
  }

  ChartOptions() {
    const { metric, ablation, ids } = this.mode;
    const rate = UnitOf(metric) === 'percent';
    const title = ablation
      ? `${MetricLabel(metric)}: mean over seeds, 95 % band, each seed thin`
      : MetricLabel(metric);
    const export_name = ablation
      ? `study-${ablation}-${metric}`
      : `jobs-${ids.join('-')}-${metric}`;
    return {
      title,
      export_name,
      unit: UnitOf(metric),
      percent: rate,
      y_range: rate ? [0, 1] : undefined,
    };
  }

  Update(shown) {
    this.heading.textContent = shown.title;
    if (shown.names) this.picker.Fill(shown.names);
    this.chart.Set(shown.lines, shown.bands);
    if (this.mode.ablation) return this.UpdateStudy(shown);
    this.summary.replaceChildren(
      ...shown.jobs.map((j) =>
        h(
          'tr',
          {},
          h('th', {}, JobLabel(j)),
          h(
            'td',
            {},
            `${j.state} · peak ${FormatPercent(j.peak_success)} · final ${FormatPercent(j.final_success)}`,
          ),
        ),
      ),
    );
  }

  UpdateStudy(shown) {
    this.seeds.textContent = SeedsText(shown.bands);
    const few = shown.bands.filter((b) => b.seeds.length < 3);
    this.warning.hidden = !few.length;
    this.warning.textContent = few.length
      ? `Fewer than 3 seeds (${few.map((b) => b.label).join(', ')}): the 95 % band rests on too few runs to mean much.`
      : '';
    this.report.replaceChildren(ReportSection(shown.report, shown.id));
  }

  Destroy() {
    this.chart.Destroy();
  }
}

// Checkboxes of jobs to overlay and a list of studies (ablations: model.js IsStudy) to open, each with its state; redrawn on
// every refresh, keeping what is ticked. Returns whether every listed job has finished.
async function ShowPickers(box, chosen) {
  const jobs = ListFrom(await Get('/jobs', { query: { limit: 200 } }), 'jobs').map(ReadJob);
  const ticked = box.querySelector('#compare-picker')
    ? [...box.querySelectorAll('#compare-picker input:checked')].map((c) => c.value)
    : chosen;
  const State = (j) =>
    h('span', { class: 'muted', dataset: { jobState: j.state } }, ` (${j.state})`);
  const boxes = jobs
    .filter((j) => !IsStudy(j))
    .map((j) =>
      h(
        'label',
        { class: 'check', dataset: { jobId: String(j.id) } },
        h('input', {
          type: 'checkbox',
          value: String(j.id),
          checked: ticked.includes(String(j.id)),
        }),
        ` ${JobLabel(j)}`,
        State(j),
      ),
    );
  const form = h(
    'form',
    { class: 'picker', id: 'compare-picker' },
    h(
      'div',
      { class: 'checks column' },
      boxes.length ? boxes : h('p', { class: 'muted' }, 'no jobs yet'),
    ),
    h('button', { type: 'submit' }, 'Overlay'),
  );
  form.addEventListener('submit', (event) => {
    event.preventDefault();
    location.hash = `#/compare?jobs=${boxes
      .map((l) => l.firstChild)
      .filter((c) => c.checked)
      .map((c) => c.value)
      .join(',')}`;
  });
  const ablations = jobs.filter(IsStudy);
  const list = ablations.length
    ? h(
        'ul',
        { id: 'compare-ablations' },
        ablations.map((a) =>
          h(
            'li',
            { dataset: { jobId: String(a.id) } },
            h('a', { href: `#/compare?ablation=${a.id}` }, JobLabel(a)),
            State(a),
          ),
        ),
      )
    : h('p', { class: 'muted' }, 'no ablations yet');
  box.replaceChildren(h('h2', {}, 'Ablations'), list, h('h2', {}, 'Overlay jobs'), form);
  return jobs.every((j) => kTerminalStates.includes(j.state));
}

// The route's choice: {ablation, ids, metric, names (offered before the first answer)}.
function ModeOf(route, context) {
  const metric = route.query.get('metric') || kDefaultMetric;
  const info_names = ListFrom(context.info()?.metrics)
    .map((m) => m.name)
    .filter(Boolean);
  return {
    ablation: route.query.get('ablation'),
    ids: (route.query.get('jobs') || '').split(',').filter(Boolean),
    metric,
    names: info_names,
  };
}

// A new metric: the route says it (and the page is built again for it).
function ChooseMetric(mode, metric) {
  const query = new URLSearchParams();
  if (mode.ablation) query.set('ablation', mode.ablation);
  else query.set('jobs', mode.ids.join(','));
  if (metric !== kDefaultMetric) query.set('metric', metric);
  location.hash = `#/compare?${query}`;
}

export function Mount(container, route, context) {
  const main = h(
    'section',
    { class: 'panel' },
    h('h1', {}, 'Compare'),
    h('p', { class: 'muted' }, 'loading…'),
  );
  const side = h('section', { class: 'panel', id: 'compare-side' });
  container.append(h('div', { class: 'compare-layout' }, main, side));
  const mode = ModeOf(route, context);
  const state = { panel: null, timer: null, stopped: false };

  // Fetches the comparison and the side list, and again every few seconds while anything in
  // them runs; the page is built once and updated in place.
  async function Refresh() {
    let running = false;
    try {
      running = !(await ShowPickers(side, mode.ids));
      if (mode.ablation || mode.ids.length) {
        const shown = mode.ablation
          ? await AblationData(mode.ablation, mode.metric)
          : await JobsData(mode.ids, mode.metric);
        if (state.stopped) return;
        state.panel ||= new ComparePanel(main, mode, (metric) => ChooseMetric(mode, metric));
        state.panel.Update(shown);
        container.dataset.ready = 'true';
        container.dataset.refreshes = String(Number(container.dataset.refreshes || 0) + 1);
        running = running || !shown.finished;
      } else {
        main.replaceChildren(
          h('h1', {}, 'Compare'),
          h('p', { class: 'muted' }, 'Pick jobs to overlay, or an ablation.'),
        );
      }
    } catch (error) {
      if (state.stopped) return;
      context.report(error);
      // Asked again at the next refresh, unless the server said there is no such job.
      running = !(error instanceof ApiError && error.status === 404);
    }
    if (!state.stopped && running) state.timer = setTimeout(Refresh, kRefreshMs);
  }
  Refresh();
  return () => {
    state.stopped = true;
    clearTimeout(state.timer);
    if (state.panel) state.panel.Destroy();
  };
}
