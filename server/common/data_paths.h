// Every path under a data directory is built here and nowhere else (as LevelDB's db/filename.h
// does for a database's files):
//
//   DATA/needlerl.db                  the store (SQLite; -wal and -shm beside it)
//   DATA/needlerl.lock                held (flock) by the one daemon serving DATA
//   DATA/daemon_id                    that daemon's id, the tag of every Slurm job it submits
//   DATA/.storage-probe               written and removed to learn whether DATA takes writes
//   DATA/checkpoints/J/aA-S-K.ckpt    job J's checkpoint of attempt A at step S, kind K
//   DATA/episodes/J.log               job J's episode log (its replay buffer, for an exact resume)
//   DATA/slurm/                       Slurm batch output (unless --slurm-log-dir names another)
//
// Paths the store records (a checkpoint's `path`, the files a deletion frees) are relative to
// DATA, so that a data directory can be moved or copied whole.
#ifndef NEEDLERL_SERVER_DATA_PATHS_H_
#define NEEDLERL_SERVER_DATA_PATHS_H_

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace needlerl::server::data_paths {

inline std::filesystem::path Database(const std::filesystem::path& data) {
  return data / "needlerl.db";
}
inline std::filesystem::path Lock(const std::filesystem::path& data) {
  return data / "needlerl.lock";
}
inline std::filesystem::path DaemonId(const std::filesystem::path& data) {
  return data / "daemon_id";
}
inline std::filesystem::path StorageProbe(const std::filesystem::path& data) {
  return data / ".storage-probe";
}

inline std::filesystem::path CheckpointsDir(const std::filesystem::path& data) {
  return data / "checkpoints";
}
// The directory of one job's checkpoint files.
inline std::filesystem::path JobCheckpointsDir(const std::filesystem::path& data, int64_t job_id) {
  return CheckpointsDir(data) / std::to_string(job_id);
}
// A checkpoint file, relative to the data directory (as the store records it).
inline std::string CheckpointFile(int64_t job_id, int attempt, int64_t step,
                                  std::string_view kind) {
  return "checkpoints/" + std::to_string(job_id) + "/a" + std::to_string(attempt) + "-" +
         std::to_string(step) + "-" + std::string(kind) + ".ckpt";
}

inline std::filesystem::path EpisodesDir(const std::filesystem::path& data) {
  return data / "episodes";
}
// A job's episode log, relative to the data directory.
inline std::string EpisodeLogFile(int64_t job_id) {
  return "episodes/" + std::to_string(job_id) + ".log";
}
inline std::filesystem::path EpisodeLog(const std::filesystem::path& data, int64_t job_id) {
  return data / EpisodeLogFile(job_id);
}

// Where Slurm writes batch output: `log_dir` when set, else DATA/slurm.
inline std::filesystem::path SlurmLogDir(const std::filesystem::path& data,
                                         const std::filesystem::path& log_dir) {
  return log_dir.empty() ? data / "slurm" : log_dir;
}

}  // namespace needlerl::server::data_paths

#endif  // NEEDLERL_SERVER_DATA_PATHS_H_
