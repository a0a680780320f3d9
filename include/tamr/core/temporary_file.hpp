#pragma once
// Temporary files for atomic outputs: every writer writes "<name>.partial-<pid>-<16 hex>" next to
// its output, created exclusively (O_EXCL), and renames it at the end; two writers to one name
// never share a temporary file, and none truncates a file it did not create (docs/format.md,
// "Writing"). A writer killed by SIGKILL leaves its temporary file behind under that pattern.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace tamr {

/// Creates a new temporary file next to `path` and returns its open descriptor (write only,
/// close-on-exec); its name goes to `temporary`. Throws IoError when it cannot be created.
int create_temporary_file(const std::filesystem::path& path, std::filesystem::path& temporary);

/// The same, closed: the name of a new, empty file that is this writer's alone (for libraries
/// that open files by name). Throws IoError.
std::filesystem::path reserve_temporary_file(const std::filesystem::path& path);

/// fsyncs the directory that holds `file`: a rename is durable only once the directory entry is
/// on disk. File systems that cannot sync a directory (EINVAL) are accepted. Throws IoError.
void sync_parent_directory(const std::filesystem::path& file);

/// Writes all `size` bytes at `offset` of descriptor `fd` (pwrite, again after EINTR or a short
/// write). Throws IoError("cannot write <what>: <reason>").
void write_fully_at(int fd, const void* data, std::size_t size, std::uint64_t offset, const std::string& what);

/// Reads all `size` bytes at `offset` of `fd` (pread, again after EINTR or a short read); a file
/// that ends first is an error. Throws IoError("cannot read <what>: <reason>").
void read_fully_at(int fd, void* data, std::size_t size, std::uint64_t offset, const std::string& what);

}  // namespace tamr
