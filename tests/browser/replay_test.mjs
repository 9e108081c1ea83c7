// The replay view plays a recorded episode: a smoke prior is trained, its final checkpoint is
// evaluated with recorded episodes, and the 3D view steps through one of them when played.

import assert from 'node:assert/strict';

import { BrowserSession, WaitFor, WaitSucceeded } from './harness.mjs';

const kJobTimeoutMs = 300000;
const session = BrowserSession();

// A job with recorded episodes: the prior itself when it records any, else an eval of its
// final checkpoint.
async function JobWithEpisodes(api) {
  const prior = await api.Post('/jobs', {
    kind: 'prior',
    preset: 'smoke',
    seed: 0,
  });
  await WaitSucceeded(api, prior.id, kJobTimeoutMs);
  const own = await api.Get(`/jobs/${prior.id}/episodes`);
  if ((own.episodes ?? own).length) return prior.id;
  const checkpoints = await api.Get(`/jobs/${prior.id}/checkpoints`);
  const list = checkpoints.checkpoints ?? checkpoints;
  const final = list.find((c) => c.kind === 'final') ?? list[list.length - 1];
  assert.ok(final, `prior ${prior.id} has no checkpoint`);
  const evaluation = await api.Post('/jobs', {
    kind: 'eval',
    checkpoint: final.id,
    episodes: 3,
    record_episodes: 2,
  });
  await WaitSucceeded(api, evaluation.id, kJobTimeoutMs);
  return evaluation.id;
}

session.Test('the replay view plays a recorded episode', async () => {
  const { page, api, url } = session;
  const id = await JobWithEpisodes(api);
  await page.goto(`${url}/#/replay/${id}`);
  const stage = page.locator('#replay-stage');
  await page.locator('#replay-stage[data-ready=true] canvas').waitFor();
  assert.equal(await stage.getAttribute('data-step'), '0');
  const last = Number(await page.locator('#replay-slider').getAttribute('max'));
  assert.ok(last > 0, `the episode has ${last + 1} steps`);
  await session.Shot('replay-start');

  await page.click('#replay-play');
  await WaitFor(
    'playback to pass step 0',
    async () => Number(await stage.getAttribute('data-step')) > 0,
    { timeout_ms: 20000 },
  );
  await WaitFor(
    'playback to reach the last step and stop',
    async () => (await stage.getAttribute('data-playing')) === 'false',
    { timeout_ms: 120000 },
  );
  assert.equal(Number(await stage.getAttribute('data-step')), last);
  assert.equal(await page.locator('#replay-slider').inputValue(), String(last));
  assert.match(
    await page.locator('#replay-readout').textContent(),
    new RegExp(`step ${last} / ${last}`),
  );

  // The slider seeks.
  await page.locator('#replay-slider').fill('1');
  assert.equal(await stage.getAttribute('data-step'), '1');
  await session.Shot('replay');

  // Episode seeds are 64-bit: the picker shows each as the server wrote it, digit for digit
  // (read as doubles, seeds that differ in the last digits come out the same).
  const raw = await (await fetch(`${url}/api/v1/jobs/${id}/episodes`)).text();
  const seeds = [...raw.matchAll(/"seed":\s*(\d+)/g)].map((m) => m[1]);
  assert.ok(seeds.length >= 2, `recorded seeds: ${seeds}`);
  const labels = await page.locator('#replay-episode option').allTextContents();
  for (const seed of seeds) {
    assert.ok(
      labels.some((l) => l.includes(`seed ${seed} `)),
      `seed ${seed} in ${labels.join(' | ')}`,
    );
  }
  assert.equal(new Set(seeds).size, seeds.length, `the recorded seeds differ: ${seeds}`);
  assert.ok(
    seeds.some((s) => !Number.isSafeInteger(Number(s))),
    `a seed beyond 2^53 among ${seeds}`,
  );
});
