// A loop of passes that sleeps between them until woken: the executors' dispatch threads (each
// local worker claiming and running one job a pass; the Slurm executor's reconciliation). A Wake
// ends the sleep at once, including one that has not begun yet (a wake-up during a pass is
// remembered), and RequestStop ends every loop after its pass in progress.
//
// Thread safety: every method may be called from any thread; several threads may Run one loop
// (a Wake wakes them all).
#ifndef NEEDLERL_SERVER_WAKE_LOOP_H_
#define NEEDLERL_SERVER_WAKE_LOOP_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>

namespace needlerl::server {

class WakeLoop {
 public:
  // Runs `pass` until RequestStop. After a pass that returns false (nothing more to do now) it
  // sleeps until a Wake, RequestStop or `period`; after one that returns true the next pass
  // starts at once. `pass` must catch its own exceptions.
  void Run(std::chrono::milliseconds period, const std::function<bool()>& pass);
  // A pass may be due (a job submitted, retried, released or ended).
  void Wake();
  // Ends every Run after its pass in progress, and for good: a later Run returns at once.
  void RequestStop();
  // Set by RequestStop; a running job polls it to checkpoint and stop.
  const std::atomic<bool>& stopping() const { return stopping_; }

 private:
  std::atomic<bool> stopping_{false};
  std::mutex mu_;
  std::condition_variable wake_;
  uint64_t wake_count_ = 0;  // GUARDED_BY(mu_)
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_WAKE_LOOP_H_
