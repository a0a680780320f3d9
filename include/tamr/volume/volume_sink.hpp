#pragma once
// Writers of volumes, fed z-slabs in order. Data goes to a temporary file next to the target
// and is renamed into place by commit(); a sink destroyed without commit() removes it, so a
// failed or interrupted conversion never leaves a file under the final name.

#include <cstddef>
#include <filesystem>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "tamr/volume/volume_info.hpp"

namespace tamr {

class VolumeSink {
public:
    virtual ~VolumeSink();

    const VolumeInfo& info() const { return info_; }

    /// Writes slices [z0, z0 + depth) from `slab` (X*Y*depth floats). Slabs must come in order
    /// without gaps (z0 = slices written so far). Integer types round to nearest and clamp to
    /// their range. Throws InvalidArgument out of order, IoError when the disk refuses.
    void write_slab(std::size_t z0, std::size_t depth, std::span<const float> slab);

    /// Flushes, fsyncs and renames the temporary file to the target. Throws InvalidArgument if
    /// not every slice was written, IoError on failure.
    void commit();

    const std::filesystem::path& path() const { return path_; }

protected:
    VolumeSink(VolumeInfo info, std::filesystem::path path);
    /// The format's writer for one slab of samples already converted to info().dtype
    /// (`bytes` holds X*Y*depth samples, little endian).
    virtual void do_write_slab(std::size_t z0, std::size_t depth, std::span<const unsigned char> bytes) = 0;
    /// Called by commit() before the rename: finish the temporary file(s).
    virtual void do_finish() = 0;
    /// Temporary files of this sink, renamed in order to their targets by commit().
    void add_output(std::filesystem::path temporary, std::filesystem::path target);
    const std::filesystem::path& temporary_path(std::size_t i) const { return outputs_[i].first; }

    VolumeInfo info_;
    std::filesystem::path path_;

private:
    std::vector<std::pair<std::filesystem::path, std::filesystem::path>> outputs_;
    std::size_t written_ = 0;
    bool committed_ = false;
    std::vector<unsigned char> staging_;
};

/// Converts floats to `type` (round to nearest and clamp for integers) into little-endian bytes.
void encode_samples(std::span<const float> in, DType type, unsigned char* out);

/// Decodes `count` samples of `type` (little endian unless `big_endian`) to float.
void decode_samples(const unsigned char* in, std::size_t count, DType type, bool big_endian, float* out);

}  // namespace tamr
