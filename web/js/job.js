// The Job view: state and progress (the server's, ETA included), why a failed job failed (first),
// live learning curves over SSE (success rate, episode length, losses, Q, epsilon and anything
// else the job records), its spec and result, its checkpoints with download links, every
// attempt, and its log (job_log.js: lifecycle, evaluations, checkpoints). A study's page (an
// ablation's) is its report with its definitions and exports, and its runs; an evaluation's shows
// its own results. Which of these a job shows its kind's row says (model.js: IsStudy, Trains,
// IsEvaluation), so a kind the server's table does not list gets the generic page (header, spec,
// result, attempts, log). A job waiting for storage (a full disk) says so in its header.

import { ApiError, FollowEvents, Get, GetAll } from './api.js';
import { CurveBoard } from './job_board.js';
import {
  AttemptsList,
  CheckpointTable,
  EvalPanel,
  Header,
  KeyValues,
  NetworkText,
} from './job_panels.js';
import { JobLog } from './job_log.js';
import { JobTable, RowSet } from './jobs_table.js';
import {
  IsEvaluation,
  IsStudy,
  kTerminalStates,
  LearnsFromPrior,
  ListFrom,
  ReadJob,
  ReadMetrics,
  ReadProgress,
  ReadStorageWait,
  Trains,
} from './model.js';
import { ReportSection } from './report_table.js';
import { h, PatchChildren } from './util.js';

const kMaxPoints = 2000;
const kRunsMs = 2000;

// The page's elements, built once.
function Elements(id) {
  const e = {
    header: h('div', { class: 'job-header' }),
    grid: h('div', { class: 'chart-grid', id: 'job-charts' }),
    spec: h('pre', {
      class: 'spec',
      id: 'job-spec',
      tabindex: '0',
      role: 'region',
      'aria-label': 'the spec as JSON',
    }),
    network: h('p', { class: 'muted', id: 'job-network', hidden: true }),
    result: h('div', { id: 'job-result' }),
    checkpoints: h('div', { id: 'job-checkpoints' }),
    children: h('div', { id: 'job-children' }),
    attempts: h('div', { id: 'job-attempts-box' }),
    live: h('span', { class: 'muted live', id: 'job-live' }, 'connecting…'),
    no_curves: h('p', { class: 'muted', id: 'job-no-curves', hidden: true }),
    eval: h('section', { class: 'panel', hidden: true, 'aria-labelledby': 'eval-heading' }),
    study: h('div', { id: 'job-study' }),
    runs_body: h('tbody'),
  };
  e.board = new CurveBoard(e.grid, id);
  e.curves = h(
    'section',
    { class: 'panel', 'aria-label': 'learning curves' },
    h('div', { class: 'toolbar' }, h('h2', {}, 'Learning curves'), e.live, e.board.toolbar),
    e.no_curves,
    e.grid,
  );
  e.runs = h(
    'section',
    { class: 'panel', hidden: true, 'aria-label': 'study' },
    h('h2', {}, 'Report'),
    e.study,
    h('h2', {}, 'Runs of this study'),
    h(
      'div',
      { class: 'table-wrap', tabindex: '0', role: 'region', 'aria-label': 'runs of this study' },
      JobTable(e.runs_body, 'job-runs'),
    ),
  );
  e.side = h(
    'section',
    { class: 'panel' },
    h('h2', {}, 'Result'),
    e.result,
    h('h2', {}, 'Checkpoints'),
    e.checkpoints,
    e.children,
  );
  return e;
}

