// The read-side routes of the API: metrics (downsampled), event streams, checkpoints, reports,
// episodes, info and health (see http_api.h; /metrics is in http_prometheus.cc).
#include <httplib.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "learner/config.h"
#include "learner/metric_names.h"
#include "learner/variants.h"
#include "server/api/http_api.h"
#include "server/api/http_pages.h"
#include "server/api/http_util.h"
#include "server/common/files.h"
#include "server/common/timestamp.h"
#include "server/exec/attempt.h"
#include "server/exec/executor.h"
#include "server/http/http_semantics.h"
#include "server/http/httplib_adapter.h"
#include "server/jobs/contract.h"
#include "server/jobs/json_schema.h"
#include "server/jobs/report.h"
#include "server/store/job_vocab.h"
#include "sim/env.h"

namespace needlerl::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Page sizes (default, maximum) of the lists: checkpoint rows are small, recorded episodes are
// whole trajectories.
constexpr int kCheckpointsPage = 100, kCheckpointsPageMax = 1000;
constexpr int kEpisodesPage = 20, kEpisodesPageMax = 100;

std::vector<std::string> SplitNames(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (!name.empty()) out.push_back(name);
  }
  return out;
}

}  // namespace

void Api::JobMetrics(const httplib::Request& req, httplib::Response& res) {
  Job job = MustGetJob(store_, req);
  int64_t from = QueryInt(req, "from", 0, INT64_MAX).value_or(0);
  int64_t to = QueryInt(req, "to", 0, INT64_MAX).value_or(INT64_MAX);
  int max_points = static_cast<int>(QueryInt(req, "max_points", 2, 100000).value_or(1000));
  std::vector<std::string> names = req.has_param("names") ? SplitNames(req.get_param_value("names"))
                                                          : store_.results().MetricNames(job.id);
  json series = json::object();
  bool downsampled = false;
  for (const std::string& name : names) {
    ResultStore::Downsampled sampled =
        store_.results().DownsampledSeries(job.id, name, from, to, max_points);
    downsampled = downsampled || sampled.downsampled;
    json points = json::array();
    for (auto [s, v] : sampled.points) points.push_back({s, v});
    series[name] = std::move(points);
  }
  SendJson(res, 200,
           {{"job_id", job.id},
            {"series", series},
            {"downsampled", downsampled},
            {"max_points", max_points}});
}

void Api::JobCurves(const httplib::Request& req, httplib::Response& res) {
  Job job = MustGetJob(store_, req);
  if (job.kind != job_kind::kAblation) {
    throw ApiError(ErrorCode::kNotAnAblation, "job " + std::to_string(job.id) + " is a " +
                                                  job.kind + " job; curves exist for ablations");
  }
  const int max_points = static_cast<int>(QueryInt(req, "max_points", 2, 100000).value_or(1000));
  const bool named = req.has_param("names");
  const std::vector<std::string> asked =
      named ? SplitNames(req.get_param_value("names")) : std::vector<std::string>{};
  JobFilter filter;
  filter.parent_id = job.id;
  filter.kind = std::string(job_kind::kTarget);
  filter.limit = 10000;
  std::vector<Job> children = store_.queue().List(filter);
  std::sort(children.begin(), children.end(),
            [](const Job& a, const Job& b) { return a.id < b.id; });
  // Every run's series of the names asked (all of them by default), and the names any run has.
  std::set<std::string> all_names;
  json runs = json::array();
  for (const Job& child : children) {
    const std::vector<std::string> names = store_.results().MetricNames(child.id);
    all_names.insert(names.begin(), names.end());
    json series = json::object();
    for (const std::string& name : named ? asked : names) {
      json points = json::array();
      for (auto [s, v] :
           store_.results().DownsampledSeries(child.id, name, 0, INT64_MAX, max_points).points)
        points.push_back({s, v});
      series[name] = std::move(points);
    }
    runs.push_back({{"id", child.id},
                    {"variant", child.spec.value("variant", "")},
                    {"seed", child.spec.value("seed", json())},
                    {"state", child.state},
                    {"series", std::move(series)}});
  }
  SendJson(res, 200,
           {{"job_id", job.id}, {"names", all_names}, {"max_points", max_points}, {"runs", runs}});
}

