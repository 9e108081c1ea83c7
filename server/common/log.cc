#include "server/common/log.h"

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <memory>
#include <mutex>
#include <utility>

#include <spdlog/logger.h>
#include <spdlog/sinks/base_sink.h>
#include <spdlog/sinks/stdout_sinks.h>

#include "server/common/timestamp.h"

namespace needlerl::server::log {

namespace {

using Json = nlohmann::ordered_json;

spdlog::level::level_enum ToSpdlog(Level level) {
  switch (level) {
    case Level::kTrace:
      return spdlog::level::trace;
    case Level::kDebug:
      return spdlog::level::debug;
    case Level::kInfo:
      return spdlog::level::info;
    case Level::kWarn:
      return spdlog::level::warn;
    case Level::kError:
      return spdlog::level::err;
    case Level::kOff:
      break;
  }
  return spdlog::level::off;
}

const char* LevelName(spdlog::level::level_enum level) {
  switch (level) {
    case spdlog::level::trace:
      return "trace";
    case spdlog::level::debug:
      return "debug";
    case spdlog::level::info:
      return "info";
    case spdlog::level::warn:
      return "warn";
    case spdlog::level::err:
      return "error";
    default:
      return "critical";
  }
}

// The syslog priority journald reads from a line's "<N>" prefix.
int SyslogPriority(spdlog::level::level_enum level) {
  switch (level) {
    case spdlog::level::trace:
    case spdlog::level::debug:
      return 7;
    case spdlog::level::info:
      return 6;
    case spdlog::level::warn:
      return 4;
    case spdlog::level::err:
      return 3;
    default:
      return 2;
  }
}

// RFC 3339 UTC with milliseconds, as the API writes times: 2025-01-02T03:04:05.678Z.
std::string Timestamp(std::chrono::system_clock::time_point time) {
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(time.time_since_epoch());
  return Rfc3339Millis(ms.count());
}

// Whether stderr is journald's stream: $JOURNAL_STREAM is "<device>:<inode>" of it.
bool StderrIsJournal() {
  const char* stream = std::getenv("JOURNAL_STREAM");
  struct stat st {};
  if (!stream || ::fstat(STDERR_FILENO, &st) != 0) return false;
  unsigned long long dev = 0, ino = 0;
  if (std::sscanf(stream, "%llu:%llu", &dev, &ino) != 2) return false;
  return dev == static_cast<unsigned long long>(st.st_dev) &&
         ino == static_cast<unsigned long long>(st.st_ino);
}

// The line around a payload Write rendered for the format (see Payload).
class LineFormatter : public spdlog::formatter {
 public:
  LineFormatter(Format format, bool journal) : format_(format), journal_(journal) {}

  void format(const spdlog::details::log_msg& msg, spdlog::memory_buf_t& dest) override {
    auto append = [&dest](std::string_view text) {
      dest.append(text.data(), text.data() + text.size());
    };
    // journald takes the "<N>" off as the entry's priority: its message is the rest.
    if (journal_) {
      const char prefix[] = {'<', static_cast<char>('0' + SyslogPriority(msg.level)), '>'};
      append(std::string_view(prefix, sizeof prefix));
    }
    if (format_ == Format::kJson) {
      append("{\"ts\":\"");
      append(Timestamp(msg.time));
      append("\",\"level\":\"");
      append(LevelName(msg.level));
      append("\",");
    } else {
      if (!journal_) {
        append(Timestamp(msg.time));
        append(" ");
      }
      append(LevelName(msg.level));
      append(" ");
    }
    append(std::string_view(msg.payload.data(), msg.payload.size()));
    append(format_ == Format::kJson ? "}\n" : "\n");
  }
  std::unique_ptr<spdlog::formatter> clone() const override {
    return std::make_unique<LineFormatter>(format_, journal_);
  }

 private:
  Format format_;
  bool journal_;
};

// Hands each formatted line to a callback (Options::sink).
class CallbackSink : public spdlog::sinks::base_sink<std::mutex> {
 public:
  explicit CallbackSink(std::function<void(std::string_view)> callback)
      : callback_(std::move(callback)) {}

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t line;
    formatter_->format(msg, line);
    callback_(std::string_view(line.data(), line.size()));
  }
  void flush_() override {}

