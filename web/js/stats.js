// Statistics for the compare view: mean and 95 % confidence band over seeds of curves that may
// have been evaluated at slightly different steps, a rate's interval rule, smoothing and the
// training wall clock. Pure functions; node tests them.

// Two-sided 97.5 % quantiles of Student's t for 1..30 degrees of freedom; 1.96 beyond.
const kT975 = [
  12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.16, 2.145,
  2.131, 2.12, 2.11, 2.101, 2.093, 2.086, 2.08, 2.074, 2.069, 2.064, 2.06, 2.056, 2.052, 2.048,
  2.045, 2.042,
];

export function T975(dof) {
  if (dof < 1) return NaN;
  return dof <= kT975.length ? kT975[dof - 1] : 1.96;
}

// Mean and half-width of the 95 % CI of the mean of `values` (Student's t; half 0 for one value).
export function MeanCi(values) {
  const n = values.length;
  if (n === 0) return { mean: NaN, half: NaN, n };
  const mean = values.reduce((a, b) => a + b, 0) / n;
  if (n === 1) return { mean, half: 0, n };
  const variance = values.reduce((a, v) => a + (v - mean) ** 2, 0) / (n - 1);
  return { mean, half: T975(n - 1) * Math.sqrt(variance / n), n };
}

// The value of curve [steps, values] at `step` by linear interpolation, or null outside it.
export function ValueAt([steps, values], step) {
  if (!steps.length || step < steps[0] || step > steps[steps.length - 1]) return null;
  let lo = 0;
  let hi = steps.length - 1;
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (steps[mid] <= step) lo = mid;
    else hi = mid;
  }
  if (steps[lo] === step) return values[lo];
  if (steps[hi] === step) return values[hi];
  const t = (step - steps[lo]) / (steps[hi] - steps[lo]);
  return values[lo] + t * (values[hi] - values[lo]);
}

// A rate's interval cut to [0, 1] (learner/stats.h ClippedToRate, the daemon's report): with few
// seeds Student's t reaches far outside, and no rate can. The one rule the chart's band and the
// report table both follow.
export function ClipRate(value) {
  return Math.min(1, Math.max(0, value));
}

// Mean curve and 95 % band over `curves` (each [steps, values], one per seed), aligned by
// evaluation as the daemon's report aligns them (learner/study.h MeanCurve): the k-th point is
// the mean over the seeds of their k-th evaluation, at the mean of those evaluations' steps
// (rounded), and the curve is as long as the shortest seed's. Seeds end at slightly different
// steps (30011 … 30096), so aligning by step would average the last points over one or two seeds;
// every point here is over all of them (`n` says how many). With `rate`, the band is cut to
// [0, 1] (ClipRate). Returns {steps, mean, lower, upper, n} (arrays of equal length).
export function MeanBand(curves, rate = false) {
  const out = { steps: [], mean: [], lower: [], upper: [], n: [] };
  if (!curves.length) return out;
  const length = Math.min(...curves.map(([steps]) => steps.length));
  const Cut = (v) => (rate ? ClipRate(v) : v);
  for (let k = 0; k < length; k++) {
    const { mean, half } = MeanCi(curves.map(([, values]) => values[k]));
    const step = curves.reduce((sum, [steps]) => sum + steps[k], 0) / curves.length;
    out.steps.push(Math.round(step * 1000) / 1000);
    out.mean.push(mean);
    out.lower.push(Cut(mean - half));
    out.upper.push(Cut(mean + half));
    out.n.push(curves.length);
  }
  return out;
}

// Series sharing one x axis, as uPlot wants them: [xs, ys1, ys2, ...] with null where a series
// has no point at that x.
export function AlignSeries(curves) {
  const all = new Set();
  for (const [steps] of curves) steps.forEach((s) => all.add(s));
  const xs = [...all].sort((a, b) => a - b);
  const index = new Map(xs.map((x, i) => [x, i]));
  const ys = curves.map(([steps, values]) => {
    const row = new Array(xs.length).fill(null);
    steps.forEach((s, i) => {
      row[index.get(s)] = values[i];
    });
    return row;
  });
  return [xs, ...ys];
}

// An exponential moving average of `values` with weight `weight` in [0, 1) on the previous
// average, debiased at the start (as TensorBoard smooths): the first output is the first value,
// not a fraction of it. Points are weighted by index, not by their spacing. Nulls stay null and
// do not move the average. Weight 0 returns the values as they are.
export function Ema(values, weight) {
  if (!(weight > 0)) return values.slice();
  let average = 0;
  let mass = 0;
  return values.map((v) => {
    if (v === null || v === undefined || !Number.isFinite(v)) return null;
    average = weight * average + (1 - weight) * v;
    mass = weight * mass + (1 - weight);
    return average / mass;
  });
}

// The training wall time at any step, from a job's perf/wall_s series ([steps, seconds], the
// trainer's cumulative wall time at each evaluation): linear between its points, from (0, 0)
// before the first, and at the rate of the last stretch after the last (a running job's newest
// points, a final evaluation that has no perf/wall_s of its own). Returns a function step ->
// seconds, or null when the series has no point.
export function WallClock(series) {
  const [steps, walls] = series || [[], []];
  if (!steps.length) return null;
  const xs = steps[0] > 0 ? [0, ...steps] : steps;
  const ys = steps[0] > 0 ? [0, ...walls] : walls;
  const n = xs.length;
  return (step) => {
    if (n === 1) return ys[0];
    if (step >= xs[n - 1]) {
      const rate = (ys[n - 1] - ys[n - 2]) / Math.max(1e-9, xs[n - 1] - xs[n - 2]);
      return ys[n - 1] + rate * (step - xs[n - 1]);
    }
    return ValueAt([xs, ys], Math.max(xs[0], step));
  };
}
