// Line charts on uPlot: steps (or training wall time) on x, one line per series, optional 95 %
// bands. Each line gets a colour from a colour-blind-safe palette and a dash pattern of its own,
// and with `end_labels` its name written at its last point shown, so the chart reads without
// colour too. A chart may belong to a ChartGroup (chart_group.js): the group's toolbar sets its
// smoothing, log y and x unit, and its cursor and x zoom are shared with the group's charts.
//
// The chart's figure carries data-series (line count), data-bands (band count),
// data-seed-lines, data-band-min/max (the band's extent), data-points (points drawn),
// data-end-labels (names written on the plot), data-end-labels-outside (those that would not fit
// inside the plot area: 0 unless the plot is tiny), data-raw-lines (faint raw lines behind
// smoothed ones), data-x-unit (steps | wall), data-y-distr (1 linear, 3 log, 4 asinh),
// data-cursor-idx and data-zoomed, data-x-min/max, data-y-min (the range shown) for the browser
// test and for anyone inspecting the page; the figure's `chart` property is the LineChart.

import uPlot from 'uplot';

import { ExportPng, ExportSvg } from './chart_export.js';
import { AlignSeries, Ema, MeanBand } from './stats.js';
import { FormatSeconds, FormatSteps, FormatValue, h } from './util.js';

// Okabe–Ito colours and distinct dash patterns.
const kColours = ['#0072B2', '#D55E00', '#009E73', '#CC79A7', '#E69F00', '#56B4E9', '#000000',
                  '#F0E442'];
const kDashes = [[], [8, 4], [2, 3], [10, 3, 2, 3], [4, 4], [1, 6], [12, 6], [6, 2, 2, 2]];

export function StyleOf(index) {
  return {
    stroke: kColours[index % kColours.length],
    dash: kDashes[index % kDashes.length],
  };
}