 private:
  std::function<void(std::string_view)> callback_;
};

struct State {
  std::shared_ptr<spdlog::logger> logger;
  Format format = Format::kText;
};

std::mutex g_mu;
std::shared_ptr<const State> g_state;  // GUARDED_BY(g_mu)
std::atomic<int> g_level{static_cast<int>(Level::kInfo)};

std::shared_ptr<const State> MakeState(const Options& options) {
  auto state = std::make_shared<State>();
  state->format = options.format;
  spdlog::sink_ptr sink;
  bool journal = false;
  if (options.sink) {
    sink = std::make_shared<CallbackSink>(options.sink);
  } else {
    sink = std::make_shared<spdlog::sinks::stderr_sink_mt>();
    journal = StderrIsJournal();
  }
  state->logger = std::make_shared<spdlog::logger>("needlerl", std::move(sink));
  state->logger->set_formatter(std::make_unique<LineFormatter>(options.format, journal));
  state->logger->set_level(ToSpdlog(options.level));
  return state;
}

std::shared_ptr<const State> Current() {
  std::lock_guard<std::mutex> lock(g_mu);
  if (!g_state) g_state = MakeState(Options{});
  return g_state;
}

// A text value: bare when it reads back unambiguously, else a JSON string.
std::string TextValue(const Json& value) {
  if (!value.is_string()) return value.dump(-1, ' ', false, Json::error_handler_t::replace);
  const std::string& s = value.get_ref<const std::string&>();
  bool bare = !s.empty();
  for (unsigned char c : s) bare = bare && c > ' ' && c != '"' && c != '=' && c != 0x7f;
  return bare ? s : value.dump(-1, ' ', false, Json::error_handler_t::replace);
}

// What Write hands spdlog: for text, the message (newlines escaped) and key=value pairs; for
// JSON, the members after ts and level ("msg":"...","job":7), which LineFormatter wraps.
std::string Payload(Format format, std::string_view message, const Fields& fields) {
  if (format == Format::kJson) {
    Json line = Json::object();
    line["msg"] = std::string(message);
    if (fields.is_object()) {
      for (const auto& [key, value] : fields.items()) {
        const bool reserved = key == "ts" || key == "level" || key == "msg";
        line[reserved ? "field_" + key : key] = value;
      }
    }
    std::string text = line.dump(-1, ' ', false, Json::error_handler_t::replace);
    return text.substr(1, text.size() - 2);
  }
  std::string out;
  for (char c : message) {
    if (c == '\n') {
      out += "\\n";
    } else if (c != '\r') {
      out += c;
    }
  }
  if (fields.is_object()) {
    for (const auto& [key, value] : fields.items()) out += " " + key + "=" + TextValue(value);
  }
  return out;
}

}  // namespace

std::optional<Level> ParseLevel(std::string_view name) {
  for (size_t i = 0; i < std::size(kLevelNames); ++i) {
    if (name == kLevelNames[i]) return static_cast<Level>(i);
  }
  return std::nullopt;
}

std::optional<Format> ParseFormat(std::string_view name) {
  if (name == "text") return Format::kText;
  if (name == "json") return Format::kJson;
  return std::nullopt;
}

void Init(const Options& options) {
  std::shared_ptr<const State> state = MakeState(options);
  std::lock_guard<std::mutex> lock(g_mu);
  g_state = std::move(state);
  g_level = static_cast<int>(options.level);
}

bool Enabled(Level level) {
  return level != Level::kOff && static_cast<int>(level) >= g_level.load(std::memory_order_relaxed);
}

void Write(Level level, std::string_view message, const Fields& fields) {
  if (!Enabled(level)) return;
  std::shared_ptr<const State> state = Current();
  const std::string payload = Payload(state->format, message, fields);
  state->logger->log(ToSpdlog(level), spdlog::string_view_t(payload.data(), payload.size()));
}

}  // namespace needlerl::server::log
