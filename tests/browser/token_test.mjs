// A daemon started with a token: the page asks for it, keeps it in localStorage, and then
// lists jobs; a wrong token is refused with the server's message; cancel and retry from the
// table work with it.

import assert from 'node:assert/strict';

import { Api, BrowserSession } from './harness.mjs';

const kToken = 'browser-test-token-3f9c';
const session = BrowserSession({ token: kToken });

session.Test(
  'the page asks for the token, stores it and then lists jobs',
  async () => {
    const { page, api, url } = session;
    const job = await api.Post('/jobs', {
      kind: 'prior',
      preset: 'fast',
      seed: 4,
      name: 'token-check',
    });
    assert.equal((await Api(url).Call('GET', '/jobs')).status, 401);

    await page.goto(`${url}/#/jobs`);
    await page.locator('#token-form').waitFor();
    // The form and the banner's message come from the same refusal but may paint apart.
    await page.locator('#banner:has-text("token")').waitFor();
    assert.match(await page.locator('#banner').textContent(), /token/i);

    await page.fill('#token-input', 'wrong');
    await page.click('#token-form button');
    await page.locator('#banner:has-text("token")').waitFor();
    assert.equal(await page.locator(`#jobs-table tr[data-job-id="${job.id}"]`).count(), 0);

    await page.fill('#token-input', kToken);
    await page.click('#token-form button');
    await page.locator(`#jobs-table tr[data-job-id="${job.id}"]`).waitFor();
    assert.equal(await page.locator('#banner').isHidden(), true);
    assert.equal(await page.evaluate(() => localStorage.getItem('needlerl.token')), kToken);

    // The stored token is used after a reload.
    await page.reload();
    await page.locator(`#jobs-table tr[data-job-id="${job.id}"]`).waitFor();
    await session.Shot('jobs-token');
  },
  { allow: /status of 401/ },
);

session.Test('cancel and retry from the table carry the token', async () => {
  const { page, api, url } = session;
  const id = (await api.Get('/jobs?kind=prior&limit=1')).jobs[0].id;
  const row = (state) => page.locator(`#jobs-table tr[data-job-id="${id}"][data-state=${state}]`);
  await page.goto(`${url}/#/jobs`);
  await page.locator(`#jobs-table tr[data-job-id="${id}"] button[data-action=cancel]`).click();
  await row('cancelled').waitFor();
  await page.locator(`#jobs-table tr[data-job-id="${id}"] button[data-action=retry]`).click();
  await page
    .locator(`#jobs-table tr[data-job-id="${id}"]:is([data-state=queued], [data-state=running])`)
    .waitFor();
  assert.equal((await api.Get(`/jobs/${id}`)).attempts >= 1, true);
  await api.Call('POST', `/jobs/${id}/cancel`);
});