class JobPage {
  constructor(container, id, context) {
    Object.assign(this, {
      container,
      id,
      context,
      job: null,
      stopped: false,
      not_found: false,
      stream: null,
    });
    Object.assign(this, {
      last_event_id: null,
      reload_timer: null,
      reload_failures: 0,
      loading: null,
      load_again: false,
    });
    Object.assign(this, {
      metrics_loaded: false,
      shown: false, // the first load has drawn the header and the panels
      opened: 0,
      streams: 0,
      runs_timer: null,
      log: new JobLog(),
      waits: new Map(),
    });
    this.e = Elements(id);
    this.runs = new RowSet(this.e.runs_body, context, () => this.Reload());
    this.ListenToNetwork();
    const e = this.e;
    container.append(
      e.header,
      e.eval,
      e.curves,
      e.runs,
      h(
        'div',
        { class: 'two-col' },
        e.side,
        h(
          'section',
          { class: 'panel', 'aria-label': 'spec' },
          h('h2', {}, 'Spec'),
          e.network,
          e.spec,
        ),
      ),
      h(
        'div',
        { class: 'two-col' },
        h(
          'section',
          { class: 'panel', 'aria-label': 'attempts' },
          h('h2', {}, 'Attempts'),
          e.attempts,
        ),
        this.log.panel,
      ),
    );
  }

  // Offline, the stream cannot be trusted (an open one may just stay silent): it is dropped,
  // and followed again, with a reload, once the browser is back online.
  ListenToNetwork() {
    this.on_offline = () => {
      this.Unfollow();
      this.ShowLive('retrying');
    };
    this.on_online = () => {
      if (!this.Finished()) this.Follow();
      this.Reload();
    };
    window.addEventListener('offline', this.on_offline);
    window.addEventListener('online', this.on_online);
  }

  DrawHeader() {
    PatchChildren(this.e.header, Header(this.job, this).filter(Boolean));
    this.e.attempts.replaceChildren(AttemptsList(this.log.lines));
  }

  // After a button of the header: a retried job's stream is opened again (its new attempts are
  // on it), a deleted one leaves the page.
  AfterAction(verb) {
    if (verb === 'delete') {
      location.hash = this.job && this.job.parent ? `#/job/${this.job.parent}` : '#/jobs';
      return;
    }
    if (verb === 'retry') {
      this.Unfollow();
      this.Follow();
    }
    this.Reload();
  }

  async LoadMetrics() {
    const answer = await Get(`/jobs/${this.id}/metrics`, { query: { max_points: kMaxPoints } });
    this.e.board.AddAnswer(answer);
    const success = ReadMetrics(answer).get('eval/success_rate');
    if (success)
      this.log.AddCurvePoints(
        success[0].map((step, i) => ({ name: 'eval/success_rate', step, value: success[1][i] })),
      );
    this.metrics_loaded = true;
  }

  // A study (an ablation) has no curves of its own: its report and runs are shown instead.
  async LoadStudy() {
    const [answer, report] = await Promise.all([
      Get('/jobs', { query: { parent: this.id, limit: 500 } }),
      Get(`/jobs/${this.id}/report`).catch((error) => error),
    ]);
    const runs = ListFrom(answer, 'jobs')
      .map(ReadJob)
      .sort((a, b) => a.id - b.id);
    this.runs.Show(runs, 'no runs');
    this.e.study.replaceChildren(ReportSection(report, this.id));
  }

  // A study's page follows its state events, at most every two seconds.
  ScheduleStudy() {
    if (this.runs_timer || this.stopped) return;
    this.runs_timer = setTimeout(() => {
      this.runs_timer = null;
      if (!this.stopped) this.LoadStudy().catch(this.context.report);
    }, kRunsMs);
  }

  async LoadSide() {
    const job = this.job;
    const checkpoints = await GetAll(`/jobs/${this.id}/checkpoints`, 'checkpoints').catch(() => []);
    this.e.checkpoints.replaceChildren(
      CheckpointTable(ListFrom(checkpoints, 'checkpoints'), this.context),
    );
    if (job.children.length && !IsStudy(job)) {
      this.e.children.replaceChildren(
        h('h2', {}, 'Children'),
        h(
          'p',
          {},
          job.children.map((c) => h('a', { href: `#/job/${c}`, class: 'chip' }, `#${c}`)),
        ),
      );
    }
    // What a waiting job waits on, with their states.
    this.waits = new Map();
    if (job.state === 'waiting') {
      for (const dep of job.raw.depends_on || [])
        this.waits.set(dep, (await Get(`/jobs/${dep}`).catch(() => ({}))).state || '?');
    }
  }

