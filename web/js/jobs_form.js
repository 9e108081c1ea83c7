// The submit form of the Jobs view: presets prior / target (with a prior picked from finished
// priors) / ablation (variants x seeds). The page does not judge values: it sends the spec as
// typed (integers exactly, spec.js ExactInt; an ablation's seeds as the API reads them, a count
// or a list) and shows the server's validation message next to the field named by error.field,
// until that field is edited.

import { ApiError, Get, Post, StringifyJson } from './api.js';
import { ListFrom, ReadJob } from './model.js';
import { BuildSpec, DescribeSeeds, FieldFor, FormKinds, kFormFields, ShownFields } from './spec.js';
import { h } from './util.js';

const kPresetKey = 'needlerl.preset';
const kFields = kFormFields;
// Three seeds: fewer is a study the compare view warns about.
const kDefaultSeeds = '0, 1, 2';

function Names(list) {
  return ListFrom(list, 'presets', 'variants', 'names')
    .map((item) => (typeof item === 'string' ? item : item && item.name))
    .filter(Boolean);
}

function NewKey() {
  return globalThis.crypto && crypto.randomUUID
    ? crypto.randomUUID()
    : `${Date.now()}-${Math.random().toString(16).slice(2)}`;
}

// A labelled field wrapper with a hint and a slot for the server's message.
function Field(name, label, control, hint) {
  return h(
    'div',
    { class: 'field', dataset: { field: name } },
    h(
      control.id ? 'label' : 'span',
      { for: control.id || undefined, class: 'field-label', id: `label-${name}` },
      label,
    ),
    control,
    hint ? h('small', { class: 'muted', id: `hint-${name}` }, hint) : null,
    h('div', { class: 'field-error', role: 'alert', id: `error-${name}` }),
  );
}

// The form's controls, from the server's vocabulary (GET /api/v1/info), never a copy of it.
function Controls(info) {
  const presets = Names(info.presets);
  const variants = Names(info.variants);
  const preset = h(
    'select',
    { id: 'f-preset' },
    presets.map((p) => h('option', { value: p }, p)),
  );
  // The preset last submitted is the default of the next visit.
  const remembered = localStorage.getItem(kPresetKey);
  preset.value = presets.includes(remembered)
    ? remembered
    : presets.includes('fast')
      ? 'fast'
      : presets[0];
  return {
    // The kinds the server's table lets the form submit, the first checked.
    kind: FormKinds(info.kind_table).map((row, i) =>
      h(
        'label',
        { class: 'radio', title: row.doc || '' },
        h('input', { type: 'radio', name: 'kind', value: row.name, checked: i === 0 }),
        ` ${row.name}`,
      ),
    ),
    name: h('input', { id: 'f-name', type: 'text', placeholder: 'optional' }),
    preset,
    seed: h('input', { id: 'f-seed', type: 'text', inputmode: 'numeric', value: '0' }),
    variant: h(
      'select',
      { id: 'f-variant' },
      variants.map((v) => h('option', { value: v }, v)),
    ),
    prior: h('select', { id: 'f-prior' }),
    // The first two variants of the server's table are the method and its plain baseline.
    variants: variants.map((v, i) =>
      h(
        'label',
        { class: 'check' },
        h('input', { type: 'checkbox', value: v, checked: i < 2 }),
        ` ${v}`,
      ),
    ),
    seeds: h('input', {
      id: 'f-seeds',
      type: 'text',
      value: kDefaultSeeds,
      placeholder: 'e.g. 0, 1, 2',
    }),
    config: h('textarea', { id: 'f-config', rows: '3', placeholder: '{"eval_every": 1000}' }),
  };
}

function Fields(c) {
  return {
    kind: Field(
      'kind',
      'Kind',
      h('div', { class: 'radios', role: 'radiogroup', 'aria-labelledby': 'label-kind' }, c.kind),
    ),
    name: Field('name', 'Name', c.name),
    preset: Field(
      'preset',
      'Preset',
      c.preset,
      'smoke: seconds, fast: a 2-core CPU, paper: the paper',
    ),
    seed: Field('seed', 'Seed', c.seed),
    variant: Field('variant', 'Variant', c.variant),
    prior: Field('prior', 'Prior', c.prior),
    variants: Field(
      'variants',
      'Variants',
      h('div', { class: 'checks', role: 'group', 'aria-labelledby': 'label-variants' }, c.variants),
    ),
    seeds: Field('seeds', 'Seeds', c.seeds, DescribeSeeds(kDefaultSeeds)),
    config: Field('config', 'Overrides (JSON)', c.config),
  };
}

class SubmitForm {
  constructor(container, context, on_submitted) {
    Object.assign(this, { context, on_submitted, key: NewKey(), priors_serial: 0 });
    this.c = Controls(context.info() || {});
    this.fields = Fields(this.c);
    this.preview = h('pre', {
      class: 'spec-preview',
      id: 'spec-preview',
      tabindex: '0',
      'aria-label': 'the spec to submit',
    });
    this.form_error = h('div', {
      class: 'field-error form-error',
      role: 'alert',
      id: 'error-form',
    });
    this.status = h('div', { class: 'submit-status', role: 'status', id: 'submit-status' });
    this.submit = h('button', { type: 'submit', id: 'submit-job' }, 'Submit');
    this.form = h(
      'form',
      { id: 'submit-form', novalidate: true, 'aria-labelledby': 'submit-heading' },
      h('h2', { id: 'submit-heading' }, 'Submit a job'),
      kFields.map((f) => this.fields[f]),
      this.form_error,
      h('details', {}, h('summary', {}, 'spec'), this.preview),
      h('div', { class: 'submit-row' }, this.submit, this.status),
    );
    container.append(this.form);
    this.form.addEventListener('input', (event) => this.OnInput(event));
    this.form.addEventListener('change', (event) => this.OnChange(event));
    this.form.addEventListener('submit', (event) => this.OnSubmit(event));
    this.LoadPriors();
  }

