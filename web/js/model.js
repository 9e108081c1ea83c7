// Reading the daemon's JSON into the few shapes the views draw: a job row, metric series, a
// report table, recorded episodes. Pure functions (no DOM, no fetch), so node can test them.
//
// The readers accept the documented field names and a few close spellings (an array or an
// object wrapping it, progress flat or nested), so a small change on the server side shows up
// as a missing value rather than a broken page.

import { TimeSeconds } from './util.js';

// The one function that reads the API's times (util.js): RFC 3339 strings, and Unix seconds as
// an older daemon sends them.
export { TimeSeconds };

export const kTerminalStates = ['succeeded', 'failed', 'cancelled'];
export const kStates = ['waiting', 'queued', 'running', ...kTerminalStates];

function Num(value) {
  const number = typeof value === 'string' && value.trim() !== '' ? Number(value) : value;
  return typeof number === 'number' && Number.isFinite(number) ? number : null;
}

// The first array found in `body` itself or under one of `keys`.
export function ListFrom(body, ...keys) {
  if (Array.isArray(body)) return body;
  if (body && typeof body === 'object') {
    for (const key of [...keys, 'items', 'data', 'results']) {
      if (Array.isArray(body[key])) return body[key];
    }
  }
  return [];
}

// {done, total, fraction (0..1 or null), eta_s (or null), children} from a job or an SSE state
// or progress event; `children` is an ablation's {total, finished, running, failed} (else null).
export function ReadProgress(source) {
  const p =
    source && typeof source.progress === 'object' && source.progress !== null
      ? source.progress
      : source || {};
  const done = Num(p.steps_done ?? p.done ?? p.step);
  const total = Num(p.steps_total ?? p.total);
  let fraction = Num(p.fraction);
  if (fraction === null && done !== null && total) fraction = done / total;
  if (fraction !== null) fraction = Math.min(1, Math.max(0, fraction));
  const eta_s = Num(p.eta_s ?? p.eta_seconds ?? p.eta);
  const c = p.children ?? source?.children;
  const children =
    c && typeof c === 'object' && !Array.isArray(c) && Num(c.total) !== null
      ? {
          total: Num(c.total),
          finished: Num(c.finished) ?? 0,
          running: Num(c.running) ?? 0,
          failed: Num(c.failed) ?? 0,
        }
      : null;
  return { done, total, fraction, eta_s, children };
}

// The server's kind table (GET /api/v1/info's kind_table) by name. The views show a job by its
// kind's row, never by its name (the predicates below), so a new kind shows as its row says.
let kind_rows = new Map();

// Makes `kind_table` (info.kind_table: [{name, inputs, counts_steps, result, …}]) the table the
// predicates below read; anything but an array empties it.
export function UseKindTable(kind_table) {
  const rows = Array.isArray(kind_table) ? kind_table : [];
  kind_rows = new Map(rows.filter((row) => row && row.name).map((row) => [row.name, row]));
}

// The row of `job`'s kind ({kind} is enough), or null for a kind the table does not list (the
// views then show a generic job: header, spec, result, attempts and log).
export function KindRow(job) {
  return kind_rows.get(job?.kind) ?? null;
}

// Whether `job` is a study: its children are its work (inputs "children"); it is never run, so it
// has no curves or checkpoints of its own, and its page shows its report and its runs.
export const IsStudy = (job) => KindRow(job)?.inputs === 'children';

// Whether `job` trains: its progress counts env steps (counts_steps), so it has learning curves
// and checkpoints one can evaluate, and its success is its evaluations' peak.
export const Trains = (job) => KindRow(job)?.counts_steps === true;

// Whether `job`'s result is an evaluation's (the EvalResult component): a success rate over its
// episodes, of which it recorded some to replay.
export const IsEvaluation = (job) => KindRow(job)?.result === 'EvalResult';

// Whether `job` learns from a prior's checkpoint (inputs "prior"): the prior its spec names is
// its lineage until a checkpoint is chosen, and it draws the guidance weight ε and the lift rate.
export const LearnsFromPrior = (job) => KindRow(job)?.inputs === 'prior';