  // The stream is the page's one source of live state: it is followed while the job is
  // unfinished (again after a retry, resuming where the last one stopped), and every connection
  // reloads the job, so nothing missed while disconnected stays on the page. A finished job's
  // stream sends its log and ends; it is closed then.
  Follow() {
    if (this.stream || this.stopped || this.not_found) return;
    this.streams++;
    this.e.live.dataset.streams = String(this.streams);
    this.stream = FollowEvents(
      this.id,
      (type, data) => this.OnEvent(type, data),
      (status, error) => this.OnStatus(status, error),
      { last_id: this.last_event_id },
    );
    this.ShowLive('connecting');
  }

  Unfollow() {
    if (!this.stream) return;
    this.last_event_id = this.stream.last_id();
    const s = this.stream;
    this.stream = null;
    s.close();
  }

  Finished() {
    return this.job && kTerminalStates.includes(this.job.state);
  }

  OnStatus(status, error) {
    if (this.stopped) return;
    if (status === 'closed' && this.stream) {
      // The server refused the stream (4xx): a reload says why, or finds the job finished.
      this.last_event_id = this.stream.last_id();
      this.stream = null;
      if (error && error.status === 404) return this.ShowNotFound(error);
    }
    // A finished job's stream ended: all of it has come.
    if (status === 'retrying' && this.Finished()) return this.Unfollow();
    this.ShowLive(status);
    // Every connection but the first (made with the page's first load) reloads the job.
    if (status === 'open' && this.opened++ > 0) this.Reload();
  }

  ShowNotFound(error) {
    this.not_found = true;
    clearTimeout(this.reload_timer);
    this.Unfollow();
    this.container.dataset.notFound = 'true';
    // Said once, here (not in the banner too).
    this.e.header.replaceChildren(
      h('h1', {}, `No job #${this.id}`),
      h('p', { class: 'error-box', id: 'job-not-found' }, error.message),
      h('p', {}, h('a', { href: '#/jobs' }, 'all jobs')),
    );
    for (const panel of this.container.querySelectorAll('section, .two-col')) panel.hidden = true;
    this.ShowLive('closed');
  }

  // Reloads the job; with one reload under way, runs one more after it.
  Reload() {
    if (this.loading) {
      this.load_again = true;
      return this.loading;
    }
    this.loading = this.LoadJob().finally(() => {
      this.loading = null;
      if (this.load_again && !this.stopped) {
        this.load_again = false;
        this.Reload();
      }
    });
    return this.loading;
  }

  // Which panels the job's kind row and state show: an evaluation's panel, the curves and the
  // checkpoints of a job that trains, a study's runs.
  ShowPanels() {
    const job = this.job;
    const e = this.e;
    e.spec.textContent = JSON.stringify(job.spec, null, 2);
    e.network.hidden = !NetworkText(job);
    e.network.textContent = NetworkText(job)
      ? `the evaluated checkpoint's network: ${NetworkText(job)}`
      : '';
    e.result.replaceChildren(KeyValues(job.result));
    e.eval.hidden = !IsEvaluation(job);
    if (IsEvaluation(job))
      e.eval.replaceChildren(h('h2', { id: 'eval-heading' }, 'Evaluation'), EvalPanel(job));
    e.curves.hidden = !Trains(job);
    e.side.hidden = !Trains(job);
    e.runs.hidden = !IsStudy(job);
    // A job that ended without a point: one line says so instead of empty charts.
    const empty = this.Finished() && this.metrics_loaded && !e.board.Points();
    e.no_curves.hidden = !empty;
    e.no_curves.textContent = empty
      ? `no learning curves: the job ${job.state} before its first evaluation`
      : '';
    e.grid.hidden = empty;
  }

