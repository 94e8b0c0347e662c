#include "files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

namespace lsm::io {

namespace fs = std::filesystem;

void write_file_atomic(const std::string& path, const std::string& text) {
    const fs::path final_path(path);
    const fs::path dir = final_path.has_parent_path() ? final_path.parent_path() : fs::path(".");
    const fs::path tmp =
        dir / (final_path.filename().string() + ".tmp." + std::to_string(::getpid()));
    auto fail = [&](const std::string& what) {
        const std::string reason = std::strerror(errno);
        ::unlink(tmp.c_str());
        throw OutputError("cannot write " + path + ": " + what + ": " + reason);
    };
    // A leftover at the temporary name (a killed writer with the same pid) or a planted link
    // is removed, never followed: O_EXCL | O_NOFOLLOW create a new file or fail.
    ::unlink(tmp.c_str());
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd < 0) fail("open");
    std::size_t done = 0;
    while (done < text.size()) {
        const ssize_t w = ::write(fd, text.data() + done, text.size() - done);
        if (w < 0) {
            if (errno == EINTR) continue;
            ::close(fd);
            fail("write");
        }
        done += static_cast<std::size_t>(w);
    }
    if (::fsync(fd) != 0) {
        ::close(fd);
        fail("fsync");
    }
    if (::close(fd) != 0) fail("close");
    if (::rename(tmp.c_str(), final_path.c_str()) != 0) fail("rename");
    const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (dfd >= 0) {
        ::fsync(dfd);
        ::close(dfd);
    }
}

std::string read_regular_file(const std::string& path, std::uintmax_t max_bytes) {
    // O_NONBLOCK: opening a FIFO or a device must not wait for a writer; the type is then
    // checked on the open descriptor itself (no window between a check and the open).
    const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) throw ReadError("cannot open " + path + ": " + std::strerror(errno));
    struct stat st {};
    if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        ::close(fd);
        throw ReadError(path + " is not a regular file");
    }
    if (static_cast<std::uintmax_t>(st.st_size) > max_bytes) {
        ::close(fd);
        throw ReadError(path + " is " + std::to_string(st.st_size) + " bytes; the limit is " +
                        std::to_string(max_bytes));
    }
    std::string bytes;
    char buf[1 << 16];
    while (true) {
        const ssize_t r = ::read(fd, buf, sizeof buf);
        if (r < 0) {
            if (errno == EINTR) continue;
            const std::string reason = std::strerror(errno);
            ::close(fd);
            throw ReadError("cannot read " + path + ": " + reason);
        }
        if (r == 0) break;
        bytes.append(buf, static_cast<std::size_t>(r));
        if (bytes.size() > max_bytes) {
            ::close(fd);
            throw ReadError(path + " grew past " + std::to_string(max_bytes) + " bytes");
        }
    }
    ::close(fd);
    return bytes;
}

std::string checksum_path(const std::string& path) {
    return path + ".sha256";
}

std::string dump_json(const nlohmann::json& j) {
    return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

}  // namespace lsm::io
