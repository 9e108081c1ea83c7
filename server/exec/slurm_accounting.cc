#include "server/exec/slurm_accounting.h"

#include <algorithm>
#include <regex>
#include <sstream>
#include <vector>

namespace needlerl::server {

namespace {

std::vector<std::string> Split(const std::string& line, char sep) {
  std::vector<std::string> fields;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, sep)) fields.push_back(field);
  if (!line.empty() && line.back() == sep) fields.emplace_back();
  return fields;
}

// "0:0" → exit 0, signal 0; "75:0" → 75; "0:9" → signal 9.
void SetExitCode(SlurmFinal& f, const std::string& text) {
  size_t colon = text.find(':');
  if (colon == std::string::npos || colon == 0) return;
  try {
    f.exit_code = std::stoi(text.substr(0, colon));
    f.signal = std::stoi(text.substr(colon + 1));
  } catch (const std::exception&) {
    f.exit_code.reset();
  }
}

// "CANCELLED by 0" → "CANCELLED".
std::string BareState(const std::string& text) { return text.substr(0, text.find(' ')); }

}  // namespace

std::optional<double> ParseSlurmDuration(const std::string& text) {
  static const std::regex kFull(R"(^(?:(\d+)-)?(\d+):(\d{2}):(\d{2})(?:\.(\d+))?$)");
  static const std::regex kShort(R"(^(\d+):(\d{2})(?:\.(\d+))?$)");
  static const std::regex kMinutes(R"(^(\d+)$)");
  std::smatch m;
  if (std::regex_match(text, m, kFull)) {
    double s = (m[1].matched ? std::stod(m[1]) * 86400 : 0) + std::stod(m[2]) * 3600 +
               std::stod(m[3]) * 60 + std::stod(m[4]);
    return m[5].matched ? s + std::stod("0." + m[5].str()) : s;
  }
  if (std::regex_match(text, m, kShort)) {
    double s = std::stod(m[1]) * 60 + std::stod(m[2]);
    return m[3].matched ? s + std::stod("0." + m[3].str()) : s;
  }
  if (std::regex_match(text, m, kMinutes)) return std::stod(m[1]) * 60;
  return std::nullopt;
}

std::optional<int64_t> ParseSlurmBytes(const std::string& text) {
  static const std::regex kSize(R"(^(\d+(?:\.\d+)?)([KMGTP]?)$)");
  std::smatch m;
  if (!std::regex_match(text, m, kSize)) return std::nullopt;
  const std::string units = "KMGTP";
  double bytes = std::stod(m[1]);
  if (m[2].length() > 0) {
    for (size_t i = 0; i <= units.find(m[2].str()[0]); ++i) bytes *= 1024;
  }
  return static_cast<int64_t>(bytes);
}

std::map<std::string, SlurmFinal> ParseSacct(const std::string& out) {
  std::map<std::string, SlurmFinal> jobs;
  std::map<std::string, int64_t> step_rss;  // the peak over a job's steps
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::vector<std::string> f = Split(line, '|');
    if (f.size() < 7 || f[0].empty()) continue;
    const size_t dot = f[0].find('.');
    if (dot != std::string::npos) {
      // A step (1234.batch): only its memory matters.
      if (auto rss = ParseSlurmBytes(f[6])) {
        int64_t& peak = step_rss[f[0].substr(0, dot)];
        peak = std::max(peak, *rss);
      }
      continue;
    }
    SlurmFinal job;
    job.slurm_id = f[0];
    job.name = f[1];
    job.state = BareState(f[2]);
    SetExitCode(job, f[3]);
    if (f[4] != "None assigned") job.node = f[4];
    job.elapsed_s = ParseSlurmDuration(f[5]);
    job.max_rss_bytes = ParseSlurmBytes(f[6]);
    jobs[job.slurm_id] = std::move(job);
  }
  for (const auto& [id, rss] : step_rss) {
    auto it = jobs.find(id);
    if (it != jobs.end())
      it->second.max_rss_bytes = std::max(it->second.max_rss_bytes.value_or(0), rss);
  }
  return jobs;
}

std::optional<SlurmFinal> ParseScontrolJob(const std::string& out) {
  std::map<std::string, std::string> kv;
  std::istringstream in(out.substr(0, out.find('\n')));
  std::string word;
  while (in >> word) {
    size_t eq = word.find('=');
    if (eq != std::string::npos && !kv.count(word.substr(0, eq)))
      kv[word.substr(0, eq)] = word.substr(eq + 1);
  }
  if (!kv.count("JobId") || !kv.count("JobState")) return std::nullopt;
  SlurmFinal job;
  job.slurm_id = kv["JobId"];
  if (kv.count("ArrayJobId") && kv.count("ArrayTaskId"))
    job.slurm_id = kv["ArrayJobId"] + "_" + kv["ArrayTaskId"];
  job.name = kv["JobName"];
  job.state = kv["JobState"];
  SetExitCode(job, kv["ExitCode"]);
  if (kv["NodeList"] != "(null)") job.node = kv["NodeList"];
  job.elapsed_s = ParseSlurmDuration(kv["RunTime"]);
  job.stdout_path = kv["StdOut"];
  return job;
}

std::optional<int64_t> MemoryKillRss(const std::string& output) {
  static const std::regex kKill(R"(exceeded memory limit \((\d+) > (\d+)\))");
  std::optional<int64_t> peak;
  for (auto it = std::sregex_iterator(output.begin(), output.end(), kKill);
       it != std::sregex_iterator(); ++it) {
    peak = std::max(peak.value_or(0), static_cast<int64_t>(std::stoll((*it)[1].str())));
  }
  return peak;
}

SlurmEnd ClassifySlurmEnd(const SlurmFinal& final, bool memory_killed) {
  if (final.state == "OUT_OF_MEMORY" || memory_killed) return SlurmEnd::kOutOfMemory;
  if (final.state == "PREEMPTED" || final.state == "TIMEOUT" || final.state == "NODE_FAIL" ||
      final.state == "BOOT_FAIL" || final.state == "DEADLINE") {
    return SlurmEnd::kInterrupted;
  }
  if (final.exit_code == kExitInterrupted && final.signal == 0) return SlurmEnd::kInterrupted;
  return SlurmEnd::kLost;
}

}  // namespace needlerl::server
