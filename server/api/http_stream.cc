// The event stream of a job (Server-Sent Events), the static dashboard files and the OpenAPI
// document (http_api.h).
#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "server/api/http_api.h"
#include "server/api/http_util.h"
#include "server/api/openapi.h"
#include "server/common/files.h"
#include "server/common/json_text.h"
#include "server/common/timestamp.h"
#include "server/http/httplib_adapter.h"
#include "server/jobs/job_progress.h"
#include "server/store/job_vocab.h"

namespace needlerl::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Where a stream is: the last event row and the last metric step it sent. The SSE id is
// "<event id>-<metric step>", so a reconnecting client's Last-Event-ID resumes both.
struct StreamCursor {
  int64_t job_id = 0;
  int64_t event_id = 0;
  int64_t metric_step = -1;
  std::string last_state;  // the state/progress last sent, to send changes only
  std::chrono::steady_clock::time_point last_write = std::chrono::steady_clock::now();
};

bool ParseCursor(const std::string& text, StreamCursor* cursor) {
  size_t dash = text.find('-');
  if (dash == std::string::npos) return false;
  try {
    cursor->event_id = std::stoll(text.substr(0, dash));
    cursor->metric_step = std::stoll(text.substr(dash + 1));
  } catch (const std::exception&) {
    return false;
  }
  return true;
}

bool Send(httplib::DataSink& sink, StreamCursor& cursor, const std::string& type,
          const json& data) {
  std::string frame = "id: " + std::to_string(cursor.event_id) + "-" +
                      std::to_string(cursor.metric_step) + "\nevent: " + type +
                      "\ndata: " + SafeDump(data) + "\n\n";
  cursor.last_write = std::chrono::steady_clock::now();
  RequestMetrics::NoteStreamBytes(frame.size());
  return sink.write(frame.data(), frame.size());
}

// The "state" event: the job's state, steps and ETA as GET /jobs/{id} reports them (an
// ablation's over its children, with their counts; job_progress.h). The event is sent only when
// something in it changes; the ETA, rounded to two digits, changes seldom while nothing else does.
json StateEvent(Store& store, const Job& job) {
  const double now = NowSeconds();
  std::optional<ChildrenSummary> children;
  if (IsStudyKind(job.kind)) children = store.queue().Children(job.id);
  const JobView view = ViewJob(job, children ? &*children : nullptr, now);
  json state = {{"id", job.id},
                {"state", view.state},
                {"attempts", job.attempts},
                {"steps_done", view.progress["steps_done"]},
                {"steps_total", view.progress["steps_total"]},
                {"eta_s", view.progress["eta_s"]},
                {"error", job.error_reason ? json{{"reason", *job.error_reason},
                                                  {"message", job.error_message.value_or("")}}
                                           : json()},
                {"waiting_for_storage", WaitingForStorage(store, view.state)}};
  if (view.progress.contains("children")) state["children"] = view.progress["children"];
  return state;
}

bool IsFinished(const std::string& state) { return job_state::IsFinal(state); }

// Where a stream asked for by `req` starts: at its Last-Event-ID (the header, else the
// last_event_id parameter); a new stream gets all of the (few) log events, and metric points
// from now on (history comes from /metrics, downsampled).
StreamCursor StartCursor(const httplib::Request& req, const Job& job) {
  StreamCursor cursor;
  cursor.job_id = job.id;
  std::string resume = req.get_header_value("Last-Event-ID");
  if (resume.empty() && req.has_param("last_event_id"))
    resume = req.get_param_value("last_event_id");
  if (!ParseCursor(resume, &cursor)) {
    cursor.event_id = 0;
    cursor.metric_step = job.steps_done;
  }
  return cursor;
}

// The steps of one pass of a stream (StreamPass). Each sends what is new since the cursor and
// sets `wrote` when it sent something; false when the client is gone.
bool SendLogEvents(Store& store, StreamCursor& cursor, httplib::DataSink& sink, bool& wrote) {
  for (const EventRow& e : store.queue().Events(cursor.job_id, cursor.event_id, 200)) {
    cursor.event_id = e.id;
    if (!Send(sink, cursor, "log",
              {{"time", Rfc3339(e.time)}, {"level", e.level}, {"message", e.message}}))
      return false;
    wrote = true;
  }
  return true;
}

bool SendMetricPoints(Store& store, StreamCursor& cursor, httplib::DataSink& sink, bool& wrote) {
  auto points = store.results().MetricsAfter(cursor.job_id, cursor.metric_step, 5000);
  if (points.empty()) return true;
  json list = json::array();
  for (const MetricRow& p : points) {
    list.push_back({{"name", p.name}, {"step", p.step}, {"value", p.value}});
  }
  // Only whole steps advance the cursor, so a step split across batches is not skipped.
  int64_t last = points.back().step;
  if (points.size() == 5000 && points.front().step != last) {
    while (!list.empty() && list.back()["step"] == last) list.erase(list.end() - 1);
    last = list.back()["step"];
  }
  cursor.metric_step = last;
  if (!Send(sink, cursor, "metrics", {{"points", list}})) return false;
  wrote = true;
  return true;
}

