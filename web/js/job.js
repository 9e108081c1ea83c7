// The Job view: state and progress, live learning curves over SSE (success rate, episode length,
// losses, Q, epsilon and anything else the job records), its spec and result, its checkpoints
// with download links, its children, and its log.

import { ApiError, Download, FollowEvents, Get, GetAll, Post } from './api.js';
import { ChartGroup } from './chart_group.js';
import { LineChart } from './charts.js';
import { JobActions, JobLinks, JobRow, JobTable, ProgressBar, StateBadge } from './jobs.js';
import { ChartGroupOf, kChartGroups, kTerminalStates, ListFrom, MergePoints, ReadJob,
         ReadMetrics, ReadProgress, UnitOf } from './model.js';
import { WallClock } from './stats.js';
import { FormatNumber, FormatPercent, FormatTime, h } from './util.js';

const kRedrawMs = 400;
const kMaxPoints = 2000;

// Short label of a metric inside its chart: "eval/success_rate" -> "eval success rate".
function MetricLabel(name) {
  return name.replace(/[/_]+/g, ' ');
}

// A result field's label and value: rates in per cent, "wall_s" as "wall time" in seconds,
// "steps_to_90pct_of_peak" as "steps to 90 % of peak" (none when negative).
// Why the job failed, or what it waits for while the daemon's disk cannot take writes.
function ErrorBox(job) {
  const waiting = job.raw.waiting_for_storage;
  if (job.error) {
    return h('div', { class: 'error-box' }, h('strong', {}, job.error.reason || 'error'), ': ', job.error.message || '');
  }
  if (waiting && typeof waiting === 'object') {
    return h('div', { class: 'error-box' }, h('strong', {}, 'waiting for storage'), ': ', waiting.message || waiting.code || '');
  }
  return '';
}