// A band's fill (or a seed's thin line): the line's colour, translucent.
function BandFill(colour, alpha = 0.18) {
  const n = parseInt(colour.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

const kLabelFontPx = 12;
const kDefaultSettings = { smooth: 0, log: false, x: 'steps' };

// Sets each spot's `y` to its label's baseline: just above its point, never above the plot's
// `top` nor below its `bottom`, labels `line_px` apart at least (sorted by y; a stack pushed below
// the plot, as by lines that end together near 0, is moved back up). Shared with the SVG export.
export function PlaceLabels(spots, top, bottom, line_px, ratio = 1) {
  for (const spot of spots) spot.y = Math.min(bottom - 2 * ratio, Math.max(top + line_px, spot.y - 3 * ratio));
  spots.sort((a, b) => a.y - b.y);
  for (let i = 1; i < spots.length; i++) spots[i].y = Math.max(spots[i].y, spots[i - 1].y + line_px);
  for (let i = spots.length - 1; i >= 0; i--) {
    const limit = bottom - 2 * ratio - (spots.length - 1 - i) * line_px;
    if (spots[i].y > limit) spots[i].y = limit;
  }
  return spots;
}

// Writes each labelled line's name just above-left of its last point inside the x range shown,
// in the line's colour on a pale backing. Labels that would overlap are pushed apart vertically,
// and the set is kept inside the plot area: clear of the axes' numbers and of a zoomed-out edge.
// Returns {count, outside}: labels written, and how many could still not fit inside.
function DrawEndLabels(u, labelled) {
  const ctx = u.ctx;
  const ratio = uPlot.pxRatio || 1;
  const { left, top, width: plot_w, height: plot_h } = u.bbox;
  const bottom = top + plot_h;
  const right = left + plot_w;
  const x_min = u.scales.x.min;
  const x_max = u.scales.x.max;
  const spots = [];
  for (const { index, colour, text } of labelled) {
    const series = u.series[index];
    const ys = u.data[index];
    if (!series.show || !ys) continue;
    let last = ys.length - 1;
    while (last >= 0 && (ys[last] === null || ys[last] === undefined || u.data[0][last] > x_max)) last--;
    if (last < 0 || u.data[0][last] < x_min) continue;
    spots.push({ text, colour,
                 x: u.valToPos(u.data[0][last], 'x', true), y: u.valToPos(ys[last], 'y', true) });
  }
  const line_px = (kLabelFontPx + 4) * ratio;
  ctx.save();
  ctx.font = `600 ${kLabelFontPx * ratio}px system-ui, sans-serif`;
  PlaceLabels(spots, top, bottom, line_px, ratio);
  ctx.textAlign = 'right';
  ctx.textBaseline = 'bottom';
  let outside = 0;
  for (const spot of spots) {
    const width = ctx.measureText(spot.text).width;
    const x = Math.min(right - 2 * ratio, Math.max(left + width + 2 * ratio, spot.x - 4 * ratio));
    const y = spot.y;
    const box = [x - width - 2 * ratio, y - line_px + 2 * ratio, width + 4 * ratio, line_px - 2 * ratio];
    if (box[0] < left - 0.5 || box[1] < top - 0.5 || box[0] + box[2] > right + 0.5 || box[1] + box[3] > bottom + 0.5) outside++;
    ctx.fillStyle = 'rgba(255, 255, 255, 0.8)';
    ctx.fillRect(...box);
    ctx.fillStyle = spot.colour;
    ctx.fillText(spot.text, x, y);
  }
  ctx.restore();
  return { count: spots.length, outside };
}

// A curve [steps, values] with its x in the chart's unit: steps as they are, or the training
// wall time at each step by `clock` (stats.js WallClock; no clock, no points).
function OnX(curve, x_unit, clock) {
  if (x_unit !== 'wall') return curve;
  if (!clock) return [[], []];
  return [curve[0].map(clock), curve[1]];
}

export class LineChart {
  // `options`: {title, y_label, y_range: [min, max] (optional), percent, unit, height,
  // end_labels, group, export}; end_labels true names every line at its end, 'several' only when the
  // chart has two lines or more; `unit` (model.js UnitOf; percent: 'percent') is how the y axis
  // and a line without a unit of its own read; `group` is a ChartGroup.
  constructor(container, options = {}) {
    this.options = options;
    this.group = options.group || null;
    this.x_zoom = null;  // without a group: this chart's own zoom
    this.full_x = null;
    this.applying = false;
    this.container = container;
    this.plot = null;
    this.shape = '';
    this.input = { lines: [], bands: [] };
    // With `export`, the caption offers the figure as SVG and PNG files.
    const exports = options.export
        ? h('span', { class: 'chart-export' }, 'export ',
            h('button', { type: 'button', class: 'small', dataset: { export: 'svg' }, onclick: () => this.plot && ExportSvg(this) }, 'SVG'),
            h('button', { type: 'button', class: 'small', dataset: { export: 'png' }, onclick: () => this.plot && ExportPng(this) }, 'PNG'))
        : '';
    this.frame = h('figure', { class: 'chart' },
                   h('figcaption', {}, h('span', {}, options.title || ''), exports),
                   this.body = h('div', { class: 'chart-body' }),
                   this.empty = h('p', { class: 'muted chart-empty' }, 'no points yet'));
    this.frame.chart = this;
    container.append(this.frame);
    if (this.group) this.group.Add(this);
    this.observer = new ResizeObserver(() => this.Resize());
    this.observer.observe(this.body);
  }

  Settings() {
    return this.group ? this.group.settings : kDefaultSettings;
  }

  Zoomed() {
    return this.group ? this.group.x_zoom : this.x_zoom;
  }

  Width() {
    return Math.max(240, Math.floor(this.body.clientWidth || this.frame.clientWidth || 480));
  }

  Resize() {
    if (this.plot && Math.abs(this.plot.width - this.Width()) > 2) {
      this.plot.setSize({ width: this.Width(), height: this.options.height || 220 });
    }
  }

  // The unit of the chart's y axis.
  Unit() {
    return this.options.unit || (this.options.percent ? 'percent' : 'number');
  }

  // `lines`: [{label, data: [steps, values], unit, clock}]; `bands`: [{label, steps, mean, lower,
  // upper, n, seeds: [[steps, values]...], clocks: [clock per seed], clamp: [lo, hi]}]. `clock`
  // maps a step to training wall time (stats.js WallClock), for x as wall time; a band is then
  // formed again over its seeds' wall times. A band draws its mean as a line (styled like a line
  // of the same index), the band behind, and each seed as a thin line of its colour; hovering the
  // mean reads "mean [lower, upper] · n = k". Data of an unchanged set of series is swapped in
  // place, keeping a zoomed x range.
  Set(lines, bands = []) {
    this.input = { lines, bands };
    this.Render();
  }

  // Draws the last Set()'s data as the settings (the group's toolbar) say.
  Render() {
    const { lines, bands } = this.input;
    const settings = this.Settings();
    const x_unit = settings.x;
    const weight = settings.smooth;
    const Smooth = (values) => Ema(values, weight);
    const curves = [];
    const FormatX = x_unit === 'wall' ? FormatSeconds : FormatSteps;
    const series = [{ label: x_unit === 'wall' ? 'wall time' : 'step', value: (u, v) => (v === null ? '–' : FormatX(v)) }];
    const band_defs = [];
    const labelled = [];  // {index, colour, text}: series whose name is written at its end
    const hidden_rows = [];  // series left out of the legend (band edges, seeds, raw lines)
    let style = 0;
    let seed_lines = 0;
    let raw_lines = 0;
    let band_min = Infinity;
    let band_max = -Infinity;
    const AddRaw = (label, curve, colour) => {
      hidden_rows.push(series.length);
      curves.push(curve);
      series.push({ label: `${label} (raw)`, stroke: BandFill(colour, 0.3), width: 1, spanGaps: true,
                    points: { show: false }, class: 'raw' });
      raw_lines++;
    };
    for (const given of bands) {
      const s = StyleOf(style++);
      const unit = given.unit || this.Unit();
      const seeds = (given.seeds || []).map((c, k) => OnX(c, x_unit, given.clocks ? given.clocks[k] : null));
      const band = x_unit === 'wall' ? { ...MeanBand(seeds.filter((c) => c[0].length), 1, given.clamp || null), label: given.label }
                                     : given;
      if (weight > 0) AddRaw(band.label, [band.steps, band.mean], s.stroke);
      const base = series.length;
      const n_at = new Map(band.steps.map((step, i) => [step, band.n ? band.n[i] : null]));
      curves.push([band.steps, Smooth(band.mean)], [band.steps, Smooth(band.upper)], [band.steps, Smooth(band.lower)]);
      for (const v of [...band.lower, ...band.upper]) {
        band_min = Math.min(band_min, v);
        band_max = Math.max(band_max, v);
      }
      labelled.push({ index: base, colour: s.stroke, text: band.label });
      const F = (v) => FormatValue(unit, v);
      series.push({ label: `${band.label} (mean)`, ...s, width: 2, spanGaps: true,
                    points: { show: true, size: 5 },
                    value: (u, v, si, idx) => {
                      if (v === null || idx === null || idx === undefined) return '–';
                      const n = n_at.get(u.data[0][idx]);
                      return `${F(v)} [${F(u.data[base + 2][idx])}, ${F(u.data[base + 1][idx])}]` +
                             (n !== null && n !== undefined ? ` · n = ${n}` : '');
                    } });
      series.push({ label: `${band.label} upper`, stroke: 'transparent', class: 'band-edge',
                    spanGaps: true, points: { show: false } });
      series.push({ label: `${band.label} lower`, stroke: 'transparent', class: 'band-edge',
                    spanGaps: true, points: { show: false } });
      hidden_rows.push(base + 1, base + 2);
      band_defs.push({ series: [base + 1, base + 2], fill: BandFill(s.stroke) });
      for (const [k, seed] of seeds.entries()) {
        hidden_rows.push(series.length);
        curves.push(seed);
        series.push({ label: `${band.label} seed ${k + 1}`, stroke: BandFill(s.stroke, 0.55), width: 1,
                      spanGaps: true, points: { show: false } });
        seed_lines++;
      }
    }
    for (const line of lines) {
      const curve = OnX(line.data, x_unit, line.clock);
      const line_style = StyleOf(style++);
      const unit = line.unit || this.Unit();
      if (weight > 0) AddRaw(line.label, curve, line_style.stroke);
      curves.push([curve[0], Smooth(curve[1])]);
      labelled.push({ index: series.length, colour: line_style.stroke, text: line.label });
      series.push({ label: line.label, ...line_style, width: 2, spanGaps: true,
                    points: { show: true, size: 5 }, value: (u, v) => FormatValue(unit, v) });
    }
    this.labelled = labelled;
    const data = AlignSeries(curves);
    const points = curves.reduce((n, c) => n + c[0].length, 0);
    const d = this.frame.dataset;
    d.series = String(lines.length + bands.length);
    d.bands = String(bands.length);
    d.seedLines = String(seed_lines);
    d.rawLines = String(raw_lines);
    d.points = String(points);
    d.xUnit = x_unit;
    if (bands.length && Number.isFinite(band_min)) {
      d.bandMin = String(band_min);
      d.bandMax = String(band_max);
    }
    this.empty.hidden = points > 0;
    this.full_x = data[0].length ? [data[0][0], data[0][data[0].length - 1]] : null;

    const y_scale = this.YScale(data.slice(1));
    d.yDistr = String(y_scale.distr || 1);
    const shape = JSON.stringify([series.map((s) => s.label), x_unit, y_scale.distr || 1]);
    this.applying = true;
    try {
      if (this.plot && shape === this.shape) {
        this.plot.setData(data);
      } else {
        this.shape = shape;
        if (this.plot) this.plot.destroy();
        this.plot = new uPlot(this.PlotOptions(series, band_defs, labelled, hidden_rows, y_scale), data, this.body);
      }
      const zoom = this.Zoomed();
      if (zoom) this.plot.setScale('x', zoom);
    } finally {
      this.applying = false;
    }
    this.NoteScale();
  }

  // The y scale: linear ([0, 1] charts reach a little past both ends, so that a line at 0 % or
  // 100 % is drawn clear of the axis and the frame); with log y, log10 when every value is
  // positive, else asinh (log-like away from 0, linear near it: losses cross 0).
  YScale(columns) {
    const y_range = this.options.y_range;
    if (this.Settings().log) {
      let positive = true;
      let smallest = Infinity;
      for (const column of columns) {
        for (const v of column) {
          if (v === null || !Number.isFinite(v)) continue;
          if (v <= 0) positive = false;
          if (v !== 0) smallest = Math.min(smallest, Math.abs(v));
        }
      }
      if (positive) return { distr: 3, log: 10, auto: true };
      const linthresh = Number.isFinite(smallest) ? 10 ** Math.floor(Math.log10(smallest)) : 1e-3;
      return { distr: 4, asinh: linthresh, log: 10, auto: true };
    }
    if (!y_range) return { auto: true };
    const pad = 0.03 * (y_range[1] - y_range[0]);
    return { range: [y_range[0] - pad, y_range[1] + pad] };
  }

  // A change of the x range by the user (drag, double click): shared with the group.
  OnScale(u, key) {
    if (key !== 'x' || this.applying || !this.full_x) return;
    const { min, max } = u.scales.x;
    const span = Math.max(1, this.full_x[1] - this.full_x[0]);
    const zoomed = min > this.full_x[0] + 1e-6 * span || max < this.full_x[1] - 1e-6 * span;
    const range = zoomed ? { min, max } : null;
    if (this.group) this.group.Zoom(range, this);
    else this.x_zoom = range;
    this.NoteScale();
  }

  // Shows the group's x zoom (or everything), as another chart of the group set it.
  ApplyZoom() {
    if (!this.plot || !this.full_x) return;
    const zoom = this.Zoomed();
    this.applying = true;
    try {
      // Zoomed out: the data again with its scales reset to their automatic ranges (a chart with
      // one point has no range of its own to set).
      if (zoom) this.plot.setScale('x', zoom);
      else this.plot.setData(this.plot.data, true);
    } finally {
      this.applying = false;
    }
    this.NoteScale();
  }

  NoteScale() {
    if (!this.plot) return;
    this.frame.dataset.zoomed = String(Boolean(this.Zoomed()));
    this.frame.dataset.xMin = String(this.plot.scales.x.min);
    this.frame.dataset.xMax = String(this.plot.scales.x.max);
    this.frame.dataset.yMin = String(this.plot.scales.y.min);
  }

  PlotOptions(series, band_defs, labelled, hidden_rows, y_scale) {
    const hooks = {
      setScale: [(u, key) => this.OnScale(u, key)],
      setCursor: [(u) => (this.frame.dataset.cursorIdx = u.cursor.idx === null || u.cursor.idx === undefined ? '' : String(u.cursor.idx))],
      init: [(u) => {
        const rows = u.root.querySelectorAll('.u-legend .u-series');
        for (const i of hidden_rows) if (rows[i]) rows[i].hidden = true;
      }],
    };
    const end_labels = this.options.end_labels;
    if (end_labels === true || (end_labels === 'several' && labelled.length >= 2)) {
      hooks.draw = [(u) => {
        const { count, outside } = DrawEndLabels(u, labelled);
        this.frame.dataset.endLabels = String(count);
        this.frame.dataset.endLabelsOutside = String(outside);
      }];
    }
    const unit = this.Unit();
    let y_values;
    if (unit === 'percent' && y_scale.distr) {
      y_values = (u, splits) => splits.map((v) => `${Number((100 * v).toPrecision(2))} %`);
    } else if (unit === 'percent') {
      y_values = (u, splits) => splits.map((v) => (v < -1e-9 || v > 1 + 1e-9 ? '' : `${Math.round(100 * v)} %`));
    } else if (unit === 'seconds') {
      y_values = (u, splits) => splits.map(FormatSeconds);
    }
    const wall = this.Settings().x === 'wall';
    const cursor = { drag: { x: true, y: false } };
    if (this.group) cursor.sync = { key: this.group.sync_key, setSeries: false };
    return {
      width: this.Width(),
      height: this.options.height || 220,
      series,
      bands: band_defs,
      scales: { x: { time: false }, y: y_scale },
      axes: [
        { label: wall ? 'training wall time' : 'environment steps',
          values: (u, splits) => splits.map(wall ? FormatSeconds : FormatSteps) },
        { label: this.options.y_label || '', size: 56, ...(y_values ? { values: y_values } : {}) },
      ],
      legend: { live: true },
      cursor,
      hooks,
    };
  }

  Destroy() {
    this.observer.disconnect();
    if (this.group) this.group.Remove(this);
    if (this.plot) this.plot.destroy();
    this.plot = null;
  }
}
