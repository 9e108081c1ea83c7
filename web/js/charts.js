// Line charts on uPlot: steps (or training wall time) on x, one line per series, optional 95 %
// bands. Each line gets a colour from a colour-blind-safe palette and a dash pattern of its own,
// and with `end_labels` its name written at its last point shown, so the chart reads without
// colour too. A chart may belong to a ChartGroup (chart_group.js): the group's toolbar sets its
// smoothing, log y and x unit, and its cursor and x zoom are shared with the group's charts.
//
// The chart's figure carries data-series (line count), data-bands (band count),
// data-seed-lines, data-band-min/max (the band's extent), data-points (points drawn),
// data-end-labels (names written on the plot), data-end-labels-outside (those that would not fit
// inside the plot area: 0 unless the plot is tiny), data-end-labels-covering (those lying over a
// point of their own line), data-raw-lines (faint raw lines behind smoothed ones), data-x-unit
// (steps | wall), data-y-distr (1 linear, 3 log, 4 asinh), data-cursor-idx and data-zoomed,
// data-x-min/max, data-y-min (the range shown) for the browser test and for anyone inspecting
// the page; the figure's `chart` property is the LineChart.

import uPlot from 'uplot';

import { ExportPng, ExportSvg } from './chart_export.js';
import { DrawEndLabels } from './chart_labels.js';
import { AlignSeries, Ema, MeanBand } from './stats.js';
import { FormatSeconds, FormatSteps, FormatValue, h, TickLabels } from './util.js';

// Okabe–Ito colours and distinct dash patterns.
const kColours = [
  '#0072B2',
  '#D55E00',
  '#009E73',
  '#CC79A7',
  '#E69F00',
  '#56B4E9',
  '#000000',
  '#F0E442',
];
const kDashes = [[], [8, 4], [2, 3], [10, 3, 2, 3], [4, 4], [1, 6], [12, 6], [6, 2, 2, 2]];

export function StyleOf(index) {
  return { stroke: kColours[index % kColours.length], dash: kDashes[index % kDashes.length] };
}

