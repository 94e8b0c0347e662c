// A run's output directory: created, checked writable and locked for the life of the run (a
// second runner pointed at it refuses instead of interleaving files); every subdirectory it
// writes into is a real directory, never a link out of it; temporaries of killed writers are
// removed when it is opened.
#pragma once

#include <filesystem>
#include <string>

namespace lsm::io {

class OutputDir {
  public:
    // Throws OutputError (exit 4) if it cannot be created, written or locked.
    OutputDir(const std::string& path, bool quiet);
    ~OutputDir();
    OutputDir(const OutputDir&) = delete;
    OutputDir& operator=(const OutputDir&) = delete;

    const std::filesystem::path& path() const { return dir_; }
    std::filesystem::path checkpoints() const { return dir_ / "checkpoints"; }
    std::filesystem::path snapshots() const { return dir_ / "snapshots"; }
    std::string summary_path() const { return (dir_ / "summary.json").string(); }

  private:
    std::filesystem::path dir_;
    int lock_fd_ = -1;
};

// A directory the run writes into: created if missing; refused (OutputError) if the name is
// taken by anything else, a symbolic link included.
void make_real_directory(const std::filesystem::path& dir);

}  // namespace lsm::io
