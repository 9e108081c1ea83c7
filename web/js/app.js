// The dashboard's shell: hash routing between the four views, the token field, the server's
// /info line (its kind table is what the views show each job by) and the error banner. Each view
// module exports Mount(container, route, context) and returns a function that stops its timers
// and streams when the view is left.

import { ApiError, Get, GetToken, OnReachable, SetToken } from './api.js';
import { UseKindTable } from './model.js';
import { Clear, ParseRoute } from './util.js';

// Views load on first use, so the jobs page does not wait for three.js.
const kViews = {
  jobs: () => import('./jobs.js'),
  job: () => import('./job.js'),
  compare: () => import('./compare.js'),
  replay: () => import('./replay.js'),
};

const view_el = document.getElementById('view');
const banner_el = document.getElementById('banner');
const token_form = document.getElementById('token-form');
const token_input = document.getElementById('token-input');
let unmount = null;
let info = null;

// Shows (or with an empty message hides) the page-wide banner; `network` marks a message about
// the daemon being out of reach, which goes as soon as it answers again.
function ShowBanner(message, network = false) {
  banner_el.textContent = message || '';
  banner_el.hidden = !message;
  banner_el.dataset.network = String(Boolean(message) && network);
}

OnReachable((ok) => {
  if (ok && banner_el.dataset.network === 'true') ShowBanner('');
});

// A failed request from any view: 401 asks for the token, others go to the banner.
function ReportError(error) {
  if (error instanceof ApiError && error.status === 401) {
    token_form.hidden = false;
    ShowBanner(`The daemon needs an API token: ${error.message}`);
    return;
  }
  if (error && error.name === 'AbortError') return;
  // fetch() rejects with a TypeError when no answer came ("Failed to fetch").
  const network = error instanceof TypeError;
  ShowBanner(
    error instanceof Error
      ? network
        ? `The daemon does not answer: ${error.message}`
        : error.message
      : String(error),
    network,
  );
}

async function LoadInfo() {
  try {
    info = await Get('/info');
    UseKindTable(info.kind_table);
    const version = info.version ? `needlerl ${info.version}` : 'needlerl';
    const count =
      typeof info.workers === 'object' && info.workers ? info.workers.count : info.workers;
    const workers = count !== undefined ? ` · ${count} worker${count === 1 ? '' : 's'}` : '';
    document.getElementById('server-info').textContent = `${version}${workers}`;
    ShowBanner('');
  } catch (error) {
    info = null;
    UseKindTable(null);
    ReportError(error);
  }
}

let route_serial = 0;

async function Route() {
  if (unmount) unmount();
  unmount = null;
  // A banner belongs to the view that raised it (a missing token is asked for again by the next).
  ShowBanner('');
  const serial = ++route_serial;
  const route = ParseRoute(location.hash);
  let view;
  try {
    view = await (kViews[route.name] || kViews.jobs)();
  } catch (error) {
    return ReportError(error);
  }
  if (serial !== route_serial) return;
  for (const link of document.querySelectorAll('[data-nav]')) {
    const active =
      link.dataset.nav === route.name || (route.name === 'job' && link.dataset.nav === 'jobs');
    link.classList.toggle('active', active);
    if (active) link.setAttribute('aria-current', 'page');
    else link.removeAttribute('aria-current');
  }
  Clear(view_el);
  view_el.dataset.view = route.name;
  const context = { info: () => info, report: ReportError, banner: ShowBanner };
  unmount = view.Mount(view_el, route, context) || null;
}

token_input.value = GetToken();
token_form.hidden = !GetToken();
token_form.addEventListener('submit', async (event) => {
  event.preventDefault();
  SetToken(token_input.value.trim());
  ShowBanner('');
  await LoadInfo();
  Route();
});

window.addEventListener('hashchange', Route);
window.addEventListener('unhandledrejection', (event) => {
  event.preventDefault();
  ReportError(event.reason);
});
if (!location.hash) history.replaceState(null, '', '#/jobs');
LoadInfo().then(Route);
