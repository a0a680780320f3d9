#pragma once
// The .tamr container (docs/format.md, "Container"): a fixed header, the brick payloads, the
// brick index (one entry per octree node, in node-id order), optional global bases, all
// checksummed with xxHash (XXH3-64). The writer streams payloads to <name>.partial, writes
// index and header last, fsyncs and renames; the reader maps the file and validates every
// offset, size, count and checksum before it trusts them, and is safe to share across threads.

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <vector>

#include "tamr/codec/quantization_scheme.hpp"
#include "tamr/hierarchy/brick_sink.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/hierarchy/octree.hpp"
#include "tamr/volume/volume_info.hpp"

namespace tamr {

enum class ModelType : std::uint8_t { bricked = 1, global = 2 };

/// The fixed header at the start of every container; the payloads follow it.
inline constexpr std::size_t kContainerHeaderBytes = 512;

struct ContainerHeader {
    ModelType model = ModelType::bricked;
    DType dtype = DType::f32;  ///< sample type of the source volume
    Dims3 dims{0, 0, 0};
    std::array<double, 3> spacing{1, 1, 1};
    ValueRange range;
    std::uint32_t inner = 28;   ///< brick inner voxels per axis
    std::uint32_t border = 2;   ///< voxels of overlap on each side
    std::uint32_t rank = 16;    ///< stored rank per mode
    QuantizationScheme quantization;
    /// Coded containers (quantization.core == coded): the one core step of every brick, in the
    /// volume's units; 0 otherwise.
    double step = 0;
    std::vector<std::uint32_t> lod_ranks;  ///< ranks whose errors each entry records (model 2), <= 8

    Octree octree() const { return Octree(dims, inner, border); }
};

struct BrickEntry {
    static constexpr std::uint32_t kConstant = 1;  ///< flags: empty brick, one value, no payload
    static constexpr std::uint32_t kFloor = 2;     ///< on disk only: `floor` is active (version 4)

    BrickId brick;
    std::uint32_t flags = 0;
    std::uint32_t rank = 0;          ///< rank of the stored core (0 for constant bricks)
    std::uint64_t offset = 0;        ///< payload position in the file
    std::uint64_t size = 0;          ///< payload bytes
    float constant = 0;              ///< value of a constant brick
    std::uint64_t checksum = 0;      ///< XXH3-64 of the payload
    std::array<float, kMaxLodRanks> lod_errors{};  ///< RMSE per rank of lod_ranks
    BrickFloor floor;                ///< what every decoder applies to the brick (stored as kFloor)

    bool is_constant() const { return flags & kConstant; }
};

class ContainerWriter final : public BrickSink {
public:
    /// Creates its own temporary file next to `path`, "<path>.partial-<pid>-<16 hex digits>",
    /// exclusively (two writers to one name never share one). It is removed on any failure, by
    /// the destructor and on SIGINT/SIGTERM (a handler installed for signals still at their
    /// default disposition); only kill -9 or a crash leaves it behind (docs/format.md).
    /// Throws IoError, InvalidArgument for a bad header.
    ContainerWriter(std::filesystem::path path, ContainerHeader header);
    /// Removes the temporary file unless finish() succeeded.
    ~ContainerWriter() override;
    ContainerWriter(const ContainerWriter&) = delete;
    ContainerWriter& operator=(const ContainerWriter&) = delete;

    /// Appends one brick's payload (thread safe; any order). Throws InvalidArgument for a brick
    /// outside the octree or given twice, IoError when the disk refuses.
    void add_brick(const BrickId& brick, std::span<const unsigned char> payload, std::uint32_t rank,
                   const std::array<float, kMaxLodRanks>& lod_errors = {}, const BrickFloor& floor = {}) override;
    /// Records a constant (empty) brick: no payload.
    void add_constant_brick(const BrickId& brick, float value,
                            const std::array<float, kMaxLodRanks>& lod_errors = {}) override;
    /// The value range of the source, known only at the end of a streaming build.
    void set_range(const ValueRange& range) override { header_.range = range; }
    /// The global bases section (model 2), stored once.
    void set_bases(std::span<const unsigned char> bases) override;

    /// Writes index, bases and header, fsyncs, renames to the final path and fsyncs its
    /// directory. Throws
    /// InvalidArgument if a brick is missing, IoError on failure.
    void finish();

    std::uint64_t payload_bytes() const { return payload_bytes_; }

    /// Distributed builds (store/distributed_writer.hpp): the payloads are written into
    /// temporary_path() by every rank at the offsets the ranks agreed on. place_payloads
    /// reserves the payload section (before any add_brick) and add_placed_brick records one
    /// entry inside it; finish() then works as for any build.
    void place_payloads(std::uint64_t bytes);
    void add_placed_brick(const BrickEntry& entry);
    const std::filesystem::path& temporary_path() const { return temporary_; }

private:
    void write_at(std::uint64_t offset, const void* data, std::size_t size);
    std::filesystem::path path_;
    std::filesystem::path temporary_;
    ContainerHeader header_;
    Octree octree_;
    int fd_ = -1;
    std::mutex mutex_;
    std::uint64_t end_ = 0;
    std::uint64_t payload_bytes_ = 0;
    std::vector<BrickEntry> entries_;
    std::vector<bool> present_;
    std::vector<unsigned char> bases_;
    bool finished_ = false;
    std::size_t cleanup_slot_ = 0;  // the signal handler's entry for temporary_ (container.cpp)
};

class ContainerReader {
public:
    /// Maps and validates the file; throws FormatError naming what is wrong, IoError if it
    /// cannot be read.
    static std::shared_ptr<const ContainerReader> open(const std::filesystem::path& path);
    ~ContainerReader();

    const ContainerHeader& header() const { return header_; }
    const Octree& octree() const { return octree_; }
    const std::string& name() const { return name_; }
    std::uint64_t file_size() const { return size_; }
    std::uint64_t brick_count() const { return entries_.size(); }
    const BrickEntry& entry(std::uint64_t node_id) const { return entries_.at(node_id); }
    const BrickEntry& entry(const BrickId& brick) const { return entries_.at(octree_.node_id(brick)); }
    /// The payload bytes of a non-constant brick after checking its checksum (FormatError).
    std::span<const unsigned char> payload(std::uint64_t node_id) const;
    std::span<const unsigned char> bases() const;
    /// Model 2: the parsed global bases (validated against the header at open); else null.
    const GlobalBases* global_bases() const { return global_bases_.get(); }

private:
    ContainerReader(std::string name, ContainerHeader header, Octree octree) : name_(std::move(name)), header_(std::move(header)), octree_(std::move(octree)) {}
    std::string name_;
    ContainerHeader header_;
    Octree octree_;
    int fd_ = -1;
    const unsigned char* map_ = nullptr;
    std::uint64_t size_ = 0;
    std::uint64_t bases_offset_ = 0, bases_size_ = 0, bases_checksum_ = 0;
    std::vector<BrickEntry> entries_;
    std::shared_ptr<const GlobalBases> global_bases_;
};

/// True if the file starts with the container magic.
bool is_container(const std::filesystem::path& path);

}  // namespace tamr
