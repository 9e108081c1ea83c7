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
// crash. Creates parent directories. OK, or an error saying which step failed and why:
// storage_full or storage_unwritable when the file system is full or read-only (WriteError),
// io_error otherwise. A failed write leaves no temporary file behind when it can remove it.
Status WriteFileAtomic(const std::filesystem::path& path, std::string_view bytes);

// The whole file, or an io_error when it cannot be read.
Result<std::string> ReadWholeFile(const std::filesystem::path& path);

// Lowercase hex SHA-256 of `bytes`.
std::string Sha256Hex(std::string_view bytes);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_FILES_H_
