// `needlerl job logs [-f]` and `needlerl job wait`: both read the job's event stream
// (GET /jobs/{id}/events), which sends the job's log events, then its state, at every pass, and
// ends once the job has ended and everything was sent. A dropped stream (a daemon restarted
// under it) is reopened where it stopped, with Last-Event-ID, so no line is printed twice.
#include <chrono>
#include <iostream>
#include <optional>

#include "base/exit_codes.h"
#include "client/format.h"
#include "client/job_subcommands.h"

namespace needlerl::client {

using nlohmann::json;

namespace {

// How long a follower waits for a daemon that went away (a restart, an upgrade) to come back.
constexpr std::chrono::seconds kFollowReconnect(600);
// The same for a one-off read of the log so far.
constexpr std::chrono::seconds kReadReconnect(10);

bool IsFinal(const std::string& state) {
  return state == "succeeded" || state == "failed" || state == "cancelled";
}

void PrintLogEvent(const json& data) {
  const std::string level = data.value("level", "");
  std::cout << FormatTime(data.value("time", json())) << "  " << level
            << std::string(level.size() < 5 ? 5 - level.size() : 0, ' ') << "  "
            << data.value("message", "") << "\n";
}

}  // namespace

int ShowLogs(const JobContext& c) {
  const int64_t id = c.options.ids.at(0);
  std::string last_id, last_state;
  const auto on_event = [&](const Event& event) {
    if (c.options.json) {
      std::cout << json{{"id", event.id}, {"event", event.type}, {"data", event.data}}.dump()
                << "\n";
    } else if (event.type == "log") {
      PrintLogEvent(event.data);
    }
    if (event.type != "state") return true;
    const std::string state = event.data.value("state", "");
    // Without -f: a pass of the stream sends the log events so far, then the state, so the
    // first state ends a running job's log (a job has tens of events, under the 200 a pass
    // sends); a finished job's stream ends once all is sent.
    if (!c.options.follow) return IsFinal(state);
    if (!c.options.json && state != last_state) {
      std::cout << "-- " << state << (IsFinal(state) ? "" : " " + FormatProgress(event.data))
                << "\n";
    }
    last_state = state;
    std::cout.flush();
    return !IsFinal(state);
  };
  const Result<bool> followed =
      c.api.Follow(JobPath(id, "/events"), last_id, on_event,
                   c.options.follow ? kFollowReconnect : kReadReconnect, std::nullopt,
                   /*end_is_done=*/!c.options.follow);
  if (!followed.ok()) return Fail(c, followed.status());
  return exit_code::kOk;
}

int WaitForJob(const JobContext& c, int64_t id) {
  std::string last_id;
  json end;
  std::optional<std::chrono::steady_clock::time_point> deadline;
  if (c.options.timeout_s > 0) {
    deadline = std::chrono::steady_clock::now() +
               std::chrono::milliseconds(static_cast<int64_t>(c.options.timeout_s * 1000));
  }
  const auto on_event = [&](const Event& event) {
    if (event.type != "state" || !IsFinal(event.data.value("state", ""))) return true;
    end = event.data;
    return false;
  };
  const Result<bool> followed =
      c.api.Follow(JobPath(id, "/events"), last_id, on_event, kFollowReconnect, deadline);
  if (!followed.ok()) return Fail(c, followed.status());
  if (!*followed) {
    std::cerr << c.command << ": job " << id << " has not ended after " << c.options.timeout_s
              << " s (--timeout)\n";
    return exit_code::kTryAgain;
  }
  if (c.options.json) {
    Result<json> job = c.api.Get(JobPath(id));
    if (!job.ok()) return Fail(c, job.status());
    std::cout << job->dump(2) << "\n";
  } else {
    std::cout << EndLine(end) << "\n";
  }
  return ExitCodeOfState(end.value("state", ""));
}

}  // namespace needlerl::client
