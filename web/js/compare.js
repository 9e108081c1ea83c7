// The Compare view. Two modes, chosen by the route:
//   #/compare?jobs=3,4,9   the success curves of the chosen jobs overlaid, one line each;
//   #/compare?ablation=7   for an ablation, one curve per variant: the mean over its seeds with a
//                          95 % band (the paper's Fig. 4), and the report table of /jobs/7/report.
// Without a choice it shows pickers for both.

import { ApiError, Get } from './api.js';
import { ChartGroup } from './chart_group.js';
import { LineChart } from './charts.js';
import { kTerminalStates, ListFrom, ReadJob, ReadMetrics, SuccessSeries } from './model.js';
import { MeanBand, WallClock } from './stats.js';
import { FormatNumber, FormatPercent, FormatSteps, h } from './util.js';

const kMaxPoints = 1000;
const kRefreshMs = 5000;

// A job's success curve [steps, values] and its clock (step -> training wall time, or null).
async function SuccessOf(job_id) {
  const series = ReadMetrics(await Get(`/jobs/${job_id}/metrics`, { query: { max_points: kMaxPoints } }));
  return { curve: SuccessSeries(series) || [[], []], clock: WallClock(series.get('perf/wall_s')) };
}

function JobLabel(job) {
  const parts = [`#${job.id}`, job.kind];
  if (job.variant) parts.push(job.variant);
  if (job.seed !== '') parts.push(`seed ${job.seed}`);
  return parts.join(' ');
}

// A cell of the report table: {n, mean, ci95: [lo, hi]} as "mean [lo, hi]" (success rates in
// per cent, '–' when no seed finished), lists joined (numbers sorted), numbers as they are.
function Cell(value, column) {
  const percent = /success|_rate$/.test(column);
  const steps = /^steps/.test(column);
  const Fmt = (v) => (percent ? FormatPercent(v) : steps ? (v < 0 ? '–' : FormatSteps(v)) : FormatNumber(v));
  if (value === null || value === undefined) return '–';
  if (typeof value === 'number') return Fmt(value);
  if (Array.isArray(value)) {
    // Lists of numbers (the seeds) in order, whatever order the runs finished in.
    const list = value.every((v) => typeof v === 'number') ? [...value].sort((a, b) => a - b) : value;
    return list.length ? list.map((v) => Cell(v, column)).join(', ') : '–';
  }
  if (typeof value === 'object' && value.mean !== undefined) {
    if (value.n === 0) return '–';
    const ci = value.ci95 ?? value.ci;
    let lo = value.lo ?? value.low ?? value.lower ?? (Array.isArray(ci) ? ci[0] : undefined);
    let hi = value.hi ?? value.high ?? value.upper ?? (Array.isArray(ci) ? ci[1] : undefined);
    const half = value.half ?? value.half_width ?? (typeof ci === 'number' ? ci : undefined);
    if (lo === undefined && half !== undefined) [lo, hi] = [value.mean - half, value.mean + half];
    let text = Fmt(value.mean);
    if (lo !== undefined && hi !== undefined) text += ` [${Fmt(lo)}, ${Fmt(hi)}]`;
    return text;
  }
  if (typeof value === 'object') return JSON.stringify(value);
  return String(value);
}

// A column's heading: "steps_to_90pct_of_peak" -> "steps to 90 % of peak".
export function ColumnLabel(column) {
  return column.replace(/(\d+)pct/g, '$1 %').replace(/_/g, ' ');
}

