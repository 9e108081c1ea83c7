// The dashboard's questions about a job's kind (model.js), answered from the server's kind table
// (GET /api/v1/info's kind_table) by each row's properties: under renamed kinds and a kind the
// table does not list, as the server's own rows would read.

import assert from 'node:assert/strict';
import { afterEach, test } from 'node:test';

import {
  EvaluationKinds,
  HasEpisodes,
  IsEvaluation,
  IsStudy,
  KindRow,
  LearnsFromPrior,
  LineageOf,
  ReadJob,
  Trains,
  UseKindTable,
} from '../../web/js/model.js';

// Rows shaped as the server's (server/store/job_vocab.h kJobKinds), under other names.
const kTable = [
  { name: 'pretrain', stage: 'prior', inputs: 'none', counts_steps: true, result: 'PriorResult' },
  {
    name: 'finetune',
    stage: 'target',
    inputs: 'prior',
    counts_steps: true,
    result: 'TargetResult',
  },
  { name: 'sweep', stage: '', inputs: 'children', counts_steps: false, result: 'AblationResult' },
  {
    name: 'assess',
    stage: 'eval',
    inputs: 'checkpoint',
    counts_steps: false,
    result: 'EvalResult',
  },
];

// What the predicates say of a job of `kind`.
const Answers = (kind) => {
  const job = { kind };
  return {
    study: IsStudy(job),
    trains: Trains(job),
    evaluation: IsEvaluation(job),
    from_prior: LearnsFromPrior(job),
  };
};

afterEach(() => UseKindTable(null));

test("a kind's questions are answered by its row, whatever its name", () => {
  UseKindTable(kTable);
  const no = { study: false, trains: false, evaluation: false, from_prior: false };
  assert.deepEqual(Answers('pretrain'), { ...no, trains: true });
  assert.deepEqual(Answers('finetune'), { ...no, trains: true, from_prior: true });
  assert.deepEqual(Answers('sweep'), { ...no, study: true });
  assert.deepEqual(Answers('assess'), { ...no, evaluation: true });
  assert.deepEqual(EvaluationKinds(), ['assess']);
  assert.equal(KindRow({ kind: 'sweep' }), kTable[2]);
  // The names the server uses today mean nothing to a table that does not list them.
  for (const kind of ['prior', 'target', 'ablation', 'eval']) assert.deepEqual(Answers(kind), no);
});

test("a job's success, episodes and lineage follow its kind's row", () => {
  UseKindTable(kTable);
  const assess = ReadJob({
    id: 5,
    kind: 'assess',
    state: 'succeeded',
    spec: { checkpoint: 3, record_episodes: 1 },
    result: { success_rate: 0.75 },
  });
  assert.equal(assess.eval_success, 0.75);
  assert.equal(HasEpisodes(assess), true);
  const finetune = ReadJob({
    id: 6,
    kind: 'finetune',
    state: 'waiting',
    spec: { prior: { job: 2 } },
  });
  assert.deepEqual(LineageOf(finetune), [{ label: 'prior', job: 2 }]);
  const pretrain = ReadJob({ id: 7, kind: 'pretrain', spec: { prior: { job: 2 } } });
  assert.deepEqual(LineageOf(pretrain), [], 'a kind without a prior input has no prior lineage');
});

test('a kind the table does not list is a generic job; no table, no kinds', () => {
  UseKindTable(kTable);
  const job = ReadJob({
    id: 8,
    kind: 'mystery',
    state: 'succeeded',
    spec: { prior: { job: 2 }, record_episodes: 3 },
    result: { success_rate: 0.5, peak_success: 0.25 },
  });
  assert.equal(KindRow(job), null);
  assert.deepEqual(Answers('mystery'), {
    study: false,
    trains: false,
    evaluation: false,
    from_prior: false,
  });
  assert.equal(job.eval_success, null);
  assert.equal(job.peak_success, 0.25);
  assert.equal(HasEpisodes(job), false);
  assert.deepEqual(LineageOf(job), []);
  for (const table of [null, undefined, {}, 'sweep', [null, { inputs: 'children' }]]) {
    UseKindTable(table);
    assert.deepEqual(EvaluationKinds(), [], JSON.stringify(table));
    assert.equal(IsStudy({ kind: 'sweep' }), false, JSON.stringify(table));
  }
});
