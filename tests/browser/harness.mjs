// What the browser tests share: a real needlerl daemon on a free port with a fresh data
// directory (stopped by its pid), Debian's chromium driven by playwright-core with a fresh
// profile, a console-error collector, screenshots into the artifacts directory, and a small
// JSON client for setting up jobs over the API.
//
// A test file normally calls BrowserSession() once and writes its scenarios with session.Test:
// the session's hooks start and stop the daemon and the browser, and each scenario fails on any
// console error it did not expect and leaves a screenshot of the page when it fails.
//
// Environment (set by tests/browser/CMakeLists.txt):
//   NEEDLERL_BIN   the needlerl binary            NEEDLERL_WEB  the web/ directory
//   ARTIFACTS_DIR  where screenshots go           CHROMIUM      default /usr/bin/chromium
//   NEEDLERL_URL   (optional) use this running daemon instead of starting one

import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { after, before, test } from 'node:test';

const kWeb = process.env.NEEDLERL_WEB || path.resolve(import.meta.dirname, '../../web');
const kArtifacts =
  process.env.ARTIFACTS_DIR || path.join(os.tmpdir(), 'needlerl-browser-artifacts');
const kChromium = process.env.CHROMIUM || '/usr/bin/chromium';

// A port the kernel just handed out and released; the daemon binds it right after.
function FreePort() {
  return new Promise((resolve, reject) => {
    const server = net.createServer();
    server.unref();
    server.on('error', reject);
    server.listen(0, '127.0.0.1', () => {
      const { port } = server.address();
      server.close(() => resolve(port));
    });
  });
}

// Calls `probe` until it returns a truthy value or `timeout_ms` passes; returns that value.
// For waiting on a real process or job whose progress cannot be pushed to the test.
export async function WaitFor(what, probe, { timeout_ms = 60000, interval_ms = 200 } = {}) {
  const deadline = Date.now() + timeout_ms;
  let last_error = null;
  for (;;) {
    try {
      const value = await probe();
      if (value) return value;
    } catch (error) {
      last_error = error;
    }
    if (Date.now() > deadline) {
      throw new Error(
        `timed out after ${timeout_ms} ms waiting for ${what}` +
          (last_error ? ` (last error: ${last_error.message})` : ''),
      );
    }
    await new Promise((resolve) => setTimeout(resolve, interval_ms));
  }
}

// The `needlerl serve` arguments for a daemon on `port` with data in `data` (a token, when given,
// written to a file there).
function ServeArgs({ port, data, workers, token, extra_args }) {
  const args = [
    'serve',
    '--listen',
    `127.0.0.1:${port}`,
    '--data',
    data,
    '--web',
    kWeb,
    '--workers',
    String(workers),
    ...extra_args,
  ];
  if (token) {
    const token_file = path.join(data, 'token');
    fs.writeFileSync(token_file, `${token}\n`, { mode: 0o600 });
    args.push('--token-file', token_file);
  }
  return args;
}

