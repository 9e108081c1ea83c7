// A job's learning curves: every metric series it has, drawn one chart per group of
// model.js kChartGroups (shown before their first point), then one per metric that fits no group
// (throughput, wall time, ...), each on its own scale. Redraws are batched. The charts are one
// ChartGroup (smoothing, log y, x as steps or wall time, one cursor and zoom): its toolbar is
// `toolbar`. Wall time comes from the job's own perf/wall_s series.

import { ChartGroup } from './chart_group.js';
import { LineChart } from './charts.js';
import { ChartGroupOf, kChartGroups, MergePoints, ReadMetrics, UnitOf } from './model.js';
import { WallClock } from './stats.js';
import { h } from './util.js';

const kRedrawMs = 400;

// Short label of a metric inside its chart: "eval/success_rate" -> "eval success rate".
export function MetricLabel(name) {
  return name.replace(/[/_]+/g, ' ');
}

export class CurveBoard {
  constructor(grid, job_id) {
    this.grid = grid;
    this.job_id = job_id;
    this.group = new ChartGroup();
    this.toolbar = this.group.toolbar;
    this.series = new Map(); // name -> [[steps], [values]]
    this.charts = new Map(); // chart key -> LineChart
    this.timer = null;
    this.from_prior = false; // whether the job learns from a prior (model.js LearnsFromPrior)
  }

  // Adds points in any shape MergePoints reads; redraws soon if any were new.
  Add(points) {
    if (MergePoints(this.series, points).size) this.Schedule();
  }

  // Adds a metrics answer of /jobs/{id}/metrics.
  AddAnswer(answer) {
    for (const [name, [steps, values]] of ReadMetrics(answer)) {
      MergePoints(
        this.series,
        steps.map((s, i) => ({ name, step: s, value: values[i] })),
      );
    }
    this.Schedule();
  }

  // Points of all series.
  Points() {
    let n = 0;
    for (const [steps] of this.series.values()) n += steps.length;
    return n;
  }

  Schedule() {
    if (!this.timer) this.timer = setTimeout(() => this.Draw(), kRedrawMs);
  }

  // The charts to draw: each group's metric names, then one chart per other metric.
  Groups() {
    const groups = new Map(kChartGroups.map((g) => [g.key, { title: g.title, names: [] }]));
    for (const name of [...this.series.keys()].sort()) {
      const key = ChartGroupOf(name);
      if (key === 'other')
        groups.set(`metric:${name}`, { title: MetricLabel(name), names: [name] });
      else groups.get(key).names.push(name);
    }
    return groups;
  }

  Chart(key, group) {
    if (!this.charts.has(key)) {
      const slot = h('div', { class: 'chart-slot', dataset: { chart: key } });
      this.grid.append(slot);
      const rate = key === 'success' || key === 'lift';
      const unit = group.names.length
        ? UnitOf(group.names[0])
        : rate
          ? 'percent'
          : key === 'length'
            ? 'steps'
            : 'number';
      const options = {
        title: group.title,
        y_range: rate ? [0, 1] : undefined,
        percent: rate,
        unit,
        end_labels: 'several',
        group: this.group,
      };
      this.charts.set(
        key,
        new LineChart(slot, {
          ...options,
          export: true,
          export_name: `job-${this.job_id}-${group.title}`,
        }),
      );
    }
    return this.charts.get(key);
  }

  Draw() {
    this.timer = null;
    const clock = WallClock(this.series.get('perf/wall_s'));
    for (const [key, group] of this.Groups()) {
      // ε (the prior's guidance weight) and the lift rate exist only for a job that learns from a
      // prior (a stage-2 target): its charts wait for their first points, the others' do not show.
      if ((key === 'epsilon' || key === 'lift') && !group.names.length && !this.from_prior)
        continue;
      this.Chart(key, group).Set(
        group.names.map((n) => ({
          label: MetricLabel(n),
          data: this.series.get(n),
          unit: UnitOf(n),
          clock,
        })),
      );
    }
  }

  Destroy() {
    clearTimeout(this.timer);
    for (const chart of this.charts.values()) chart.Destroy();
  }
}
