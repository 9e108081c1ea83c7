// Durable files for checkpoints and results: atomic writes (temporary name, fsync, rename, fsync
// of the directory), whole-file reads and SHA-256 digests.
//
// Thread safety: the functions are thread-safe; concurrent writers of the same path are not
// (each job writes only its own files).
#ifndef NEEDLERL_SERVER_FILES_H_
#define NEEDLERL_SERVER_FILES_H_

#include <filesystem>
#include <string>
#include <string_view>

#include "base/status.h"

namespace needlerl::server {

// Writes `bytes` so that `path` holds either its old content or all of the new, even after a
// crash. Creates parent directories. OK, or an io_error saying which step failed and why.
Status WriteFileAtomic(const std::filesystem::path& path, std::string_view bytes);

// The whole file, or an io_error when it cannot be read.
Result<std::string> ReadWholeFile(const std::filesystem::path& path);

// Lowercase hex SHA-256 of `bytes`.
std::string Sha256Hex(std::string_view bytes);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_FILES_H_
