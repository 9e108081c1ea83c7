// The submit form of the Jobs view: presets prior / target (with a prior picked from finished
// priors) / ablation (variants x seeds). The page does not judge values: it sends the spec and
// shows the server's validation message next to the field named by error.field.

import { ApiError, Get, Post } from './api.js';
import { ListFrom, ReadJob } from './model.js';
import { BuildSpec, FieldFor, kPresetKinds } from './spec.js';
import { h } from './util.js';

const kPresetKey = 'needlerl.preset';
const kFields = ['kind', 'name', 'preset', 'seed', 'variant', 'prior', 'variants', 'seeds', 'config'];
// Which fields each preset shows.
const kShown = {
  prior: ['kind', 'name', 'preset', 'seed', 'config'],
  target: ['kind', 'name', 'preset', 'seed', 'variant', 'prior', 'config'],
  ablation: ['kind', 'name', 'preset', 'variants', 'seeds', 'prior', 'config'],
};

function Names(list, fallback) {
  const names = ListFrom(list, 'presets', 'variants', 'names')
                    .map((item) => (typeof item === 'string' ? item : item && item.name))
                    .filter(Boolean);
  if (names.length) return names;
  if (list && typeof list === 'object' && !Array.isArray(list)) {
    const keys = Object.keys(list);
    if (keys.length) return keys;
  }
  return fallback;
}

function NewKey() {
  return globalThis.crypto && crypto.randomUUID ? crypto.randomUUID()
                                                 : `${Date.now()}-${Math.random().toString(16).slice(2)}`;
}

// A labelled field wrapper with a slot for the server's message.
function Field(name, label, control, hint) {
  return h('div', { class: 'field', dataset: { field: name } },
           h('label', { for: control.id || undefined }, label), control,
           hint ? h('small', { class: 'muted' }, hint) : null,
           h('div', { class: 'field-error', role: 'alert', id: `error-${name}` }));
}

