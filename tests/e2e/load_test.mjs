// Load on a real `needlerl serve` while a smoke prior trains (issue 16): 100 keep-alive clients
// for 20 s, each a request every 100 ms over the read API, 20 event streams held open the whole
// time, and a monitor asking /healthz every 100 ms. Fails on any crash, any 5xx, any client-side
// error (refused or reset connection, timeout), any stream neither served nor refused with 503.
// The report prints the latencies (healthz percentiles, slowest refusal); the suite asserts no
// bound on them (machines here are shared, and a timing assertion fails on a busy one), but a
// quiet-machine check may set NEEDLERL_LOAD_P99_MS to fail above that healthz p99 (issue 16
// asked for 100 ms).
//
// Usage: node load_test.mjs PATH/TO/needlerl   (NEEDLERL_LOAD_SECONDS, NEEDLERL_LOAD_CLIENTS and
// NEEDLERL_LOAD_STREAMS override 20, 100 and 20.)
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import http from 'node:http';
import os from 'node:os';
import path from 'node:path';

const kBin = process.argv[2];
const kSeconds = Number(process.env.NEEDLERL_LOAD_SECONDS || 20);
const kClients = Number(process.env.NEEDLERL_LOAD_CLIENTS || 100);
const kStreams = Number(process.env.NEEDLERL_LOAD_STREAMS || 20);
const kP99Ms = process.env.NEEDLERL_LOAD_P99_MS ? Number(process.env.NEEDLERL_LOAD_P99_MS) : null;
const kToken = 'load-test-token-0123456789';

function StartDaemon() {
  const data = fs.mkdtempSync(path.join(os.tmpdir(), 'needlerl-load-'));
  fs.writeFileSync(path.join(data, 'token'), `${kToken}\n`);
  fs.mkdirSync(path.join(data, 'web'));
  const child = spawn(kBin, ['serve', '--listen', '127.0.0.1:0', '--data', path.join(data, 'db'),
                             '--web', path.join(data, 'web'), '--workers', '1',
                             '--token-file', path.join(data, 'token')],
                      { stdio: ['ignore', 'ignore', 'pipe'] });
  let log = '';
  const port = new Promise((resolve, reject) => {
    child.stderr.on('data', (chunk) => {
      log += chunk;
      const m = log.match(/listening on http:\/\/127\.0\.0\.1:(\d+)/);
      if (m) resolve(Number(m[1]));
    });
    child.on('exit', (code, signal) => reject(new Error(`daemon exited (${code ?? signal}): ${log}`)));
  });
  return { child, data, port, Log: () => log };
}

// One request; resolves {status, body, ms}, or {error} for a client-side failure.
function Request(agent, port, method, route, body) {
  const start = performance.now();
  return new Promise((resolve) => {
    const headers = { Authorization: `Bearer ${kToken}` };
    if (body !== undefined) headers['Content-Type'] = 'application/json';
    const req = http.request({ host: '127.0.0.1', port, method, path: route, agent, headers,
                               timeout: 10000 }, (res) => {
      let text = '';
      res.setEncoding('utf8');
      res.on('data', (d) => (text += d));
      res.on('end', () => resolve({ status: res.statusCode, body: text, ms: performance.now() - start }));
      res.on('error', (error) => resolve({ error: error.message }));
    });
    req.on('timeout', () => req.destroy(new Error('timeout')));
    req.on('error', (error) => resolve({ error: error.message }));
    req.end(body === undefined ? undefined : JSON.stringify(body));
  });
}

// An event stream held open until `stop`; records how it was answered and what it received.
function Stream(port, job_id, stop) {
  return new Promise((resolve) => {
    const out = { status: 0, ms: 0, events: 0, error: null };
    const start = performance.now();
    const req = http.get({ host: '127.0.0.1', port, path: `/api/v1/jobs/${job_id}/events`,
                           headers: { Authorization: `Bearer ${kToken}`, Accept: 'text/event-stream' },
                           agent: false }, (res) => {
      out.status = res.statusCode;
      out.ms = performance.now() - start;
      res.setEncoding('utf8');
      res.on('data', (d) => (out.events += d.split('event: ').length - 1));
      res.on('error', () => {});
      res.on('end', () => resolve(out));
      stop.then(() => { req.destroy(); resolve(out); });
    });
    req.on('error', (error) => {
      if (!out.status) out.error = error.message;
      resolve(out);
    });
  });
}

const Percentile = (values, p) => {
  const sorted = [...values].sort((a, b) => a - b);
  return sorted[Math.min(sorted.length - 1, Math.ceil((p / 100) * sorted.length) - 1)];
};

