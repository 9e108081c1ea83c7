// Checks the OpenAPI document (server/api/openapi.json) with ajv, and live responses against it.
//   node tests/server/openapi_check.mjs OPENAPI_JSON [RESPONSES_DIR]
// Without RESPONSES_DIR: the document is valid OpenAPI 3.1 (the specification's own JSON Schema,
// from @apidevtools/openapi-schemas) and every schema in it compiles under JSON Schema 2020-12 in
// ajv's strict mode. With RESPONSES_DIR (written by tests/e2e/server_e2e.sh): every response
// listed in its manifest.tsv (lines "METHOD<TAB>ROUTE TEMPLATE<TAB>FILE", FILE the body and
// FILE.headers curl's -D dump) has a status, Content-Type, headers and body its route documents.
// Each failure names the route and the schema error; the exit status is 1 on any.
import { existsSync, readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { join } from 'node:path';
import Ajv2020 from 'ajv/dist/2020.js';

const require = createRequire(import.meta.url);
const [doc_path, responses_dir] = process.argv.slice(2);
if (!doc_path) {
  console.error('usage: node openapi_check.mjs OPENAPI_JSON [RESPONSES_DIR]');
  process.exit(2);
}
const doc = JSON.parse(readFileSync(doc_path, 'utf8'));
const failures = [];
const fail = (what) => failures.push(what);

// The error list of a validator, one line each, with the value's location and the detail ajv
// keeps in params (the additional property, the allowed values).
function Explain(errors) {
  return (errors || [])
    .map((e) => `${e.instancePath || '(root)'} ${e.message}${Object.keys(e.params || {}).length ? ' ' + JSON.stringify(e.params) : ''}`)
    .join('; ');
}

// 1. The document against the OpenAPI 3.1 schema.
{
  // Its schema objects are "$dynamicRef": "#meta" to {"$dynamicAnchor": "meta", "type":
  // ["object", "boolean"]}, which ajv resolves to the wrong anchor; a plain $ref says the same.
  const meta = JSON.parse(
    JSON.stringify(require('@apidevtools/openapi-schemas/schemas/v3.1/schema.json')).replaceAll(
      '"$dynamicRef":"#meta"', '"$ref":"#/$defs/schema"'));
  const ajv = new Ajv2020({ allErrors: true, strict: false, validateFormats: false });
  const validate = ajv.compile(meta);
  if (!validate(doc)) fail(`${doc_path} is not a valid OpenAPI 3.1 document: ${Explain(validate.errors)}`);
}

// 2. The document's schemas in one strict ajv: the document itself is added as a schema, its
// OpenAPI members declared as keywords without meaning, so that "#/components/..." resolves.
const ajv = new Ajv2020({ allErrors: true, strict: true, validateFormats: false });
for (const keyword of ['openapi', 'info', 'jsonSchemaDialect', 'servers', 'security', 'tags', 'paths', 'components', 'webhooks', 'externalDocs']) {
  ajv.addKeyword(keyword);
}
// OpenAPI's own schema keyword: which member of a oneOf the "kind" names, an annotation for
// validation (the oneOf decides).
ajv.addKeyword('discriminator');
const kDocId = 'https://needlerl.example/openapi.json';
ajv.addSchema({ ...doc, $id: kDocId });

const Pointer = (parts) => '#/' + parts.map((p) => String(p).replaceAll('~', '~0').replaceAll('/', '~1')).join('/');
const validators = new Map();
// A validator of the schema at `parts` in the document (cached).
function Validator(parts) {
  const ref = kDocId + Pointer(parts);
  if (!validators.has(ref)) validators.set(ref, ajv.compile({ $ref: ref }));
  return validators.get(ref);
}
// What a local reference object names.
function Deref(node) {
  if (!node || typeof node !== 'object' || typeof node.$ref !== 'string') return node;
  if (!node.$ref.startsWith('#/')) return node;
  return node.$ref.slice(2).split('/').map((p) => p.replaceAll('~1', '/').replaceAll('~0', '~')).reduce((n, p) => n?.[p], doc);
}
// The JSON Schema 'schema' members under `node`, with their paths.
function* Schemas(node, parts) {
  if (!node || typeof node !== 'object') return;
  for (const [key, value] of Object.entries(node)) {
    if (key === 'schema' && value && typeof value === 'object') yield [parts.concat(key), value];
    else if (!(parts[0] === 'components' && parts[1] === 'schemas')) yield* Schemas(value, parts.concat(key));
  }
}
const kMethods = ['get', 'put', 'post', 'delete', 'options', 'head', 'patch', 'trace'];
let compiled = 0;
{
  const places = [...Object.keys(doc.components?.schemas || {}).map((name) => ['components', 'schemas', name])];
  for (const [parts, schema] of Schemas(doc.paths, ['paths'])) {
    places.push(parts);
  }
  for (const [parts] of Schemas(doc.components, ['components'])) places.push(parts);
  for (const parts of places) {
    try {
      Validator(parts);
      compiled++;
    } catch (e) {
      fail(`schema at ${Pointer(parts)} does not compile: ${e.message}`);
    }
  }
}

// 3. Live responses against their routes.
function ParseHeaders(text) {
  // curl -D keeps every response of the exchange; the last block is the answer.
  const blocks = text.split(/\r?\n\r?\n/).filter((b) => b.trim().startsWith('HTTP/'));
  const lines = (blocks.at(-1) || '').split(/\r?\n/);
  const status = lines[0].split(' ')[1];
  const headers = {};
  for (const line of lines.slice(1)) {
    const colon = line.indexOf(':');
    if (colon > 0) headers[line.slice(0, colon).trim().toLowerCase()] = line.slice(colon + 1).trim();
  }
  return { status, headers };
}

function CheckHeaders(route, status, documented, headers) {
  for (const [name, h] of Object.entries(documented || {})) {
    const header = Deref(h);
    const value = headers[name.toLowerCase()];
    if (value === undefined) {
      if (header.required) fail(`${route} ${status}: required header ${name} is missing`);
      continue;
    }
    const schema = header.schema || {};
    const typed = schema.type === 'integer' || schema.type === 'number' ? Number(value) : value;
    const v = ajv.compile(schema);
    if (!v(typed)) fail(`${route} ${status}: header ${name}: ${JSON.stringify(value)} ${Explain(v.errors)}`);
  }
}

function CheckResponse(method, template, file) {
  const route = `${method} ${template}`;
  const operation = doc.paths?.[template]?.[method.toLowerCase()];
  if (!operation) return fail(`${route}: the document has no such operation (${file})`);
  const { status, headers } = ParseHeaders(readFileSync(file + '.headers', 'utf8'));
  const key = operation.responses[status] ? status : 'default';
  const response = Deref(operation.responses[key]);
  if (!response) return fail(`${route}: status ${status} is not documented (${file})`);
  if (key === 'default' && Number(status) < 400) return fail(`${route}: status ${status} is not documented (${file})`);
  CheckHeaders(route, status, response.headers, headers);
  // (curl writes no file for an empty body.)
  const body = existsSync(file) ? readFileSync(file) : Buffer.alloc(0);
  if (!response.content) {
    if (body.length > 0) fail(`${route} ${status}: a body of ${body.length} bytes where none is documented`);
    return;
  }
  const type = (headers['content-type'] || '').split(';')[0].trim();
  if (!response.content[type]) {
    return fail(`${route} ${status}: Content-Type ${JSON.stringify(type)} is not one of ${Object.keys(response.content).join(', ')}`);
  }
  if (!type.endsWith('json')) return;
  let value;
  try {
    value = JSON.parse(body.toString('utf8'));
  } catch (e) {
    return fail(`${route} ${status}: the body is not JSON: ${e.message}`);
  }
  // The response object where it is written: at the operation, or the one its $ref names.
  const ref = operation.responses[key].$ref;
  const at = ref ? ref.slice(2).split('/').map((p) => p.replaceAll('~1', '/').replaceAll('~0', '~'))
    : ['paths', template, method.toLowerCase(), 'responses', key];
  const validate = Validator(at.concat('content', type, 'schema'));
  if (!validate(value)) fail(`${route} ${status} (${file}): ${Explain(validate.errors)}`);
}

let checked = 0;
if (responses_dir) {
  const manifest = readFileSync(join(responses_dir, 'manifest.tsv'), 'utf8').split('\n').filter((l) => l.trim());
  for (const line of manifest) {
    const [method, template, file] = line.split('\t');
    try {
      CheckResponse(method, template, join(responses_dir, file));
    } catch (e) {
      fail(`${method} ${template}: ${e.message}`);
    }
    checked++;
  }
  if (checked === 0) fail(`${responses_dir}/manifest.tsv lists no response`);
}

for (const f of failures) console.error(`FAIL ${f}`);
console.log(`openapi: ${compiled} schemas compiled, ${checked} responses checked, ${failures.length} failures`);
process.exit(failures.length === 0 ? 0 : 1);
