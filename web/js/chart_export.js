// A chart as a figure file: SVG (vector: the plot's lines, bands, ticks and line names written
// from its data and scales, so it scales and edits cleanly) or PNG (the drawn canvas, with the
// title, on white). Each is handed to the browser as a download.

import { PlaceLabels } from './charts.js';
import { FormatSeconds, FormatSteps } from './util.js';

const kFont = 'system-ui, sans-serif';

function Escape(text) {
  return String(text).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
}

// About `count` round tick values between `min` and `max` (1, 2 or 5 times a power of ten apart).
export function NiceTicks(min, max, count = 6) {
  if (!Number.isFinite(min) || !Number.isFinite(max) || max <= min) return [];
  const raw = (max - min) / count;
  const power = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw);
  const ticks = [];
  for (let v = Math.ceil(min / step) * step; v <= max + 1e-9 * step; v += step) ticks.push(Number(v.toPrecision(12)));
  return ticks;
}

function Save(blob, filename) {
  const url = URL.createObjectURL(blob);
  const link = document.createElement('a');
  link.href = url;
  link.download = filename;
  document.body.append(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10000);
}

function FileName(title, ext) {
  const slug = String(title || 'chart').toLowerCase().replace(/[^a-z0-9]+/g, '-').replace(/^-|-$/g, '').slice(0, 60);
  return `needlerl-${slug || 'chart'}.${ext}`;
}