bool SendChangedState(Store& store, const Job& job, StreamCursor& cursor, httplib::DataSink& sink,
                      bool& wrote) {
  json state = StateEvent(store, job);
  if (SafeDump(state) == cursor.last_state) return true;
  cursor.last_state = SafeDump(state);
  if (!Send(sink, cursor, "state", state)) return false;
  wrote = true;
  return true;
}

// One call of a stream's content provider: sends what is new (log events, metric points, a
// changed state); ends the stream when the job is gone, the daemon stops, or the job has
// finished and nothing was left to send; else, when nothing was new, waits `poll` (with a
// comment now and then, which keeps proxies from closing the stream and notices a gone client).
// False when the client is gone.
bool StreamPass(Store& store, StreamCursor& cursor, httplib::DataSink& sink,
                const std::atomic<bool>& stopping, std::chrono::milliseconds poll) {
  auto current = store.queue().Get(cursor.job_id);
  if (!current || stopping) {
    sink.done();
    return true;
  }
  bool wrote = false;
  if (!SendLogEvents(store, cursor, sink, wrote) || !SendMetricPoints(store, cursor, sink, wrote) ||
      !SendChangedState(store, *current, cursor, sink, wrote)) {
    return false;
  }
  if (IsFinished(current->state) && !wrote) {
    sink.done();
    return true;
  }
  if (!wrote) {
    if (std::chrono::steady_clock::now() - cursor.last_write > std::chrono::seconds(15)) {
      cursor.last_write = std::chrono::steady_clock::now();
      if (!sink.write(":\n\n", 3)) return false;
    }
    std::this_thread::sleep_for(poll);
  }
  return sink.is_writable();
}

}  // namespace

std::shared_ptr<void> Api::AcquireStream(const std::string& client) {
  std::lock_guard<std::mutex> lock(streams_mu_);
  if (streams_open_ >= options_.max_streams ||
      streams_by_client_[client] >= options_.max_streams_per_client) {
    return nullptr;
  }
  ++streams_open_;
  ++streams_by_client_[client];
  // The handle points at the Api only to be non-null; its deleter releases the slot.
  return std::shared_ptr<void>(static_cast<void*>(this), [this, client](void*) {
    std::lock_guard<std::mutex> lock(streams_mu_);
    --streams_open_;
    if (--streams_by_client_[client] == 0) streams_by_client_.erase(client);
  });
}

std::string Api::ClientAddress(const httplib::Request& req) const {
  if (!options_.trust_proxy || !req.has_header("X-Forwarded-For")) return req.remote_addr;
  // Several fields are one list, in order; the last entry is the proxy's.
  const size_t count = req.get_header_value_count("X-Forwarded-For");
  std::string last = req.get_header_value("X-Forwarded-For", count - 1);
  last = last.substr(last.rfind(',') == std::string::npos ? 0 : last.rfind(',') + 1);
  const size_t begin = last.find_first_not_of(" \t");
  const size_t end = last.find_last_not_of(" \t");
  if (begin == std::string::npos) return req.remote_addr;
  return last.substr(begin, end - begin + 1);
}

void Api::JobEvents(const httplib::Request& req, httplib::Response& res) {
  Job job = MustGetJob(store_, req);
  // Streams are capped in all and per client; beyond, an immediate 503.
  std::shared_ptr<void> slot = AcquireStream(ClientAddress(req));
  if (!slot) {
    res.set_header("Retry-After", "10");
    throw ApiError(ErrorCode::kTooManyStreams,
                   "too many event streams are open (at most " +
                       std::to_string(options_.max_streams) + ", " +
                       std::to_string(options_.max_streams_per_client) +
                       " per client); retry later or poll /api/v1/jobs/" + std::to_string(job.id));
  }
  // The stream holds this thread until it ends, outside the request threads' count.
  GuardedServer::BeginStream();
  requests_->NoteStream();
  auto cursor = std::make_shared<StreamCursor>(StartCursor(req, job));
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Accel-Buffering", "no");
  res.set_chunked_content_provider(
      "text/event-stream", [this, cursor, slot](size_t, httplib::DataSink& sink) {
        try {
          return StreamPass(store_, *cursor, sink, stopping_, options_.sse_poll);
        } catch (const std::exception&) {
          return false;
        }
      });
}

