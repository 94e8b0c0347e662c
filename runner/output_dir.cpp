#include "output_dir.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "files.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

// Temporary files of writers that were killed (write_file_atomic names them <name>.tmp.<pid>).
// Called with the directory lock held, so no live writer owns one.
int remove_orphaned_temporaries(const fs::path& dir) {
    int removed = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string n = e.path().filename().string();
        const std::size_t at = n.rfind(".tmp.");
        if (at == std::string::npos || at == 0 || at + 5 == n.size()) continue;
        if (n.find_first_not_of("0123456789", at + 5) != std::string::npos) continue;
        const fs::file_status st = e.symlink_status(ec);
        if (ec || fs::is_directory(st)) continue;
        if (fs::remove(e.path(), ec)) ++removed;
    }
    return removed;
}

}  // namespace

// A directory the run writes into: created if missing; refused if the name is taken by
// anything else, a symbolic link included (it would lead the outputs out of the run's directory).
void make_real_directory(const fs::path& dir) {
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(dir, ec);
    if (st.type() == fs::file_type::not_found) {
        fs::create_directory(dir, ec);
        if (ec) throw OutputError("cannot create " + dir.string() + ": " + ec.message());
    } else if (st.type() != fs::file_type::directory) {
        throw OutputError(dir.string() + " is not a directory (" +
                          (st.type() == fs::file_type::symlink ? "a symbolic link" : "a file") +
                          "): refusing to write through it");
    }
}

OutputDir::OutputDir(const std::string& path, bool quiet) : dir_(path) {
    std::error_code ec;
    fs::create_directories(dir_, ec);
    if (ec || !fs::is_directory(dir_))
        throw OutputError("cannot create output directory " + path + ": " +
                          (ec ? ec.message() : "exists and is not a directory"));
    if (::access(path.c_str(), W_OK) != 0)
        throw OutputError("output directory " + path + " is not writable");
    // The lock, for the life of the run.
    const fs::path p = dir_ / ".lsm-runner.lock";
    // Never through a link planted at the name (it could create a file anywhere).
    lock_fd_ = ::open(p.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC, 0644);
    if (lock_fd_ < 0)
        throw OutputError("cannot create lock file " + p.string() + ": " +
                          (errno == ELOOP ? std::string("it is a symbolic link")
                                          : std::string(std::strerror(errno))));
    struct stat st {};
    if (::fstat(lock_fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(lock_fd_);
        throw OutputError("lock file " + p.string() + " is not a regular file");
    }
    if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
        ::close(lock_fd_);
        throw OutputError("another lsm-runner is using " + dir_.string());
    }
    try {
        make_real_directory(checkpoints());
        if (fs::exists(fs::symlink_status(snapshots()))) make_real_directory(snapshots());
    } catch (...) {
        ::close(lock_fd_);  // no destructor runs for a constructor that throws
        throw;
    }
    const bool have_snapshots = fs::is_directory(snapshots());
    // Writers killed mid-write (SIGKILL, power loss) leave <name>.tmp.<pid> files behind; with
    // the lock held no live writer owns one.
    int orphans = remove_orphaned_temporaries(dir_) + remove_orphaned_temporaries(checkpoints());
    if (have_snapshots) orphans += remove_orphaned_temporaries(snapshots());
    if (orphans > 0 && !quiet)
        std::fprintf(stderr, "lsm-runner: removed %d temporary file(s) of an interrupted write\n",
                     orphans);
}

OutputDir::~OutputDir() {
    if (lock_fd_ >= 0) ::close(lock_fd_);
}

}  // namespace lsm::io
