#include "server/common/heartbeat.h"

#include <utility>

namespace needlerl::server {

Heartbeat::Heartbeat(std::chrono::milliseconds period, std::function<void()> beat)
    : period_(period), beat_(std::move(beat)), thread_([this] { Loop(); }) {}

Heartbeat::~Heartbeat() { Stop(); }

void Heartbeat::Stop() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopped_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Heartbeat::Loop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopped_) {
    // A full period between beats unless Stop wakes us; the beat runs without the lock so that
    // Stop never waits on it for more than the beat in progress.
    if (wake_.wait_for(lock, period_, [this] { return stopped_; })) break;
    lock.unlock();
    beat_();
    lock.lock();
  }
}

}  // namespace needlerl::server