void Api::JobCheckpoints(const httplib::Request& req, httplib::Response& res) {
  Job job = MustGetJob(store_, req);
  const PageRequest page = ReadPage(req, kCheckpointsPage, kCheckpointsPageMax);
  // One more than the page, to know whether a next page exists.
  std::vector<CheckpointRow> rows =
      store_.results().Checkpoints(job.id, page.after.value_or(0), page.limit + 1);
  std::optional<int64_t> last;
  if (rows.size() > static_cast<size_t>(page.limit)) {
    rows.pop_back();
    last = rows.back().id;
  }
  json list = json::array();
  for (const CheckpointRow& c : rows) {
    json item = CheckpointRowJson(c);
    item["created_at"] = Rfc3339(c.created_at);
    item["url"] = "/api/v1/checkpoints/" + std::to_string(c.id);
    list.push_back(std::move(item));
  }
  json next = NextPage(req, res, last);
  SendJson(res, 200, {{"checkpoints", list}, {"next_cursor", next}});
}

void Api::DownloadCheckpoint(const httplib::Request& req, httplib::Response& res) {
  int64_t id = PathId(req);
  auto row = store_.results().GetCheckpoint(id);
  if (!row)
    throw ApiError(ErrorCode::kNotFound, "checkpoint " + std::to_string(id) + " does not exist");
  // A checkpoint's bytes never change: its SHA-256 is a strong validator, checked before the
  // file is read.
  const std::string etag = StrongETag(row->sha256);
  res.set_header("Accept-Ranges", "bytes");
  if (NotModified(req, res, etag)) return;
  // Checked against its recorded sha256 on every read: a file changed on disk is refused (500
  // checkpoint_corrupt), never served.
  Result<std::string> bytes = ReadCheckpointFile(options_.data_dir, *row);
  if (!bytes.ok()) throw ApiError(bytes.status());
  // The file's SHA-256 as the JSON listing has it (hex) and as RFC 9530 says (base64).
  res.set_header("X-Checkpoint-Sha256", row->sha256);
  if (const std::string digest = ReprDigestSha256(row->sha256); !digest.empty()) {
    res.set_header("Repr-Digest", digest);
  }
  // One range of the file (a resumed download), or all of it (see http_semantics.h); with
  // If-Range, the range only of this very file (a strong match), else all of it.
  std::string range_field = req.get_header_value(kRangeField);
  if (req.has_header("If-Range") && req.get_header_value("If-Range") != etag) range_field.clear();
  const RangeRequest range = ParseRange(range_field, bytes->size());
  if (range.kind == RangeRequest::kUnsatisfiable) {
    res.set_header("Content-Range", ContentRange(range, bytes->size()));
    throw ApiError(ErrorCode::kRangeNotSatisfiable,
                   "Range: \"" + BriefText(range_field) + "\" selects no byte of checkpoint " +
                       std::to_string(id) + " (" + std::to_string(bytes->size()) + " bytes)",
                   "Range");
  }
  res.set_header("Content-Disposition",
                 "attachment; filename=\"needlerl-job" + std::to_string(row->job_id) + "-step" +
                     std::to_string(row->step) + "-" + row->kind + ".ckpt\"");
  res.status = 200;
  if (range.kind == RangeRequest::kPartial) {
    res.status = 206;
    res.set_header("Content-Range", ContentRange(range, bytes->size()));
    *bytes = bytes->substr(range.first, range.last - range.first + 1);
  }
  res.set_content(std::move(*bytes), "application/octet-stream");
}

void Api::JobReport(const httplib::Request& req, httplib::Response& res) {
  Job job = MustGetJob(store_, req);
  if (job.kind != job_kind::kAblation) {
    throw ApiError(ErrorCode::kNotAnAblation, "job " + std::to_string(job.id) + " is a " +
                                                  job.kind + " job; reports exist for ablations");
  }
  JobFilter filter;
  filter.parent_id = job.id;
  filter.limit = 10000;
  json report = AblationReport(store_.queue().List(filter));
  report["job_id"] = job.id;
  report["state"] = job.state;
  // The paper's numbers, for the dashboard's table to set beside ours.
  report["paper"] = {{"seeds", learner::kPaperSeeds}, {"results", learner::PaperResultsJson()}};
  SendJson(res, 200, report);
}

