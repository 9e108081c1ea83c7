// A heartbeat: a thread that calls a beat action once every period until it is stopped. The
// local workers use it to flush metric batches and renew a job's lease in the store; the Slurm
// batch step (`needlerl work`) uses it to send progress to the daemon, which renews the lease
// there. Stopping wakes the thread at once; a beat already running is finished, none follows.
//
// Thread safety: Stop and the destructor belong to the owner's thread (Stop may be called more
// than once); the beat runs on the heartbeat's own thread and must lock what it shares.
#ifndef NEEDLERL_SERVER_HEARTBEAT_H_
#define NEEDLERL_SERVER_HEARTBEAT_H_

#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

namespace needlerl::server {

class Heartbeat {
 public:
  // Starts the thread; the first beat comes one period from now. Exceptions the beat throws
  // are its own business: it must catch them (one escaping ends the process).
  Heartbeat(std::chrono::milliseconds period, std::function<void()> beat);
  // Stops the heartbeat if Stop has not.
  ~Heartbeat();
  Heartbeat(const Heartbeat&) = delete;
  Heartbeat& operator=(const Heartbeat&) = delete;

  // Wakes the thread and returns once it has ended (after the beat in progress, if any).
  void Stop();

 private:
  void Loop();

  const std::chrono::milliseconds period_;
  const std::function<void()> beat_;
  std::mutex mu_;
  std::condition_variable wake_;
  bool stopped_ = false;  // GUARDED_BY(mu_)
  std::thread thread_;    // started last, after the state it reads
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_HEARTBEAT_H_