// Starts `needlerl serve` on a free port with a fresh data dir; resolves once /healthz answers.
// With `token`, the daemon requires it as a bearer token on every /api request.
// `extra_args` are more `needlerl serve` flags.
export async function StartDaemon({ workers = 2, token = '', extra_args = [] } = {}) {
  if (process.env.NEEDLERL_URL)
    return {
      url: process.env.NEEDLERL_URL.replace(/\/$/, ''),
      Stop: async () => {},
    };
  const bin = process.env.NEEDLERL_BIN;
  assert.ok(bin && fs.existsSync(bin), `NEEDLERL_BIN must name the needlerl binary, got '${bin}'`);
  const data = fs.mkdtempSync(path.join(os.tmpdir(), 'needlerl-browser-data-'));
  const port = await FreePort();
  const url = `http://127.0.0.1:${port}`;
  const args = ServeArgs({ port, data, workers, token, extra_args });
  const env = { ...process.env };
  delete env.NEEDLERL_TOKEN;
  const child = spawn(bin, args, { stdio: ['ignore', 'pipe', 'pipe'], env });
  let output = '';
  child.stdout.on('data', (d) => (output += d));
  child.stderr.on('data', (d) => (output += d));
  let exited = null;
  child.on('exit', (code, signal) => (exited = { code, signal }));
  await WaitFor(
    'the daemon to answer /healthz',
    async () => {
      if (exited) throw new Error(`daemon exited early (${JSON.stringify(exited)}): ${output}`);
      const response = await fetch(`${url}/healthz`);
      return response.ok;
    },
    { timeout_ms: 30000, interval_ms: 100 },
  ).catch((error) => {
    child.kill('SIGKILL');
    throw new Error(`${error.message}\ndaemon output:\n${output}`);
  });
  return {
    url,
    pid: child.pid,
    data,
    Output: () => output,
    // SIGTERM by pid, then SIGKILL if it is still there after 15 s; removes the data dir.
    async Stop() {
      if (!exited) {
        const gone = new Promise((resolve) => child.once('exit', resolve));
        process.kill(child.pid, 'SIGTERM');
        const timer = setTimeout(() => !exited && process.kill(child.pid, 'SIGKILL'), 15000);
        await gone;
        clearTimeout(timer);
      }
      fs.rmSync(data, { recursive: true, force: true });
    },
  };
}

// Headless chromium with a fresh profile. Returns {page, errors, Shot, Close}: `errors` collects
// console errors, page errors and failed requests of the page's own origin.
// `args` are more chromium flags.
export async function OpenBrowser(base_url, { args = [] } = {}) {
  const { chromium } = await import(path.join(kWeb, 'node_modules/playwright-core/index.mjs'));
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), 'needlerl-chromium-'));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: kChromium,
    headless: true,
    viewport: { width: 1440, height: 900 },
    args: [
      '--headless',
      '--no-sandbox',
      '--disable-gpu',
      '--disable-quic',
      '--no-first-run',
      '--disable-background-networking',
      '--disable-component-update',
      '--disable-sync',
      '--enable-unsafe-swiftshader',
      ...args,
    ],
  });
  const page = context.pages()[0] || (await context.newPage());
  // Generous: the machine is shared, and a cold page load fetches three.js and uPlot.
  page.setDefaultTimeout(60000);
  page.setDefaultNavigationTimeout(120000);
  const errors = [];
  page.on('console', (message) => {
    if (message.type() === 'error') errors.push(`console: ${message.text()}`);
  });
  page.on('pageerror', (error) => errors.push(`page: ${error.message}`));
  page.on('response', (response) => {
    if (response.url().startsWith(base_url) && response.status() >= 500) {
      errors.push(`http ${response.status()}: ${response.url()}`);
    }
  });
  fs.mkdirSync(kArtifacts, { recursive: true });
  return {
    page,
    errors,
    async Shot(name) {
      const file = path.join(kArtifacts, `${name}.png`);
      await page.screenshot({ path: file, fullPage: true });
      return file;
    },
    async Close() {
      await context.close();
      fs.rmSync(profile, { recursive: true, force: true });
    },
  };
}

// The accessibility violations axe-core (web/'s lockfile) finds on the page as it is now, as
// readable lines ("color-contrast: .badge (3.4:1)"); none is the bar.
export async function AxeViolations(page) {
  if (!(await page.evaluate(() => Boolean(window.axe)))) {
    await page.addScriptTag({ path: path.join(kWeb, 'node_modules/axe-core/axe.min.js') });
  }
  const violations = await page.evaluate(async () => {
    const result = await window.axe.run(document, { resultTypes: ['violations'] });
    return result.violations.map(
      (v) =>
        `${v.id}: ${v.nodes.map((n) => `${n.target.join(' ')}${n.failureSummary ? ` (${n.failureSummary.split('\n').slice(1).join(' ').trim()})` : ''}`).join('; ')}`,
    );
  });
  return violations;
}