const daemon = StartDaemon();
let failed = false;
try {
  const port = await daemon.port;
  const setup = new http.Agent({ keepAlive: true });
  const submitted = await Request(setup, port, 'POST', '/api/v1/jobs',
                                  { kind: 'prior', preset: 'smoke', name: 'load',
                                    config: { total_steps: 2000000 } });  // outlasts the load
  assert.equal(submitted.status, 201, submitted.body);
  const job = JSON.parse(submitted.body).id;

  const deadline = performance.now() + kSeconds * 1000;
  let release;
  const stop = new Promise((resolve) => (release = resolve));
  const streams = Array.from({ length: kStreams }, () => Stream(port, job, stop));

  const stats = { requests: 0, by_status: {}, errors: [], slowest_ms: 0 };
  const routes = [`/api/v1/jobs`, `/api/v1/jobs/${job}`, `/api/v1/jobs/${job}/metrics?max_points=200`,
                  `/api/v1/info`, `/healthz`, `/metrics`, `/api/v1/jobs/${job}/checkpoints`];
  async function Client(index) {
    const agent = new http.Agent({ keepAlive: true, maxSockets: 1 });
    for (let i = 0; performance.now() < deadline; ++i) {
      const route = routes[(index + i) % routes.length];
      const r = await Request(agent, port, 'GET', route);
      ++stats.requests;
      if (r.error) stats.errors.push(`${route}: ${r.error}`);
      else {
        stats.by_status[r.status] = (stats.by_status[r.status] || 0) + 1;
        stats.slowest_ms = Math.max(stats.slowest_ms, r.ms);
      }
      await new Promise((resolve) => setTimeout(resolve, 100));  // the client's pace
    }
    agent.destroy();
  }
  const health = [];
  async function Monitor() {
    const agent = new http.Agent({ keepAlive: true, maxSockets: 1 });
    while (performance.now() < deadline) {
      const r = await Request(agent, port, 'GET', '/healthz');
      if (r.error || r.status !== 200) stats.errors.push(`healthz: ${r.error ?? r.status}`);
      else health.push(r.ms);
      await new Promise((resolve) => setTimeout(resolve, 100));
    }
    agent.destroy();
  }
  await Promise.all([...Array.from({ length: kClients }, (_, i) => Client(i)), Monitor()]);
  release();
  const stream_results = await Promise.all(streams);
  const state = JSON.parse((await Request(setup, port, 'GET', `/api/v1/jobs/${job}`)).body);
  setup.destroy();

  const served = stream_results.filter((s) => s.status === 200);
  const refused = stream_results.filter((s) => s.status === 503);
  const report = {
    seconds: kSeconds, clients: kClients, requests: stats.requests,
    rate_per_s: Math.round(stats.requests / kSeconds), by_status: stats.by_status,
    client_errors: stats.errors.length, slowest_ms: Math.round(stats.slowest_ms),
    healthz: { n: health.length, p50_ms: +Percentile(health, 50).toFixed(1),
               p99_ms: +Percentile(health, 99).toFixed(1), max_ms: +Math.max(...health).toFixed(1) },
    streams: { asked: kStreams, served: served.length, refused_503: refused.length,
               slowest_refusal_ms: refused.length ? Math.max(...refused.map((s) => s.ms)) : null,
               slowest_answer_ms: Math.round(Math.max(...stream_results.map((s) => s.ms))),
               least_events: Math.min(...served.map((s) => s.events)) },
    job: { state: state.state, steps_done: state.progress.steps_done },
  };
  console.log(JSON.stringify(report, null, 1));
  assert.equal(daemon.child.exitCode, null, 'the daemon died');
  assert.deepEqual(stats.errors.slice(0, 5), [], 'client-side errors');
  for (const status of Object.keys(stats.by_status)) assert.ok(Number(status) < 500, `a ${status} answer`);
  assert.equal(served.length + refused.length, kStreams, 'every stream served or refused');
  assert.ok(served.every((s) => s.events >= 1), 'a served stream received nothing');
  assert.ok(state.progress.steps_done > 0 && state.state === 'running', 'the job did not train');
  if (kP99Ms !== null) {
    assert.ok(report.healthz.p99_ms <= kP99Ms, `healthz p99 ${report.healthz.p99_ms} ms > ${kP99Ms}`);
  }
} catch (error) {
  failed = true;
  console.error(`FAIL: ${error.message}`);
  console.error(daemon.Log().split('\n').filter((l) => l && !l.startsWith('ODE')).slice(-10).join('\n'));
} finally {
  daemon.child.kill('SIGKILL');
  fs.rmSync(daemon.data, { recursive: true, force: true });
}
process.exit(failed ? 1 : 0);
