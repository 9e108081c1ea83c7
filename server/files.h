// Durable files for checkpoints and results: atomic writes (temporary name, fsync, rename, fsync
// of the directory), whole-file reads and SHA-256 digests.
//
// Thread safety: the functions are thread-safe; concurrent writers of the same path are not
// (each job writes only its own files).
#ifndef NEEDLERL_SERVER_FILES_H_
#define NEEDLERL_SERVER_FILES_H_

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace needlerl::server {

// Writes `bytes` so that `path` holds either its old content or all of the new, even after a
// crash. Creates parent directories. Returns an error message, or empty on success.
std::string WriteFileAtomic(const std::filesystem::path& path, std::string_view bytes);

// The whole file, or nothing if it cannot be read.
std::optional<std::string> ReadWholeFile(const std::filesystem::path& path);

// Lowercase hex SHA-256 of `bytes`.
std::string Sha256Hex(std::string_view bytes);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_FILES_H_
