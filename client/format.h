// How `needlerl job` prints what the API answers for a person: times, durations, aligned tables,
// progress, and an ablation's report as Markdown or CSV. Scripts use --json, which prints the
// API's JSON as it came.
//
// Every time goes through TimeSeconds/FormatTime, which read both forms the API may use (Unix
// seconds as a number, or an RFC 3339 string), so a change of the wire format changes nothing
// here.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_CLIENT_FORMAT_H_
#define NEEDLERL_CLIENT_FORMAT_H_

#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace needlerl::client {

// A time of the API as Unix seconds: a number as it is, an RFC 3339 string
// ("2026-12-20T10:00:03.25Z", "...+01:00") converted; nothing for null or anything else.
std::optional<double> TimeSeconds(const nlohmann::json& time);
// The time as local "YYYY-MM-DD HH:MM:SS"; "-" when there is none.
std::string FormatTime(const nlohmann::json& time);
// Seconds as "2h 05m", "3m 07s", "12.3s"; "-" for a negative value.
std::string FormatDuration(double seconds);
// A job's progress as "1200/30000 (4%)", with ", eta 3m 07s" when the API gives one; "-" when
// it has none.
std::string FormatProgress(const nlohmann::json& progress);

// Rows of cells printed as columns aligned on the widest cell, two spaces apart.
class Table {
 public:
  explicit Table(std::vector<std::string> header) : rows_{std::move(header)} {}
  void Add(std::vector<std::string> row) { rows_.push_back(std::move(row)); }
  void Print(std::ostream& out) const;

 private:
  std::vector<std::vector<std::string>> rows_;
};

// An ablation's report (GET /api/v1/jobs/{id}/report) as a Markdown table: per variant the
// peak of the mean success curve, final success and episode length, each mean [95 % CI], and the
// seeds that succeeded of those that ran.
std::string ReportMarkdown(const nlohmann::json& report);
// The same as CSV, one row per variant with each statistic's mean, low and high in columns.
std::string ReportCsv(const nlohmann::json& report);

}  // namespace needlerl::client

#endif  // NEEDLERL_CLIENT_FORMAT_H_
