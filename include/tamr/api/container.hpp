#pragma once
// The stable facade for reading (docs/api.md): open a container, ask what it holds, read any
// box of any level at any rank into a caller's buffer. What the CLI's `info` and `extract`
// and the Python module use.

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "tamr/core/dtype.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/store/container.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// The LOD errors of one level at one rank (model 2, Sec. 5.3): the mean, standard deviation
/// and maximum over the level's bricks of each brick's RMSE against the original.
struct LodErrorStats {
    std::uint32_t rank = 0;
    double mean = 0, std = 0, max = 0;
};

/// A level's bricks by kind, from the index: constant ones, those with a floor (docs/format.md,
/// flag 2) and the payload bytes of all.
struct LevelBricks {
    std::uint64_t constant = 0, floored = 0, payload_bytes = 0;
};

/// What to read: a level, a rank (0: the stored one; 1..stored truncates every brick, Sec. 3.5)
/// and a box in level voxels, end exclusive (empty: the whole level), as `tamr extract --box`.
using Region = ExtractRequest;

class Container {
public:
    /// Maps and validates the file. `cache_bytes` bounds the decoded bricks kept between reads
    /// (0: none). Throws IoError (missing, unreadable), FormatError (not a valid container).
    static Container open(const std::filesystem::path& path, std::size_t cache_bytes = std::size_t{256} << 20);

    const std::filesystem::path& path() const { return path_; }
    ModelType model() const;
    std::size_t levels() const;
    /// Level dims X, Y, Z (x fastest): ceil(dims / 2^level). Throws InvalidArgument above the root.
    Dims3 dims(std::size_t level = 0) const;
    /// The voxel size at a level (the source's, times 2^level).
    std::array<double, 3> spacing(std::size_t level = 0) const;
    /// The source's sample type: what read() gives back by default.
    DType dtype() const;
    ValueRange value_range() const;
    /// The stored rank per mode (the largest any brick has).
    std::size_t rank() const;
    /// The ranks whose LOD errors every brick records (model 2; empty for model 1).
    std::vector<std::uint32_t> lod_ranks() const;
    /// One entry per LOD rank. Throws InvalidArgument for a level above the root.
    std::vector<LodErrorStats> lod_errors(std::size_t level) const;
    /// One entry per level, from the index.
    std::vector<LevelBricks> level_bricks() const;
    std::uint64_t file_bytes() const;
    /// The JSON document of `tamr info --json` (with every brick when `bricks`).
    std::string info_json(bool bricks = false) const;

    /// The dims a read of `region` fills (its box, or the whole level). Throws InvalidArgument
    /// for a level, rank or box outside the container.
    Dims3 region_dims(const Region& region) const;
    /// Reads `region` as floats into `out` (region_dims voxels, x fastest). Thread safe.
    void read(const Region& region, std::span<float> out) const;
    /// Reads `region` as samples of `type` (rounded to nearest and clamped for integers, as
    /// `tamr extract` writes them) into `out` (voxels x dtype_size(type) bytes). Thread safe.
    void read(const Region& region, DType type, std::span<std::byte> out) const;
    /// The same into a new tensor of floats.
    Tensor<float> read(const Region& region = {}) const;

    /// The reader underneath, for what the facade does not cover (brick entries, payloads).
    const ContainerReader& reader() const { return *reader_; }

private:
    Container() = default;
    Region checked(const Region& region) const;
    std::filesystem::path path_;
    std::shared_ptr<const ContainerReader> reader_;
    std::shared_ptr<DecodedBrickCache> cache_;
    std::vector<std::vector<LodErrorStats>> lod_stats_;  ///< per level, per LOD rank (one pass at open)
};

}  // namespace tamr