// The SVG document of a LineChart's plot: its series with their colours and dashes, bands as
// filled polygons, axes with ticks in the chart's units, each labelled line's name at its end.
export function ChartSvg(chart) {
  const u = chart.plot;
  const title = chart.options.title || '';
  const pad = { left: 64, right: 16, top: 28, bottom: 44 };
  const plot_w = u.bbox.width / (window.devicePixelRatio || 1);
  const plot_h = u.bbox.height / (window.devicePixelRatio || 1);
  const width = pad.left + plot_w + pad.right;
  const height = pad.top + plot_h + pad.bottom;
  const { min: x0, max: x1 } = u.scales.x;
  const X = (v) => pad.left + u.valToPos(v, 'x');
  const Y = (v) => pad.top + u.valToPos(v, 'y');
  const wall = chart.Settings().x === 'wall';
  const out = [`<svg xmlns="http://www.w3.org/2000/svg" width="${width}" height="${height}" viewBox="0 0 ${width} ${height}" font-family="${kFont}" font-size="11">`,
               `<rect width="100%" height="100%" fill="#fff"/>`,
               `<text x="${pad.left}" y="16" font-size="13" font-weight="600">${Escape(title)}</text>`,
               `<rect class="plot" x="${pad.left}" y="${pad.top}" width="${plot_w}" height="${plot_h}" fill="none" stroke="#ccc"/>`];
  // Ticks: x in steps or seconds; y as the chart's own axis reads them.
  const y_axis = u.axes[1];
  const y_ticks = NiceTicks(u.scales.y.min, u.scales.y.max, 8);
  const y_text = typeof y_axis.values === 'function' ? y_axis.values(u, y_ticks, 1, 0, 0) : y_ticks.map(String);
  y_ticks.forEach((v, i) => {
    const y = Y(v);
    out.push(`<line x1="${pad.left}" x2="${pad.left + plot_w}" y1="${y}" y2="${y}" stroke="#eee"/>`,
             `<text x="${pad.left - 6}" y="${y + 4}" text-anchor="end">${Escape(y_text[i] ?? '')}</text>`);
  });
  for (const v of NiceTicks(x0, x1, 6)) {
    const x = X(v);
    out.push(`<line x1="${x}" x2="${x}" y1="${pad.top}" y2="${pad.top + plot_h}" stroke="#eee"/>`,
             `<text x="${x}" y="${pad.top + plot_h + 16}" text-anchor="middle">${Escape(wall ? FormatSeconds(v) : FormatSteps(v))}</text>`);
  }
  out.push(`<text x="${pad.left + plot_w / 2}" y="${height - 6}" text-anchor="middle">${wall ? 'training wall time' : 'environment steps'}</text>`);
  out.push(`<clipPath id="plot-area"><rect x="${pad.left}" y="${pad.top}" width="${plot_w}" height="${plot_h}"/></clipPath>`, '<g clip-path="url(#plot-area)">');
  // Bands: the polygon over the upper edge and back along the lower one.
  for (const band of u.bands || []) {
    const [hi, lo] = band.series;
    const pts = [];
    u.data[0].forEach((x, i) => u.data[hi][i] !== null && pts.push(`${X(x)},${Y(u.data[hi][i])}`));
    for (let i = u.data[0].length - 1; i >= 0; i--) if (u.data[lo][i] !== null) pts.push(`${X(u.data[0][i])},${Y(u.data[lo][i])}`);
    if (pts.length) out.push(`<polygon class="band" points="${pts.join(' ')}" fill="${band.fill}" stroke="none"/>`);
  }
  u.series.forEach((s, k) => {
    if (k === 0 || !s.show || s.stroke === undefined) return;
    const stroke = typeof s.stroke === 'function' ? s.stroke(u, k) : s.stroke;
    if (!stroke || stroke === 'transparent') return;
    const pts = [];
    u.data[0].forEach((x, i) => u.data[k][i] !== null && u.data[k][i] !== undefined && pts.push(`${X(x).toFixed(1)},${Y(u.data[k][i]).toFixed(1)}`));
    if (pts.length < 1) return;
    const dash = s.dash && s.dash.length ? ` stroke-dasharray="${s.dash.join(' ')}"` : '';
    const width_px = s.width || 1;
    out.push(`<path class="series" data-label="${Escape(s.label)}" d="M${pts.join('L')}" fill="none" stroke="${stroke}" stroke-width="${width_px}"${dash}/>`);
  });
  out.push('</g>');
  // Line names at their ends, placed as the chart places them (the figure reads without colour).
  const spots = [];
  for (const { index, colour, text } of chart.labelled || []) {
    const ys = u.data[index];
    let last = ys ? ys.length - 1 : -1;
    while (last >= 0 && (ys[last] === null || u.data[0][last] > x1)) last--;
    if (last < 0 || u.data[0][last] < x0) continue;
    spots.push({ text, colour, x: X(u.data[0][last]), y: Y(ys[last]) });
  }
  PlaceLabels(spots, pad.top, pad.top + plot_h, 14);
  for (const spot of spots) {
    const x = Math.min(pad.left + plot_w - 2, Math.max(pad.left + 60, spot.x - 4));
    out.push(`<text class="line-name" x="${x}" y="${spot.y}" text-anchor="end" font-weight="600" fill="${spot.colour}" ` +
             `stroke="#fff" stroke-width="3" paint-order="stroke">${Escape(spot.text)}</text>`);
  }
  out.push('</svg>');
  return out.join('\n');
}

export function ExportSvg(chart) {
  Save(new Blob([ChartSvg(chart)], { type: 'image/svg+xml' }), FileName(chart.options.title, 'svg'));
}

// The drawn canvas (axes, lines, bands and line names are all on it) under the title, on white.
export function ExportPng(chart) {
  const source = chart.plot.ctx.canvas;
  const ratio = window.devicePixelRatio || 1;
  const title_px = Math.round(24 * ratio);
  const canvas = document.createElement('canvas');
  canvas.width = source.width;
  canvas.height = source.height + title_px;
  const ctx = canvas.getContext('2d');
  ctx.fillStyle = '#fff';
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  ctx.fillStyle = '#111';
  ctx.font = `600 ${13 * ratio}px ${kFont}`;
  ctx.fillText(chart.options.title || '', 8 * ratio, 17 * ratio);
  ctx.drawImage(source, 0, title_px);
  canvas.toBlob((blob) => Save(blob, FileName(chart.options.title, 'png')), 'image/png');
}
