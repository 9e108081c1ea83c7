// The job spec the submit form sends, built from the form's values, and the mapping from the
// server's error.field back to the form field that shows it. Pure functions; node tests them.

export const kPresetKinds = ['prior', 'target', 'ablation'];

// Parses "0, 1, 2" or "3" (a count: seeds 0..2) into a list of seeds. Values that are not
// integers are kept as they are so that the server, not the page, judges them.
export function ParseSeeds(text) {
  const trimmed = String(text ?? '').trim();
  if (trimmed === '') return [];
  const parts = trimmed.split(/[\s,]+/).filter(Boolean);
  const numbers = parts.map((p) => (/^-?\d+$/.test(p) ? Number(p) : p));
  return numbers;
}

// A value from a text input: an integer when it reads as one, else the text itself.
function IntOrText(text) {
  const trimmed = String(text ?? '').trim();
  return /^-?\d+$/.test(trimmed) ? Number(trimmed) : trimmed;
}

// values: {kind, name, preset, seed, variant, prior (a job id), variants: [], seeds,
// overrides (JSON text)}.
// Returns {spec} or {error: {field, message}} when the overrides are not a JSON object.
export function BuildSpec(values) {
  const spec = { kind: values.kind };
  if (values.name && values.name.trim()) spec.name = values.name.trim();
  if (values.preset) spec.preset = values.preset;
  if (values.kind === 'prior' || values.kind === 'target') spec.seed = IntOrText(values.seed);
  if (values.kind === 'target') spec.variant = values.variant;
  if (values.kind === 'ablation') {
    spec.variants = values.variants || [];
    spec.seeds = ParseSeeds(values.seeds);
  }
  // A prior is {"job": id} of a finished prior; an ablation without one trains its own at the
  // same size.
  const has_prior = values.prior !== '' && values.prior !== undefined && values.prior !== null;
  if ((values.kind === 'target' || values.kind === 'ablation') && has_prior) {
    spec.prior = { job: IntOrText(values.prior) };
  } else if (values.kind === 'ablation') {
    spec.prior = { train: values.preset ? { preset: values.preset } : {} };
  }
  const overrides = String(values.overrides ?? '').trim();
  if (overrides) {
    let parsed;
    try {
      parsed = JSON.parse(overrides);
    } catch (error) {
      return { error: { field: 'config', message: `config: must be a JSON object (${error.message})` } };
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
  let name = String(field).replace(/^\/+/, '').replace(/\//g, '.').replace(/\[\d+\]/g, '');
  if (name.startsWith('spec.')) name = name.slice(5);
  const parts = name.split('.');
  for (let n = parts.length; n > 0; n--) {
    const candidate = parts.slice(0, n).join('.');
    if (known.includes(candidate)) return candidate;
  }
  return '';
}
