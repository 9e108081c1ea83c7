#include "server/store/storage_health.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <string>
#include <utility>

#include "server/common/data_paths.h"
#include "server/common/log.h"
#include "server/store/job_queue.h"

namespace needlerl::server {

namespace {

// The probe's size: a disk with less room than this free is as good as full.
constexpr size_t kProbeBytes = 64 * 1024;

}  // namespace

StorageHealth::StorageHealth(std::filesystem::path dir) : dir_(std::move(dir)) {}

void StorageHealth::Fault(const Status& fault) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (degraded_) return;
    degraded_ = Degraded{fault, NowSeconds()};
    // The next probe waits its turn: the write that just failed was as good as one.
    last_probe_ = std::chrono::steady_clock::now();
  }
  log::Error(
      "store degraded: the data directory cannot take writes; jobs wait, submissions "
      "are refused (507) until it can",
      {{"code", fault.code_name()}, {"error", fault.message()}, {"data", dir_.string()}});
}

std::optional<StorageHealth::Degraded> StorageHealth::degraded() const {
  std::lock_guard<std::mutex> lock(mu_);
  return degraded_;
}

bool StorageHealth::Probe() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!degraded_) return true;
    const auto now = std::chrono::steady_clock::now();
    if (probing_ || now - last_probe_ < kProbeEvery) return false;
    probing_ = true;
    last_probe_ = now;
  }
  const Status probe = WriteProbe();
  double seconds = 0;
  {
    std::lock_guard<std::mutex> lock(mu_);
    probing_ = false;
    if (!probe.ok()) return false;
    seconds = NowSeconds() - degraded_->since;
    degraded_.reset();
  }
  cleared_.notify_all();
  log::Warn("store recovered: the data directory takes writes again; jobs go on",
            {{"degraded_s", seconds}, {"data", dir_.string()}});
  return true;
}

bool StorageHealth::WaitWritable(const std::function<bool()>& stop) {
  while (!(stop && stop())) {
    if (Probe()) return true;
    std::unique_lock<std::mutex> lock(mu_);
    // Woken early when another thread's probe passes.
    cleared_.wait_for(lock, kProbeEvery, [&] { return !degraded_.has_value(); });
  }
  return false;
}

void StorageHealth::BeginWait(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  ++waiting_[job_id];
}

void StorageHealth::EndWait(int64_t job_id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = waiting_.find(job_id);
  if (it == waiting_.end()) return;
  if (--it->second == 0) waiting_.erase(it);
}

size_t StorageHealth::waiting() const {
  std::lock_guard<std::mutex> lock(mu_);
  return waiting_.size();
}

Status StorageHealth::WriteProbe() const {
  if (dir_.empty()) return Status::Ok();
  const std::filesystem::path path = data_paths::StorageProbe(dir_);
  const std::string what = "probe '" + path.string() + "'";
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return WriteError(errno, "cannot create " + what);
  const std::string bytes(kProbeBytes, '\0');
  Status status;
  size_t written = 0;
  while (status.ok() && written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) status = WriteError(errno, "cannot write " + what);
    if (n > 0) written += static_cast<size_t>(n);
  }
  if (status.ok() && ::fsync(fd) != 0) status = WriteError(errno, "cannot fsync " + what);
  ::close(fd);
  ::unlink(path.c_str());
  return status;
}

}  // namespace needlerl::server