export function ResultLabel(key) {
  if (/_s$/.test(key)) return `${key.slice(0, -2).replace(/_/g, ' ')} time`.replace(/ time time$/, ' time');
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
function KeyValues(object) {
  const rows = Object.entries(object || {}).filter(([, v]) => typeof v !== 'object' || v === null);
  if (!rows.length) return h('p', { class: 'muted' }, 'none yet');
  return h('table', { class: 'kv' }, rows.map(([k, v]) => h('tr', { dataset: { key: k } }, h('th', {}, ResultLabel(k)),
                                                          h('td', {}, ResultValue(k, v)))));
}

// What a checkpoint is: the trainer saves each periodic one as kind "latest", so only the newest
// of them is the latest; the others are "periodic".
export function CheckpointLabel(checkpoint, list) {
  if (checkpoint.kind !== 'latest') return checkpoint.kind ?? '';
  const newest = Math.max(...list.filter((c) => c.kind === 'latest').map((c) => c.step ?? -1));
  return (checkpoint.step ?? -1) === newest ? 'latest' : 'periodic';
}

function CheckpointTable(list, context) {
  if (!list.length) return h('p', { class: 'muted' }, 'no checkpoints yet');
  return h('table', { class: 'checkpoints' },
           h('thead', {}, h('tr', {}, ['id', 'step', 'kind', 'size', 'sha256', ''].map((t) => h('th', {}, t)))),
           h('tbody', {}, list.map((c) => {
             const path = `/checkpoints/${c.id}`;
             // The server names the file (Content-Disposition); the link's own name is a fallback.
             const fallback = `needlerl-job${c.job_id ?? ''}-step${c.step ?? ''}-${c.kind ?? 'checkpoint'}.ckpt`;
             const link = h('a', { href: `api/v1${path}`, download: fallback, class: 'download' }, 'download');
             link.addEventListener('click', (event) => {
               event.preventDefault();
               Download(path, fallback).then((name) => (link.dataset.savedAs = name)).catch(context.report);
             });
             const evaluate = h('button', { class: 'small', title: 'evaluate this checkpoint and record episodes for the replay view' }, 'evaluate');
             evaluate.addEventListener('click', async () => {
               evaluate.disabled = true;
               try {
                 const answer = await Post('/jobs', { kind: 'eval', checkpoint: c.id, record_episodes: 3 });
                 location.hash = `#/job/${(answer.job ?? answer).id}`;
               } catch (error) {
                 context.report(error);
                 evaluate.disabled = false;
               }
             });
             return h('tr', { dataset: { checkpointId: String(c.id) } }, h('td', { class: 'num' }, c.id), h('td', { class: 'num' }, c.step ?? '–'),
                      h('td', { class: 'checkpoint-kind' }, CheckpointLabel(c, list)), h('td', { class: 'num' }, c.bytes !== undefined ? `${(c.bytes / 1024).toFixed(1)} KiB` : '–'),
                      h('td', { class: 'mono', title: c.sha256 || '' }, (c.sha256 || '').slice(0, 16)), h('td', { class: 'actions' }, link, evaluate));
           })));
}

// The job's learning curves: every metric series it has, drawn one chart per group of
// kChartGroups (shown before their first point), then one per metric that fits no group
// (throughput, wall time, ...), each on its own scale. Redraws are batched. The charts are one
// ChartGroup (smoothing, log y, x as steps or wall time, one cursor and zoom): its toolbar is
// `toolbar`. Wall time comes from the job's own perf/wall_s series.
class CurveBoard {
  constructor(grid) {
    this.grid = grid;
    this.group = new ChartGroup();
    this.toolbar = this.group.toolbar;
    this.series = new Map();  // name -> [[steps], [values]]
    this.charts = new Map();  // chart key -> LineChart
    this.timer = null;
    this.kind = '';
  }

  // Adds points in any shape MergePoints reads; redraws soon if any were new.
  Add(points) {
    if (MergePoints(this.series, points).size) this.Schedule();
  }

  // Adds a metrics answer of /jobs/{id}/metrics.
  AddAnswer(answer) {
    for (const [name, [steps, values]] of ReadMetrics(answer)) {
      MergePoints(this.series, steps.map((s, i) => ({ name, step: s, value: values[i] })));
    }
    this.Schedule();
  }

  Schedule() {
    if (!this.timer) this.timer = setTimeout(() => this.Draw(), kRedrawMs);
  }

  Draw() {
    this.timer = null;
    const groups = new Map(kChartGroups.map((g) => [g.key, { title: g.title, names: [] }]));
    for (const name of [...this.series.keys()].sort()) {
      const key = ChartGroupOf(name);
      if (key === 'other') groups.set(`metric:${name}`, { title: MetricLabel(name), names: [name] });
      else groups.get(key).names.push(name);
    }
    const clock = WallClock(this.series.get('perf/wall_s'));
    for (const [key, group] of groups) {
      // ε (a target's guided actor loss) and the lift rate exist only for stage-2 targets.
      if ((key === 'epsilon' || key === 'lift') && !group.names.length && this.kind !== 'target') continue;
      if (!this.charts.has(key)) {
        const slot = h('div', { class: 'chart-slot', dataset: { chart: key } });
        this.grid.append(slot);
        const rate = key === 'success' || key === 'lift';
        const unit = group.names.length ? UnitOf(group.names[0]) : rate ? 'percent' : key === 'length' ? 'steps' : 'number';
        this.charts.set(key, new LineChart(slot, { title: group.title, y_range: rate ? [0, 1] : undefined, percent: rate,
                                                    unit, end_labels: 'several', group: this.group }));
      }
      this.charts.get(key).Set(group.names.map((n) => ({ label: MetricLabel(n), data: this.series.get(n),
                                                         unit: UnitOf(n), clock })));
    }
  }

  Destroy() {
    clearTimeout(this.timer);
    for (const chart of this.charts.values()) chart.Destroy();
  }
}

export function Mount(container, route, context) {
  const id = route.args[0];
  let job = null;
  let stopped = false;
  let not_found = false;
  let stream = null;
  let last_event_id = null;  // kept across streams, so a retried job's log is not repeated
  let reload_timer = null;
  let reload_failures = 0;
  let loading = null;  // the reload under way, and whether another was asked for meanwhile
  let load_again = false;
  let metrics_loaded = false;
  let opened = 0;  // connections of the stream so far
  const log_lines = [];

  const header = h('div', { class: 'job-header' });
  const chart_grid = h('div', { class: 'chart-grid', id: 'job-charts' });
  const board = new CurveBoard(chart_grid);
  const spec_box = h('pre', { class: 'spec', id: 'job-spec' });
  const result_box = h('div', { id: 'job-result' });
  const error_box = h('div', { id: 'job-error' });
  const ckpt_box = h('div', { id: 'job-checkpoints' });
  const children_box = h('div', { id: 'job-children' });
  const log_box = h('ol', { class: 'log', id: 'job-log', dataset: { empty: 'no log entries yet' } });
  const live = h('span', { class: 'muted live', id: 'job-live' }, 'connecting…');
  const curves_panel = h('section', { class: 'panel' }, h('div', { class: 'toolbar' }, h('h2', {}, 'Learning curves'), live, board.toolbar),
                         chart_grid);
  const runs_body = h('tbody');
  const runs_panel = h('section', { class: 'panel', hidden: true },
                       h('h2', {}, 'Runs of this study'), h('div', { class: 'table-wrap' }, JobTable(runs_body, 'job-runs')));
  container.append(header, curves_panel, runs_panel,
                   h('div', { class: 'two-col' },
                     h('section', { class: 'panel' }, h('h2', {}, 'Result'), error_box, result_box, h('h2', {}, 'Checkpoints'), ckpt_box, children_box),
                     h('section', { class: 'panel' }, h('h2', {}, 'Spec'), spec_box)),
                   h('section', { class: 'panel' }, h('h2', {}, 'Log'), log_box));

  function Log(level, message, time) {
    if (log_lines.some((l) => l.message === message && l.time === time)) return;
    log_lines.push({ level, message, time });
    log_box.append(h('li', { class: `level-${level}` }, h('span', { class: 'muted' }, `${FormatTime(time ?? new Date().toISOString())} `),
                     h('strong', {}, `${level} `), message));
  }

  function DrawHeader() {
    // The row's links but "view" (this page): replay only where episodes were recorded.
    const links = JobLinks(job).slice(1).filter((a) => !a.classList.contains('evaluate-link'));
    if (job.kind === 'ablation') links.splice(0, links.length, h('a', { href: `#/compare?ablation=${job.id}` }, 'compare variants'));
    header.replaceChildren(
        h('h1', {}, `#${job.id} ${job.kind}`, job.name ? ` · ${job.name}` : '', ' ', StateBadge(job.state)),
        h('div', { class: 'job-meta' },
          h('span', {}, `variant ${job.variant || '–'} · seed ${job.seed === '' ? '–' : job.seed}`),
          job.attempts !== null ? h('span', {}, ` · attempt ${job.attempts}`) : '',
          h('span', { class: 'muted' }, ` · created ${FormatTime(job.created_at)}`),
          job.parent ? h('span', {}, ' · part of ', h('a', { href: `#/job/${job.parent}` }, `#${job.parent}`)) : ''),
        h('div', { class: 'job-progress' }, ProgressBar(job)),
        h('div', { class: 'actions' }, ...links, ...JobActions(job, context, Reload)));
  }

  async function LoadMetrics() {
    board.AddAnswer(await Get(`/jobs/${id}/metrics`, { query: { max_points: kMaxPoints } }));
    metrics_loaded = true;
  }

  // An ablation has no curves of its own: its runs are listed instead.
  async function LoadRuns() {
    const answer = await Get('/jobs', { query: { parent: id, limit: 500 } });
    const runs = ListFrom(answer, 'jobs').map(ReadJob).sort((a, b) => a.id - b.id);
    runs_body.replaceChildren(...runs.map((r) => JobRow(r, context, Reload)));
  }

  // An ablation's runs table follows its state events, at most every two seconds.
  let runs_timer = null;
  function ScheduleRuns() {
    if (runs_timer || stopped) return;
    runs_timer = setTimeout(() => {
      runs_timer = null;
      if (!stopped) LoadRuns().catch(context.report);
    }, 2000);
  }

  async function LoadSide() {
    const checkpoints = await GetAll(`/jobs/${id}/checkpoints`, 'checkpoints').catch(() => []);
    ckpt_box.replaceChildren(CheckpointTable(ListFrom(checkpoints, 'checkpoints'), context));
    if (job.children.length && job.kind !== 'ablation') {
      children_box.replaceChildren(h('h2', {}, 'Children'),
                                   h('p', {}, job.children.map((c) => h('a', { href: `#/job/${c}`, class: 'chip' }, `#${c}`))));
    }
  }

  // The stream is the page's one source of live state: it is followed while the job is
  // unfinished (again after a retry, resuming where the last one stopped), and every connection
  // reloads the job, so nothing missed while disconnected stays on the page.
  function Follow() {
    if (stream || stopped || not_found) return;
    stream = FollowEvents(id, OnEvent, OnStatus, { last_id: last_event_id });
    ShowLive('connecting');
  }

  function Unfollow() {
    if (!stream) return;
    last_event_id = stream.last_id();
    const s = stream;
    stream = null;
    s.close();
  }

  function OnStatus(status, error) {
    if (stopped) return;
    if (status === 'closed' && stream) {
      // The server refused the stream (4xx): a reload says why, or finds the job finished.
      last_event_id = stream.last_id();
      stream = null;
      if (error && error.status === 404) return ShowNotFound(error);
    }
    ShowLive(status);
    // Every connection but the first (made with the page's first load) reloads the job.
    if (status === 'open' && opened++ > 0) Reload();
  }

  function ShowNotFound(error) {
    not_found = true;
    clearTimeout(reload_timer);
    Unfollow();
    container.dataset.notFound = 'true';
    header.replaceChildren(h('h1', {}, `#${id}`), h('p', { class: 'error-box', id: 'job-not-found' }, error.message));
    curves_panel.hidden = true;
    ShowLive('closed');
    context.report(error);
  }

  // Reloads the job; with one reload under way, runs one more after it.
  function Reload() {
    if (loading) {
      load_again = true;
      return loading;
    }
    loading = LoadJob().finally(() => {
      loading = null;
      if (load_again && !stopped) {
        load_again = false;
        Reload();
      }
    });
    return loading;
  }

  async function LoadJob() {
    clearTimeout(reload_timer);
    if (stopped || not_found) return;
    try {
      const before = job ? job.state : null;
      job = ReadJob(await Get(`/jobs/${id}`));
      if (stopped) return;
      board.kind = job.kind;
      const finished = kTerminalStates.includes(job.state);
      DrawHeader();
      spec_box.textContent = JSON.stringify(job.spec, null, 2);
      result_box.replaceChildren(KeyValues(job.result));
      error_box.replaceChildren(ErrorBox(job));
      for (const e of ListFrom(job.raw.events ?? job.raw.log)) Log(e.level || 'info', e.message, e.time);
      curves_panel.hidden = job.kind === 'ablation';
      runs_panel.hidden = job.kind !== 'ablation';
      if (job.kind === 'ablation') await LoadRuns();
      if (before !== job.state || finished) await LoadSide();
      if (!metrics_loaded || finished) await LoadMetrics();
      reload_failures = 0;
      context.banner('');
      if (finished) Unfollow();
      else Follow();
      if (!stream) ShowLive('closed');
    } catch (error) {
      if (stopped) return;
      if (error instanceof ApiError && error.status === 404) return ShowNotFound(error);
      context.report(error);
      // A failed reload is tried again, 1 s, 2 s, … up to 10 s later; meanwhile the stream
      // (when it reconnects) asks for one too.
      const delay_ms = Math.min(10000, 1000 * 2 ** reload_failures++);
      reload_timer = setTimeout(Reload, delay_ms);
    }
  }

  // Progress from a state or progress event. The stream's events carry no ETA: it is estimated
  // from the rate seen since the first event on this page (the server's, until there is one).
  let rate_start = null;  // {time_s, done}
  function UpdateProgress(data) {
    if (!job) return;
    const before = job.progress;
    job.progress = ReadProgress(data);
    if (!job.progress.children) job.progress.children = before.children;
    const { done, total } = job.progress;
    if (job.progress.eta_s !== null || done === null || !total) return;
    const now_s = performance.now() / 1000;
    if (!rate_start || done < rate_start.done) rate_start = { time_s: now_s, done };
    const rate = (done - rate_start.done) / (now_s - rate_start.time_s);
    job.progress.eta_s = rate > 0 && now_s - rate_start.time_s > 1 ? (total - done) / rate : before.eta_s;
  }

  // One SSE message: "log" {time, level, message}, "metrics" {points: [{name, step, value}]},
  // "state" {state, steps_done, steps_total, error}; other types are read by what they hold.
  // A change of state reloads the job (its result, checkpoints, buttons).
  function OnEvent(type, data) {
    if (!data || typeof data !== 'object') return;
    if (type === 'log') return Log(data.level || 'info', data.message ?? '', data.time);
    const has_points = (data.name !== undefined && data.step !== undefined) || Array.isArray(data.points) ||
                       Array.isArray(data.metrics) || Array.isArray(data);
    if (/metric/.test(type) || has_points) {
      live.dataset.metricEvents = String(Number(live.dataset.metricEvents || 0) + 1);
      return board.Add(data);
    }
    if (data.state !== undefined) {
      UpdateProgress(data);
      if (job && job.kind === 'ablation') ScheduleRuns();
      if (job && data.state !== job.state) {
        Log('info', `state ${job.state} → ${data.state}`, data.time);
        job.state = data.state;
        DrawHeader();
        Reload();
      } else if (job) {
        DrawHeader();
      }
      return;
    }
    if (type === 'progress' || data.steps_done !== undefined || data.progress) {
      UpdateProgress(data.progress ?? data);
      if (job) DrawHeader();
      return;
    }
    if (data.message) Log(data.level || 'info', data.message, data.time);
  }

  // The stream's status next to the curves; no stream for a finished job reads 'finished'.
  function ShowLive(status) {
    const finished = job && kTerminalStates.includes(job.state);
    live.textContent = { open: 'live', connecting: 'connecting…', retrying: 'reconnecting…',
                         closed: finished ? 'finished' : 'not live' }[status];
    live.dataset.status = status;
  }

  Follow();
  Reload();
  return () => {
    stopped = true;
    clearTimeout(reload_timer);
    clearTimeout(runs_timer);
    Unfollow();
    board.Destroy();
  };
}
