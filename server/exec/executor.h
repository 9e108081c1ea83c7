// Where the daemon's jobs run. `local` is the WorkerPool (worker threads in this process);
// `slurm` is the SlurmExecutor (each job an sbatch submission whose batch step, `needlerl work`,
// talks back over the HTTP API). The API only wakes an executor and asks how busy it is.
//
// Thread safety: implementations must allow Start/Wake/Stop and the accessors from any thread.
#ifndef NEEDLERL_SERVER_EXECUTOR_H_
#define NEEDLERL_SERVER_EXECUTOR_H_

#include <string>

namespace needlerl::server {

class Executor {
 public:
  virtual ~Executor() = default;
  virtual void Start() = 0;
  // A job may have become runnable (submitted, retried, released) or cancellable.
  virtual void Wake() = 0;
  // Stops taking jobs and returns once the executor's own threads have ended.
  virtual void Stop() = 0;
  // How many jobs can run at once (local: worker threads; slurm: batch jobs in flight, at most)
  // and how many run now.
  virtual int size() const = 0;
  virtual int busy() const = 0;
  // The workers that exist now: local, its threads (size()); slurm, its batch jobs in Slurm,
  // pending or running (each a worker while it lives).
  virtual int workers() const { return size(); }
  // "local" or "slurm", for /info and /metrics.
  virtual std::string name() const = 0;
};

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_EXECUTOR_H_
