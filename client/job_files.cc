// `needlerl job download` and `needlerl job report`, and how a dry run's estimate is printed.
#include <cinttypes>
#include <cstdio>
#include <iostream>

#include "base/exit_codes.h"
#include "client/format.h"
#include "client/job_subcommands.h"

namespace needlerl::client {

using nlohmann::json;

namespace {

// Every checkpoint of the job, oldest first, through all pages.
Result<json> Checkpoints(const JobContext& c, int64_t job_id) {
  json rows = json::array();
  for (std::string cursor;;) {
    Result<json> page = c.api.Get(JobPath(job_id, "/checkpoints?limit=1000") +
                                  (cursor.empty() ? "" : "&cursor=" + cursor));
    if (!page.ok()) return page.status();
    for (json& row : (*page)["checkpoints"]) rows.push_back(std::move(row));
    if (!page->value("next_cursor", json()).is_string()) return rows;
    cursor = (*page)["next_cursor"].get<std::string>();
  }
}

// The checkpoint to download: --checkpoint N among the job's, else its final one, else its
// newest (the highest step).
Result<json> ChooseCheckpoint(const JobContext& c, int64_t job_id, const json& rows) {
  if (c.options.checkpoint > 0) {
    for (const json& row : rows) {
      if (row.value("id", int64_t{0}) == c.options.checkpoint) return row;
    }
    return NotFoundError("--checkpoint " + std::to_string(c.options.checkpoint) +
                         ": not a checkpoint of job " + std::to_string(job_id) +
                         " (its checkpoints: needlerl job download " + std::to_string(job_id) +
                         " --list)");
  }
  const json* chosen = nullptr;
  for (const json& row : rows) {
    if (row.value("kind", "") == "final") return row;
    if (!chosen || row.value("step", int64_t{0}) >= chosen->value("step", int64_t{0}))
      chosen = &row;
  }
  if (!chosen) return NotFoundError("job " + std::to_string(job_id) + " has no checkpoint");
  return *chosen;
}

std::string Number(const json& value, const char* format = "%.0f") {
  if (!value.is_number()) return "-";
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, format, value.get<double>());
  return buffer;
}

}  // namespace

int DownloadCheckpoint(const JobContext& c) {
  const int64_t job_id = c.options.ids.at(0);
  Result<json> rows = Checkpoints(c, job_id);
  if (!rows.ok()) return Fail(c, rows.status());
  if (c.options.list_checkpoints) {
    if (c.options.json) {
      std::cout << json{{"checkpoints", *rows}}.dump(2) << "\n";
      return exit_code::kOk;
    }
    Table t({"ID", "STEP", "KIND", "BYTES", "SHA256"});
    for (const json& row : *rows) {
      t.Add({row["id"].dump(), row["step"].dump(), row.value("kind", ""), row["bytes"].dump(),
             row.value("sha256", "")});
    }
    t.Print(std::cout);
    return exit_code::kOk;
  }
  Result<json> row = ChooseCheckpoint(c, job_id, *rows);
  if (!row.ok()) return Fail(c, row.status());
  const int64_t id = row->value("id", int64_t{0});
  const std::string file = !c.options.output.empty()
                               ? c.options.output
                               : "needlerl-job" + std::to_string(job_id) + "-step" +
                                     (*row)["step"].dump() + "-" + row->value("kind", "") + ".ckpt";
  Result<DownloadResult> got =
      c.api.Download("/api/v1/checkpoints/" + std::to_string(id), file, row->value("sha256", ""));
  if (!got.ok()) return Fail(c, got.status());
  if (c.options.json) {
    json out = *row;
    out["file"] = file;
    out["bytes_resumed"] = got->bytes_resumed;
    std::cout << out.dump(2) << "\n";
  } else {
    std::cout << "checkpoint " << id << " (job " << job_id << ", step " << (*row)["step"] << ", "
              << row->value("kind", "") << ") saved to " << file << ": " << got->bytes_total
              << " bytes"
              << (got->bytes_resumed > 0 ? ", resumed after " + std::to_string(got->bytes_resumed)
                                         : std::string())
              << ", sha256 " << got->sha256 << " verified\n";
  }
  return exit_code::kOk;
}

int ShowReport(const JobContext& c) {
  Result<json> report = c.api.Get(JobPath(c.options.ids.at(0), "/report"));
  if (!report.ok()) return Fail(c, report.status());
  if (c.options.json || c.options.format == "json") {
    std::cout << report->dump(2) << "\n";
  } else if (c.options.format == "csv") {
    std::cout << ReportCsv(*report);
  } else {
    std::cout << ReportMarkdown(*report);
  }
  return exit_code::kOk;
}

void PrintDryRun(const json& answer) {
  const json totals = answer.value("totals", json::object());
  const json estimate = answer.value("estimate", json::object());
  std::cout << "dry run (nothing was stored): " << Number(totals.value("runs", json()))
            << " run(s)\n";
  Table runs({"  RUN", "KIND", "VARIANT", "SEED", "ENV STEPS", "UPDATES", "CORE-H", "PRICED FROM"});
  int index = 0;
  for (const json& run : answer.value("runs", json::array())) {
    const json spec = run.value("spec", json::object());
    runs.Add({"  " + std::to_string(index++), run.value("kind", ""),
              spec.value("variant", json("-")).is_string() ? spec.value("variant", "-") : "-",
              spec.contains("seed") ? spec["seed"].dump() : "-",
              Number(run.value("env_steps", json())), Number(run.value("updates", json())),
              Number(json(run.value("core_seconds", 0.0) / 3600), "%.3g"),
              run.value("priced_from", "-")});
  }
  runs.Print(std::cout);
  Table t({"env steps", Number(totals.value("env_steps", json())) + " training, at most " +
                            Number(totals.value("eval_steps", json())) + " in evaluations"});
  t.Add({"updates", Number(totals.value("updates", json()))});
  // "%.3g": a smoke run's 0.000194 core-hours as a paper study's 520.
  t.Add({"estimate", Number(estimate.value("core_hours", json()), "%.3g") + " core-hours (" +
                         FormatDuration(estimate.value("core_seconds", -1.0)) +
                         " of one core) on the daemon's machine; wall " +
                         FormatDuration(estimate.value("wall_s", -1.0)) + " on " +
                         Number(estimate.value("parallel", json())) + " " +
                         estimate.value("parallel_unit", "worker(s)")});
  if (estimate.contains("basis")) t.Add({"measured", estimate.value("basis_text", "")});
  t.Print(std::cout);
}

}  // namespace needlerl::client
