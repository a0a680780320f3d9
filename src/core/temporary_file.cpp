#include "tamr/core/temporary_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr {

int create_temporary_file(const std::filesystem::path& path, std::filesystem::path& temporary) {
    static std::atomic<std::uint64_t> counter{0};
    std::random_device entropy;
    for (int attempt = 0; attempt < 100; ++attempt) {
        const std::uint64_t tag = (std::uint64_t{entropy()} << 32) ^ entropy() ^ counter.fetch_add(1);
        char suffix[64];
        std::snprintf(suffix, sizeof suffix, ".partial-%ld-%016llx", static_cast<long>(::getpid()),
                      static_cast<unsigned long long>(tag));
        temporary = path;
        temporary += suffix;
        const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
        if (fd >= 0) return fd;
        if (errno == ENOENT) throw NotFound("cannot create " + temporary.string() + ": " + std::strerror(errno));
        if (errno != EEXIST) throw IoError("cannot create " + temporary.string() + ": " + std::strerror(errno));
    }
    throw IoError("cannot create a temporary file next to " + path.string() + ": every name taken");
}

std::filesystem::path reserve_temporary_file(const std::filesystem::path& path) {
    std::filesystem::path temporary;
    ::close(create_temporary_file(path, temporary));
    return temporary;
}

void write_fully_at(int fd, const void* data, std::size_t size, std::uint64_t offset, const std::string& what) {
    const auto* p = static_cast<const unsigned char*>(data);
    while (size > 0) {
        const ssize_t n = ::pwrite(fd, p, size, static_cast<off_t>(offset));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) throw IoError("cannot write " + what + ": " + (n == 0 ? std::string("no progress") : std::strerror(errno)));
        p += n, offset += std::uint64_t(n), size -= std::size_t(n);
    }
}

void read_fully_at(int fd, void* data, std::size_t size, std::uint64_t offset, const std::string& what) {
    auto* p = static_cast<unsigned char*>(data);
    while (size > 0) {
        const ssize_t n = ::pread(fd, p, size, static_cast<off_t>(offset));
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) throw IoError("cannot read " + what + ": " + (n == 0 ? std::string("short file") : std::strerror(errno)));
        p += n, offset += std::uint64_t(n), size -= std::size_t(n);
    }
}

void sync_parent_directory(const std::filesystem::path& file) {
    const std::filesystem::path dir = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
    const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd < 0) throw IoError("cannot open the directory " + dir.string() + " to flush it: " + std::strerror(errno));
    const int rc = ::fsync(fd);
    const int error = errno;
    ::close(fd);
    if (rc != 0 && error != EINVAL) throw IoError("cannot flush the directory " + dir.string() + ": " + std::strerror(error));
}

}  // namespace tamr
