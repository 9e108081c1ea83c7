// Line names written at the end of their lines, shared by the drawn chart (charts.js) and its
// SVG export (chart_export.js), so that a figure reads without colour.

const kLabelFontPx = 12;

// Sets each spot's `y` to its label's baseline: just above its point, never above the plot's
// `top` nor below its `bottom`, labels `line_px` apart at least (sorted by y; a stack pushed below
// the plot, as by lines that end together near 0, is moved back up).
export function PlaceLabels(spots, top, bottom, line_px, ratio = 1) {
  for (const spot of spots) {
    spot.y = Math.min(bottom - 2 * ratio, Math.max(top + line_px, spot.y - 6 * ratio));
  }
  spots.sort((a, b) => a.y - b.y);
  for (let i = 1; i < spots.length; i++)
    spots[i].y = Math.max(spots[i].y, spots[i - 1].y + line_px);
  for (let i = spots.length - 1; i >= 0; i--) {
    const limit = bottom - 2 * ratio - (spots.length - 1 - i) * line_px;
    if (spots[i].y > limit) spots[i].y = limit;
  }
  return spots;
}

// The index of the last point of `ys` inside [x_min, x_max] of `xs`, or -1.
function LastShown(xs, ys, x_min, x_max) {
  let last = ys.length - 1;
  while (last >= 0 && (ys[last] === null || ys[last] === undefined || xs[last] > x_max)) last--;
  return last >= 0 && xs[last] >= x_min ? last : -1;
}

// The drawn points of series `index` (canvas pixels) among its newest `count`.
function NewestPoints(u, index, last, count = 40) {
  const points = [];
  for (let i = Math.max(0, last - count); i <= last; i++) {
    const y = u.data[index][i];
    if (y === null || y === undefined) continue;
    points.push([u.valToPos(u.data[0][i], 'x', true), u.valToPos(y, 'y', true)]);
  }
  return points;
}

// Whether any point of `points` lies inside `box` ([x, y, w, h]) or within `pad` of it.
function Covers(box, points, pad) {
  return points.some(
    ([x, y]) =>
      x >= box[0] - pad &&
      x <= box[0] + box[2] + pad &&
      y >= box[1] - pad &&
      y <= box[1] + box[3] + pad,
  );
}

// The label's box for a baseline at `y` ending at `x` (right-aligned).
function LabelBox(x, y, width, line_px, ratio) {
  return [x - width, y - line_px + 3 * ratio, width, line_px - 3 * ratio];
}

// Writes each labelled line's name left of its last point inside the x range shown, in the
// line's colour with a thin white outline and no backing, so it hides no point; a label that
// would sit on the line's newest points moves below them. Labels are kept apart and inside the
// plot area. Returns {count, outside, covering}: labels written, those that could not fit inside,
// and those still lying over a point of their own line.
export function DrawEndLabels(u, labelled, ratio) {
  const ctx = u.ctx;
  const { left, top, width: plot_w, height: plot_h } = u.bbox;
  const bottom = top + plot_h;
  const right = left + plot_w;
  const spots = [];
  for (const { index, colour, text } of labelled) {
    if (!u.series[index].show || !u.data[index]) continue;
    const last = LastShown(u.data[0], u.data[index], u.scales.x.min, u.scales.x.max);
    if (last < 0) continue;
    spots.push({
      text,
      colour,
      x: u.valToPos(u.data[0][last], 'x', true),
      y: u.valToPos(u.data[index][last], 'y', true),
      points: NewestPoints(u, index, last),
    });
  }
  const line_px = (kLabelFontPx + 4) * ratio;
  ctx.save();
  ctx.font = `600 ${kLabelFontPx * ratio}px system-ui, sans-serif`;
  PlaceLabels(spots, top, bottom, line_px, ratio);
  const counts = { count: spots.length, outside: 0, covering: 0 };
  for (const spot of spots)
    DrawLabel(ctx, spot, { left, right, top, bottom, line_px, ratio }, counts);
  ctx.restore();
  return counts;
}

// One label of DrawEndLabels: placed above-left of the point, else below it, else further left.
function DrawLabel(ctx, spot, area, counts) {
  const { left, right, top, bottom, line_px, ratio } = area;
  const width = ctx.measureText(spot.text).width;
  const x = Math.min(right - 2 * ratio, Math.max(left + width + 2 * ratio, spot.x - 8 * ratio));
  const pad = 2 * ratio;
  const candidates = [spot.y, spot.y + line_px + 12 * ratio, spot.y - line_px].map((y) =>
    Math.min(bottom - 2 * ratio, Math.max(top + line_px, y)),
  );
  let y = candidates.find((c) => !Covers(LabelBox(x, c, width, line_px, ratio), spot.points, pad));
  if (y === undefined) {
    y = candidates[0];
    counts.covering++;
  }
  const box = LabelBox(x, y, width, line_px, ratio);
  if (
    box[0] < left - 0.5 ||
    box[1] < top - 0.5 ||
    box[0] + box[2] > right + 0.5 ||
    box[1] + box[3] > bottom + 0.5
  ) {
    counts.outside++;
  }
  ctx.textAlign = 'right';
  ctx.textBaseline = 'bottom';
  ctx.lineJoin = 'round';
  ctx.lineWidth = 3 * ratio;
  ctx.strokeStyle = 'rgba(255, 255, 255, 0.9)';
  ctx.strokeText(spot.text, x, y);
  ctx.fillStyle = spot.colour;
  ctx.fillText(spot.text, x, y);
}
