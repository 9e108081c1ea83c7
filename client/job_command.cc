// `needlerl job`: dispatch, and the subcommands that are one request each (submit, list, status,
// cancel, retry, delete). The followers (logs, wait) are in job_follow.cc, the files (download,
// report) in job_files.cc.
#include "client/job_command.h"

#include <cstdio>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>

#include "base/exit_codes.h"
#include "client/format.h"
#include "client/job_subcommands.h"

namespace needlerl::client {

using nlohmann::json;

namespace {

// The spec in `file` ("-": standard input), parsed.
Result<json> ReadSpec(const std::string& file) {
  std::string text;
  if (file == "-") {
    text.assign(std::istreambuf_iterator<char>(std::cin), std::istreambuf_iterator<char>());
  } else {
    std::ifstream in(file, std::ios::binary);
    if (!in) return NotFoundError("cannot read the spec file '" + file + "'");
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  const std::string source = file == "-" ? "standard input" : "'" + file + "'";
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    // nlohmann's message after its "[json.exception.parse_error.101] " tag.
    std::string why = e.what();
    why = why.substr(why.find("] ") == std::string::npos ? 0 : why.find("] ") + 2);
    return Status(ErrorCode::kMalformedJson, source + " is not a JSON spec: " + why);
  }
}

// A fresh Idempotency-Key: a retried submission of this command makes one job.
std::string RandomKey() {
  std::ifstream urandom("/dev/urandom", std::ios::binary);
  unsigned char raw[12] = {};
  urandom.read(reinterpret_cast<char*>(raw), sizeof raw);
  std::string key = "needlerl-cli-";
  for (unsigned char b : raw) key += "0123456789abcdef"[b >> 4], key += "0123456789abcdef"[b & 15];
  return key;
}

std::string Text(const json& value) {
  if (value.is_null()) return "-";
  if (value.is_string()) return value.get<std::string>();
  if (value.is_number_float()) {
    char buffer[32];
    std::snprintf(buffer, sizeof buffer, "%.4g", value.get<double>());
    return buffer;
  }
  return value.dump();
}

// The scalar fields of a job's result, "key value" pairs (curves and nested objects left out).
std::string ResultSummary(const json& result) {
  std::string out;
  if (!result.is_object()) return out;
  for (const auto& [key, value] : result.items()) {
    if (value.is_structured() || value.is_null()) continue;
    out += (out.empty() ? "" : ", ") + key + " " + Text(value);
  }
  return out;
}

void PrintJob(const json& job) {
  std::cout << "job " << job.value("id", int64_t{0}) << "  " << job.value("kind", "") << "  "
            << job.value("state", "")
            << (job.value("name", "").empty() ? "" : "  \"" + job.value("name", "") + "\"") << "\n";
  Table t({"  progress", FormatProgress(job.value("progress", json()))});
  t.Add({"  attempts", Text(job.value("attempts", json())) + " of " +
                           Text(job.value("max_attempts", json())) + " (" +
                           Text(job.value("interrupted", json())) + " interrupted)"});
  t.Add({"  created", FormatTime(job.value("created_at", json()))});
  t.Add({"  started", FormatTime(job.value("started_at", json()))});
  std::string finished = FormatTime(job.value("finished_at", json()));
  const auto start = TimeSeconds(job.value("started_at", json()));
  const auto end = TimeSeconds(job.value("finished_at", json()));
  if (start && end) finished += "  (" + FormatDuration(*end - *start) + ")";
  t.Add({"  finished", finished});
  if (job.value("parent_id", json()).is_number()) t.Add({"  parent", Text(job["parent_id"])});
  if (job.contains("depends_on") && !job["depends_on"].empty())
    t.Add({"  depends on", job["depends_on"].dump()});
  if (job.contains("children") && !job["children"].empty()) {
    t.Add({"  children", std::to_string(job["children"].size()) + " (needlerl job list --parent " +
                             Text(job["id"]) + ")"});
  }
  if (const json& e = job.value("error", json()); e.is_object()) {
    t.Add({"  error", e.value("reason", "") + ": " + e.value("message", "")});
  }
  if (const std::string r = ResultSummary(job.value("result", json())); !r.empty()) {
    t.Add({"  result", r});
  }
  t.Print(std::cout);
}

}  // namespace

int Fail(const JobContext& c, const Status& status) {
  std::cerr << c.command << ": " << status.ToString() << "\n";
  return ExitCodeFor(status.code());
}

std::string JobPath(int64_t id, const std::string& rest) {
  return "/api/v1/jobs/" + std::to_string(id) + rest;
}

int ExitCodeOfState(const std::string& state) {
  if (state == "succeeded") return exit_code::kOk;
  if (state == "cancelled") return exit_code::kJobCancelled;
  return exit_code::kJobFailed;
}

std::string EndLine(const json& job) {
  std::string line = "job " + Text(job.value("id", json())) + " " + job.value("state", "");
  if (const json& e = job.value("error", json()); e.is_object()) {
    line += ": " + e.value("reason", "") + ": " + e.value("message", "");
  }
  return line;
}

int SubmitJob(const JobContext& c) {
  Result<json> spec = ReadSpec(c.options.spec_file);
  if (!spec.ok()) return Fail(c, spec.status());
  if (c.options.dry_run) {
    std::string path = "/api/v1/jobs?dry_run=true";
    if (c.options.parallel > 0) path += "&parallel=" + std::to_string(c.options.parallel);
    Result<json> answer = c.api.Post(path, *spec);
    if (!answer.ok()) return Fail(c, answer.status());
    if (c.options.json) {
      std::cout << answer->dump(2) << "\n";
    } else {
      PrintDryRun(*answer);
    }
    return exit_code::kOk;
  }
  const std::string key =
      c.options.idempotency_key.empty() ? RandomKey() : c.options.idempotency_key;
  Result<json> job = c.api.Post("/api/v1/jobs", *spec, {{"Idempotency-Key", key}});
  if (!job.ok()) return Fail(c, job.status());
  const int64_t id = job->value("id", int64_t{0});
  if (c.options.json && !c.options.wait) {
    std::cout << job->dump(2) << "\n";
  } else {
    std::cout << "job " << id << " submitted: " << job->value("kind", "") << ", "
              << job->value("state", "")
              << (job->value("name", "").empty() ? "" : ", \"" + job->value("name", "") + "\"")
              << "\n";
  }
  if (!c.options.wait) return exit_code::kOk;
  std::cout.flush();
  return WaitForJob(c, id);
}

int ListJobs(const JobContext& c) {
  std::string query = "limit=" + std::to_string(c.options.limit);
  if (!c.options.state.empty()) query += "&state=" + c.options.state;
  if (!c.options.kind.empty()) query += "&kind=" + c.options.kind;
  if (c.options.parent > 0) query += "&parent=" + std::to_string(c.options.parent);
  json jobs = json::array();
  json page;
  for (std::string cursor;;) {
    Result<json> answer =
        c.api.Get("/api/v1/jobs?" + query + (cursor.empty() ? "" : "&cursor=" + cursor));
    if (!answer.ok()) return Fail(c, answer.status());
    page = std::move(*answer);
    for (json& job : page["jobs"]) jobs.push_back(std::move(job));
    if (!c.options.all || !page.value("next_cursor", json()).is_string()) break;
    cursor = page["next_cursor"].get<std::string>();
  }
  if (c.options.json) {
    page["jobs"] = jobs;
    if (c.options.all) page["next_cursor"] = page["next_after"] = nullptr;
    std::cout << page.dump(2) << "\n";
    return exit_code::kOk;
  }
  Table t({"ID", "KIND", "STATE", "PROGRESS", "CREATED", "NAME"});
  for (const json& job : jobs) {
    t.Add({Text(job["id"]), job.value("kind", ""), job.value("state", ""),
           FormatProgress(job.value("progress", json())),
           FormatTime(job.value("created_at", json())), job.value("name", "")});
  }
  t.Print(std::cout);
  if (page.value("next_cursor", json()).is_string()) {
    std::cerr << "(more: --all, or --limit above " << c.options.limit << ")\n";
  }
  return exit_code::kOk;
}

int ShowStatus(const JobContext& c) {
  int code = exit_code::kOk;
  for (int64_t id : c.options.ids) {
    Result<json> job = c.api.Get(JobPath(id));
    if (!job.ok()) {
      code = code ? code : Fail(c, job.status());
      continue;
    }
    if (c.options.json) {
      std::cout << job->dump(2) << "\n";
    } else {
      PrintJob(*job);
    }
  }
  return code;
}

int ActOnJobs(const JobContext& c, const std::string& action) {
  int code = exit_code::kOk;
  for (int64_t id : c.options.ids) {
    if (action == "delete") {
      if (Status s = c.api.Delete(JobPath(id)); !s.ok()) {
        code = code ? code : Fail(c, s);
        continue;
      }
      std::cout << (c.options.json ? json{{"id", id}, {"deleted", true}}.dump()
                                   : "job " + std::to_string(id) + " deleted")
                << "\n";
      continue;
    }
    Result<json> job = c.api.Post(JobPath(id, "/" + action));
    if (!job.ok()) {
      code = code ? code : Fail(c, job.status());
      continue;
    }
    if (c.options.json) {
      std::cout << job->dump(2) << "\n";
    } else if (action == "cancel" && job->value("state", "") == "running") {
      std::cout << "job " << id << " cancel requested (it stops at its next episode boundary)\n";
    } else {
      std::cout << "job " << id << " " << (action == "retry" ? "requeued: " : "")
                << job->value("state", "") << "\n";
    }
  }
  return code;
}

int RunJobCommand(const std::string& subcommand, const JobOptions& options) {
  const std::string command = "needlerl job " + subcommand;
  Result<Connection> connection = ResolveConnection(options.url, options.token_file);
  if (!connection.ok()) {
    std::cerr << command << ": " << connection.status().ToString() << "\n";
    return connection.status().code() == ErrorCode::kInvalidArgument &&
                   connection.status().message().rfind("--url", 0) == 0
               ? exit_code::kUsage
               : exit_code::kConfig;
  }
  ApiClient api(*connection);
  const JobContext c{options, api, command};
  static const std::map<std::string, int (*)(const JobContext&)> kCommands = {
      {"submit", SubmitJob},
      {"list", ListJobs},
      {"status", ShowStatus},
      {"logs", ShowLogs},
      {"download", DownloadCheckpoint},
      {"report", ShowReport},
  };
  if (auto it = kCommands.find(subcommand); it != kCommands.end()) return it->second(c);
  if (subcommand == "wait") return WaitForJob(c, options.ids.at(0));
  if (subcommand == "cancel" || subcommand == "retry" || subcommand == "delete") {
    return ActOnJobs(c, subcommand);
  }
  std::cerr << command << ": unknown subcommand\n";
  return exit_code::kUsage;
}

}  // namespace needlerl::client