// JSON over the daemon's API, for setting up and checking what the page shows.
export function Api(base_url, token = '') {
  async function Call(method, route, body) {
    const headers = body === undefined ? {} : { 'Content-Type': 'application/json' };
    if (token) headers.Authorization = `Bearer ${token}`;
    const response = await fetch(`${base_url}/api/v1${route}`, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
    });
    const text = await response.text();
    return { status: response.status, body: text ? JSON.parse(text) : null };
  }
  return {
    Call,
    async Get(route) {
      const { status, body } = await Call('GET', route);
      assert.equal(status, 200, `GET ${route}: ${JSON.stringify(body)}`);
      return body;
    },
    async Post(route, spec) {
      const { status, body } = await Call('POST', route, spec);
      assert.equal(status, 201, `POST ${route}: ${JSON.stringify(body)}`);
      return body.job ?? body;
    },
  };
}

// Waits until job `id` is in a finished state; fails unless it succeeded.
export async function WaitSucceeded(api, id, timeout_ms) {
  const job = await WaitFor(
    `job ${id} to finish`,
    async () => {
      const j = await api.Get(`/jobs/${id}`);
      return ['succeeded', 'failed', 'cancelled'].includes(j.state) ? j : null;
    },
    { timeout_ms, interval_ms: 500 },
  );
  assert.equal(job.state, 'succeeded', `job ${id}: ${JSON.stringify(job.error ?? job)}`);
  return job;
}

// A file name for `text`: lower case, runs of other characters as one dash.
function Slug(text) {
  return text
    .toLowerCase()
    .replace(/[^a-z0-9]+/g, '-')
    .replace(/^-|-$/g, '')
    .slice(0, 80);
}

// Registers the hooks of one test file: before its tests, a daemon (StartDaemon's `options`; with
// `browser_args`, more chromium flags), an
// API client with the same token and a browser; after them, both stopped. Returns the session,
// whose fields are set once the before hook has run:
//   daemon, url, api, browser, page, Shot(name)
//   Test(name, fn, {allow})  a node:test test running `fn(t)`; it then fails if the page logged
//                            errors other than those matching the RegExp `allow`. On a failure it
//                            saves failed-<name>.png and reports the daemon's last output lines.
export function BrowserSession(options = {}) {
  const session = {
    daemon: null,
    url: '',
    api: null,
    browser: null,
    page: null,
    Shot: (name) => session.browser.Shot(name),
    // Fails unless axe-core finds no violation on the page (`what` names the page).
    async Accessible(what) {
      const violations = await AxeViolations(session.page);
      assert.deepEqual(violations, [], `axe-core on ${what}`);
    },
    Test(name, fn, { allow = null } = {}) {
      test(name, async (t) => {
        const errors = session.browser.errors;
        errors.length = 0;
        try {
          await fn(t);
          assert.deepEqual(
            errors.filter((e) => !(allow && allow.test(e))),
            [],
            'the page logged errors',
          );
        } catch (error) {
          const file = await session.Shot(`failed-${Slug(name)}`).catch(() => null);
          if (file) t.diagnostic(`screenshot of the failure: ${file}`);
          const output = session.daemon.Output ? session.daemon.Output() : '';
          const tail = output
            .split('\n')
            .filter((l) => l && !l.startsWith('ODE Message'))
            .slice(-20);
          for (const line of tail) t.diagnostic(`daemon: ${line}`);
          throw error;
        }
      });
    },
  };
  before(async () => {
    session.daemon = await StartDaemon(options);
    session.url = session.daemon.url;
    session.api = Api(session.url, options.token || '');
    session.browser = await OpenBrowser(session.url, {
      args: options.browser_args || [],
    });
    session.page = session.browser.page;
  });
  after(async () => {
    if (session.browser) await session.browser.Close();
    if (session.daemon) await session.daemon.Stop();
  });
  return session;
}
