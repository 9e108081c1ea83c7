// Line charts on uPlot: step on x, one line per series, optional 95 % bands. Each line gets a
// colour from a colour-blind-safe palette and a dash pattern of its own, and with `end_labels`
// its name written at its last point, so the chart reads without colour too.
//
// The chart's container carries data-series (line count), data-bands (band count),
// data-seed-lines, data-band-min/max (the band's extent), data-points (points drawn),
// data-end-labels (names written on the plot) and data-zoomed, data-x-min/max, data-y-min (the
// range shown) for the browser test and for anyone inspecting the page.

import uPlot from 'uplot';

import { AlignSeries } from './stats.js';
import { FormatNumber, FormatPercent, FormatSteps, h } from './util.js';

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

// Writes each labelled line's name just above-left of its last point, in the line's colour on a
// pale backing; labels that would overlap are pushed apart vertically. Returns how many it wrote.
function DrawEndLabels(u, labelled) {
  const ctx = u.ctx;
  const ratio = uPlot.pxRatio || 1;
  const spots = [];
  for (const { index, colour, text } of labelled) {
    const series = u.series[index];
    const ys = u.data[index];
    if (!series.show || !ys) continue;
    let last = ys.length - 1;
    while (last >= 0 && (ys[last] === null || ys[last] === undefined)) last--;
    if (last < 0) continue;
    spots.push({ text, colour,
                 x: u.valToPos(u.data[0][last], 'x', true), y: u.valToPos(ys[last], 'y', true) });
  }
  const line_px = (kLabelFontPx + 4) * ratio;
  spots.sort((a, b) => a.y - b.y);
  for (let i = 1; i < spots.length; i++) spots[i].y = Math.max(spots[i].y, spots[i - 1].y + line_px);
  ctx.save();
  ctx.font = `600 ${kLabelFontPx * ratio}px system-ui, sans-serif`;
  ctx.textAlign = 'right';
  ctx.textBaseline = 'bottom';
  for (const spot of spots) {
    const width = ctx.measureText(spot.text).width;
    const x = Math.max(u.bbox.left + width, spot.x - 4 * ratio);
    const y = Math.max(u.bbox.top + line_px, spot.y - 3 * ratio);
    ctx.fillStyle = 'rgba(255, 255, 255, 0.8)';
    ctx.fillRect(x - width - 2 * ratio, y - line_px + 2 * ratio, width + 4 * ratio, line_px - 2 * ratio);
    ctx.fillStyle = spot.colour;
    ctx.fillText(spot.text, x, y);
  }
  ctx.restore();
  return spots.length;
}

export class LineChart {
  // `options`: {title, y_label, y_range: [min, max] (optional), percent, height, end_labels};
  // end_labels true names every line at its end, 'several' only when the chart has two lines or
  // more; percent reads values (axis and hover) as per cent.
  constructor(container, options = {}) {
    this.options = options;
    this.x_zoom = null;
    this.full_x = null;
    this.applying = false;
    this.container = container;
    this.plot = null;
    this.shape = '';
    this.frame = h('figure', { class: 'chart' },
                   h('figcaption', {}, options.title || ''),
                   this.body = h('div', { class: 'chart-body' }),
                   this.empty = h('p', { class: 'muted chart-empty' }, 'no points yet'));
    container.append(this.frame);
    this.observer = new ResizeObserver(() => this.Resize());
    this.observer.observe(this.body);
  }

  Width() {
    return Math.max(240, Math.floor(this.body.clientWidth || this.frame.clientWidth || 480));
  }

  Resize() {
    if (this.plot && Math.abs(this.plot.width - this.Width()) > 2) {
      this.plot.setSize({ width: this.Width(), height: this.options.height || 220 });
    }
  }

  // How a value of this chart reads: per cent on a [0, 1] chart, else a plain number.
  Format(v) {
    if (v === null || v === undefined || Number.isNaN(v)) return '–';
    return this.options.percent ? FormatPercent(v) : FormatNumber(v);
  }

