// A client of the daemon typed by openapi-typescript from the saved OpenAPI document (api.d.ts,
// made by contract_test.sh), checked with `tsc --strict`, then run with node against a daemon:
//   node client.mjs URL TOKEN
// It submits a tiny prior, waits for it to finish, and reads its result through the generated
// types; the exit status is 1 when the daemon's answers do not have the documented shape.
import type { components } from './api.js';

type Schemas = components['schemas'];
type Job = Schemas['Job'];
type JobSpecPrior = Schemas['JobSpecPrior'];

// Type-level checks: each fails to compile when the document types a field loosely (a result
// typed Record<string, never> makes final_success `never`; a config without its fields accepts
// any name).
type Is<T, Want> = [T] extends [never] ? false : [T] extends [Want] ? ([Want] extends [T] ? true : false) : false;
const checks: [
  Is<NonNullable<Schemas['PriorResult']['final_success']>, number>,
  Is<NonNullable<Schemas['EvalResult']['success_rate']>, number>,
  Is<NonNullable<Schemas['TargetResult']['prior_checkpoint']>['checkpoint'], number>,
  Is<NonNullable<NonNullable<JobSpecPrior['config']>['batch_size']>, number>,
  Is<Job['created_at'], string>,
] = [true, true, true, true, true];
// @ts-expect-error: total_step is not a config field (total_steps is).
export const typo: JobSpecPrior = { kind: 'prior', config: { total_step: 1000 } };

const [url, token] = process.argv.slice(2);
const headers = { Authorization: `Bearer ${token}`, 'Content-Type': 'application/json' };

function Fail(message: string): never {
  console.error(`FAIL ${message}`);
  process.exit(1);
}

async function GetJob(id: number): Promise<Job> {
  const res = await fetch(`${url}/api/v1/jobs/${id}`, { headers });
  if (res.status !== 200) Fail(`GET /api/v1/jobs/${id} answered ${res.status}`);
  return (await res.json()) as Job;
}

// The share a rate is, or a failure naming it.
function Rate(name: string, value: number | undefined): number {
  if (typeof value !== 'number' || value < 0 || value > 1) Fail(`${name} is ${value}, expected a share`);
  return value;
}

async function Main(): Promise<void> {
  const spec: JobSpecPrior = {
    kind: 'prior',
    name: 'typed client',
    preset: 'smoke',
    config: { total_steps: 400, preload_steps: 100, eval_every: 200, eval_episodes: 2, val_episodes: 0 },
  };
  const res = await fetch(`${url}/api/v1/jobs`, { method: 'POST', headers, body: JSON.stringify(spec) });
  if (res.status !== 201) Fail(`POST /api/v1/jobs answered ${res.status}: ${await res.text()}`);
  const submitted = (await res.json()) as Job;
  let job = submitted;
  const deadline = Date.now() + 120_000;
  while (job.state !== 'succeeded' && job.state !== 'failed' && job.state !== 'cancelled') {
    if (Date.now() > deadline) Fail(`job ${job.id} is still ${job.state}`);
    await new Promise((resolve) => setTimeout(resolve, 200));
    job = await GetJob(submitted.id);
  }
  if (job.state !== 'succeeded') Fail(`job ${job.id} ${job.state}: ${JSON.stringify(job.error)}`);
  // The kind narrows spec and result to the prior's.
  if (job.kind !== 'prior') Fail(`job ${job.id} is a ${job.kind}`);
  if (job.result === null) Fail(`job ${job.id} succeeded without a result`);
  const final = Rate('result.final_success', job.result.final_success);
  const peak = Rate('result.peak_success', job.result.peak_success);
  if (peak < final) Fail(`peak_success ${peak} < final_success ${final}`);
  const steps: number | undefined = job.result.steps;
  if (steps !== job.spec.config?.total_steps) Fail(`result.steps ${steps}, spec total_steps ${job.spec.config?.total_steps}`);
  // Times are RFC 3339 strings, in order.
  const times = [job.created_at, job.started_at, job.finished_at].map((t) => (t === null ? NaN : Date.parse(t)));
  if (!times.every(Number.isFinite) || !(times[0] <= times[1] && times[1] <= times[2])) {
    Fail(`times out of order or unreadable: ${job.created_at}, ${job.started_at}, ${job.finished_at}`);
  }
  console.log(`job ${job.id}: final_success ${final}, peak_success ${peak}, ${steps} steps ` +
              `(and ${checks.length} type checks compiled)`);
}

await Main();
