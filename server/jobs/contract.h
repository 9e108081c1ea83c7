// The parts of the API's contract made from the code's own tables, so that they cannot drift:
//   - every job spec's `config` schema (schema/job.common.schema.json, definitions.config), from
//     learner/config.cc's field table with the limits this server adds (SpecLimits);
//   - the job kinds' enum (the same file's definitions.kind) and the OpenAPI document's kind
//     components, from server/store/job_vocab.h's table of kinds;
//   - the OpenAPI document's copy of the job schemas (server/api/openapi.json, the last entries of
//     components/schemas from "JobSpec" on), bundled from schema/*.schema.json so that a saved
//     document resolves without the daemon.
// `needlerl-contract SOURCE_DIR` (server/jobs/contract_main.cc) writes both files; the test
// server.contract_generated runs it with --check, which fails when a committed file differs.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_CONTRACT_H_
#define NEEDLERL_SERVER_CONTRACT_H_

#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "base/status.h"
#include "learner/config.h"
#include "server/jobs/spec.h"

namespace needlerl::server {

// learner::ConfigFieldsJson(defaults) with the ranges this server enforces on a normalized spec:
// a field whose name ends in "steps" at most limits.max_config_steps, checkpoint_every at least
// limits.min_checkpoint_every (what GET /api/v1/info reports as config_fields).
nlohmann::json EnforcedConfigFields(const learner::Config& defaults, const SpecLimits& limits);

// The JSON Schema of a spec's `config`: every field of EnforcedConfigFields with its type and
// range or values, no other field.
nlohmann::ordered_json ConfigSchema(const SpecLimits& limits);

// The job kinds' names (server/store/job_vocab.h), as schema/job.common.schema.json's
// definitions.kind.enum holds them.
nlohmann::ordered_json KindEnum();

// The job schemas (file name → parsed schema/*.schema.json) as OpenAPI components: "JobSpec"
// (one of the kinds, by "kind"), then "JobSpec<Kind>" per job.<kind>.schema.json and
// "JobSpec<Definition>" for each definition of job.common.schema.json they use, their $refs
// rewritten to #/components/schemas/; then the kinds' own components, from the kinds' table:
// "JobKind" (every kind), "JobRunKind" (the kinds a worker runs) and "JobOfKind" (one of
// "<Kind>Job": the kind's constant, its spec and its result).
nlohmann::ordered_json BundledJobSchemas(const std::map<std::string, nlohmann::ordered_json>& docs);

// `openapi_text` (server/api/openapi.json) with the entries of components/schemas from "JobSpec" to
// the end replaced by `components` (appended when there is none), the rest byte for byte. An
// internal error when the text is not such a document.
Result<std::string> SpliceComponents(const std::string& openapi_text,
                                     const nlohmann::ordered_json& components);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_CONTRACT_H_
