#include "server/common/wake_loop.h"

namespace needlerl::server {

void WakeLoop::Run(std::chrono::milliseconds period, const std::function<bool()>& pass) {
  while (!stopping_) {
    // The count before the pass: a Wake during it ends the sleep that follows.
    uint64_t seen;
    {
      std::lock_guard<std::mutex> lock(mu_);
      seen = wake_count_;
    }
    if (pass()) continue;
    std::unique_lock<std::mutex> lock(mu_);
    wake_.wait_for(lock, period, [&] { return stopping_ || wake_count_ != seen; });
  }
}

void WakeLoop::Wake() {
  std::lock_guard<std::mutex> lock(mu_);
  ++wake_count_;
  wake_.notify_all();
}

void WakeLoop::RequestStop() {
  stopping_ = true;
  Wake();
}

}  // namespace needlerl::server
