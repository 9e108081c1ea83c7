// The job page's log panel: the job's log as the daemon keeps it (its lifecycle, and what the
// trainer reported: each evaluation with its numbers, each checkpoint), in order and with times;
// and, for a job run before the daemon logged its evaluations, those listed from its curves.

import { FormatPercent, FormatSteps, FormatTime, h } from './util.js';

// The daemon's line for an evaluation (server/store/result_store.h EvaluationLine).
const kEvaluationLine = /^evaluation at step \d+/;

export class JobLog {
  constructor() {
    // {level, message, time} in the order they came.
    this.lines = [];
    this.logged_evaluations = false;
    this.curve_steps = new Set();
    this.list = h('ol', {
      class: 'log',
      id: 'job-log',
      tabindex: '0',
      'aria-label': 'log',
      dataset: { empty: 'no log entries yet' },
    });
    this.evaluations = h('ol', {
      class: 'log',
      id: 'job-log-evaluations',
      tabindex: '0',
      'aria-label': 'evaluations, from the curves',
    });
    this.from_curves = h(
      'div',
      { hidden: true },
      h('h3', {}, "Evaluations, from the curves (this job's log has none)"),
      this.evaluations,
    );
    this.panel = h(
      'section',
      { class: 'panel', 'aria-label': 'log' },
      h('h2', {}, 'Log'),
      this.list,
      this.from_curves,
    );
  }

  // A line of the log (a "log" event of the stream); one seen already is left out.
  Add(level, message, time) {
    if (this.lines.some((l) => l.message === message && l.time === time)) return;
    this.lines.push({ level, message, time });
    if (kEvaluationLine.test(message)) this.logged_evaluations = true;
    const when = time === null || time === undefined ? '' : `${FormatTime(time)} `;
    this.list.append(
      h(
        'li',
        // The daemon's own time, to tell two lines of the same text within a second apart (a
        // retried job's first attempt and its retry's are both "attempt 1 started by ...").
        { class: `level-${level}`, dataset: { time: String(time ?? '') } },
        h('span', { class: 'muted' }, when),
        h('strong', {}, `${level} `),
        message,
      ),
    );
    this.ShowFromCurves();
  }

  // The evaluations among metric points `points` ({name, step, value}), for the list from the
  // curves, in step order (shown only while the log has no evaluation of its own).
  AddCurvePoints(points) {
    for (const p of points) {
      if (p.name !== 'eval/success_rate' || this.curve_steps.has(p.step)) continue;
      this.curve_steps.add(p.step);
      const item = h(
        'li',
        { class: 'level-eval', dataset: { step: String(p.step) } },
        `evaluation at step ${FormatSteps(p.step)}: success ${FormatPercent(p.value)}`,
      );
      const after = [...this.evaluations.children].find((li) => Number(li.dataset.step) > p.step);
      this.evaluations.insertBefore(item, after ?? null);
    }
    this.ShowFromCurves();
  }

  ShowFromCurves() {
    this.from_curves.hidden = this.logged_evaluations || this.curve_steps.size === 0;
  }
}