  async LoadJob() {
    clearTimeout(this.reload_timer);
    if (this.stopped || this.not_found) return;
    try {
      const before = this.job ? this.job.state : null;
      this.job = ReadJob(await Get(`/jobs/${this.id}`));
      if (this.stopped) return;
      this.e.board.from_prior = LearnsFromPrior(this.job);
      if (IsStudy(this.job)) await this.LoadStudy();
      if (before !== this.job.state || this.Finished()) await this.LoadSide();
      if (!IsStudy(this.job) && (!this.metrics_loaded || this.Finished())) await this.LoadMetrics();
      this.DrawHeader();
      this.ShowPanels();
      this.shown = true;
      this.reload_failures = 0;
      this.context.banner('');
      if (!this.Finished()) this.Follow();
      if (!this.stream) this.ShowLive('closed');
    } catch (error) {
      this.LoadFailed(error);
    }
  }

  LoadFailed(error) {
    if (this.stopped) return;
    if (error instanceof ApiError && error.status === 404) return this.ShowNotFound(error);
    this.context.report(error);
    // A failed reload is tried again, 1 s, 2 s, … up to 10 s later; meanwhile the stream (when
    // it reconnects) asks for one too.
    const delay_ms = Math.min(10000, 1000 * 2 ** this.reload_failures++);
    this.reload_timer = setTimeout(() => this.Reload(), delay_ms);
  }

  // Progress from a state or progress event: the server's, ETA included.
  UpdateProgress(data) {
    if (!this.job) return;
    const before = this.job.progress;
    this.job.progress = ReadProgress(data);
    if (!this.job.progress.children) this.job.progress.children = before.children;
    if (data.attempts !== undefined) this.job.attempts = data.attempts;
    if ('waiting_for_storage' in data)
      this.job.storage_wait = ReadStorageWait(data.waiting_for_storage);
  }

  // One SSE message: "log" {time, level, message}, "metrics" {points: [{name, step, value}]},
  // "state" {state, steps_done, steps_total, eta_s, error, waiting_for_storage}. A change of
  // state reloads the job.
  OnEvent(type, data) {
    if (!data || typeof data !== 'object') return;
    if (type === 'log') {
      this.log.Add(data.level || 'info', data.message ?? '', data.time);
      if (this.job) this.e.attempts.replaceChildren(AttemptsList(this.log.lines));
      return;
    }
    if (/metric/.test(type) || Array.isArray(data.points)) {
      this.e.live.dataset.metricEvents = String(Number(this.e.live.dataset.metricEvents || 0) + 1);
      this.log.AddCurvePoints(Array.isArray(data.points) ? data.points : [data]);
      return this.e.board.Add(data);
    }
    if (data.state === undefined || !this.job) return;
    this.UpdateProgress(data);
    if (IsStudy(this.job)) this.ScheduleStudy();
    if (data.state !== this.job.state) {
      this.job.state = data.state;
      this.Reload();
    }
    // The header is drawn with the panels the job's kind shows: not before the first load has
    // shown them (an event can come while that load still waits on the side and the metrics).
    if (this.shown) this.DrawHeader();
  }

  // The stream's status next to the curves; no stream for a finished job reads 'finished'.
  ShowLive(status) {
    const labels = {
      open: 'live',
      connecting: 'connecting…',
      retrying: 'reconnecting…',
      closed: this.Finished() ? 'finished' : 'not live',
    };
    this.e.live.textContent = labels[status];
    this.e.live.dataset.status = status;
  }

  Stop() {
    window.removeEventListener('offline', this.on_offline);
    window.removeEventListener('online', this.on_online);
    this.stopped = true;
    clearTimeout(this.reload_timer);
    clearTimeout(this.runs_timer);
    this.Unfollow();
    this.e.board.Destroy();
  }
}

export function Mount(container, route, context) {
  const page = new JobPage(container, route.args[0], context);
  page.Follow();
  page.Reload();
  return () => page.Stop();
}