// The kinds that evaluate a checkpoint (inputs "checkpoint", an EvalResult), in table order: what
// an "evaluate" button submits (the first) and the replay view lists.
export function EvaluationKinds() {
  return [...kind_rows.values()]
    .filter((row) => row.inputs === 'checkpoint' && row.result === 'EvalResult')
    .map((row) => row.name);
}

// The normalized form of one job, whatever the daemon's exact spelling.
export function ReadJob(raw) {
  const spec = raw.spec && typeof raw.spec === 'object' ? raw.spec : {};
  const result = raw.result && typeof raw.result === 'object' ? raw.result : {};
  const error =
    raw.error && typeof raw.error === 'object'
      ? raw.error
      : raw.error || raw.error_message
        ? { reason: raw.error_reason || '', message: raw.error_message || raw.error }
        : null;
  const variant =
    raw.variant ?? spec.variant ?? (Array.isArray(spec.variants) ? spec.variants.join(', ') : null);
  const seed =
    raw.seed ??
    spec.seed ??
    (Array.isArray(spec.seeds) ? spec.seeds.join(', ') : (spec.seeds ?? null));
  const children = ListFrom(raw.children).map((c) => (typeof c === 'object' ? c.id : c));
  const kind = raw.kind ?? spec.kind ?? '';
  return {
    id: raw.id,
    kind,
    name: raw.name || '',
    state: raw.state || '',
    variant: variant ?? '',
    seed: seed ?? '',
    preset: spec.preset ?? raw.preset ?? '',
    progress: ReadProgress(raw),
    peak_success: Num(result.peak_success ?? raw.peak_success),
    final_success: Num(result.final_success),
    // An evaluation's success rate over its episodes.
    eval_success: IsEvaluation({ kind }) ? Num(result.success_rate) : null,
    // {id, job_id, step, kind}: the checkpoint a target or an eval starts from, or null.
    source_checkpoint:
      raw.source_checkpoint && typeof raw.source_checkpoint === 'object'
        ? raw.source_checkpoint
        : null,
    result,
    error,
    spec,
    parent: raw.parent_id ?? raw.parent ?? null,
    children,
    attempts: raw.attempts ?? null,
    created_at: raw.created_at ?? null,
    started_at: raw.started_at ?? null,
    finished_at: raw.finished_at ?? null,
    storage_wait: ReadStorageWait(raw.waiting_for_storage),
    raw,
  };
}

// What an unfinished job waits for while the daemon's data directory cannot take writes: the
// API's waiting_for_storage ({code, message, since}; null while the disk takes writes) as
// {code, message, since}, or null.
export function ReadStorageWait(value) {
  if (!value || typeof value !== 'object') return null;
  return {
    code: String(value.code ?? ''),
    message: String(value.message ?? ''),
    since: value.since ?? null,
  };
}

// A storage wait (ReadStorageWait) in words: what is wrong with the disk, then the daemon's
// message: "the data directory is full (no space left on device)".
export function StorageWaitText(wait) {
  const what =
    {
      storage_full: 'the data directory is full',
      storage_unwritable: 'the data directory is read-only',
    }[wait.code] ?? `the data directory cannot take writes${wait.code ? ` (${wait.code})` : ''}`;
  return wait.message ? `${what} (${wait.message})` : what;
}

// How long a job has run: from its start to its end, or to `now_s` while it runs; null before.
// Times may be Unix seconds or RFC 3339 strings (util.js TimeSeconds).
export function DurationOf(job, now_s = Date.now() / 1000) {
  const start = TimeSeconds(job.started_at);
  if (start === null) return null;
  const end = TimeSeconds(job.finished_at) ?? (kTerminalStates.includes(job.state) ? null : now_s);
  return end === null ? null : Math.max(0, end - start);
}

// What a waiting job waits on: the jobs it depends on (its depends_on, else the prior job its
// spec names), as ids.
export function WaitsOn(job) {
  const deps = ListFrom(job.raw?.depends_on).filter((d) => Num(d) !== null);
  if (deps.length) return deps.map(Number);
  const prior = job.spec?.prior;
  return prior && typeof prior === 'object' && Num(prior.job) !== null ? [Number(prior.job)] : [];
}

