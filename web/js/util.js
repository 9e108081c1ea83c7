// Small DOM and formatting helpers shared by the views.

// Creates an element: h('a', {href: '#', class: 'x', onclick: fn}, 'text', child...).
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith('on') && typeof value === 'function') {
      el.addEventListener(key.slice(2), value);
    } else if (key === 'class') {
      el.className = value;
    } else if (key === 'dataset') {
      for (const [name, data] of Object.entries(value)) {
        if (data !== undefined && data !== null) el.dataset[name] = data;
      }
    } else if (key in el && typeof value !== 'string') {
      el[key] = value;
    } else {
      el.setAttribute(key, value === true ? '' : String(value));
    }
  }
  for (const child of children.flat(Infinity)) {
    if (child === undefined || child === null || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return el;
}

export function Clear(el) {
  while (el.firstChild) el.firstChild.remove();
  return el;
}

// A share in [0, 1] in per cent: "91.1 %" ('–' when there is none).
export function FormatPercent(fraction, digits = 1) {
  return fraction === null || fraction === undefined || Number.isNaN(fraction)
    ? '–'
    : `${(100 * fraction).toFixed(digits)} %`;
}

export function FormatDuration(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return '–';
  const s = Math.max(0, Math.round(seconds));
  if (s < 60) return `${s} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min ${s % 60} s`;
  return `${Math.floor(s / 3600)} h ${Math.floor((s % 3600) / 60)} min`;
}

// Steps as "950", "29.4k", "1.25M"; with `digits`, that many decimals after the k or M.
export function FormatSteps(n, digits = null) {
  if (n === null || n === undefined) return '–';
  const abs = Math.abs(n);
  if (abs >= 1e6) return `${(n / 1e6).toFixed(digits ?? (n % 1e6 ? 2 : 0))}M`;
  if (abs >= 1e3) return `${(n / 1e3).toFixed(digits ?? (n % 1e3 ? 1 : 0))}k`;
  return digits === null ? String(n) : String(Number(n.toFixed(Math.min(digits, 2))));
}

// Gives `parent` the children `fresh` (elements), keeping in place each one whose HTML is what
// the last call built there: a redraw (a job's header on every state event) then leaves focus, a
// text selection and a hover in its unchanged parts alone.
export function PatchChildren(parent, fresh) {
  fresh.forEach((node, i) => {
    const old = parent.children[i];
    const html = node.outerHTML;
    if (old && old.built === html) return;
    node.built = html;
    if (old) parent.replaceChild(node, old);
    else parent.append(node);
  });
  while (parent.children.length > fresh.length) parent.lastElementChild.remove();
}

// Axis tick labels of `values` by `Format(value, digits)`, with the fewest digits (0 to 4) that
// keep neighbouring ticks apart: a zoomed-in axis reads "29.41k 29.42k", not "29.4k 29.4k".
export function TickLabels(values, Format) {
  for (let digits = 0; digits <= 4; digits++) {
    const labels = values.map((v) => (v === null || v === undefined ? '' : Format(v, digits)));
    if (labels.every((l, i) => i === 0 || l !== labels[i - 1])) return labels;
  }
  return values.map((v) => (v === null || v === undefined ? '' : Format(v, 4)));
}

// Every time the API sends, as Unix seconds (or null): RFC 3339 strings
// ("2026-12-23T17:43:44.5Z"), and numbers of seconds as an older daemon sends them; both read
// here, so that no view parses a time itself.
export function TimeSeconds(value) {
  if (typeof value === 'number') return Number.isFinite(value) ? value : null;
  if (typeof value !== 'string' || value.trim() === '') return null;
  if (/^-?\d+(\.\d+)?$/.test(value.trim())) return Number(value);
  const ms = Date.parse(value);
  return Number.isNaN(ms) ? null : ms / 1000;
}

// An API time (TimeSeconds) as a Date, or null.
function ToDate(value) {
  const seconds = TimeSeconds(value);
  return seconds === null ? null : new Date(seconds * 1000);
}

// An API time as local date and time.
export function FormatTime(value) {
  const date = ToDate(value);
  return date ? date.toLocaleString() : value ? String(value) : '–';
}

// The same, short: the time of day for today, else the date and minutes.
export function FormatShortTime(value) {
  const date = ToDate(value);
  if (!date) return '–';
  const today = date.toDateString() === new Date().toDateString();
  return today
    ? date.toLocaleTimeString([], { hour: '2-digit', minute: '2-digit', second: '2-digit' })
    : date.toLocaleString([], {
        month: 'short',
        day: 'numeric',
        hour: '2-digit',
        minute: '2-digit',
      });
}

export function FormatNumber(value, digits = 3) {
  if (typeof value !== 'number' || !Number.isFinite(value)) return value ?? '–';
  if (Number.isInteger(value)) return String(value);
  return Math.abs(value) >= 1000 || Math.abs(value) < 0.001
    ? value.toExponential(2)
    : value.toFixed(digits);
}

// A hash route "#/job/12?tab=x" as {name: 'job', args: ['12'], query: URLSearchParams}.
export function ParseRoute(hash) {
  const text = (hash || '').replace(/^#\/?/, '');
  const [path, query = ''] = text.split('?');
  const [name = 'jobs', ...args] = path.split('/').filter(Boolean);
  return { name, args, query: new URLSearchParams(query) };
}

// A value in `unit` (model.js UnitOf): "91.1 %", "12.3 s", "35 µs", "1.2k /s", "12.5 steps".
export function FormatValue(unit, v) {
  if (v === null || v === undefined || !Number.isFinite(v)) return '–';
  switch (unit) {
    case 'percent':
      return FormatPercent(v);
    case 'seconds':
      return FormatSeconds(v);
    case 'microseconds':
      return `${FormatNumber(v, 1)} µs`;
    case 'per_second':
      return `${FormatSteps(Math.round(v))} /s`;
    case 'steps':
      return `${FormatSteps(Math.round(v * 10) / 10)} steps`;
    default:
      return String(FormatNumber(v));
  }
}

// Seconds short enough for an axis tick: "45 s", "2.5 min", "1.2 h" (`digits` decimals).
export function FormatSeconds(s, digits = null) {
  if (s === null || s === undefined || !Number.isFinite(s)) return '–';
  const Fixed = (v, d) => Number(v.toFixed(digits ?? d));
  if (Math.abs(s) < 120) return `${Fixed(s, s < 10 ? 1 : 0)} s`;
  if (Math.abs(s) < 7200) return `${Fixed(s / 60, 1)} min`;
  return `${Fixed(s / 3600, 1)} h`;
}

// A file name's part for `text`: lower case, runs of other characters as one dash.
export function Slug(text, max = 60) {
  return String(text || '')
    .toLowerCase()
    .replace(/[^a-z0-9]+/g, '-')
    .replace(/^-|-$/g, '')
    .slice(0, max);
}

// Hands `blob` to the browser as a download named `filename`.
export function SaveBlob(blob, filename) {
  const url = URL.createObjectURL(blob);
  const link = document.createElement('a');
  link.href = url;
  link.download = filename;
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}
