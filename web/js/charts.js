// Line charts on uPlot: step on x, one line per series, optional 95 % bands. Each line gets a
// colour from a colour-blind-safe palette and a dash pattern and point shape of its own, so the
// chart reads without colour too.
//
// The chart's container carries data-series (line count), data-bands (band count) and
// data-points (points drawn) for the browser test and for anyone inspecting the page.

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

export class LineChart {
  // `options`: {title, y_label, y_range: [min, max] (optional), height}.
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
    let style = 0;
    for (const band of bands) {
      const s = StyleOf(style++);
      curves.push([band.steps, band.mean], [band.steps, band.upper], [band.steps, band.lower]);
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
      series.push({ label: line.label, ...StyleOf(style++), width: 2, spanGaps: true,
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
    }, data, this.body);
  }

  Destroy() {
    this.observer.disconnect();
    if (this.plot) this.plot.destroy();
    this.plot = null;
  }
}
