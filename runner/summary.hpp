// Output helpers: atomic file writes and the JSON summary (schemas/summary.schema.json).
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <string>

namespace lsm::io {

// Output or I/O failure (exit code 4).
struct OutputError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Writes `text` to `path` atomically: a temporary file in the same directory, flushed and
// fsync'd, then renamed over `path`. A half-written file never carries the final name.
void write_file_atomic(const std::string& path, const std::string& text);

// Serialises a summary; non-finite numbers become null (nlohmann's default) and invalid UTF-8
// is replaced rather than thrown on.
std::string dump_json(const nlohmann::json& j);

}  // namespace lsm::io