// Every attempt of a job, from its log ({level, message, time} in order): each "attempt N
// started" opens one (a retry starts again at 1, so `round` counts the retries before it), the
// next "succeeded", "failed: …", "cancelled…" or "…requeued" line ends it. Returns
// [{round, attempt, started, ended, outcome, message}] oldest first; outcome is '' while it runs.
export function AttemptsOf(log) {
  const attempts = [];
  let round = 0;
  for (const line of log) {
    const message = String(line.message ?? '');
    const started = /^attempt (\d+) started/.exec(message);
    const open =
      attempts.length && !attempts[attempts.length - 1].outcome
        ? attempts[attempts.length - 1]
        : null;
    if (message === 'retried') round++;
    else if (started) {
      attempts.push({
        round,
        attempt: Number(started[1]),
        started: line.time,
        ended: null,
        outcome: '',
        message: '',
      });
    } else if (open) {
      const end =
        /^(succeeded|failed|cancelled)(: (.*))?/.exec(message) ||
        (/requeued|worker lost/.test(message) ? [message, 'requeued', '', message] : null);
      if (end) Object.assign(open, { ended: line.time, outcome: end[1], message: end[3] || '' });
    }
  }
  return attempts;
}

// Where a job comes from, for the runs table's lineage links: [{label, job}] from the job
// itself back (a job that learns from a prior: its prior checkpoint, then the prior's job, or the
// prior job its spec names before one is chosen; an evaluation: its checkpoint and that
// checkpoint's job).
export function LineageOf(job) {
  const source = job.source_checkpoint;
  if (source && source.id !== undefined) {
    return [
      {
        label: `checkpoint ${source.id}${source.step !== undefined ? ` (step ${source.step})` : ''}`,
        job: source.job_id ?? null,
      },
    ];
  }
  const prior = job.spec && job.spec.prior;
  if (LearnsFromPrior(job) && prior && typeof prior === 'object' && prior.job !== undefined) {
    return [{ label: 'prior', job: prior.job }];
  }
  return [];
}

// Whether a job has recorded episodes to replay: only evaluations record them (record_episodes,
// 3 unless the spec says otherwise), once they have succeeded.
export function HasEpisodes(job) {
  if (!IsEvaluation(job) || job.state !== 'succeeded') return false;
  return Num(job.spec?.record_episodes) === null || Num(job.spec.record_episodes) > 0;
}

// Points of one series as [[step...], [value...]], sorted by step, finite values only.
function PointsFrom(series) {
  let pairs = [];
  if (Array.isArray(series)) {
    pairs = series.map((p) => (Array.isArray(p) ? [p[0], p[1]] : [p.step, p.value]));
  } else if (series && typeof series === 'object') {
    const steps = series.steps || series.step || series.x || [];
    const values = series.values || series.value || series.y || [];
    pairs = steps.map((s, i) => [s, values[i]]);
    if (!steps.length && Array.isArray(series.points)) return PointsFrom(series.points);
  }
  pairs = pairs.map(([s, v]) => [Num(s), Num(v)]).filter(([s, v]) => s !== null && v !== null);
  pairs.sort((a, b) => a[0] - b[0]);
  return [pairs.map((p) => p[0]), pairs.map((p) => p[1])];
}

// A metrics answer as Map(name -> [[steps], [values]]). Accepts {"series": {name: points}},
// {name: points}, [{name, points|steps/values}] and flat [{name, step, value}] rows.
export function ReadMetrics(body) {
  const out = new Map();
  const source = body && body.series !== undefined ? body.series : (body?.metrics ?? body);
  if (Array.isArray(source)) {
    const flat = source.length && source[0].step !== undefined && source[0].name !== undefined;
    if (flat) {
      const grouped = {};
      for (const row of source) (grouped[row.name] ||= []).push([row.step, row.value]);
      for (const [name, rows] of Object.entries(grouped)) out.set(name, PointsFrom(rows));
    } else {
      for (const s of source) out.set(s.name, PointsFrom(s.points ?? s));
    }
  } else if (source && typeof source === 'object') {
    for (const [name, series] of Object.entries(source)) {
      if (name === 'job_id' || name === 'id') continue;
      out.set(name, PointsFrom(series));
    }
  }
  return out;
}