void Api::JobEpisodes(const httplib::Request& req, httplib::Response& res) {
  Job job = MustGetJob(store_, req);
  const PageRequest page = ReadPage(req, kEpisodesPage, kEpisodesPageMax);
  std::vector<ResultStore::RecordingRow> rows =
      store_.results().Recordings(job.id, page.after.value_or(0), page.limit + 1);
  std::optional<int64_t> last;
  if (rows.size() > static_cast<size_t>(page.limit)) {
    rows.pop_back();
    last = rows.back().id;
  }
  json list = json::array();
  for (const ResultStore::RecordingRow& r : rows) list.push_back(json::parse(r.data));
  json next = NextPage(req, res, last);
  SendJson(res, 200, {{"job_id", job.id}, {"episodes", list}, {"next_cursor", next}});
}

namespace {

// The tasks as the learner sees them: the scene observation's layout (from the sim, so it cannot
// drift), goals, action, step limit and success threshold.
json TasksInfo() {
  json layout = json::array();
  for (const sim::ObsField& f : sim::ObservationLayout()) {
    layout.push_back({{"name", f.name}, {"offset", f.offset}, {"size", f.size}});
  }
  auto task = [&](sim::TaskKind kind, std::string_view name, std::string_view stage,
                  std::string_view achieved, json desired) {
    sim::TaskConfig c = sim::DefaultTaskConfig(kind);
    return json{{"name", name},
                {"stage", stage},
                {"observation", {{"size", sim::kObsDim}, {"fields", layout}}},
                {"achieved_goal", achieved},
                {"desired_goals", std::move(desired)},
                {"goal_size", sim::kGoalDim},
                {"action",
                 {{"size", sim::kActionDim},
                  {"bound", sim::kActionBound},
                  {"fields", {"dx", "dy", "dz", "dyaw", "jaw"}}}},
                {"max_steps", c.max_steps},
                {"success_threshold_m", c.success_threshold_m},
                {"step_s", sim::StepDurationS()}};
  };
  return json::array(
      {task(sim::TaskKind::kNeedleReach, "NeedleReach", "prior", "tip_pos", {"g1_needle_point"}),
       task(sim::TaskKind::kNeedlePickAndPlace, "NeedlePickAndPlace", "target", "needle_point",
            {"g1_needle_point", "g2_place"})});
}

// Every metric a run may emit (learner/metric_names.h): name, unit, what it measures.
json MetricsInfo() {
  json rows = json::array();
  for (const learner::MetricInfo& m : learner::Metrics()) {
    rows.push_back({{"name", m.name}, {"unit", m.unit}, {"doc", m.doc}});
  }
  return rows;
}

// Every job kind (server/store/job_vocab.h) with what its schema allows and requires, so that a
// client builds its form from them, and what its job is (its inputs, whether it counts steps, its
// result's component), so that a client shows a job by its kind's row.
json KindTable() {
  json rows = json::array();
  for (const JobKind& kind : kJobKinds) {
    const std::string schema = kind.schema();
    json fields = json::array();
    for (const auto& [name, property] : SchemaValue(schema, "/properties").items()) {
      fields.push_back(name);
    }
    rows.push_back({{"name", kind.name},
                    {"stage", kind.stage},
                    {"inputs", InputsName(kind.inputs)},
                    {"runs", kind.runs()},
                    {"counts_steps", kind.counts_steps},
                    {"result", kind.result},
                    {"schema", schema},
                    {"fields", std::move(fields)},
                    {"required", SchemaValue(schema, "/required")},
                    {"doc", kind.doc}});
  }
  return rows;
}

// The variants' names (learner/variants.h), in table order.
json VariantNames() {
  json names = json::array();
  for (const learner::Variant& v : learner::Variants()) names.push_back(v.name);
  return names;
}

}  // namespace

