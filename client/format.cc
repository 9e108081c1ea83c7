#include "client/format.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <regex>
#include <sstream>

namespace needlerl::client {

using nlohmann::json;

namespace {

// "2026-12-20T10:00:03[.25](Z|+01:00|-0500)" as Unix seconds (RFC 3339; a space for the T, and
// lowercase t and z, as RFC 3339 allows).
std::optional<double> ParseRfc3339(const std::string& text) {
  static const std::regex kTime(
      R"((\d{4})-(\d{2})-(\d{2})[Tt ](\d{2}):(\d{2}):(\d{2})(\.\d+)?([Zz]|([+-])(\d{2}):?(\d{2})))");
  std::smatch m;
  if (!std::regex_match(text, m, kTime)) return std::nullopt;
  std::tm tm{};
  tm.tm_year = std::stoi(m[1]) - 1900;
  tm.tm_mon = std::stoi(m[2]) - 1;
  tm.tm_mday = std::stoi(m[3]);
  tm.tm_hour = std::stoi(m[4]);
  tm.tm_min = std::stoi(m[5]);
  tm.tm_sec = std::stoi(m[6]);
  double seconds = static_cast<double>(timegm(&tm));
  if (m[7].matched) seconds += std::stod("0" + m[7].str());
  if (m[9].matched) {
    const double offset = std::stoi(m[10]) * 3600.0 + std::stoi(m[11]) * 60.0;
    seconds -= m[9] == "+" ? offset : -offset;
  }
  return seconds;
}

// A statistic {"mean", "ci95": [low, high], "n"} of the report as "0.85 [0.71, 0.99]".
std::string MeanCi(const json& stat, int digits = 2) {
  if (!stat.is_object() || !stat.value("mean", json()).is_number()) return "-";
  char buffer[96];
  const double mean = stat["mean"].get<double>();
  const json ci = stat.value("ci95", json());
  if (ci.is_array() && ci.size() == 2 && ci[0].is_number() && ci[1].is_number()) {
    std::snprintf(buffer, sizeof buffer, "%.*f [%.*f, %.*f]", digits, mean, digits,
                  ci[0].get<double>(), digits, ci[1].get<double>());
  } else {
    std::snprintf(buffer, sizeof buffer, "%.*f", digits, mean);
  }
  return buffer;
}

// The statistics both report forms print, by their key in a variant's row.
constexpr const char* kReportStats[] = {"peak_of_mean_success", "final_success",
                                        "mean_episode_length"};

std::string Cell(const json& value) {
  if (value.is_null()) return "";
  if (value.is_string()) return value.get<std::string>();
  return value.dump();
}

// A CSV field, quoted when it holds a comma, quote or newline.
std::string Csv(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

}  // namespace

std::optional<double> TimeSeconds(const json& time) {
  if (time.is_number()) return time.get<double>();
  if (time.is_string()) return ParseRfc3339(time.get<std::string>());
  return std::nullopt;
}

std::string FormatTime(const json& time) {
  const std::optional<double> seconds = TimeSeconds(time);
  if (!seconds) return "-";
  const std::time_t t = static_cast<std::time_t>(std::floor(*seconds));
  std::tm local{};
  localtime_r(&t, &local);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%d %H:%M:%S", &local);
  return buffer;
}

std::string FormatDuration(double seconds) {
  if (seconds < 0 || !std::isfinite(seconds)) return "-";
  char buffer[48];
  const auto whole = static_cast<long long>(std::llround(seconds));
  if (seconds < 60) {
    std::snprintf(buffer, sizeof buffer, "%.1fs", seconds);
  } else if (whole < 3600) {
    std::snprintf(buffer, sizeof buffer, "%lldm %02llds", whole / 60, whole % 60);
  } else {
    std::snprintf(buffer, sizeof buffer, "%lldh %02lldm", whole / 3600, whole / 60 % 60);
  }
  return buffer;
}

std::string FormatProgress(const json& progress) {
  if (!progress.is_object()) return "-";
  const json done = progress.value("steps_done", json()),
             total = progress.value("steps_total", json());
  if (!done.is_number_integer() || !total.is_number_integer() || total.get<int64_t>() <= 0) {
    return "-";
  }
  const int64_t d = done.get<int64_t>(), t = total.get<int64_t>();
  std::string out = std::to_string(d) + "/" + std::to_string(t) + " (" +
                    std::to_string(std::min<int64_t>(100, d * 100 / t)) + "%)";
  const json eta = progress.value("eta_s", json());
  if (eta.is_number()) out += ", eta " + FormatDuration(eta.get<double>());
  return out;
}

void Table::Print(std::ostream& out) const {
  std::vector<size_t> width;
  for (const auto& row : rows_) {
    width.resize(std::max(width.size(), row.size()));
    for (size_t i = 0; i < row.size(); ++i) width[i] = std::max(width[i], row[i].size());
  }
  for (const auto& row : rows_) {
    std::string line;
    for (size_t i = 0; i < row.size(); ++i) {
      line += row[i];
      if (i + 1 < row.size()) line += std::string(width[i] - row[i].size() + 2, ' ');
    }
    out << line << "\n";
  }
}

std::string ReportMarkdown(const json& report) {
  std::ostringstream out;
  out << "Study " << Cell(report.value("job_id", json())) << " ("
      << Cell(report.value("state", json())) << "): " << Cell(report.value("finished", json()))
      << " of " << Cell(report.value("total", json())) << " runs finished; "
      << "mean [95 % CI] over seeds, on test episodes\n\n";
  out << "| variant | seeds | peak of mean success | at step | final success | "
         "episode length |\n| --- | --- | --- | --- | --- | --- |\n";
  const json variants = report.value("variants", json::object());
  for (const auto& [name, row] : variants.items()) {
    const json peak = row.value("peak_of_mean_success", json());
    out << "| " << name << " | " << Cell(row.value("succeeded", json())) << "/"
        << Cell(row.value("runs", json())) << " | " << MeanCi(peak) << " | "
        << (peak.is_object() ? Cell(peak.value("step", json())) : "") << " | "
        << MeanCi(row.value("final_success", json())) << " | "
        << MeanCi(row.value("mean_episode_length", json()), 1) << " |\n";
  }
  return out.str();
}

std::string ReportCsv(const json& report) {
  std::ostringstream out;
  out << "variant,runs,succeeded,peak_step";
  for (const char* stat : kReportStats) {
    out << "," << stat << "_mean," << stat << "_ci95_low," << stat << "_ci95_high";
  }
  out << "\n";
  const json variants = report.value("variants", json::object());
  for (const auto& [name, row] : variants.items()) {
    const json peak = row.value("peak_of_mean_success", json());
    out << Csv(name) << "," << Cell(row.value("runs", json())) << ","
        << Cell(row.value("succeeded", json())) << ","
        << (peak.is_object() ? Cell(peak.value("step", json())) : "");
    for (const char* stat : kReportStats) {
      const json s = row.value(stat, json());
      const json ci = s.is_object() ? s.value("ci95", json()) : json();
      const bool has_ci = ci.is_array() && ci.size() == 2;
      out << "," << (s.is_object() ? Cell(s.value("mean", json())) : "") << ","
          << (has_ci ? Cell(ci[0]) : "") << "," << (has_ci ? Cell(ci[1]) : "");
    }
    out << "\n";
  }
  return out.str();
}

}  // namespace needlerl::client
