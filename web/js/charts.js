// Line charts on uPlot: step on x, one line per series, optional 95 % bands. Each line gets a
// colour from a colour-blind-safe palette and a dash pattern of its own, and with `end_labels`
// its name written at its last point, so the chart reads without colour too.
//
// The chart's container carries data-series (line count), data-bands (band count),
// data-points (points drawn) and data-end-labels (names written on the plot) for the browser
// test and for anyone inspecting the page.

import uPlot from 'uplot';

import { AlignSeries } from './stats.js';
import { FormatNumber, FormatSteps, h } from './util.js';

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

// A band's fill: the line's colour, translucent.
function BandFill(colour) {
  const n = parseInt(colour.slice(1), 16);
  return `rgba(${(n >> 16) & 255}, ${(n >> 8) & 255}, ${n & 255}, 0.18)`;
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
  // `options`: {title, y_label, y_range: [min, max] (optional), height, end_labels}; end_labels
  // true names every line at its end, 'several' only when the chart has two lines or more.
  constructor(container, options = {}) {
    this.options = options;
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

  // `lines`: [{label, data: [steps, values]}]; `bands`: [{label, steps, mean, lower, upper}].
  // A band draws its mean as a line (styled like a line of the same index) and the band behind.
  Set(lines, bands = []) {
    const curves = [];
    const series = [{ label: 'step', value: (u, v) => (v === null ? '–' : FormatSteps(v)) }];
    const band_defs = [];
    const labelled = [];  // {index, colour, text}: series whose name is written at its end
    let style = 0;
    for (const band of bands) {
      const s = StyleOf(style++);
      curves.push([band.steps, band.mean], [band.steps, band.upper], [band.steps, band.lower]);
      labelled.push({ index: series.length, colour: s.stroke, text: band.label });
      series.push({ label: `${band.label} (mean)`, ...s, width: 2, spanGaps: true,
                    points: { show: true, size: 5 } });
      series.push({ label: `${band.label} upper`, stroke: 'transparent', class: 'band-edge',
                    spanGaps: true, points: { show: false } });
      series.push({ label: `${band.label} lower`, stroke: 'transparent', class: 'band-edge',
                    spanGaps: true, points: { show: false } });
      const base = series.length - 3;
      band_defs.push({ series: [base + 1, base + 2], fill: BandFill(s.stroke) });
    }
    for (const line of lines) {
      curves.push(line.data);
      const line_style = StyleOf(style++);
      labelled.push({ index: series.length, colour: line_style.stroke, text: line.label });
      series.push({ label: line.label, ...line_style, width: 2, spanGaps: true,
                    points: { show: true, size: 5 },
                    value: (u, v) => (v === null ? '–' : FormatNumber(v)) });
    }
    const data = AlignSeries(curves);
    const points = curves.reduce((n, c) => n + c[0].length, 0);
    this.frame.dataset.series = String(lines.length + bands.length);
    this.frame.dataset.bands = String(bands.length);
    this.frame.dataset.points = String(points);
    this.empty.hidden = points > 0;

    const shape = JSON.stringify(series.map((s) => s.label));
    if (this.plot && shape === this.shape) {
      this.plot.setData(data);
      return;
    }
    this.shape = shape;
    if (this.plot) this.plot.destroy();
    const y_range = this.options.y_range;
    const hooks = {};
    const end_labels = this.options.end_labels;
    if (end_labels === true || (end_labels === 'several' && labelled.length >= 2)) {
      hooks.draw = [(u) => (this.frame.dataset.endLabels = String(DrawEndLabels(u, labelled)))];
    }
    this.plot = new uPlot({
      width: this.Width(),
      height: this.options.height || 220,
      series,
      bands: band_defs,
      scales: { x: { time: false }, y: y_range ? { range: y_range } : { auto: true } },
      axes: [
        { label: 'environment steps', values: (u, splits) => splits.map(FormatSteps) },
        { label: this.options.y_label || '', size: 56 },
      ],
      legend: { live: true },
      cursor: { drag: { x: true, y: false } },
      hooks,
    }, data, this.body);
  }

  Destroy() {
    this.observer.disconnect();
    if (this.plot) this.plot.destroy();
    this.plot = null;
  }
}