void Api::Info(const httplib::Request&, httplib::Response& res) {
  static constexpr std::string_view kCommon = "job.common.schema.json",
                                    kAblation = "job.ablation.schema.json",
                                    kEval = "job.eval.schema.json";
  const SpecLimits& l = options_.limits;
  json info = {{"version", kServerVersion},
               {"kinds", std::vector<std::string>(kJobKindNames.begin(), kJobKindNames.end())},
               {"kind_table", KindTable()},
               {"tasks", TasksInfo()},
               {"variants", VariantNames()},
               {"variant_table", learner::VariantsJson()},
               {"metrics", MetricsInfo()},
               {"config_fields", EnforcedConfigFields(*learner::Preset("fast", "prior"), l)},
               {"presets", std::vector<std::string>(learner::PresetNames().begin(),
                                                    learner::PresetNames().end())},
               {"grasp_modes", std::vector<std::string>(sim::GraspModeNames().begin(),
                                                        sim::GraspModeNames().end())},
               {"limits",
                {{"body_bytes", options_.body_limit},
                 {"name_chars", SchemaValue(kCommon, "/definitions/name/maxLength")},
                 {"depends_on", SchemaValue(kCommon, "/definitions/depends_on/maxItems")},
                 {"variants_x_seeds", l.max_runs},
                 {"seeds", SchemaValue(kAblation, "/properties/seeds/oneOf/1/maxItems")},
                 {"eval_episodes", SchemaValue(kEval, "/properties/episodes/maximum")},
                 {"record_episodes", SchemaValue(kEval, "/properties/record_episodes/maximum")},
                 {"config_steps", l.max_config_steps},
                 {"checkpoint_every", l.min_checkpoint_every}}},
               {"workers", workers_ ? workers_->size() : 0},
               {"executor", workers_ ? workers_->name() : "none"},
               {"auth", !options_.token.empty()}};
  SendJson(res, 200, info);
}

// The JSON Schemas every submitted spec is checked against (server/jobs/json_schema.h), as compiled
// into this binary; a schema's $id ends in its name, so a client resolves "$ref"s against them.
void Api::ListSchemas(const httplib::Request&, httplib::Response& res) {
  json names = json::array();
  for (const EmbeddedSchema& s : EmbeddedSchemas()) names.push_back(s.name);
  SendJson(res, 200, {{"schemas", names}, {"kinds", SchemaKinds()}});
}

void Api::GetSchema(const httplib::Request& req, httplib::Response& res) {
  const EmbeddedSchema* schema = FindSchema(req.matches[1].str());
  if (!schema) {
    throw ApiError(
        ErrorCode::kNotFound,
        "no schema " + BriefText(req.matches[1].str()) + "; GET /api/v1/schemas lists them",
        "name");
  }
  // The same bytes for the life of this binary: revalidated by ETag, never stale.
  res.set_header("Cache-Control", "no-cache");
  if (NotModified(req, res, StrongETag(Sha256Hex(schema->text)))) return;
  res.set_content(std::string(schema->text), "application/schema+json");
}

void Api::Health(const httplib::Request&, httplib::Response& res) {
  bool ok = false;
  std::string detail;
  try {
    store_.queue().CountByState();
    ok = true;
  } catch (const std::exception& e) {
    detail = e.what();
  }
  if (!ok) throw ApiError(ErrorCode::kStorageError, "database check failed: " + detail);
  // A data directory that cannot take writes: alive and readable, but degraded: 503 in the
  // error shape, with why and for how long; a monitor's check fails until it takes writes again.
  store_.health().Probe();
  if (const auto degraded = store_.health().degraded()) {
    res.set_header("Retry-After", "30");
    const auto seconds = static_cast<int64_t>(NowSeconds() - degraded->since);
    SetError(res, 503,
             Status(degraded->fault.code(), "store degraded for " + std::to_string(seconds) +
                                                " s: the data directory cannot take writes (" +
                                                degraded->fault.message() +
                                                "); jobs wait, submissions are refused"));
    return;
  }
  SendJson(res, 200, {{"ok", true}, {"db", "ok"}, {"version", kServerVersion}});
}

}  // namespace needlerl::server
