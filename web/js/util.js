// Small DOM and formatting helpers shared by the views.

import { TimeSeconds } from './model.js';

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
      Object.assign(el.dataset, value);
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

export function FormatSteps(n) {
  if (n === null || n === undefined) return '–';
  if (n >= 1e6) return `${(n / 1e6).toFixed(n % 1e6 ? 2 : 0)}M`;
  if (n >= 1e3) return `${(n / 1e3).toFixed(n % 1e3 ? 1 : 0)}k`;
  return String(n);
}

// An API time (model.js TimeSeconds) as a Date, or null.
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
  return today ? date.toLocaleTimeString([], { hour: '2-digit', minute: '2-digit', second: '2-digit' })
               : date.toLocaleString([], { month: 'short', day: 'numeric', hour: '2-digit', minute: '2-digit' });
}

export function FormatNumber(value, digits = 3) {
  if (typeof value !== 'number' || !Number.isFinite(value)) return value ?? '–';
  if (Number.isInteger(value)) return String(value);
  return Math.abs(value) >= 1000 || Math.abs(value) < 0.001 ? value.toExponential(2)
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
    case 'percent': return FormatPercent(v);
    case 'seconds': return FormatSeconds(v);
    case 'microseconds': return `${FormatNumber(v, 1)} µs`;
    case 'per_second': return `${FormatSteps(Math.round(v))} /s`;
    case 'steps': return `${FormatSteps(Math.round(v * 10) / 10)} steps`;
    default: return String(FormatNumber(v));
  }
}

// Seconds short enough for an axis tick: "45 s", "2.5 min", "1.2 h".
export function FormatSeconds(s) {
  if (s === null || s === undefined || !Number.isFinite(s)) return '–';
  if (Math.abs(s) < 120) return `${Number(s.toFixed(s < 10 ? 1 : 0))} s`;
  if (Math.abs(s) < 7200) return `${Number((s / 60).toFixed(1))} min`;
  return `${Number((s / 3600).toFixed(1))} h`;
}
