// The job spec the submit form sends, built from the form's values, and the mapping from the
// server's error.field back to the form field that shows it. Pure functions; node tests them.

// The fields of the form (jobs_form.js), in its order.
export const kFormFields = [
  'kind',
  'name',
  'preset',
  'seed',
  'variant',
  'prior',
  'variants',
  'seeds',
  'config',
];

// The kinds the form can submit: those of the server's kind table (GET /api/v1/info, kind_table)
// whose schema requires only fields the form has (an eval needs a checkpoint: it is submitted from
// a job's page).
export function FormKinds(kind_table) {
  return (Array.isArray(kind_table) ? kind_table : []).filter(
    (row) =>
      row &&
      Array.isArray(row.fields) &&
      (row.required || []).every((f) => kFormFields.includes(f)),
  );
}

// The form's fields a kind's row allows.
export function ShownFields(row) {
  return row ? kFormFields.filter((f) => row.fields.includes(f)) : ['kind'];
}

// An integer typed in a field, exactly: a Number when it is one exactly, a BigInt beyond 2^53
// (a 64-bit seed), else the text itself, so that the server, not the page, judges it.
export function ExactInt(text) {
  const trimmed = String(text ?? '').trim();
  if (!/^-?\d+$/.test(trimmed)) return trimmed;
  const number = Number(trimmed);
  return Number.isSafeInteger(number) ? number : BigInt(trimmed);
}

// An ablation's seeds as the API reads them: "3" (one integer, no comma) is a count, seeds 0..2;
// "0, 1, 2" or "3," a list. Empty leaves the API's default (3). Each value ExactInt.
export function ParseSeeds(text) {
  const trimmed = String(text ?? '').trim();
  if (trimmed === '') return undefined;
  if (/^\d+$/.test(trimmed)) return ExactInt(trimmed);
  return trimmed
    .split(/[\s,]+/)
    .filter(Boolean)
    .map(ExactInt);
}

// What the Seeds field's value means, for its hint: "3 seeds: 0, 1, 2" or "2 seeds: 5, 9".
export function DescribeSeeds(text) {
  const seeds = ParseSeeds(text);
  if (seeds === undefined) return 'the default: 3 seeds, 0, 1, 2';
  const list = Array.isArray(seeds)
    ? seeds
    : typeof seeds === 'number'
      ? [...Array(seeds).keys()]
      : [];
  if (!list.length) return 'a count n (seeds 0 … n−1) or a list such as 0, 1, 2';
  const shown =
    list.length > 6
      ? `${list.slice(0, 5).join(', ')}, …, ${list[list.length - 1]}`
      : list.join(', ');
  return `${list.length} seed${list.length === 1 ? '' : 's'}: ${shown}`;
}

// values: {kind, name, preset, seed, variant, prior (a job id), variants: [], seeds,
// overrides (JSON text)}; row: the kind's row of the server's kind table (its schema's fields
// and required fields), which says which of the values the spec carries.
// Returns {spec} or {error: {field, message}} when the overrides are not a JSON object.
export function BuildSpec(values, row) {
  const spec = { kind: values.kind };
  const allows = (field) => Boolean(row && row.fields.includes(field));
  if (values.name && values.name.trim()) spec.name = values.name.trim();
  if (values.preset) spec.preset = values.preset;
  if (allows('seed')) spec.seed = ExactInt(values.seed);
  if (allows('variant')) spec.variant = values.variant;
  if (allows('variants')) spec.variants = values.variants || [];
  const seeds = allows('seeds') ? ParseSeeds(values.seeds) : undefined;
  if (seeds !== undefined) spec.seeds = seeds;
  // A prior is {"job": id} of a finished prior; a kind whose prior is optional (an ablation)
  // trains its own at the same size without one.
  const has_prior = values.prior !== '' && values.prior !== undefined && values.prior !== null;
  if (allows('prior') && has_prior) {
    spec.prior = { job: ExactInt(values.prior) };
  } else if (allows('prior') && !(row.required || []).includes('prior')) {
    spec.prior = { train: values.preset ? { preset: values.preset } : {} };
  }
  const overrides = String(values.overrides ?? '').trim();
  if (overrides) {
    let parsed;
    try {
      parsed = JSON.parse(overrides);
    } catch (error) {
      return {
        error: { field: 'config', message: `config: must be a JSON object (${error.message})` },
      };
    }
    if (!parsed || typeof parsed !== 'object' || Array.isArray(parsed)) {
      return { error: { field: 'config', message: 'config: must be a JSON object of overrides' } };
    }
    spec.config = parsed;
  }
  return { spec };
}

// The form field that shows an error about `field` ("config.batch_size" -> "config",
// "seeds[1]" or "seeds.1" -> "seeds", "spec.seed" -> "seed"), or '' for the form as a whole.
export function FieldFor(field, known) {
  if (!field) return '';
  let name = String(field)
    .replace(/^\/+/, '')
    .replace(/\//g, '.')
    .replace(/\[\d+\]/g, '');
  if (name.startsWith('spec.')) name = name.slice(5);
  const parts = name.split('.');
  for (let n = parts.length; n > 0; n--) {
    const candidate = parts.slice(0, n).join('.');
    if (known.includes(candidate)) return candidate;
  }
  return '';
}
