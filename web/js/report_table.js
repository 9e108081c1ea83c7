// A study's report (GET /jobs/{id}/report) as the paper's table: one row per variant, the
// statistics as "mean [lo, hi]" (a rate's interval cut to [0, 1] by the rule the daemon's report
// and the chart's band follow, stats.js ClipRate), the paper's number beside ours, the report's
// definitions under it, and the table as CSV, LaTeX or copied text (tab-separated, for a
// spreadsheet). The table's text is built once (ReportRows) for all four.

import { ClipRate } from './stats.js';
import { ListFrom } from './model.js';
import { FormatNumber, FormatPercent, FormatSteps, h, SaveBlob } from './util.js';

const kPaper = 'paper';
const kOrder = ['peak_of_mean_success', 'peak_success', 'final_success', 'mean_episode_length'];

// Whether `column` holds a rate (a share in [0, 1]).
const IsRate = (column) => /success|_rate$/.test(column);

// A column's heading: "steps_to_90pct_of_peak" -> "steps to 90 % of peak".
export function ColumnLabel(column) {
  return column.replace(/(\d+)pct/g, '$1 %').replace(/_/g, ' ');
}

// A statistic {n, mean, ci95: [lo, hi]} as {mean, lo, hi} (a rate's interval ClipRate'd), or null.
function Interval(value, column) {
  if (!value || typeof value !== 'object' || value.mean === undefined || value.n === 0) return null;
  const ci = Array.isArray(value.ci95) ? value.ci95 : [];
  if (ci.length !== 2) return { mean: value.mean, lo: null, hi: null };
  const [lo, hi] = IsRate(column) ? ci.map(ClipRate) : ci;
  return { mean: value.mean, lo, hi };
}

// A cell's text: numbers in the column's unit, lists joined (numbers sorted), intervals as
// "mean [lo, hi]", '–' for nothing.
export function CellText(value, column) {
  const Fmt = (v) =>
    IsRate(column)
      ? FormatPercent(v)
      : /^steps/.test(column)
        ? v < 0
          ? '–'
          : FormatSteps(v)
        : FormatNumber(v);
  if (value === null || value === undefined) return '–';
  if (typeof value === 'number') return Fmt(value);
  if (Array.isArray(value)) {
    const list = value.every((v) => typeof v === 'number')
      ? [...value].sort((a, b) => a - b)
      : value;
    return list.length ? list.map((v) => CellText(v, column)).join(', ') : '–';
  }
  if (typeof value === 'object' && value.mean !== undefined) {
    const ci = Interval(value, column);
    if (!ci) return '–';
    return ci.lo === null ? Fmt(ci.mean) : `${Fmt(ci.mean)} [${Fmt(ci.lo)}, ${Fmt(ci.hi)}]`;
  }
  return typeof value === 'object' ? JSON.stringify(value) : String(value);
}

// The report's rows: [{variant, ...measures}] from {"variants": {name: row}}.
function Rows(body) {
  const source = body && body.variants;
  if (source && typeof source === 'object' && !Array.isArray(source)) {
    return Object.entries(source).map(([variant, row]) => ({ variant, ...row }));
  }
  return ListFrom(body, 'variants', 'rows');
}

// The columns, the variant first, counts before statistics, the paper's number after our peak.
function Columns(rows, paper) {
  const IsStat = (c) => rows.some((r) => r[c] && typeof r[c] === 'object' && !Array.isArray(r[c]));
  const Rank = (c) => (kOrder.includes(c) ? kOrder.indexOf(c) : kOrder.length);
  const columns = [...new Set(rows.flatMap((r) => Object.keys(r)))].filter((c) => c !== 'variant');
  columns.sort((a, b) => IsStat(a) - IsStat(b) || Rank(a) - Rank(b));
  columns.unshift('variant');
  if (paper.size) {
    const ours = columns.indexOf('peak_of_mean_success');
    columns.splice(ours >= 0 ? ours + 1 : columns.length, 0, kPaper);
  }
  return columns;
}

// The table as text: {columns, headings, rows: [[cell text]], paper: Map, caption}.
export function ReportRows(body) {
  const rows = Rows(body);
  const paper = new Map(ListFrom(body?.paper, 'results').map((r) => [r.variant, r]));
  const columns = rows.length ? Columns(rows, paper) : [];
  const seeds = body?.paper?.seeds;
  const headings = columns.map((c) =>
    c === kPaper
      ? `paper: peak average success${seeds ? ` (${seeds} seeds)` : ''}`
      : ColumnLabel(c),
  );
  const PaperText = (variant) => {
    const p = paper.get(variant);
    return p ? `${FormatPercent(p.peak_average_success)}${p.note ? ` (${p.note})` : ''}` : '–';
  };
  const text = rows.map((r) =>
    columns.map((c) =>
      c === kPaper ? PaperText(r.variant) : c === 'variant' ? String(r.variant) : CellText(r[c], c),
    ),
  );
  const finished =
    body?.finished !== undefined && body?.total !== undefined
      ? ` · ${body.finished} of ${body.total} runs finished`
      : '';
  const caption =
    `Mean over seeds, with the 95 % confidence interval in brackets (a rate's cut to [0 %, 100 %])${finished}` +
    (paper.size ? "; the paper's numbers (Fig. 4) beside ours" : '');
  return { columns, headings, rows: text, raw: rows, paper, caption };
}

