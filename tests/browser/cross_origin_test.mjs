// Hostile web pages against a daemon in its default configuration (no token), from a real
// browser (issue 16): a page on another origin cannot submit or cancel jobs (text/plain needs no
// preflight, so the daemon itself must refuse), cannot read the API, and a DNS name rebound to
// the daemon's address is answered 421; an origin named by --allow-origin can submit.
// Chromium resolves every *.test name to 127.0.0.1 (--host-resolver-rules); the pages of
// evil.test and friend.test come from a small server of this test.

import assert from 'node:assert/strict';
import http from 'node:http';
import { before, after } from 'node:test';

import { BrowserSession, WaitFor } from './harness.mjs';

let pages = null;
let pages_port = 0;
const options = {
  extra_args: [],
  browser_args: ['--host-resolver-rules=MAP *.test 127.0.0.1'],
};

// Before the session's own hook (registration order): the page server, whose port the daemon's
// --allow-origin names.
before(async () => {
  pages = http.createServer((req, res) => {
    res.writeHead(200, { 'Content-Type': 'text/html' });
    res.end('<!doctype html><title>elsewhere</title><p>a page on another origin</p>');
  });
  await new Promise((resolve) => pages.listen(0, '127.0.0.1', resolve));
  pages_port = pages.address().port;
  options.extra_args.push('--allow-origin', `http://friend.test:${pages_port}`);
});
after(() => pages && pages.close());

const session = BrowserSession(options);
const kSpec = {
  kind: 'prior',
  preset: 'smoke',
  config: { total_steps: 400000 },
};
// The console reports the blocked requests; those are what the test expects.
const kBlocked = /CORS|Failed to load|net::ERR|status of 4\d\d/;

async function JobCount() {
  return (await session.api.Get('/jobs')).jobs.length;
}

session.Test(
  'a page on another origin can neither submit, cancel nor read',
  async () => {
    const { page, api, url } = session;
    const victim = await api.Post('/jobs', kSpec);
    await WaitFor(
      'the victim job to run',
      async () => (await api.Get(`/jobs/${victim.id}`)).state === 'running',
    );
    const before_count = await JobCount();

    await page.goto(`http://evil.test:${pages_port}/`);
    const args = { daemon: url, spec: kSpec, id: victim.id };
    const attempts = await TrySimpleRequests(page, args);
    await PostTextPlainForm(page, url);
    Object.assign(attempts, await TryPreflightedRequests(page, args));

    assert.match(attempts.submit_json, /^blocked/, JSON.stringify(attempts));
    assert.match(attempts.read, /^blocked/, JSON.stringify(attempts));
    assert.equal(
      await JobCount(),
      before_count,
      `a job was submitted: ${JSON.stringify(attempts)}`,
    );
    const victim_now = await api.Get(`/jobs/${victim.id}`);
    assert.equal(victim_now.cancel_requested, false, 'the page cancelled a job');
    assert.equal(victim_now.state, 'running');
    await api.Call('POST', `/jobs/${victim.id}/cancel`);
  },
  { allow: kBlocked },
);

// From the page: the simple requests, sent without a preflight, whose answer the page cannot read
// (a text/plain submit of `spec`, a cancel and a delete of job `id`). Returns per attempt the
// response's type, or "blocked: ERROR" when fetch threw.
function TrySimpleRequests(page, args) {
  return page.evaluate(async ({ daemon, spec, id }) => {
    const out = {};
    const Try = async (name, fn) => {
      try {
        out[name] = await fn();
      } catch (error) {
        out[name] = `blocked: ${error.name}`;
      }
    };
    await Try(
      'submit_text_plain',
      async () =>
        (
          await fetch(`${daemon}/api/v1/jobs`, {
            method: 'POST',
            mode: 'no-cors',
            headers: { 'Content-Type': 'text/plain' },
            body: JSON.stringify(spec),
          })
        ).type,
    );
    await Try(
      'cancel_no_body',
      async () =>
        (
          await fetch(`${daemon}/api/v1/jobs/${id}/cancel`, {
            method: 'POST',
            mode: 'no-cors',
          })
        ).type,
    );
    await Try(
      'delete',
      async () =>
        (
          await fetch(`${daemon}/api/v1/jobs/${id}`, {
            method: 'DELETE',
            mode: 'no-cors',
          })
        ).type,
    );
    return out;
  }, args);
}

