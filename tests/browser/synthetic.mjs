// Synthetic jobs written straight into a running daemon's store (its SQLite file, with the
// sqlite3 shell deploy/setup.sh installs), for pages that need a 35-run study, a failed job or a
// recorded episode without training anything: the rows are what the daemon itself writes
// (schema/001_init.sql), the values made up and known to the test.

import { execFileSync } from 'node:child_process';
import path from 'node:path';

// The variants of the paper's study (learner/studies), in its order.
export const kPaperVariants = [
  'ours',
  'her',
  'her_bc',
  'her_demo',
  'her_demo_bc',
  'preload_only',
  'guidance_only',
];

const q = (text) => `'${String(text).replace(/'/g, "''")}'`;
const J = (value) => q(JSON.stringify(value));

// A SQL script of job rows (and their metrics, events, checkpoints, recordings) built in order.
export class Store {
  constructor(first_id = 1000) {
    this.next = first_id;
    this.sql = [];
    this.now = Date.now() / 1000;
  }

  // One job row; returns its id. `o`: kind, state, spec, parent, result, error: [reason,
  // message], started (seconds ago), finished (seconds ago), steps: [done, total], name, lease.
  Job(o) {
    const id = this.next++;
    const started = o.started === undefined ? null : this.now - o.started;
    const finished = o.finished === undefined ? null : this.now - o.finished;
    const [done, total] = o.steps || [0, 0];
    const lease = o.state === 'running' ? `'synthetic', ${this.now + 86400}` : 'NULL, NULL';
    const [reason, message] = o.error || [null, null];
    this.sql.push(
      'INSERT INTO jobs (id, kind, name, spec, state, parent_id, attempts, lease_owner, lease_expires, steps_done, steps_total, result, error_reason, error_message, created_at, started_at, finished_at, updated_at) VALUES ' +
        `(${id}, ${q(o.kind)}, ${q(o.name || '')}, ${J({ kind: o.kind, preset: 'smoke', ...(o.spec || {}) })}, ${q(o.state)}, ${o.parent ?? 'NULL'}, ${o.attempts ?? (started === null ? 0 : 1)}, ${lease}, ${done}, ${total}, ${o.result ? J(o.result) : 'NULL'}, ${reason ? q(reason) : 'NULL'}, ${message ? q(message) : 'NULL'}, ${this.now - 3600}, ${started ?? 'NULL'}, ${finished ?? 'NULL'}, ${this.now});`,
    );
    for (const dep of o.depends_on || [])
      this.sql.push(`INSERT INTO job_deps (job_id, depends_on) VALUES (${id}, ${dep});`);
    return id;
  }

  // A running job's progress as its worker reports it: `done` steps, now.
  Steps(job, done) {
    this.sql.push(
      `UPDATE jobs SET steps_done = ${done}, updated_at = ${Date.now() / 1000} WHERE id = ${job};`,
    );
  }

  // Points of one series: [[step, value], ...].
  Metrics(job, name, points) {
    if (!points.length) return;
    this.sql.push(
      `INSERT INTO metrics (job_id, name, step, value) VALUES ${points.map(([s, v]) => `(${job}, ${q(name)}, ${s}, ${v})`).join(', ')};`,
    );
  }

  Event(job, level, message, ago = 0) {
    this.sql.push(
      `INSERT INTO events (job_id, time, level, message) VALUES (${job}, ${this.now - ago}, ${q(level)}, ${q(message)});`,
    );
  }

  // A checkpoint row; its file need not exist. Returns its id.
  Checkpoint(job, step, kind = 'final') {
    const id = this.next++;
    this.sql.push(
      `INSERT INTO checkpoints (id, job_id, step, kind, path, bytes, sha256, created_at) VALUES (${id}, ${job}, ${step}, ${q(kind)}, ${q(`checkpoints/${job}/synthetic-${id}.ckpt`)}, 1024, ${q('0'.repeat(64))}, ${this.now});`,
    );
    return id;
  }

  Recording(job, recording) {
    this.sql.push(`INSERT INTO recordings (job_id, data) VALUES (${job}, ${J(recording)});`);
  }