// A CSV field, quoted when it must be.
const CsvField = (text) => (/[",\n]/.test(text) ? `"${text.replace(/"/g, '""')}"` : text);

export function ReportCsv(table) {
  return (
    [table.headings, ...table.rows].map((row) => row.map(CsvField).join(',')).join('\n') + '\n'
  );
}

// LaTeX's special characters escaped; "%" as "\%".
const Tex = (text) =>
  text.replace(
    /[\\&%$#_{}~^]/g,
    (c) =>
      ({ '\\': '\\textbackslash{}', '~': '\\textasciitilde{}', '^': '\\textasciicircum{}' })[c] ||
      `\\${c}`,
  );

export function ReportLatex(table) {
  const lines = [
    `\\begin{tabular}{l${'r'.repeat(Math.max(0, table.columns.length - 1))}}`,
    '\\hline',
    `${table.headings.map(Tex).join(' & ')} \\\\`,
    '\\hline',
    ...table.rows.map((row) => `${row.map(Tex).join(' & ')} \\\\`),
    '\\hline',
    '\\end{tabular}',
  ];
  return `% ${Tex(table.caption)}\n${lines.join('\n')}\n`;
}

export const ReportTsv = (table) =>
  [table.headings, ...table.rows].map((row) => row.join('\t')).join('\n') + '\n';

// The HTML table.
function TableElement(table) {
  return h(
    'table',
    { class: 'report', id: 'report-table' },
    h('caption', {}, table.caption),
    h(
      'thead',
      {},
      h(
        'tr',
        {},
        table.columns.map((c, i) =>
          h('th', { dataset: { column: c }, scope: 'col' }, table.headings[i]),
        ),
      ),
    ),
    h(
      'tbody',
      {},
      table.raw.map((r, k) =>
        h(
          'tr',
          { dataset: { variant: String(r.variant ?? '') } },
          table.columns.map((c, i) => {
            if (c !== kPaper)
              return h(i === 0 ? 'th' : 'td', i === 0 ? { scope: 'row' } : {}, table.rows[k][i]);
            const p = table.paper.get(r.variant);
            return h(
              'td',
              {
                class: 'paper',
                dataset: { paper: p ? String(p.peak_average_success) : '' },
                title: p?.note || undefined,
              },
              table.rows[k][i],
            );
          }),
        ),
      ),
    ),
  );
}

// What each measure is (the report's `definitions`), as a list under the table.
function Definitions(body) {
  const definitions =
    body?.definitions && typeof body.definitions === 'object'
      ? Object.entries(body.definitions)
      : [];
  if (!definitions.length) return '';
  return h(
    'dl',
    { class: 'definitions', id: 'report-definitions' },
    definitions.map(([k, v]) => [h('dt', {}, ColumnLabel(k)), h('dd', {}, v)]),
  );
}

// The export buttons: CSV and LaTeX files named for the study, the tab-separated text copied.
function ExportBar(table, study_id, status) {
  const name = `needlerl-study-${study_id}-report`;
  const Save = (text, ext, type) => () => SaveBlob(new Blob([text], { type }), `${name}.${ext}`);
  const copy = async () => {
    try {
      await navigator.clipboard.writeText(ReportTsv(table));
      status.textContent = 'copied';
    } catch (error) {
      status.textContent = `not copied: ${error.message}`;
    }
  };
  return h(
    'div',
    { class: 'report-export', role: 'group', 'aria-label': 'export the table' },
    'table: ',
    h(
      'button',
      {
        type: 'button',
        class: 'small',
        dataset: { export: 'csv' },
        onclick: Save(ReportCsv(table), 'csv', 'text/csv'),
      },
      'CSV',
    ),
    h(
      'button',
      {
        type: 'button',
        class: 'small',
        dataset: { export: 'latex' },
        onclick: Save(ReportLatex(table), 'tex', 'application/x-tex'),
      },
      'LaTeX',
    ),
    h(
      'button',
      { type: 'button', class: 'small', dataset: { export: 'copy' }, onclick: copy },
      'copy',
    ),
    status,
  );
}

// The report's section: the table, its exports and its definitions (or why there is none).
export function ReportSection(body, study_id) {
  if (body instanceof Error) return h('p', { class: 'muted' }, `report: ${body.message}`);
  const table = ReportRows(body);
  if (!table.rows.length)
    return h('p', { class: 'muted' }, 'no report yet: no run of the study has finished');
  const status = h('span', { class: 'muted', role: 'status', id: 'report-export-status' });
  return h(
    'div',
    { class: 'report-section' },
    ExportBar(table, study_id, status),
    h(
      'div',
      { class: 'table-wrap', tabindex: '0', role: 'region', 'aria-label': 'the report table' },
      TableElement(table),
    ),
    Definitions(body),
  );
}
