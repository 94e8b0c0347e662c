// File writing and reading for every output: atomic writes (temporary, fsync, rename), whole-file
// reads that never block, and the JSON dump of summaries and indexes.
#pragma once

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <stdexcept>
#include <string>

namespace lsm::io {

// Output or I/O failure (exit code 4).
struct OutputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Writes `text` to `path` atomically: a temporary file in the same directory, flushed and
// fsync'd, then renamed over `path`. A half-written file never carries the final name.
void write_file_atomic(const std::string& path, const std::string& text);

// A file that cannot be read as an ordinary file (missing, a FIFO or device, too large).
struct ReadError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// The whole content of the regular file `path`, at most `max_bytes`. Never blocks on a FIFO
// or a device planted at the name: those are refused (ReadError) like a missing file.
std::string read_regular_file(const std::string& path, std::uintmax_t max_bytes);

// Where the SHA-256 of a checksummed file (a checkpoint) is kept: beside it, as <path>.sha256.
std::string checksum_path(const std::string& path);

// Serialises a summary; non-finite numbers become null (nlohmann's default) and invalid UTF-8
// is replaced rather than thrown on.
std::string dump_json(const nlohmann::json& j);

}  // namespace lsm::io