  // `lines`: [{label, data: [steps, values]}]; `bands`: [{label, steps, mean, lower, upper, n,
  // seeds: [[steps, values]...]}]. A band draws its mean as a line (styled like a line of the
  // same index), the band behind, and each seed as a thin line of its colour; hovering the mean
  // reads "mean [lower, upper] · n = k". Data of an unchanged set of series is swapped in place,
  // keeping a zoomed x range.
  Set(lines, bands = []) {
    const curves = [];
    const series = [{ label: 'step', value: (u, v) => (v === null ? '–' : FormatSteps(v)) }];
    const band_defs = [];
    const labelled = [];  // {index, colour, text}: series whose name is written at its end
    const hidden_rows = [];  // series left out of the legend (band edges, seeds)
    let style = 0;
    let seed_lines = 0;
    let band_min = Infinity;
    let band_max = -Infinity;
    for (const band of bands) {
      const s = StyleOf(style++);
      const base = series.length;
      const n_at = new Map(band.steps.map((step, i) => [step, band.n ? band.n[i] : null]));
      curves.push([band.steps, band.mean], [band.steps, band.upper], [band.steps, band.lower]);
      for (const v of [...band.lower, ...band.upper]) {
        band_min = Math.min(band_min, v);
        band_max = Math.max(band_max, v);
      }
      labelled.push({ index: base, colour: s.stroke, text: band.label });
      series.push({ label: `${band.label} (mean)`, ...s, width: 2, spanGaps: true,
                    points: { show: true, size: 5 },
                    value: (u, v, si, idx) => {
                      if (v === null || idx === null || idx === undefined) return '–';
                      const n = n_at.get(u.data[0][idx]);
                      return `${this.Format(v)} [${this.Format(u.data[base + 2][idx])}, ${this.Format(u.data[base + 1][idx])}]` +
                             (n !== null && n !== undefined ? ` · n = ${n}` : '');
                    } });
      series.push({ label: `${band.label} upper`, stroke: 'transparent', class: 'band-edge',
                    spanGaps: true, points: { show: false } });
      series.push({ label: `${band.label} lower`, stroke: 'transparent', class: 'band-edge',
                    spanGaps: true, points: { show: false } });
      hidden_rows.push(base + 1, base + 2);
      band_defs.push({ series: [base + 1, base + 2], fill: BandFill(s.stroke) });
      for (const [k, seed] of (band.seeds || []).entries()) {
        hidden_rows.push(series.length);
        curves.push(seed);
        series.push({ label: `${band.label} seed ${k + 1}`, stroke: BandFill(s.stroke, 0.55), width: 1,
                      spanGaps: true, points: { show: false } });
        seed_lines++;
      }
    }
    for (const line of lines) {
      curves.push(line.data);
      const line_style = StyleOf(style++);
      labelled.push({ index: series.length, colour: line_style.stroke, text: line.label });
      series.push({ label: line.label, ...line_style, width: 2, spanGaps: true,
                    points: { show: true, size: 5 }, value: (u, v) => this.Format(v) });
    }
    const data = AlignSeries(curves);
    const points = curves.reduce((n, c) => n + c[0].length, 0);
    this.frame.dataset.series = String(lines.length + bands.length);
    this.frame.dataset.bands = String(bands.length);
    this.frame.dataset.seedLines = String(seed_lines);
    this.frame.dataset.points = String(points);
    if (bands.length && Number.isFinite(band_min)) {
      this.frame.dataset.bandMin = String(band_min);
      this.frame.dataset.bandMax = String(band_max);
    }
    this.empty.hidden = points > 0;
    this.full_x = data[0].length ? [data[0][0], data[0][data[0].length - 1]] : null;

    const shape = JSON.stringify(series.map((s) => s.label));
    this.applying = true;
    try {
      if (this.plot && shape === this.shape) {
        this.plot.setData(data);
      } else {
        this.shape = shape;
        if (this.plot) this.plot.destroy();
        this.plot = new uPlot(this.PlotOptions(series, band_defs, labelled, hidden_rows), data, this.body);
      }
      if (this.x_zoom) this.plot.setScale('x', this.x_zoom);
    } finally {
      this.applying = false;
    }
    this.NoteScale();
  }

  // The x range the user zoomed to (null when it shows everything), kept across new data.
  OnScale(u, key) {
    if (key !== 'x' || this.applying || !this.full_x) return;
    const { min, max } = u.scales.x;
    const span = Math.max(1, this.full_x[1] - this.full_x[0]);
    const zoomed = min > this.full_x[0] + 1e-6 * span || max < this.full_x[1] - 1e-6 * span;
    this.x_zoom = zoomed ? { min, max } : null;
    this.NoteScale();
  }

  NoteScale() {
    if (!this.plot) return;
    this.frame.dataset.zoomed = String(Boolean(this.x_zoom));
    this.frame.dataset.xMin = String(this.plot.scales.x.min);
    this.frame.dataset.xMax = String(this.plot.scales.x.max);
    this.frame.dataset.yMin = String(this.plot.scales.y.min);
  }

  PlotOptions(series, band_defs, labelled, hidden_rows) {
    const y_range = this.options.y_range;
    const hooks = {
      setScale: [(u, key) => this.OnScale(u, key)],
      init: [(u) => {
        const rows = u.root.querySelectorAll('.u-legend .u-series');
        for (const i of hidden_rows) if (rows[i]) rows[i].hidden = true;
      }],
    };
    const end_labels = this.options.end_labels;
    if (end_labels === true || (end_labels === 'several' && labelled.length >= 2)) {
      hooks.draw = [(u) => (this.frame.dataset.endLabels = String(DrawEndLabels(u, labelled)))];
    }
    // A [0, 1] chart reaches a little below 0 and above 1, so that a line at 0 % or 100 % is
    // drawn clear of the axis and the frame.
    const y_scale = y_range ? { range: [y_range[0] - 0.03 * (y_range[1] - y_range[0]),
                                        y_range[1] + 0.03 * (y_range[1] - y_range[0])] }
                            : { auto: true };
    const y_values = this.options.percent
                         ? (u, splits) => splits.map((v) => (v < -1e-9 || v > 1 + 1e-9 ? '' : `${Math.round(100 * v)} %`))
                         : undefined;
    return {
      width: this.Width(),
      height: this.options.height || 220,
      series,
      bands: band_defs,
      scales: { x: { time: false }, y: y_scale },
      axes: [
        { label: 'environment steps', values: (u, splits) => splits.map(FormatSteps) },
        { label: this.options.y_label || '', size: 56, ...(y_values ? { values: y_values } : {}) },
      ],
      legend: { live: true },
      cursor: { drag: { x: true, y: false } },
      hooks,
    };
  }

  Destroy() {
    this.observer.disconnect();
    if (this.plot) this.plot.destroy();
    this.plot = null;
  }
}
