// A test double for the learner: normalizes a small spec ({stage, preset, seed, variant,
// config: {steps, checkpoint_every, peak_at, val_peak_at}}) and "trains" by counting steps,
// reporting metrics and checkpoints through the hooks exactly as the real learner would. Its
// eval/success_rate rises to 1 at step peak_at (default: the last step) and reads 0.5 after it;
// its val/success_rate does the same about val_peak_at (default: peak_at). With HoldAt(n), every
// run waits when it reaches step n until Release() or until it is asked to stop; with
// FailSeed(s), targets of seed s fail at step 5.
#ifndef NEEDLERL_TESTS_SERVER_FAKE_RUNNER_H_
#define NEEDLERL_TESTS_SERVER_FAKE_RUNNER_H_

#include <sys/resource.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "server/jobs/runner.h"

namespace needlerl::server {

class FakeRunner : public JobRunner {
 public:
  Result<nlohmann::json> Normalize(const nlohmann::json& spec) const override {
    using nlohmann::json;
    const std::vector<std::string> variants = {"ours", "her", "her_bc", "her_demo"};
    json out = {{"stage", spec.value("stage", "prior")},
                {"preset", "fast"},
                {"seed", 0},
                {"config", {{"steps", 100}, {"checkpoint_every", 50}}}};
    for (const auto& [key, value] : spec.items()) {
      if (key == "stage") continue;
      if (key == "preset") {
        if (!value.is_string() || (value != "fast" && value != "smoke" && value != "paper")) {
          return InvalidSpecError("preset",
                                  "must be one of paper, fast, smoke, got " + value.dump());
        }
        out["preset"] = value;
      } else if (key == "seed") {
        if (!value.is_number_integer() || value.get<int64_t>() < 0) {
          return InvalidSpecError("seed", "must be an integer >= 0, got " + value.dump());
        }
        out["seed"] = value;
      } else if (key == "variant" && out["stage"] == "target") {
        if (!value.is_string() || std::find(variants.begin(), variants.end(),
                                            value.get<std::string>()) == variants.end()) {
          return InvalidSpecError(
              "variant", "must be one of ours, her, her_bc, her_demo, got " + value.dump());
        }
        out["variant"] = value;
      } else if (key == "config" && value.is_object()) {
        for (const auto& [ck, cv] : value.items()) {
          if (ck != "steps" && ck != "checkpoint_every" && ck != "peak_at" && ck != "val_peak_at") {
            return InvalidSpecError("config." + ck, "unknown field");
          }
          if (!cv.is_number_integer() || cv.get<int64_t>() < 1 || cv.get<int64_t>() > 1000000000) {
            return InvalidSpecError("config." + ck,
                                    "must be an integer in [1, 1000000000], got " + cv.dump());
          }
          out["config"][ck] = cv;
        }
      } else {
        return InvalidSpecError(key, "unknown field");
      }
    }
    if (out["stage"] == "target" && !out.contains("variant")) out["variant"] = "ours";
    return out;
  }

  int64_t TotalSteps(const nlohmann::json& spec) const override {
    return spec.contains("config") ? spec["config"].value("steps", int64_t{0}) : 0;
  }

  learner::RunResult Run(const learner::RunRequest& request,
                         const learner::RunHooks& hooks) override {
    runs_started_++;
    run_nice_ = ::getpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()));
    const auto& config = request.spec["config"];
    const int64_t steps = config["steps"], every = config["checkpoint_every"];
    const int64_t peak_at = config.value("peak_at", steps);
    const int64_t val_peak_at = config.value("val_peak_at", peak_at);
    int64_t step = 0;
    if (request.resume_checkpoint) step = std::stoll(*request.resume_checkpoint);
    resumed_from_ = step;
    if (request.spec["stage"] == "target" && !request.prior_checkpoint) {
      return {learner::RunOutcome::kFailed, nullptr, InvalidSpecError("", "no prior checkpoint")};
    }
    if (request.prior_checkpoint) {
      std::lock_guard<std::mutex> lock(mu_);
      prior_used_ = *request.prior_checkpoint;
    }
    if (request.spec["stage"] == "eval") {
      for (int i = 0; i < request.record_episodes; ++i) hooks.on_recorded_episode({{"i", i}});
      return {learner::RunOutcome::kSucceeded, {{"success_rate", 0.5}}, Status::Ok()};
    }
    std::ofstream(request.episode_log, std::ios::app) << "resume " << step << "\n";
    while (step < steps) {
      WaitIfHeld(step, hooks);
      if (step == 5 && request.spec["stage"] == "target" &&
          request.spec["seed"] == fail_seed_.load()) {
        return {learner::RunOutcome::kFailed, nullptr, DivergedError("the test's failing seed")};
      }
      if (hooks.should_stop()) {
        hooks.on_checkpoint(step, "latest", std::to_string(step));
        return {learner::RunOutcome::kStopped, nullptr, Status::Ok()};
      }
      ++step;
      const double success = step <= peak_at ? static_cast<double>(step) / peak_at : 0.5;
      const double val = step <= val_peak_at ? static_cast<double>(step) / val_peak_at : 0.5;
      const learner::MetricPoint points[] = {{step, "eval/success_rate", success},
                                             {step, "val/success_rate", val}};
      hooks.on_metrics(points);
      hooks.on_progress(step, steps);
      if (step % every == 0 && step < steps)
        hooks.on_checkpoint(step, "latest", std::to_string(step));
    }
    hooks.on_checkpoint(step, "final", std::to_string(step));
    int64_t seed = request.spec["seed"];
    double peak = 0.5 + 0.1 * static_cast<double>(seed % 3);
    return {learner::RunOutcome::kSucceeded,
            {{"peak_success", peak},
             {"final_success", peak - 0.05},
             {"mean_episode_length", 40.0 + static_cast<double>(seed)},
             {"success_curve", {{step / 2, peak - 0.1}, {step, peak}}},
             {"steps", step}},
            Status::Ok()};
  }

  void HoldAt(int64_t step) {
    std::lock_guard<std::mutex> lock(mu_);
    hold_at_ = step;
  }
  void Release() {
    std::lock_guard<std::mutex> lock(mu_);
    hold_at_ = -1;
    cv_.notify_all();
  }
  // Targets of this seed fail (diverged) at step 5; -1: none.
  void FailSeed(int64_t seed) { fail_seed_ = seed; }
  int runs_started() const { return runs_started_; }
  // The nice value of the thread the last run ran on.
  int run_nice() const { return run_nice_; }
  int64_t resumed_from() const { return resumed_from_; }
  // The prior checkpoint's bytes (the step it was taken at) of the last run that had one.
  std::string prior_used() {
    std::lock_guard<std::mutex> lock(mu_);
    return prior_used_;
  }

 private:
  void WaitIfHeld(int64_t step, const learner::RunHooks& hooks) {
    std::unique_lock<std::mutex> lock(mu_);
    while (step == hold_at_ && !hooks.should_stop()) {
      cv_.wait_for(lock, std::chrono::milliseconds(5));
    }
  }

  std::mutex mu_;
  std::condition_variable cv_;
  int64_t hold_at_ = -1;
  std::string prior_used_;
  std::atomic<int> runs_started_{0};
  std::atomic<int> run_nice_{0};
  std::atomic<int64_t> resumed_from_{0};
  std::atomic<int64_t> fail_seed_{-1};
};

}  // namespace needlerl::server

#endif  // NEEDLERL_TESTS_SERVER_FAKE_RUNNER_H_
