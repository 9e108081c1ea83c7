// The charts of one page as a group under one toolbar: smoothing (an EMA, the raw line drawn
// faint behind), a log y axis, x as environment steps or training wall time, and one cursor and
// one x zoom for all of them (uPlot's cursor sync; a zoom in one chart is applied to the others).
// The settings are kept in localStorage, so every page opens as the user left the last one.
//
// The toolbar's controls: #chart-smooth (range 0..0.99), #chart-log (checkbox), #chart-x
// (select: steps | wall), #chart-reset (button); its element carries data-smooth, data-log,
// data-x for the browser test.

import { h } from './util.js';

const kSettingsKey = 'needlerl.charts';
let group_serial = 0;

function LoadSettings() {
  try {
    const saved = JSON.parse(localStorage.getItem(kSettingsKey) || '{}');
    return {
      smooth: Math.min(0.99, Math.max(0, Number(saved.smooth) || 0)),
      log: saved.log === true,
      x: saved.x === 'wall' ? 'wall' : 'steps',
    };
  } catch {
    return { smooth: 0, log: false, x: 'steps' };
  }
}

export class ChartGroup {
  constructor() {
    this.settings = LoadSettings();
    this.sync_key = `needlerl-charts-${++group_serial}`;
    this.charts = new Set();
    this.x_zoom = null; // {min, max} in the current x unit, or null for everything
    this.toolbar = this.BuildToolbar();
  }

  BuildToolbar() {
    const s = this.settings;
    const shown = h('output', { id: 'chart-smooth-value' }, s.smooth.toFixed(2));
    const smooth = h('input', {
      type: 'range',
      id: 'chart-smooth',
      min: '0',
      max: '0.99',
      step: '0.01',
      value: String(s.smooth),
      'aria-label': 'smoothing',
    });
    smooth.addEventListener('input', () => {
      shown.textContent = Number(smooth.value).toFixed(2);
      this.Change({ smooth: Number(smooth.value) });
    });
    const log = h('input', { type: 'checkbox', id: 'chart-log', checked: s.log });
    log.addEventListener('change', () => this.Change({ log: log.checked }));
    const x = h(
      'select',
      { id: 'chart-x', 'aria-label': 'x axis' },
      h('option', { value: 'steps' }, 'environment steps'),
      h('option', { value: 'wall' }, 'wall time'),
    );
    x.value = s.x;
    x.addEventListener('change', () => this.Change({ x: x.value }));
    const reset = h('button', { type: 'button', class: 'small', id: 'chart-reset' }, 'reset zoom');
    reset.addEventListener('click', () => this.Zoom(null, null));
    const bar = h(
      'div',
      { class: 'chart-toolbar', id: 'chart-toolbar', role: 'toolbar', 'aria-label': 'charts' },
      h(
        'label',
        { title: 'exponential moving average; the raw line stays faint behind' },
        'smoothing ',
        smooth,
        ' ',
        shown,
      ),
      h('label', {}, log, ' log y'),
      h('label', {}, 'x ', x),
      reset,
    );
    this.Note(bar);
    return bar;
  }

  Note(bar = this.toolbar) {
    bar.dataset.smooth = String(this.settings.smooth);
    bar.dataset.log = String(this.settings.log);
    bar.dataset.x = this.settings.x;
  }

  Change(changes) {
    // A zoom is a range of steps or of seconds: it means nothing in the other unit.
    if (changes.x && changes.x !== this.settings.x) this.x_zoom = null;
    Object.assign(this.settings, changes);
    try {
      localStorage.setItem(kSettingsKey, JSON.stringify(this.settings));
    } catch {
      // Private mode: the settings last as long as the page.
    }
    this.Note();
    for (const chart of this.charts) chart.Render();
  }

  Add(chart) {
    this.charts.add(chart);
  }

  Remove(chart) {
    this.charts.delete(chart);
  }

  // The x range one chart was zoomed to (null: everything), applied to every other chart.
  Zoom(range, from) {
    // A redraw reports the scale it set; only a change is passed on (and never an empty range).
    if (range && !(range.max > range.min)) return;
    const same = (a, b) => (!a && !b) || (a && b && a.min === b.min && a.max === b.max);
    if (same(range, this.x_zoom)) return;
    this.x_zoom = range;
    for (const chart of this.charts) if (chart !== from) chart.ApplyZoom();
  }
}