  Kind() {
    return this.form.querySelector('input[name=kind]:checked')?.value ?? '';
  }

  // The checked kind's row of the server's kind table.
  Row() {
    return FormKinds(this.context.info()?.kind_table).find((row) => row.name === this.Kind());
  }

  Values() {
    const c = this.c;
    return {
      kind: this.Kind(),
      name: c.name.value,
      preset: c.preset.value,
      seed: c.seed.value,
      variant: c.variant.value,
      prior: c.prior.value,
      seeds: c.seeds.value,
      overrides: c.config.value,
      variants: c.variants
        .map((l) => l.firstChild)
        .filter((b) => b.checked)
        .map((b) => b.value),
    };
  }

  // The controls of a field that carry aria-invalid and point at its message.
  Controls(field) {
    return [...this.fields[field].querySelectorAll('input, select, textarea')];
  }

  // Clears the message of one field (or, with none, of every field and the form's own).
  ClearErrors(field = null) {
    const scope = field ? this.fields[field] : this.form;
    for (const el of scope.querySelectorAll('.field-error')) el.textContent = '';
    if (!field) this.form_error.textContent = '';
    for (const el of field ? [scope] : scope.querySelectorAll('.field.invalid'))
      el.classList.remove('invalid');
    for (const el of scope.querySelectorAll('[aria-invalid]')) {
      el.removeAttribute('aria-invalid');
      el.removeAttribute('aria-describedby');
    }
  }

  ShowError(field, message) {
    const at = FieldFor(field, ShownFields(this.Row()));
    const slot = at ? this.fields[at].querySelector('.field-error') : this.form_error;
    slot.textContent = message;
    if (!at) return;
    this.fields[at].classList.add('invalid');
    for (const control of this.Controls(at)) {
      control.setAttribute('aria-invalid', 'true');
      control.setAttribute('aria-describedby', slot.id);
    }
    (this.Controls(at)[0] || slot).focus?.();
  }

  Update() {
    const shown = ShownFields(this.Row());
    for (const f of kFields) this.fields[f].hidden = !shown.includes(f);
    const built = BuildSpec(this.Values(), this.Row());
    this.preview.textContent = built.spec ? StringifyJson(built.spec, 2) : built.error.message;
    this.fields.seeds.querySelector('small').textContent = DescribeSeeds(this.c.seeds.value);
    this.key = NewKey();
  }

  // An edit clears that field's message: it answered what the server said.
  OnInput(event) {
    const field = event.target.closest('.field')?.dataset.field;
    if (field && this.fields[field].classList.contains('invalid')) this.ClearErrors(field);
    this.Update();
  }

  OnChange(event) {
    if (event.target.name === 'kind') {
      this.ClearErrors();
      this.LoadPriors();
    } else {
      this.OnInput(event);
    }
    this.Update();
  }

  async LoadPriors() {
    const serial = ++this.priors_serial;
    const options = [
      h(
        'option',
        { value: '' },
        (this.Row()?.required || []).includes('prior')
          ? '— pick a finished prior —'
          : 'train its own prior',
      ),
    ];
    try {
      const answer = await Get('/jobs', {
        query: { kind: 'prior', state: 'succeeded', limit: 100 },
      });
      for (const job of ListFrom(answer, 'jobs').map(ReadJob)) {
        const peak =
          job.peak_success !== null ? ` · peak ${(100 * job.peak_success).toFixed(0)} %` : '';
        options.push(
          h(
            'option',
            { value: String(job.id) },
            `#${job.id}${job.name ? ` ${job.name}` : ''} · ${job.preset || 'prior'} · seed ${job.seed}${peak}`,
          ),
        );
      }
    } catch (error) {
      this.context.report(error);
    }
    if (serial !== this.priors_serial) return; // a newer load is under way
    // Keep what the user picked meanwhile.
    const chosen = this.c.prior.value;
    this.c.prior.replaceChildren(...options);
    if ([...this.c.prior.options].some((o) => o.value === chosen)) this.c.prior.value = chosen;
    this.Update();
  }

  async OnSubmit(event) {
    event.preventDefault();
    this.ClearErrors();
    this.status.textContent = '';
    const built = BuildSpec(this.Values(), this.Row());
    if (built.error) return this.ShowError(built.error.field, built.error.message);
    this.submit.disabled = true;
    try {
      const answer = await Post('/jobs', built.spec, { headers: { 'Idempotency-Key': this.key } });
      const job = ReadJob(answer && answer.job ? answer.job : answer || {});
      this.status.replaceChildren('Submitted ', h('a', { href: `#/job/${job.id}` }, `#${job.id}`));
      localStorage.setItem(kPresetKey, this.c.preset.value);
      this.key = NewKey();
      this.on_submitted(job);
    } catch (error) {
      if (
        error instanceof ApiError &&
        error.status >= 400 &&
        error.status < 500 &&
        error.status !== 401
      )
        this.ShowError(error.field, error.message);
      else this.context.report(error);
    } finally {
      this.submit.disabled = false;
    }
  }
}

export function MountSubmitForm(container, context, on_submitted) {
  return new SubmitForm(container, context, on_submitted);
}
