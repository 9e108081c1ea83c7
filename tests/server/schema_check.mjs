// Validates every case of spec_cases.json against the JSON Schemas in schema/ (with ajv) and
// fails when a case's validity differs from the expected one; the C++ test checks the server's
// validation against the same expectations, so the two agree.
//   node tests/server/schema_check.mjs SCHEMA_DIR CASES_JSON
import { readFileSync, readdirSync } from 'node:fs';
import { join } from 'node:path';
import Ajv from 'ajv';

const [schema_dir, cases_path] = process.argv.slice(2);
const ajv = new Ajv({ allErrors: true, strict: true });
const validators = {};
for (const file of readdirSync(schema_dir).filter((f) => f.endsWith('.schema.json')).sort()) {
  ajv.addSchema(JSON.parse(readFileSync(join(schema_dir, file), 'utf8')));
}
for (const kind of ['prior', 'target', 'eval', 'ablation']) {
  validators[kind] = ajv.getSchema(`/api/v1/schemas/job.${kind}.schema.json`);
  if (!validators[kind]) throw new Error(`schema for kind ${kind} is missing in ${schema_dir}`);
}

// A spec is valid when it is an object whose kind's schema accepts it.
function Check(spec) {
  if (spec === null || typeof spec !== 'object' || Array.isArray(spec)) return [false, 'not an object'];
  const validate = validators[spec.kind];
  if (!validate) return [false, `kind ${JSON.stringify(spec.kind)}`];
  return [validate(spec), ajv.errorsText(validate.errors)];
}

const { cases } = JSON.parse(readFileSync(cases_path, 'utf8'));
let failures = 0;
for (const c of cases) {
  const [valid, why] = Check(c.spec);
  if (valid !== c.valid) {
    failures++;
    console.error(`MISMATCH ${c.name}: schema says ${valid ? 'valid' : 'invalid'} (${why}), expected ${c.valid ? 'valid' : 'invalid'}`);
  }
}
console.log(`${cases.length - failures}/${cases.length} cases agree with the schemas`);
process.exit(failures === 0 && cases.length > 0 ? 0 : 1);
