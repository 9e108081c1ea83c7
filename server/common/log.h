// The daemon's log: leveled lines on stderr through spdlog (Debian's libspdlog), as text or as
// one JSON object per line, with structured fields.
//
//   log::Info("job submitted", {{"job", 7}, {"kind", "prior"}, {"parent", nullptr}});
//   text: 2025-01-02T03:04:05.678Z info job submitted job=7 kind=prior parent=null
//   json: {"ts":"2025-01-02T03:04:05.678Z","level":"info","msg":"job submitted","job":7,...}
//
// Text values are written bare when they hold no space, quote or '=', else as JSON strings, so
// a line splits on spaces back into key=value pairs (logfmt). When stderr is journald's stream
// (systemd's $JOURNAL_STREAM names it), every line starts with its syslog priority ("<6>"),
// which journald takes off and keeps as the entry's PRIORITY (`journalctl -p warning`), and text
// lines carry no timestamp, since journald stamps every entry itself. JSON lines always carry ts:
// a JSON record is read on its own, away from the journal.
//
// Until Init is called, the log writes text at info to stderr. learner/ and sim/ do not use it.
//
// Thread safety: Write and the helpers may be called from any thread; Init swaps the logger
// atomically (a line being written meanwhile goes to the old one).
#ifndef NEEDLERL_SERVER_LOG_H_
#define NEEDLERL_SERVER_LOG_H_

#include <functional>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace needlerl::server::log {

enum class Level { kTrace, kDebug, kInfo, kWarn, kError, kOff };
enum class Format { kText, kJson };

// The names --log-level and --log-format accept, in order.
inline constexpr const char* kLevelNames[] = {"trace", "debug", "info", "warn", "error", "off"};
inline constexpr const char* kFormatNames[] = {"text", "json"};
// "trace" .. "off" / "text", "json"; nothing for any other name.
std::optional<Level> ParseLevel(std::string_view name);
std::optional<Format> ParseFormat(std::string_view name);

// A line's structured fields, kept in the order given.
using Fields = nlohmann::ordered_json;

struct Options {
  Level level = Level::kInfo;
  Format format = Format::kText;
  // Where each formatted line goes (with its '\n'); empty: stderr. Tests read the log with one.
  std::function<void(std::string_view line)> sink;
};
// Configures the process's log; lines below `level` are dropped.
void Init(const Options& options);

// Whether a line at `level` would be written (to skip building costly fields).
bool Enabled(Level level);

// Writes one line: the message and `fields` (a JSON object, or null for none).
void Write(Level level, std::string_view message, const Fields& fields = nullptr);

inline void Trace(std::string_view message, const Fields& fields = nullptr) {
  Write(Level::kTrace, message, fields);
}
inline void Debug(std::string_view message, const Fields& fields = nullptr) {
  Write(Level::kDebug, message, fields);
}
inline void Info(std::string_view message, const Fields& fields = nullptr) {
  Write(Level::kInfo, message, fields);
}
inline void Warn(std::string_view message, const Fields& fields = nullptr) {
  Write(Level::kWarn, message, fields);
}
inline void Error(std::string_view message, const Fields& fields = nullptr) {
  Write(Level::kError, message, fields);
}

}  // namespace needlerl::server::log

#endif  // NEEDLERL_SERVER_LOG_H_