// Adds new points (from an SSE metrics event) into `series` in place; returns the names touched.
// Accepts {name, step, value}, {step, values: {name: v}}, {points: [...]} and arrays of these.
export function MergePoints(series, data) {
  const touched = new Set();
  const Add = (name, step, value) => {
    const s = Num(step);
    const v = Num(value);
    if (!name || s === null || v === null) return;
    const [steps, values] = series.get(name) || [[], []];
    let at = steps.length;
    while (at > 0 && steps[at - 1] > s) at--;
    if (at > 0 && steps[at - 1] === s) values[at - 1] = v;
    else {
      steps.splice(at, 0, s);
      values.splice(at, 0, v);
    }
    series.set(name, [steps, values]);
    touched.add(name);
  };
  const Walk = (item) => {
    if (!item || typeof item !== 'object') return;
    if (Array.isArray(item)) return item.forEach(Walk);
    if (Array.isArray(item.points)) return item.points.forEach(Walk);
    if (Array.isArray(item.metrics)) return item.metrics.forEach(Walk);
    if (item.name !== undefined) return Add(item.name, item.step, item.value);
    if (item.values && typeof item.values === 'object') {
      for (const [name, value] of Object.entries(item.values)) Add(name, item.step, value);
    }
  };
  Walk(data);
  return touched;
}

// Which chart a metric belongs to on the job view.
export const kChartGroups = [
  { key: 'success', title: 'Success rate', test: /success/i },
  { key: 'length', title: 'Episode length (steps)', test: /length|ep_len/i },
  { key: 'loss', title: 'Losses', test: /loss/i },
  // Q values (train/mean_q, a target's train/prior_q), not train/q_filter_kept (a fraction).
  { key: 'q', title: 'Q value', test: /(^|\/|_)q($|_(?!filter))|q_mean|mean_q/i },
  { key: 'epsilon', title: 'ε (prior guidance weight)', test: /(^|\/|_)(eps|epsilon)($|_)/i },
  // Stage 2: how often the needle was lifted off the pad (evaluation, exploration, preload).
  { key: 'lift', title: 'Needle lift rate', test: /lift/i },
];

export function ChartGroupOf(name) {
  const group = kChartGroups.find((g) => g.test.test(name));
  return group ? group.key : 'other';
}

// The success-rate series of a metrics map: the evaluation one when present.
export function SuccessSeries(series) {
  const names = [...series.keys()].filter((n) => /success/i.test(n));
  const name = names.find((n) => /eval/i.test(n)) || names[0];
  return name ? series.get(name) : null;
}

// Recorded episodes from /jobs/{id}/episodes: each item may be the recording itself or wrap
// it ({id, data} with data as an object or a JSON string).
export function ReadEpisodes(body) {
  return ListFrom(body, 'episodes', 'recordings')
    .map((item, index) => {
      let data = item.data ?? item.episode ?? item.recording ?? item;
      if (typeof data === 'string') data = JSON.parse(data);
      return { id: item.id ?? index, ...data };
    })
    .filter((e) => Array.isArray(e.steps));
}

// How a metric's values read: 'percent' (success, lift and other rates and shares in [0, 1]),
// 'seconds', 'microseconds', 'per_second', 'steps' (episode lengths), or 'number'.
export function UnitOf(name) {
  if (/success|lift|_rate$|share|kept|fraction/i.test(name)) return 'percent';
  if (/_us$/.test(name)) return 'microseconds';
  if (/per_s$/.test(name)) return 'per_second';
  if (/_s$/.test(name)) return 'seconds';
  if (/length|ep_len|steps$/i.test(name)) return 'steps';
  return 'number';
}
