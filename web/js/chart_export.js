// A chart as a figure file for a paper: SVG (vector: the plot's lines, bands, ticks and line
// names written from its data and scales, so it scales and edits cleanly) or PNG (that SVG drawn
// at kPngScale times its size, print resolution). Each is handed to the browser as a download,
// named for what it shows: "needlerl-<export_name>.svg", e.g. needlerl-study-7-eval-success-rate.
//
// The daemon's study report has its own plotter (server/study/svg_plot.h), on purpose: this one
// draws the chart as the user sees it (zoom, series shown or hidden, wall-time axis, line names
// placed as on the page) from the chart's state in the browser, which the daemon never has; the
// daemon's draws a report's fixed figures from stored results without a browser.

import { PlaceLabels } from './chart_labels.js';
import { FormatSeconds, FormatSteps, SaveBlob, Slug, TickLabels } from './util.js';

// PNG pixels per SVG unit (CSS pixel): 3× is ~290 dpi at the figure's on-screen size.
export const kPngScale = 3;

const kFont = 'system-ui, sans-serif';

function Escape(text) {
  return String(text).replace(
    /[&<>"]/g,
    (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' })[c],
  );
}

// About `count` round tick values between `min` and `max` (1, 2 or 5 times a power of ten apart).
export function NiceTicks(min, max, count = 6) {
  if (!Number.isFinite(min) || !Number.isFinite(max) || max <= min) return [];
  const raw = (max - min) / count;
  const power = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw);
  const ticks = [];
  for (let v = Math.ceil(min / step) * step; v <= max + 1e-9 * step; v += step)
    ticks.push(Number(v.toPrecision(12)));
  return ticks;
}

// The file name of `chart`'s figure: its export_name, else its title.
export function FigureName(chart, ext) {
  const slug = Slug(chart.options.export_name || chart.options.title || 'chart', 80);
  return `needlerl-${slug || 'chart'}.${ext}`;
}

// The figure's geometry: the plot area (CSS pixels) with margins, and value -> position maps.
function Frame(chart) {
  const u = chart.plot;
  const pad = { left: 64, right: 16, top: 28, bottom: 44 };
  const plot_w = u.bbox.width / (window.devicePixelRatio || 1);
  const plot_h = u.bbox.height / (window.devicePixelRatio || 1);
  return {
    u,
    pad,
    plot_w,
    plot_h,
    width: pad.left + plot_w + pad.right,
    height: pad.top + plot_h + pad.bottom,
    X: (v) => pad.left + u.valToPos(v, 'x'),
    Y: (v) => pad.top + u.valToPos(v, 'y'),
    wall: chart.Settings().x === 'wall',
  };
}

// Grid lines and ticks: x in steps or seconds; y as the chart's own axis reads them.
function Axes(f, out) {
  const { u, pad, plot_w, plot_h } = f;
  const y_axis = u.axes[1];
  const y_ticks = NiceTicks(u.scales.y.min, u.scales.y.max, 8);
  const y_text =
    typeof y_axis.values === 'function' ? y_axis.values(u, y_ticks, 1, 0, 0) : y_ticks.map(String);
  y_ticks.forEach((v, i) => {
    const y = f.Y(v);
    out.push(
      `<line x1="${pad.left}" x2="${pad.left + plot_w}" y1="${y}" y2="${y}" stroke="#eee"/>`,
      `<text x="${pad.left - 6}" y="${y + 4}" text-anchor="end">${Escape(y_text[i] ?? '')}</text>`,
    );
  });
  const x_ticks = NiceTicks(u.scales.x.min, u.scales.x.max, 6);
  const x_text = TickLabels(x_ticks, f.wall ? FormatSeconds : FormatSteps);
  x_ticks.forEach((v, i) => {
    const x = f.X(v);
    out.push(
      `<line x1="${x}" x2="${x}" y1="${pad.top}" y2="${pad.top + plot_h}" stroke="#eee"/>`,
      `<text x="${x}" y="${pad.top + plot_h + 16}" text-anchor="middle">${Escape(x_text[i])}</text>`,
    );
  });
  out.push(
    `<text x="${pad.left + plot_w / 2}" y="${f.height - 6}" text-anchor="middle">${f.wall ? 'training wall time' : 'environment steps'}</text>`,
  );
}

// Bands (the polygon over the upper edge and back along the lower one), then the lines.
function Curves(f, out) {
  const { u } = f;
  for (const band of u.bands || []) {
    const [hi, lo] = band.series;
    const pts = [];
    u.data[0].forEach(
      (x, i) => u.data[hi][i] !== null && pts.push(`${f.X(x)},${f.Y(u.data[hi][i])}`),
    );
    for (let i = u.data[0].length - 1; i >= 0; i--)
      if (u.data[lo][i] !== null) pts.push(`${f.X(u.data[0][i])},${f.Y(u.data[lo][i])}`);
    if (pts.length)
      out.push(
        `<polygon class="band" points="${pts.join(' ')}" fill="${band.fill}" stroke="none"/>`,
      );
  }
  u.series.forEach((s, k) => {
    if (k === 0 || !s.show || s.stroke === undefined) return;
    const stroke = typeof s.stroke === 'function' ? s.stroke(u, k) : s.stroke;
    if (!stroke || stroke === 'transparent') return;
    const pts = [];
    u.data[0].forEach(
      (x, i) =>
        u.data[k][i] !== null &&
        u.data[k][i] !== undefined &&
        pts.push(`${f.X(x).toFixed(1)},${f.Y(u.data[k][i]).toFixed(1)}`),
    );
    if (pts.length < 1) return;
    const dash = s.dash && s.dash.length ? ` stroke-dasharray="${s.dash.join(' ')}"` : '';
    out.push(
      `<path class="series" data-label="${Escape(s.label)}" d="M${pts.join('L')}" fill="none" stroke="${stroke}" stroke-width="${s.width || 1}"${dash}/>`,
    );
  });
}

// Line names at their ends, placed as the chart places them (the figure reads without colour).
function Names(chart, f, out) {
  const { u, pad, plot_w, plot_h } = f;
  const spots = [];
  for (const { index, colour, text } of chart.labelled || []) {
    const ys = u.data[index];
    let last = ys ? ys.length - 1 : -1;
    while (last >= 0 && (ys[last] === null || u.data[0][last] > u.scales.x.max)) last--;
    if (last < 0 || u.data[0][last] < u.scales.x.min) continue;
    spots.push({ text, colour, x: f.X(u.data[0][last]), y: f.Y(ys[last]) });
  }
  PlaceLabels(spots, pad.top, pad.top + plot_h, 14);
  for (const spot of spots) {
    const x = Math.min(pad.left + plot_w - 2, Math.max(pad.left + 60, spot.x - 8));
    out.push(
      `<text class="line-name" x="${x}" y="${spot.y}" text-anchor="end" font-weight="600" fill="${spot.colour}" stroke="#fff" stroke-width="3" paint-order="stroke">${Escape(spot.text)}</text>`,
    );
  }
}

// The SVG document of a LineChart's plot: its series with their colours and dashes, bands as
// filled polygons, axes with ticks in the chart's units, each labelled line's name at its end.
export function ChartSvg(chart) {
  const f = Frame(chart);
  const { pad, plot_w, plot_h, width, height } = f;
  const out = [
    `<svg xmlns="http://www.w3.org/2000/svg" width="${width}" height="${height}" viewBox="0 0 ${width} ${height}" font-family="${kFont}" font-size="11">`,
    `<rect width="100%" height="100%" fill="#fff"/>`,
    `<text x="${pad.left}" y="16" font-size="13" font-weight="600">${Escape(chart.options.title || '')}</text>`,
    `<rect class="plot" x="${pad.left}" y="${pad.top}" width="${plot_w}" height="${plot_h}" fill="none" stroke="#ccc"/>`,
  ];
  Axes(f, out);
  out.push(
    `<clipPath id="plot-area"><rect x="${pad.left}" y="${pad.top}" width="${plot_w}" height="${plot_h}"/></clipPath>`,
    '<g clip-path="url(#plot-area)">',
  );
  Curves(f, out);
  out.push('</g>');
  Names(chart, f, out);
  out.push('</svg>');
  return out.join('\n');
}

export function ExportSvg(chart) {
  SaveBlob(new Blob([ChartSvg(chart)], { type: 'image/svg+xml' }), FigureName(chart, 'svg'));
}

// The figure's SVG drawn at kPngScale times its size, on white, as a PNG file.
export async function ExportPng(chart) {
  const svg = ChartSvg(chart);
  const f = Frame(chart);
  const url = URL.createObjectURL(new Blob([svg], { type: 'image/svg+xml' }));
  try {
    const image = new Image();
    image.src = url;
    await image.decode();
    const canvas = document.createElement('canvas');
    canvas.width = Math.round(f.width * kPngScale);
    canvas.height = Math.round(f.height * kPngScale);
    const ctx = canvas.getContext('2d');
    ctx.fillStyle = '#fff';
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.drawImage(image, 0, 0, canvas.width, canvas.height);
    const blob = await new Promise((resolve) => canvas.toBlob(resolve, 'image/png'));
    SaveBlob(blob, FigureName(chart, 'png'));
  } finally {
    URL.revokeObjectURL(url);
  }
}