// From the page: a form posting text/plain to the daemon's jobs, into a hidden frame; resolves when
// the frame has loaded the answer.
function PostTextPlainForm(page, daemon) {
  return page.evaluate(
    (daemon) =>
      new Promise((resolve) => {
        const frame = document.createElement('iframe');
        frame.name = 'sink';
        frame.onload = resolve;
        document.body.append(frame);
        const form = document.createElement('form');
        form.method = 'POST';
        form.action = `${daemon}/api/v1/jobs`;
        form.enctype = 'text/plain';
        form.target = 'sink';
        const field = document.createElement('input');
        field.name = '{"kind":"prior","x":"';
        field.value = '"}';
        form.append(field);
        document.body.append(form);
        form.submit();
      }),
    daemon,
  );
}

// From the page: a JSON submit of `spec`, which needs a preflight the daemon does not grant this
// origin, and a read of the jobs. Returns per attempt the status, or "blocked: ERROR".
function TryPreflightedRequests(page, args) {
  return page.evaluate(async ({ daemon, spec }) => {
    const out = {};
    const Try = async (name, fn) => {
      try {
        out[name] = await fn();
      } catch (error) {
        out[name] = `blocked: ${error.name}`;
      }
    };
    await Try(
      'submit_json',
      async () =>
        (
          await fetch(`${daemon}/api/v1/jobs`, {
            method: 'POST',
            headers: { 'Content-Type': 'application/json' },
            body: JSON.stringify(spec),
          })
        ).status,
    );
    await Try('read', async () => (await fetch(`${daemon}/api/v1/jobs`)).status);
    return out;
  }, args);
}

session.Test(
  'a DNS name rebound to the daemon is refused with 421',
  async () => {
    const { page, url } = session;
    const port = new URL(url).port;
    const landing = await page.goto(`http://attacker.test:${port}/`);
    assert.equal(landing.status(), 421);
    // Same origin now, as far as the browser knows: the page tries to read and to submit.
    const seen = await page.evaluate(async (spec) => {
      const list = await fetch('/api/v1/jobs');
      const submit = await fetch('/api/v1/jobs', {
        method: 'POST',
        headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify(spec),
      });
      return {
        list: list.status,
        list_body: await list.json(),
        submit: submit.status,
      };
    }, kSpec);
    assert.equal(seen.list, 421);
    assert.equal(seen.list_body.error.code, 'misdirected_request');
    assert.equal(seen.list_body.jobs, undefined);
    assert.equal(seen.submit, 421);
  },
  { allow: kBlocked },
);

session.Test(
  'an --allow-origin page can submit and read the answer',
  async () => {
    const { page, url, api } = session;
    const before_count = await JobCount();
    await page.goto(`http://friend.test:${pages_port}/`);
    const answer = await page.evaluate(
      async ({ daemon }) => {
        const response = await fetch(`${daemon}/api/v1/jobs`, {
          method: 'POST',
          headers: { 'Content-Type': 'application/json' },
          body: JSON.stringify({
            kind: 'prior',
            preset: 'smoke',
            name: 'from a friend',
          }),
        });
        return { status: response.status, job: await response.json() };
      },
      { daemon: url },
    );
    assert.equal(answer.status, 201, JSON.stringify(answer));
    assert.equal(answer.job.name, 'from a friend');
    assert.equal(await JobCount(), before_count + 1);
    await api.Call('POST', `/jobs/${answer.job.id}/cancel`);
  },
  { allow: kBlocked },
);