// The report as a table: one row per variant; the variant, then counts, then the statistics,
// with the paper's peak average success (the report's `paper`, learner/paper.h) beside our peak
// of the mean curve, its measure.
export function ReportTable(body) {
  let rows = ListFrom(body, 'variants', 'rows', 'report');
  const source = body && (body.variants ?? body.report);
  if (!rows.length && source && typeof source === 'object') {
    rows = Object.entries(source).map(([variant, row]) => ({ variant, ...row }));
  }
  if (!rows.length) return h('p', { class: 'muted' }, 'no report yet');
  const IsStat = (c) => rows.some((r) => r[c] && typeof r[c] === 'object' && !Array.isArray(r[c]));
  const columns = [...new Set(rows.flatMap((r) => Object.keys(r)))].filter((c) => c !== 'variant');
  const kOrder = ['peak_of_mean_success', 'peak_success', 'final_success', 'mean_episode_length'];
  const Rank = (c) => (kOrder.includes(c) ? kOrder.indexOf(c) : kOrder.length);
  columns.sort((a, b) => IsStat(a) - IsStat(b) || Rank(a) - Rank(b));
  columns.unshift('variant');
  const paper = new Map(ListFrom(body.paper, 'results').map((r) => [r.variant, r]));
  const kPaper = 'paper';
  if (paper.size) {
    const ours = columns.indexOf('peak_of_mean_success');
    columns.splice(ours >= 0 ? ours + 1 : columns.length, 0, kPaper);
  }
  const PaperCell = (variant) => {
    const p = paper.get(variant);
    if (!p) return h('td', { class: 'paper', dataset: { paper: '' } }, '–');
    return h('td', { class: 'paper', dataset: { paper: String(p.peak_average_success) }, title: p.note || undefined },
             FormatPercent(p.peak_average_success), p.note ? h('span', { class: 'muted' }, ` (${p.note})`) : '');
  };
  const Heading = (c) => (c === kPaper ? `paper: peak average success${body.paper.seeds ? ` (${body.paper.seeds} seeds)` : ''}`
                                       : ColumnLabel(c));
  const finished = body.finished !== undefined && body.total !== undefined
                       ? ` · ${body.finished} of ${body.total} runs finished` : '';
  return h('table', { class: 'report', id: 'report-table' },
           h('caption', {}, `Mean over seeds, with the 95 % confidence interval in brackets${finished}` +
                            (paper.size ? "; the paper's numbers (Fig. 4) beside ours" : '')),
           h('thead', {}, h('tr', {}, columns.map((c) => h('th', { dataset: { column: c } }, Heading(c))))),
           h('tbody', {}, rows.map((r) => h('tr', { dataset: { variant: String(r.variant ?? '') } },
                                           columns.map((c) => (c === kPaper ? PaperCell(r.variant)
                                                                          : h('td', {}, c === 'variant' ? r[c] : Cell(r[c], c))))))));
}

async function Children(ablation) {
  if (ablation.children.length) {
    return Promise.all(ablation.children.map(async (id) => ReadJob(await Get(`/jobs/${id}`))));
  }
  const answer = await Get('/jobs', { query: { parent: ablation.id, limit: 500 } });
  return ListFrom(answer, 'jobs').map(ReadJob);
}

// What an ablation's comparison shows: per variant, the mean curve with its 95 % band (clamped to
// [0, 1]) and each seed's own curve; the seed counts; the report.
async function AblationData(id) {
  const ablation = ReadJob(await Get(`/jobs/${id}`));
  const children = (await Children(ablation)).filter((c) => c.kind !== 'prior');
  const by_variant = new Map();
  for (const child of children) {
    const key = child.variant || 'default';
    if (!by_variant.has(key)) by_variant.set(key, []);
    by_variant.get(key).push(child);
  }
  const bands = [];
  const counts = [];
  for (const [variant, jobs] of by_variant) {
    const runs = (await Promise.all(jobs.map((j) => SuccessOf(j.id)))).filter((r) => r.curve[0].length);
    if (!runs.length) continue;
    const curves = runs.map((r) => r.curve);
    bands.push({ label: variant, ...MeanBand(curves, 1, [0, 1]), seeds: curves, clocks: runs.map((r) => r.clock),
                 clamp: [0, 1] });
    counts.push({ variant, n: curves.length });
  }
  const report = await Get(`/jobs/${id}/report`).catch((error) => error);
  return { title: `Ablation #${ablation.id}${ablation.name ? ` · ${ablation.name}` : ''}`, bands, lines: [], counts,
           report, finished: kTerminalStates.includes(ablation.state) };
}

async function JobsData(ids) {
  const jobs = await Promise.all(ids.map(async (id) => ReadJob(await Get(`/jobs/${id}`))));
  const runs = await Promise.all(jobs.map((j) => SuccessOf(j.id)));
  return { title: 'Success rate of the chosen jobs', jobs, bands: [],
           lines: jobs.map((j, i) => ({ label: JobLabel(j), data: runs[i].curve, clock: runs[i].clock, unit: 'percent' })),
           finished: jobs.every((j) => kTerminalStates.includes(j.state)) };
}

// The comparison's page, built once; Update() swaps in new data, so the chart keeps its zoom
// and hover while the jobs run.
class ComparePanel {
  constructor(box, ablation) {
    this.ablation = ablation;
    this.heading = h('h2', {});
    this.seeds = h('p', { class: 'muted', id: 'compare-seeds' });
    this.warning = h('p', { class: 'warning', id: 'compare-warning', hidden: true });
    const slot = h('div', { class: 'chart-slot wide', id: 'compare-chart' });
    this.group = new ChartGroup();
    this.report = h('div', { id: 'report' });
    this.summary = h('table', { class: 'kv', id: 'compare-jobs' });
    box.replaceChildren(this.heading, ...(ablation ? [this.seeds, this.warning] : []), this.group.toolbar, slot,
                        ...(ablation ? [h('h2', {}, 'Report'), this.report] : [this.summary]));
    const title = ablation ? 'Evaluation success rate: mean over seeds, 95 % band, each seed thin'
                           : 'Evaluation success rate';
    this.chart = new LineChart(slot, { title, y_range: [0, 1], percent: true, height: 320, end_labels: true,
                                             group: this.group, export: true });
  }

