// The Compare view. Two modes, chosen by the route:
//   #/compare?jobs=3,4,9   the success curves of the chosen jobs overlaid, one line each;
//   #/compare?ablation=7   for an ablation, one curve per variant: the mean over its seeds with a
//                          95 % band (the paper's Fig. 4), and the report table of /jobs/7/report.
// Without a choice it shows pickers for both.

import { Get } from './api.js';
import { LineChart } from './charts.js';
import { kTerminalStates, ListFrom, ReadJob, ReadMetrics, SuccessSeries } from './model.js';
import { MeanBand } from './stats.js';
import { FormatNumber, FormatPercent, h } from './util.js';

const kMaxPoints = 1000;
const kRefreshMs = 5000;

async function SuccessOf(job_id) {
  const series = ReadMetrics(await Get(`/jobs/${job_id}/metrics`, { query: { max_points: kMaxPoints } }));
  return SuccessSeries(series) || [[], []];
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
  const percent = /success/.test(column);
  const Fmt = (v) => (percent ? FormatPercent(v) : FormatNumber(v));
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

// The report as a table: one row per variant; the variant, then counts, then the statistics.
export function ReportTable(body) {
  let rows = ListFrom(body, 'variants', 'rows', 'report');
  const source = body && (body.variants ?? body.report);
  if (!rows.length && source && typeof source === 'object') {
    rows = Object.entries(source).map(([variant, row]) => ({ variant, ...row }));
  }
  if (!rows.length) return h('p', { class: 'muted' }, 'no report yet');
  const IsStat = (c) => rows.some((r) => r[c] && typeof r[c] === 'object' && !Array.isArray(r[c]));
  const columns = [...new Set(rows.flatMap((r) => Object.keys(r)))].filter((c) => c !== 'variant');
  const kOrder = ['peak_success', 'final_success', 'mean_episode_length'];
  const Rank = (c) => (kOrder.includes(c) ? kOrder.indexOf(c) : kOrder.length);
  columns.sort((a, b) => IsStat(a) - IsStat(b) || Rank(a) - Rank(b));
  columns.unshift('variant');
  const finished = body.finished !== undefined && body.total !== undefined
                       ? ` · ${body.finished} of ${body.total} runs finished` : '';
  return h('table', { class: 'report', id: 'report-table' },
           h('caption', {}, `Mean over seeds, with the 95 % confidence interval in brackets${finished}`),
           h('thead', {}, h('tr', {}, columns.map((c) => h('th', {}, c.replace(/_/g, ' '))))),
           h('tbody', {}, rows.map((r) => h('tr', { dataset: { variant: String(r.variant ?? '') } },
                                           columns.map((c) => h('td', {}, c === 'variant' ? r[c] : Cell(r[c], c)))))));
}

async function Children(ablation) {
  if (ablation.children.length) {
    return Promise.all(ablation.children.map(async (id) => ReadJob(await Get(`/jobs/${id}`))));
  }
  const answer = await Get('/jobs', { query: { parent: ablation.id, limit: 500 } });
  return ListFrom(answer, 'jobs').map(ReadJob);
}

async function ShowAblation(box, id, context) {
  const ablation = ReadJob(await Get(`/jobs/${id}`));
  const children = (await Children(ablation)).filter((c) => c.kind !== 'prior');
  const by_variant = new Map();
  for (const child of children) {
    const key = child.variant || 'default';
    if (!by_variant.has(key)) by_variant.set(key, []);
    by_variant.get(key).push(child);
  }
  const bands = [];
  const seeds_text = [];
  for (const [variant, jobs] of by_variant) {
    const curves = (await Promise.all(jobs.map((j) => SuccessOf(j.id)))).filter((c) => c[0].length);
    if (!curves.length) continue;
    bands.push({ label: variant, ...MeanBand(curves) });
    seeds_text.push(`${variant}: ${curves.length} seed${curves.length === 1 ? '' : 's'}`);
  }
  const chart_slot = h('div', { class: 'chart-slot wide', id: 'compare-chart' });
  const report_box = h('div', { id: 'report' });
  box.replaceChildren(h('h2', {}, `Ablation #${ablation.id}`, ablation.name ? ` · ${ablation.name}` : ''),
                      h('p', { class: 'muted', id: 'compare-seeds' }, seeds_text.join(' · ') || 'no evaluated runs yet'),
                      chart_slot, h('h2', {}, 'Report'), report_box);
  const chart = new LineChart(chart_slot, { title: 'Evaluation success rate: mean over seeds, 95 % band', y_range: [0, 1], height: 320,
                                                end_labels: true });
  chart.Set([], bands);
  try {
    report_box.replaceChildren(ReportTable(await Get(`/jobs/${id}/report`)));
  } catch (error) {
    report_box.replaceChildren(h('p', { class: 'muted' }, `report: ${error.message}`));
  }
  return { chart, finished: kTerminalStates.includes(ablation.state) };
}

async function ShowJobs(box, ids) {
  const jobs = await Promise.all(ids.map(async (id) => ReadJob(await Get(`/jobs/${id}`))));
  const curves = await Promise.all(jobs.map((j) => SuccessOf(j.id)));
  const chart_slot = h('div', { class: 'chart-slot wide', id: 'compare-chart' });
  box.replaceChildren(h('h2', {}, 'Success rate of the chosen jobs'), chart_slot,
                      h('table', { class: 'kv' }, jobs.map((j) => h('tr', {}, h('th', {}, JobLabel(j)),
                                                                    h('td', {}, `peak ${FormatPercent(j.peak_success)} · final ${FormatPercent(j.final_success)}`)))));
  const chart = new LineChart(chart_slot, { title: 'Evaluation success rate', y_range: [0, 1], height: 320, end_labels: true });
  chart.Set(jobs.map((j, i) => ({ label: JobLabel(j), data: curves[i] })));
  return { chart, finished: jobs.every((j) => kTerminalStates.includes(j.state)) };
}

// Checkboxes of jobs to overlay and a list of ablations to open.
async function ShowPickers(box, chosen) {
  const answer = await Get('/jobs', { query: { limit: 200 } });
  const jobs = ListFrom(answer, 'jobs').map(ReadJob);
  const ablations = jobs.filter((j) => j.kind === 'ablation');
  const boxes = jobs.filter((j) => j.kind !== 'ablation').map((j) => h('label', { class: 'check' },
      h('input', { type: 'checkbox', value: String(j.id), checked: chosen.includes(String(j.id)) }), ` ${JobLabel(j)} (${j.state})`));
  const go = h('button', { type: 'submit' }, 'Overlay');
  const form = h('form', { class: 'picker', id: 'compare-picker' }, h('div', { class: 'checks column' }, boxes.length ? boxes : h('p', { class: 'muted' }, 'no jobs yet')), go);
  form.addEventListener('submit', (event) => {
    event.preventDefault();
    const ids = boxes.map((l) => l.firstChild).filter((c) => c.checked).map((c) => c.value);
    location.hash = `#/compare?jobs=${ids.join(',')}`;
  });
  box.replaceChildren(h('h2', {}, 'Ablations'),
                      ablations.length ? h('ul', {}, ablations.map((a) => h('li', {}, h('a', { href: `#/compare?ablation=${a.id}` }, JobLabel(a)), ` (${a.state})`)))
                                       : h('p', { class: 'muted' }, 'no ablations yet'),
                      h('h2', {}, 'Overlay jobs'), form);
}

export function Mount(container, route, context) {
  const main = h('section', { class: 'panel' }, h('p', { class: 'muted' }, 'loading…'));
  const side = h('section', { class: 'panel' });
  container.append(h('div', { class: 'compare-layout' }, main, side));
  const ablation = route.query.get('ablation');
  const ids = (route.query.get('jobs') || '').split(',').filter(Boolean);
  let chart = null;
  let timer = null;
  let stopped = false;

  // Draws the chosen comparison, and again every few seconds until its jobs have finished.
  async function Show() {
    if (!ablation && !ids.length) {
      main.replaceChildren(h('p', { class: 'muted' }, 'Pick jobs to overlay, or an ablation.'));
      return;
    }
    try {
      const shown = ablation ? await ShowAblation(main, ablation, context) : await ShowJobs(main, ids);
      if (chart) chart.Destroy();
      chart = shown.chart;
      if (stopped) return chart.Destroy();
      container.dataset.ready = 'true';
      if (!shown.finished) timer = setTimeout(Show, kRefreshMs);
    } catch (error) {
      context.report(error);
    }
  }
  Show();
  ShowPickers(side, ids).catch(context.report);
  return () => {
    stopped = true;
    clearTimeout(timer);
    if (chart) chart.Destroy();
  };
}