// A band's fill (or a seed's thin line): the line's colour, translucent.
function BandFill(colour, alpha = 0.18) {
  const n = parseInt(colour.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, ${alpha})`;
}

const kDefaultSettings = { smooth: 0, log: false, x: 'steps' };

// A curve [steps, values] with its x in the chart's unit: steps as they are, or the training
// wall time at each step by `clock` (stats.js WallClock; no clock, no points).
function OnX(curve, x_unit, clock) {
  if (x_unit !== 'wall') return curve;
  if (!clock) return [[], []];
  return [curve[0].map(clock), curve[1]];
}

// What Render builds from the chart's input: uPlot's series and curves, and what it notes.
class Layout {
  constructor(x_unit, weight) {
    this.x_unit = x_unit;
    this.weight = weight;
    const FormatX = x_unit === 'wall' ? FormatSeconds : FormatSteps;
    this.series = [
      {
        label: x_unit === 'wall' ? 'wall time' : 'step',
        value: (u, v) => (v === null ? '–' : FormatX(v)),
      },
    ];
    this.curves = [];
    this.band_defs = [];
    this.labelled = []; // {index, colour, text}: series whose name is written at its end
    this.hidden_rows = []; // series left out of the legend (band edges, seeds, raw lines)
    this.style = 0;
    this.counts = { seed_lines: 0, raw_lines: 0, band_min: Infinity, band_max: -Infinity };
  }

  Smooth(values) {
    return Ema(values, this.weight);
  }

  Hidden(curve, options) {
    this.hidden_rows.push(this.series.length);
    this.curves.push(curve);
    this.series.push({ spanGaps: true, points: { show: false }, ...options });
  }

  AddRaw(label, curve, colour) {
    if (!(this.weight > 0)) return;
    this.Hidden(curve, {
      label: `${label} (raw)`,
      stroke: BandFill(colour, 0.3),
      width: 1,
      class: 'raw',
    });
    this.counts.raw_lines++;
  }

  AddLine(line, default_unit) {
    const curve = OnX(line.data, this.x_unit, line.clock);
    const style = StyleOf(this.style++);
    const unit = line.unit || default_unit;
    this.AddRaw(line.label, curve, style.stroke);
    this.curves.push([curve[0], this.Smooth(curve[1])]);
    this.labelled.push({ index: this.series.length, colour: style.stroke, text: line.label });
    this.series.push({
      label: line.label,
      ...style,
      width: 2,
      spanGaps: true,
      points: { show: true, size: 5 },
      value: (u, v) => FormatValue(unit, v),
    });
  }

  // A band: its mean as a line, the band behind, each seed thin. On wall time the band is formed
  // again over the seeds' wall times.
  AddBand(given, default_unit) {
    const s = StyleOf(this.style++);
    const unit = given.unit || default_unit;
    const seeds = (given.seeds || []).map((c, k) =>
      OnX(c, this.x_unit, given.clocks ? given.clocks[k] : null),
    );
    const band =
      this.x_unit === 'wall'
        ? {
            ...MeanBand(
              seeds.filter((c) => c[0].length),
              given.rate,
            ),
            label: given.label,
          }
        : given;
    this.AddRaw(band.label, [band.steps, band.mean], s.stroke);
    const base = this.series.length;
    this.curves.push(
      [band.steps, this.Smooth(band.mean)],
      [band.steps, this.Smooth(band.upper)],
      [band.steps, this.Smooth(band.lower)],
    );
    for (const v of [...band.lower, ...band.upper]) {
      this.counts.band_min = Math.min(this.counts.band_min, v);
      this.counts.band_max = Math.max(this.counts.band_max, v);
    }
    this.labelled.push({ index: base, colour: s.stroke, text: band.label });
    this.series.push(MeanSeries(band, s, base, unit));
    for (const edge of ['upper', 'lower']) {
      this.series.push({
        label: `${band.label} ${edge}`,
        stroke: 'transparent',
        class: 'band-edge',
        spanGaps: true,
        points: { show: false },
      });
    }
    this.hidden_rows.push(base + 1, base + 2);
    this.band_defs.push({ series: [base + 1, base + 2], fill: BandFill(s.stroke) });
    for (const [k, seed] of seeds.entries()) {
      this.Hidden(seed, {
        label: `${band.label} seed ${k + 1}`,
        stroke: BandFill(s.stroke, 0.55),
        width: 1,
      });
      this.counts.seed_lines++;
    }
  }
}

// A band's mean series: hovering reads "mean [lower, upper] · n = k".
function MeanSeries(band, style, base, unit) {
  const n_at = new Map(band.steps.map((step, i) => [step, band.n ? band.n[i] : null]));
  const F = (v) => FormatValue(unit, v);
  return {
    label: `${band.label} (mean)`,
    ...style,
    width: 2,
    spanGaps: true,
    points: { show: true, size: 5 },
    value: (u, v, si, idx) => {
      if (v === null || idx === null || idx === undefined) return '–';
      const n = n_at.get(u.data[0][idx]);
      return (
        `${F(v)} [${F(u.data[base + 2][idx])}, ${F(u.data[base + 1][idx])}]` +
        (n !== null && n !== undefined ? ` · n = ${n}` : '')
      );
    },
  };
}

// Tick labels of the y axis in `unit`; none for the axis's own numbers.
function YValues(unit, distr) {
  if (unit === 'percent' && distr)
    return (u, splits) => splits.map((v) => `${Number((100 * v).toPrecision(2))} %`);
  if (unit === 'percent') {
    return (u, splits) =>
      splits.map((v) => (v < -1e-9 || v > 1 + 1e-9 ? '' : `${Math.round(100 * v)} %`));
  }
  if (unit === 'seconds') return (u, splits) => TickLabels(splits, FormatSeconds);
  return null;
}

export class LineChart {
  // `options`: {title, y_label, y_range: [min, max] (optional), percent, unit, height,
  // end_labels, group, export, export_name}; end_labels true names every line at its end,
  // 'several' only when the chart has two lines or more; `unit` (model.js UnitOf; percent:
  // 'percent') is how the y axis and a line without a unit of its own read; `group` is a
  // ChartGroup; `export_name` names the exported files ("needlerl-<export_name>.svg").
  constructor(container, options = {}) {
    this.options = options;
    this.group = options.group || null;
    this.x_zoom = null; // without a group: this chart's own zoom
    this.full_x = null;
    this.applying = false;
    this.plot = null;
    this.shape = '';
    this.input = { lines: [], bands: [] };
    this.title = h('span', {}, options.title || '');
    this.frame = h(
      'figure',
      { class: 'chart' },
      h('figcaption', {}, this.title, options.export ? this.ExportButtons() : ''),
      (this.body = h('div', { class: 'chart-body' })),
      (this.empty = h('p', { class: 'muted chart-empty' }, 'no points yet')),
    );
    this.frame.chart = this;
    container.append(this.frame);
    if (this.group) this.group.Add(this);
    this.observer = new ResizeObserver(() => this.Resize());
    this.observer.observe(this.body);
  }

  // With `export`, the caption offers the figure as SVG and PNG files.
  ExportButtons() {
    const Button = (format, label, Export) =>
      h(
        'button',
        {
          type: 'button',
          class: 'small',
          dataset: { export: format },
          onclick: () => this.plot && Export(this),
        },
        label,
      );
    return h(
      'span',
      { class: 'chart-export' },
      'export ',
      Button('svg', 'SVG', ExportSvg),
      Button('png', 'PNG', ExportPng),
    );
  }

  // A new title (the compare view's metric changed).
  SetTitle(title, export_name) {
    this.options.title = title;
    if (export_name) this.options.export_name = export_name;
    this.title.textContent = title;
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
  // upper, n, seeds: [[steps, values]...], clocks: [clock per seed], rate}]. `clock` maps a step
  // to training wall time (stats.js WallClock), for x as wall time; `rate` cuts a band to [0, 1].
  // Data of an unchanged set of series is swapped in place, keeping a zoomed x range.
  Set(lines, bands = []) {
    this.input = { lines, bands };
    this.Render();
  }

  // Draws the last Set()'s data as the settings (the group's toolbar) say.
  Render() {
    const { lines, bands } = this.input;
    const settings = this.Settings();
    const layout = new Layout(settings.x, settings.smooth);
    for (const band of bands) layout.AddBand(band, this.Unit());
    for (const line of lines) layout.AddLine(line, this.Unit());
    this.labelled = layout.labelled;
    const data = AlignSeries(layout.curves);
    this.Note(layout, data, lines.length + bands.length, bands.length);
    const y_scale = this.YScale(data.slice(1));
    this.frame.dataset.yDistr = String(y_scale.distr || 1);
    const shape = JSON.stringify([
      layout.series.map((s) => s.label),
      settings.x,
      y_scale.distr || 1,
    ]);
    this.applying = true;
    try {
      if (this.plot && shape === this.shape) {
        this.plot.setData(data);
      } else {
        this.shape = shape;
        if (this.plot) this.plot.destroy();
        this.plot = new uPlot(this.PlotOptions(layout, y_scale), data, this.body);
      }
      const zoom = this.Zoomed();
      if (zoom) this.plot.setScale('x', zoom);
    } finally {
      this.applying = false;
    }
    this.NoteScale();
  }

  Note(layout, data, series, bands) {
    const points = layout.curves.reduce((n, c) => n + c[0].length, 0);
    const d = this.frame.dataset;
    Object.assign(d, {
      series: String(series),
      bands: String(bands),
      seedLines: String(layout.counts.seed_lines),
      rawLines: String(layout.counts.raw_lines),
      points: String(points),
      xUnit: layout.x_unit,
    });
    if (bands && Number.isFinite(layout.counts.band_min)) {
      d.bandMin = String(layout.counts.band_min);
      d.bandMax = String(layout.counts.band_max);
    }
    this.empty.hidden = points > 0;
    this.full_x = data[0].length ? [data[0][0], data[0][data[0].length - 1]] : null;
  }

  // The y scale: linear ([0, 1] charts reach a little past both ends, so that a line at 0 % or
  // 100 % is drawn clear of the axis and the frame); with log y, log10 when every value is
  // positive, else asinh (log-like away from 0, linear near it: losses cross 0).
  YScale(columns) {
    const y_range = this.options.y_range;
    if (this.Settings().log) {
      const values = columns.flat().filter((v) => v !== null && Number.isFinite(v));
      const positive = values.length && values.every((v) => v > 0);
      const smallest = Math.min(...values.map((v) => Math.abs(v)).filter((v) => v > 0));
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

  Hooks(layout) {
    const hooks = {
      setScale: [(u, key) => this.OnScale(u, key)],
      setCursor: [
        (u) =>
          (this.frame.dataset.cursorIdx =
            u.cursor.idx === null || u.cursor.idx === undefined ? '' : String(u.cursor.idx)),
      ],
      init: [
        (u) => {
          const rows = u.root.querySelectorAll('.u-legend .u-series');
          for (const i of layout.hidden_rows) if (rows[i]) rows[i].hidden = true;
        },
      ],
    };
    const end_labels = this.options.end_labels;
    if (end_labels === true || (end_labels === 'several' && layout.labelled.length >= 2)) {
      hooks.draw = [
        (u) => {
          const { count, outside, covering } = DrawEndLabels(
            u,
            layout.labelled,
            uPlot.pxRatio || 1,
          );
          Object.assign(this.frame.dataset, {
            endLabels: String(count),
            endLabelsOutside: String(outside),
            endLabelsCovering: String(covering),
          });
        },
      ];
    }
    return hooks;
  }

  PlotOptions(layout, y_scale) {
    const y_values = YValues(this.Unit(), y_scale.distr);
    const wall = this.Settings().x === 'wall';
    const cursor = { drag: { x: true, y: false } };
    if (this.group) cursor.sync = { key: this.group.sync_key, setSeries: false };
    return {
      width: this.Width(),
      height: this.options.height || 220,
      series: layout.series,
      bands: layout.band_defs,
      scales: { x: { time: false }, y: y_scale },
      axes: [
        {
          label: wall ? 'training wall time' : 'environment steps',
          values: (u, splits) => TickLabels(splits, wall ? FormatSeconds : FormatSteps),
        },
        { label: this.options.y_label || '', size: 56, ...(y_values ? { values: y_values } : {}) },
      ],
      legend: { live: true },
      cursor,
      hooks: this.Hooks(layout),
    };
  }

  Destroy() {
    this.observer.disconnect();
    if (this.group) this.group.Remove(this);
    if (this.plot) this.plot.destroy();
    this.plot = null;
  }
}