  Update(shown) {
    this.heading.textContent = shown.title;
    this.chart.Set(shown.lines, shown.bands);
    if (this.ablation) {
      this.seeds.textContent = shown.counts.map((c) => `${c.variant}: ${c.n} seed${c.n === 1 ? '' : 's'}`).join(' · ') ||
                               'no evaluated runs yet';
      const few = shown.counts.filter((c) => c.n < 3);
      this.warning.hidden = !few.length;
      this.warning.textContent = few.length
          ? `Fewer than 3 seeds (${few.map((c) => c.variant).join(', ')}): the 95 % band rests on too few runs to mean much.`
          : '';
      this.report.replaceChildren(shown.report instanceof Error
                                      ? h('p', { class: 'muted' }, `report: ${shown.report.message}`)
                                      : ReportTable(shown.report));
    } else {
      this.summary.replaceChildren(...shown.jobs.map((j) => h('tr', {}, h('th', {}, JobLabel(j)),
          h('td', {}, `${j.state} · peak ${FormatPercent(j.peak_success)} · final ${FormatPercent(j.final_success)}`))));
    }
  }

  Destroy() {
    this.chart.Destroy();
  }
}

// Checkboxes of jobs to overlay and a list of ablations to open, each with its state; redrawn on
// every refresh, keeping what is ticked. Returns whether every listed job has finished.
async function ShowPickers(box, chosen) {
  const answer = await Get('/jobs', { query: { limit: 200 } });
  const jobs = ListFrom(answer, 'jobs').map(ReadJob);
  const ticked = box.querySelector('#compare-picker')
                     ? [...box.querySelectorAll('#compare-picker input:checked')].map((c) => c.value)
                     : chosen;
  const ablations = jobs.filter((j) => j.kind === 'ablation');
  const State = (j) => h('span', { class: 'muted', dataset: { jobState: j.state } }, ` (${j.state})`);
  const boxes = jobs.filter((j) => j.kind !== 'ablation').map((j) => h('label', { class: 'check', dataset: { jobId: String(j.id) } },
      h('input', { type: 'checkbox', value: String(j.id), checked: ticked.includes(String(j.id)) }), ` ${JobLabel(j)}`, State(j)));
  const go = h('button', { type: 'submit' }, 'Overlay');
  const form = h('form', { class: 'picker', id: 'compare-picker' }, h('div', { class: 'checks column' }, boxes.length ? boxes : h('p', { class: 'muted' }, 'no jobs yet')), go);
  form.addEventListener('submit', (event) => {
    event.preventDefault();
    const ids = boxes.map((l) => l.firstChild).filter((c) => c.checked).map((c) => c.value);
    location.hash = `#/compare?jobs=${ids.join(',')}`;
  });
  box.replaceChildren(h('h2', {}, 'Ablations'),
                      ablations.length ? h('ul', { id: 'compare-ablations' }, ablations.map((a) => h('li', { dataset: { jobId: String(a.id) } },
                                                                             h('a', { href: `#/compare?ablation=${a.id}` }, JobLabel(a)), State(a))))
                                       : h('p', { class: 'muted' }, 'no ablations yet'),
                      h('h2', {}, 'Overlay jobs'), form);
  return jobs.every((j) => kTerminalStates.includes(j.state));
}

export function Mount(container, route, context) {
  const main = h('section', { class: 'panel' }, h('p', { class: 'muted' }, 'loading…'));
  const side = h('section', { class: 'panel', id: 'compare-side' });
  container.append(h('div', { class: 'compare-layout' }, main, side));
  const ablation = route.query.get('ablation');
  const ids = (route.query.get('jobs') || '').split(',').filter(Boolean);
  let panel = null;
  let timer = null;
  let stopped = false;

  // Fetches the comparison and the side list, and again every few seconds while anything in
  // them runs; the page is built once and updated in place.
  async function Refresh() {
    let running = false;
    try {
      const side_done = await ShowPickers(side, ids);
      running = !side_done;
      if (ablation || ids.length) {
        const shown = ablation ? await AblationData(ablation) : await JobsData(ids);
        if (stopped) return;
        if (!panel) panel = new ComparePanel(main, Boolean(ablation));
        panel.Update(shown);
        container.dataset.ready = 'true';
        container.dataset.refreshes = String(Number(container.dataset.refreshes || 0) + 1);
        running = running || !shown.finished;
      } else {
        main.replaceChildren(h('p', { class: 'muted' }, 'Pick jobs to overlay, or an ablation.'));
      }
    } catch (error) {
      if (stopped) return;
      context.report(error);
      // Asked again at the next refresh, unless the server said there is no such job.
      running = !(error instanceof ApiError && error.status === 404);
    }
    if (!stopped && running) timer = setTimeout(Refresh, kRefreshMs);
  }
  Refresh();
  return () => {
    stopped = true;
    clearTimeout(timer);
    if (panel) panel.Destroy();
  };
}