namespace {

constexpr const char* kPlaceholder =
    "<!doctype html><html><head><meta charset=\"utf-8\"><title>needlerl</title></head><body>"
    "<h1>needlerl</h1><p>The dashboard is not installed (no index.html in the web directory). "
    "The API is at <code>/api/v1</code>; see <a href=\"api/v1/info\">/api/v1/info</a>.</p>"
    "</body></html>";

// A body made here (the OpenAPI document, the placeholder page) with its validator:
// Cache-Control no-cache, with a strong ETag (the content's SHA-256) that turns asking into a 304
// without a body. It goes out as it is: httplib compresses a plain body on the fly (then one ETag
// would name two byte sequences, and at brotli's slowest quality three.js took seconds); a body
// from a sized content provider it leaves alone.
void SendStatic(const httplib::Request& req, httplib::Response& res, std::string bytes,
                const std::string& type) {
  res.set_header("Cache-Control", "no-cache");
  if (NotModified(req, res, StrongETag(Sha256Hex(bytes)))) return;
  res.status = 200;
  if (bytes.empty()) {
    res.set_content("", type.c_str());
    return;
  }
  auto body = std::make_shared<std::string>(std::move(bytes));
  res.set_content_provider(body->size(), type.c_str(),
                           [body](size_t offset, size_t length, httplib::DataSink& sink) {
                             return sink.write(body->data() + offset, length);
                           });
}

// A file of web/ (static_files.h): gzip-compressed when the request accepts it (compressed once,
// the same bytes for every such request, with a strong ETag of their own), else as it is; Vary:
// Accept-Encoding when there are two forms. At a versioned library URL it may be cached for a
// year; everything else is revalidated (no-cache) by its ETag, a 304 without a body.
void SendFile(const httplib::Request& req, httplib::Response& res,
              std::shared_ptr<const StaticFile> file, bool immutable) {
  res.set_header("Cache-Control", immutable ? kImmutableCache : kRevalidateCache);
  const bool two_forms = !file->gzip.empty();
  if (two_forms) res.set_header("Vary", "Accept-Encoding");
  const bool gzip = two_forms && AcceptsGzip(req.get_header_value("Accept-Encoding"));
  if (NotModified(req, res, gzip ? file->gzip_etag : file->identity_etag)) return;
  res.status = 200;
  const std::string& body = gzip ? file->gzip : file->identity;
  if (body.empty()) {
    res.set_content("", file->type.c_str());
    return;
  }
  if (gzip) res.set_header("Content-Encoding", "gzip");
  // The provider holds `file`, so the bytes live as long as the response needs them.
  res.set_content_provider(
      body.size(), file->type.c_str(),
      [file, data = body.data()](size_t offset, size_t length, httplib::DataSink& sink) {
        return sink.write(data + offset, length);
      });
}

}  // namespace

void Api::Static(const httplib::Request& req, httplib::Response& res) {
  // The decoded path must stay inside web/: no "..", no backslashes or NULs, and the resolved
  // file (after symlinks) must still lie under the resolved web directory.
  const std::string& path = req.path;
  if (path.find('\0') != std::string::npos || path.find('\\') != std::string::npos ||
      path.find("/..") != std::string::npos || path.find("../") != std::string::npos ||
      path == "..") {
    throw ApiError(ErrorCode::kBadPath, "path escapes the web directory: " + BriefText(path));
  }
  std::string rel = path.substr(1);
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  // A library named with its version (index.html's import map) is that version or nothing.
  std::optional<StaticPath> named = VersionedPath(options_.web_dir, rel);
  if (!named) {
    throw ApiError(ErrorCode::kNotFound, "no file " + BriefText(path) +
                                             " (the version in the path is not the installed one)");
  }
  rel = named->rel;
  std::error_code ec;
  fs::path root = fs::weakly_canonical(options_.web_dir, ec);
  fs::path file = fs::weakly_canonical(root / rel, ec);
  auto [end, _] = std::mismatch(root.begin(), root.end(), file.begin(), file.end());
  if (ec || end != root.end())
    throw ApiError(ErrorCode::kBadPath, "path escapes the web directory: " + BriefText(path));
  if (fs::is_directory(file, ec)) file /= "index.html";
  auto served = fs::is_regular_file(file, ec) ? static_files_.Get(file) : nullptr;
  if (served) return SendFile(req, res, std::move(served), named->immutable);
  if (rel != "index.html") throw ApiError(ErrorCode::kNotFound, "no file " + BriefText(path));
  SendStatic(req, res, kPlaceholder, "text/html; charset=utf-8");  // the dashboard is not installed
}

void Api::OpenApi(const httplib::Request& req, httplib::Response& res) {
  SendStatic(req, res, std::string(OpenApiDocument()), "application/json");
}

}  // namespace needlerl::server