export function MountSubmitForm(container, context, on_submitted) {
  const info = context.info() || {};
  // The server's vocabulary (GET /api/v1/info), never a copy of it: the page shows what the
  // daemon it talks to accepts.
  const presets = Names(info.presets, []);
  const variants = Names(info.variants, []);
  let idempotency_key = NewKey();

  const kind_radios = kPresetKinds.map((k) => h('label', { class: 'radio' },
                                               h('input', { type: 'radio', name: 'kind', value: k, checked: k === 'prior' }), ` ${k}`));
  const name = h('input', { id: 'f-name', type: 'text', placeholder: 'optional' });
  const preset = h('select', { id: 'f-preset' }, presets.map((p) => h('option', { value: p }, p)));
  // The preset last submitted is the default of the next visit.
  const remembered = localStorage.getItem(kPresetKey);
  preset.value = presets.includes(remembered) ? remembered : presets.includes('fast') ? 'fast' : presets[0];
  const seed = h('input', { id: 'f-seed', type: 'text', inputmode: 'numeric', value: '0' });
  const variant = h('select', { id: 'f-variant' }, variants.map((v) => h('option', { value: v }, v)));
  const prior = h('select', { id: 'f-prior' });
  // The first two variants of the server's table are the method and its plain baseline.
  const variant_boxes = variants.map((v, i) => h('label', { class: 'check' },
                                                  h('input', { type: 'checkbox', value: v, checked: i < 2 }), ` ${v}`));
  const seeds = h('input', { id: 'f-seeds', type: 'text', value: '0, 1', placeholder: 'e.g. 0, 1, 2' });
  const overrides = h('textarea', { id: 'f-config', rows: '3', placeholder: '{"eval_every": 1000}' });
  const preview = h('pre', { class: 'spec-preview', id: 'spec-preview' });
  const form_error = h('div', { class: 'field-error form-error', role: 'alert', id: 'error-form' });
  const status = h('div', { class: 'submit-status', role: 'status', id: 'submit-status' });
  const submit = h('button', { type: 'submit', id: 'submit-job' }, 'Submit');

  const fields = {
    kind: Field('kind', 'Kind', h('div', { class: 'radios', role: 'radiogroup', 'aria-label': 'kind' }, kind_radios)),
    name: Field('name', 'Name', name),
    preset: Field('preset', 'Preset', preset, 'smoke: seconds, fast: a 2-core CPU, paper: the paper'),
    seed: Field('seed', 'Seed', seed),
    variant: Field('variant', 'Variant', variant),
    prior: Field('prior', 'Prior', prior),
    variants: Field('variants', 'Variants', h('div', { class: 'checks' }, variant_boxes)),
    seeds: Field('seeds', 'Seeds', seeds, 'a list, e.g. 0, 1, 2'),
    config: Field('config', 'Overrides (JSON)', overrides),
  };
  const form = h('form', { id: 'submit-form', novalidate: true },
                 h('h2', {}, 'Submit a job'), kFields.map((f) => fields[f]),
                 form_error, h('details', {}, h('summary', {}, 'spec'), preview),
                 h('div', { class: 'submit-row' }, submit, status));
  container.append(form);

  const Kind = () => form.querySelector('input[name=kind]:checked').value;
  const Values = () => ({
    kind: Kind(), name: name.value, preset: preset.value, seed: seed.value, variant: variant.value,
    prior: prior.value, seeds: seeds.value, overrides: overrides.value,
    variants: variant_boxes.map((l) => l.firstChild).filter((c) => c.checked).map((c) => c.value),
  });
  // The controls of a field that carry aria-invalid and point at its message.
  const Controls = (field) => [...fields[field].querySelectorAll('input, select, textarea')];
  function ClearErrors() {
    for (const el of form.querySelectorAll('.field-error')) el.textContent = '';
    for (const el of form.querySelectorAll('.field.invalid')) el.classList.remove('invalid');
    for (const el of form.querySelectorAll('[aria-invalid]')) {
      el.removeAttribute('aria-invalid');
      el.removeAttribute('aria-describedby');
    }
  }
  function ShowError(field, message) {
    const at = FieldFor(field, kShown[Kind()]);
    const slot = at ? fields[at].querySelector('.field-error') : form_error;
    slot.textContent = message;
    if (!at) return;
    fields[at].classList.add('invalid');
    for (const control of Controls(at)) {
      control.setAttribute('aria-invalid', 'true');
      control.setAttribute('aria-describedby', slot.id);
    }
    (Controls(at)[0] || slot).focus?.();
  }
  function Update() {
    for (const f of kFields) fields[f].hidden = !kShown[Kind()].includes(f);
    const built = BuildSpec(Values());
    preview.textContent = built.spec ? JSON.stringify(built.spec, null, 2) : built.error.message;
    idempotency_key = NewKey();
  }

  let priors_serial = 0;
  async function LoadPriors() {
    const serial = ++priors_serial;
    const options = [h('option', { value: '' }, Kind() === 'ablation' ? 'train its own prior' : '— pick a finished prior —')];
    try {
      const answer = await Get('/jobs', { query: { kind: 'prior', state: 'succeeded', limit: 100 } });
      for (const job of ListFrom(answer, 'jobs').map(ReadJob)) {
        const label = `#${job.id}${job.name ? ` ${job.name}` : ''} · ${job.preset || 'prior'} · seed ${job.seed}` +
                      (job.peak_success !== null ? ` · peak ${(100 * job.peak_success).toFixed(0)} %` : '');
        options.push(h('option', { value: String(job.id) }, label));
      }
    } catch (error) {
      context.report(error);
    }
    if (serial !== priors_serial) return;  // a newer load is under way
    // Keep what the user picked meanwhile.
    const chosen = prior.value;
    prior.replaceChildren(...options);
    if ([...prior.options].some((o) => o.value === chosen)) prior.value = chosen;
    Update();
  }

  form.addEventListener('input', Update);
  form.addEventListener('change', (event) => {
    if (event.target.name === 'kind') {
      ClearErrors();
      LoadPriors();
    }
    Update();
  });
  form.addEventListener('submit', async (event) => {
    event.preventDefault();
    ClearErrors();
    status.textContent = '';
    const built = BuildSpec(Values());
    if (built.error) return ShowError(built.error.field, built.error.message);
    submit.disabled = true;
    try {
      const answer = await Post('/jobs', built.spec, { headers: { 'Idempotency-Key': idempotency_key } });
      const job = ReadJob(answer && answer.job ? answer.job : answer || {});
      status.replaceChildren('Submitted ', h('a', { href: `#/job/${job.id}` }, `#${job.id}`));
      localStorage.setItem(kPresetKey, preset.value);
      idempotency_key = NewKey();
      on_submitted(job);
    } catch (error) {
      if (error instanceof ApiError && error.status >= 400 && error.status < 500 && error.status !== 401) {
        ShowError(error.field, error.message);
      } else {
        context.report(error);
      }
    } finally {
      submit.disabled = false;
    }
  });
  LoadPriors();
}