  // A succeeded evaluation of `checkpoint`, named `name`, with success rate `success` over
  // `episodes` episodes and one recorded episode. Returns its id.
  Evaluation(checkpoint, { success, episodes, name = '' }) {
    const evaluation = this.Job({
      kind: 'eval',
      state: 'succeeded',
      name,
      spec: { checkpoint, episodes, record_episodes: 1 },
      started: 50,
      finished: 40,
      result: { success_rate: success, mean_episode_length: 31.5, episodes, checkpoint_step: 4000 },
    });
    this.Recording(evaluation, {
      task: 'NeedleReach',
      steps: [
        {
          tip_pos: [0, 0, 0.02],
          tip_yaw: 0,
          jaw_angle: 0.3,
          needle_pos: [0, 0.02, 0],
          needle_quat: [1, 0, 0, 0],
        },
      ],
    });
    return evaluation;
  }

  // A finished study named `name`: `ours` × seeds 0 and 1 over `prior`, each run succeeded
  // (success 0.5 and 0.6). Returns {study, runs}.
  FinishedStudy(prior, name = '') {
    const study = this.Job({
      kind: 'ablation',
      state: 'succeeded',
      name,
      started: 500,
      finished: 10,
      spec: { variants: ['ours'], seeds: [0, 1] },
    });
    const runs = [0, 1].map((seed) =>
      this.Job({
        kind: 'target',
        state: 'succeeded',
        parent: study,
        started: 500,
        finished: 20,
        steps: [100, 100],
        spec: { variant: 'ours', seed, prior: { job: prior } },
        result: RunResult([[100, 0.5 + 0.1 * seed]]),
      }),
    );
    return { study, runs };
  }

  // Writes the script into the daemon's store in one transaction.
  Apply(daemon) {
    execFileSync('sqlite3', ['-cmd', '.timeout 20000', path.join(daemon.data, 'needlerl.db')], {
      input: `BEGIN IMMEDIATE;\n${this.sql.join('\n')}\nCOMMIT;\n`,
    });
    this.sql = [];
  }
}

// A target run's result as the learner writes it (learner/study.h reads success_curve and the
// finals), from its curve of [step, success].
export function RunResult(curve, length = 40) {
  const peak = Math.max(...curve.map(([, v]) => v));
  return {
    peak_success: peak,
    final_success: curve[curve.length - 1][1],
    mean_episode_length: length,
    success_curve: curve,
    final_lift_rate: 0.5,
    peak_lift_rate: 0.75,
    preload_lift_rate: 0.25,
    steps: curve[curve.length - 1][0],
  };
}

// The study of the paper: every variant × `seeds` seeds of targets on one prior. Each seed's
// evaluations end at a slightly different step (30011 … 30096, as real runs do); `running` of
// the runs are still going (half done, started `run_s` ago), the others succeeded in `run_s`.
// `success(variant_index, seed)` is a run's success at every evaluation. Returns {id, prior,
// runs: [{id, variant, seed, curve, state}]}.
export function Study(
  store,
  { variants, seeds, running = 0, run_s = 600, evaluations = 4, success },
) {
  const id = store.Job({
    kind: 'ablation',
    state: 'waiting',
    name: 'synthetic study',
    started: run_s * 2,
    spec: { variants, seeds: [...Array(seeds).keys()] },
  });
  const prior = store.Job({
    kind: 'prior',
    state: 'succeeded',
    parent: id,
    started: run_s * 3,
    finished: run_s * 2,
    steps: [4000, 4000],
    result: { peak_success: 1 },
  });
  store.Checkpoint(prior, 4000);
  const runs = [];
  let left = running;
  variants.forEach((variant, v) => {
    for (let seed = 0; seed < seeds; seed++) {
      const end = 30011 + 17 * seed + 3 * v;
      const state = left-- > 0 ? 'running' : 'succeeded';
      const count = state === 'running' ? Math.ceil(evaluations / 2) : evaluations;
      const curve = Array.from({ length: count }, (_, k) => [
        Math.round(((k + 1) * end) / evaluations),
        success(v, seed, k),
      ]);
      const total = 30000;
      const run = store.Job({
        kind: 'target',
        state,
        parent: id,
        spec: { variant, seed, prior: { job: prior } },
        started: run_s,
        finished: state === 'running' ? undefined : 0,
        steps: state === 'running' ? [total / 2, total] : [total, total],
        result: state === 'running' ? null : RunResult(curve),
      });
      store.Metrics(run, 'eval/success_rate', curve);
      store.Metrics(
        run,
        'perf/wall_s',
        curve.map(([s]) => [s, (s / total) * run_s]),
      );
      store.Metrics(
        run,
        'train/critic_loss',
        curve.map(([s], k) => [s, 1 / (k + 1)]),
      );
      runs.push({ id: run, variant, seed, curve, state });
    }
  });
  return { id, prior, runs };
}
