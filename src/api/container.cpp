#include "tamr/api/container.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

#include "tamr/core/error.hpp"
#include "tamr/volume/volume_sink.hpp"

namespace tamr {

namespace {
std::vector<std::vector<LodErrorStats>> lod_statistics(const ContainerReader& reader);
}  // namespace

Container Container::open(const std::filesystem::path& path, std::size_t cache_bytes) {
    Container c;
    c.path_ = path;
    c.reader_ = ContainerReader::open(path);
    if (cache_bytes) c.cache_ = std::make_shared<DecodedBrickCache>(cache_bytes);
    c.lod_stats_ = lod_statistics(*c.reader_);
    return c;
}

ModelType Container::model() const { return reader_->header().model; }
std::size_t Container::levels() const { return reader_->octree().level_count(); }
DType Container::dtype() const { return reader_->header().dtype; }
ValueRange Container::value_range() const { return reader_->header().range; }
std::size_t Container::rank() const { return reader_->header().rank; }
std::vector<std::uint32_t> Container::lod_ranks() const { return reader_->header().lod_ranks; }
std::uint64_t Container::file_bytes() const { return reader_->file_size(); }

namespace {

void check_level(const ContainerReader& reader, std::size_t level) {
    if (level >= reader.octree().level_count())
        throw InvalidArgument("level " + std::to_string(level) + " outside [0, " + std::to_string(reader.octree().level_count() - 1) + "]");
}

// Per level, per LOD rank: mean, standard deviation and maximum of the bricks' errors.
std::vector<std::vector<LodErrorStats>> lod_statistics(const ContainerReader& reader) {
    const ContainerHeader& h = reader.header();
    const std::size_t levels = reader.octree().level_count(), ranks = h.lod_ranks.size();
    std::vector<std::vector<LodErrorStats>> out(levels, std::vector<LodErrorStats>(ranks));
    std::vector<std::vector<double>> sum(levels, std::vector<double>(ranks)), squares = sum;
    std::vector<std::uint64_t> count(levels, 0);
    for (std::uint64_t i = 0; i < reader.brick_count(); ++i) {
        const BrickEntry& e = reader.entry(i);
        count[e.brick.level]++;
        for (std::size_t r = 0; r < ranks; ++r) {
            const double v = e.lod_errors[r];
            sum[e.brick.level][r] += v;
            squares[e.brick.level][r] += v * v;
            out[e.brick.level][r].max = std::max(out[e.brick.level][r].max, v);
        }
    }
    for (std::size_t l = 0; l < levels; ++l)
        for (std::size_t r = 0; r < ranks; ++r) {
            const double n = double(std::max<std::uint64_t>(1, count[l]));
            LodErrorStats& s = out[l][r];
            s.rank = h.lod_ranks[r];
            s.mean = sum[l][r] / n;
            s.std = std::sqrt(std::max(0.0, squares[l][r] / n - s.mean * s.mean));
        }
    return out;
}

}  // namespace

Dims3 Container::dims(std::size_t level) const {
    check_level(*reader_, level);
    return reader_->octree().level_dims(level);
}

std::array<double, 3> Container::spacing(std::size_t level) const {
    check_level(*reader_, level);
    const double scale = double(std::size_t{1} << level);
    const auto& s = reader_->header().spacing;
    return {s[0] * scale, s[1] * scale, s[2] * scale};
}

std::vector<LodErrorStats> Container::lod_errors(std::size_t level) const {
    check_level(*reader_, level);
    return lod_stats_[level];
}

Region Container::checked(const Region& region) const {
    check_level(*reader_, region.level);
    const ContainerHeader& h = reader_->header();
    if (region.rank > h.rank)
        throw InvalidArgument("rank " + std::to_string(region.rank) + " above the stored rank " + std::to_string(h.rank));
    const Dims3& d = reader_->octree().level_dims(region.level);
    Region r = region;
    const bool whole = r.box.begin == Dims3{0, 0, 0} && r.box.end == Dims3{0, 0, 0};
    if (whole) r.box = Box{{0, 0, 0}, d};
    for (std::size_t n = 0; n < 3; ++n)
        if (r.box.begin[n] >= r.box.end[n] || r.box.end[n] > d[n])
            throw InvalidArgument("box " + std::to_string(r.box.begin[0]) + "," + std::to_string(r.box.begin[1]) + "," +
                                  std::to_string(r.box.begin[2]) + "," + std::to_string(r.box.end[0]) + "," +
                                  std::to_string(r.box.end[1]) + "," + std::to_string(r.box.end[2]) + " is empty or leaves level " +
                                  std::to_string(r.level) + " of dims " + dims_to_string(d));
    return r;
}

Dims3 Container::region_dims(const Region& region) const { return checked(region).box.size(); }

void Container::read(const Region& region, std::span<float> out) const {
    const Region r = checked(region);
    const Dims3 size = r.box.size();
    const std::size_t voxels = size[0] * size[1] * size[2];
    if (out.size() != voxels)
        throw InvalidArgument("read: a buffer of " + std::to_string(out.size()) + " floats for " + std::to_string(voxels) + " voxels");
    const std::size_t slice = size[0] * size[1];
    extract(*reader_, r, [&](std::size_t z, std::size_t depth, std::span<const float> data) {
        std::copy(data.begin(), data.begin() + std::ptrdiff_t(slice * depth), out.begin() + std::ptrdiff_t(slice * z));
    }, cache_.get());
}

void Container::read(const Region& region, DType type, std::span<std::byte> out) const {
    const Region r = checked(region);
    const Dims3 size = r.box.size();
    const std::size_t voxels = size[0] * size[1] * size[2], bytes = dtype_size(type);
    if (out.size() != voxels * bytes)
        throw InvalidArgument("read: a buffer of " + std::to_string(out.size()) + " bytes for " + std::to_string(voxels) + " voxels of " +
                              std::string(dtype_name(type)));
    const std::size_t slice = size[0] * size[1];
    extract(*reader_, r, [&](std::size_t z, std::size_t depth, std::span<const float> data) {
        encode_samples(data.first(slice * depth), type, reinterpret_cast<unsigned char*>(out.data()) + slice * z * bytes);
    }, cache_.get());
}

Tensor<float> Container::read(const Region& region) const {
    const Dims3 size = region_dims(region);
    Tensor<float> out(Shape{size[0], size[1], size[2]}, uninitialized);
    read(region, std::span(out.data(), out.numel()));
    return out;
}

std::vector<LevelBricks> Container::level_bricks() const {
    std::vector<LevelBricks> out(reader_->octree().level_count());
    for (std::uint64_t i = 0; i < reader_->brick_count(); ++i) {
        const BrickEntry& e = reader_->entry(i);
        LevelBricks& l = out[e.brick.level];
        l.constant += e.is_constant();
        l.floored += e.floor.active;
        l.payload_bytes += e.size;
    }
    return out;
}

std::string Container::info_json(bool bricks) const {
    const ContainerReader& reader = *reader_;
    const ContainerHeader& h = reader.header();
    const Octree& octree = reader.octree();
    const std::vector<LevelBricks> kinds = level_bricks();
    const double voxels = double(h.dims[0]) * double(h.dims[1]) * double(h.dims[2]);
    nlohmann::json j;
    j["file"] = path_.string();
    j["format"] = "tamr";
    j["model"] = h.model == ModelType::bricked ? "bricked" : "global";
    j["dims"] = {h.dims[0], h.dims[1], h.dims[2]};
    j["dtype"] = std::string(dtype_name(h.dtype));
    j["spacing"] = {h.spacing[0], h.spacing[1], h.spacing[2]};
    j["min"] = h.range.min;
    j["max"] = h.range.max;
    j["brick_size"] = octree.brick_size();
    j["brick_inner"] = h.inner;
    j["border"] = h.border;
    j["rank"] = h.rank;
    j["quantization"] = h.quantization.name();
    j["bytes"] = reader.file_size();
    j["bytes_per_voxel"] = double(reader.file_size()) / voxels;
    j["bases_bytes"] = reader.bases().size();
    nlohmann::json levels = nlohmann::json::array();
    for (std::size_t l = 0; l < octree.level_count(); ++l) {
        const Dims3& d = octree.level_dims(l);
        const auto& g = octree.grid(l);
        levels.push_back({{"level", l}, {"dims", {d[0], d[1], d[2]}}, {"grid", {g[0], g[1], g[2]}},
                          {"bricks", octree.brick_count(l)}, {"constant_bricks", kinds[l].constant}, {"floored_bricks", kinds[l].floored},
                          {"payload_bytes", kinds[l].payload_bytes}});
    }
    j["lod_ranks"] = h.lod_ranks;
    if (!h.lod_ranks.empty()) {
        // RMSE against the original at full resolution per brick (Sec. 6.3): mean, std, max
        // over the bricks of each level, per LOD rank.
        for (std::size_t l = 0; l < octree.level_count(); ++l) {
            nlohmann::json errors = nlohmann::json::array();
            for (const LodErrorStats& s : lod_stats_[l])
                errors.push_back({{"rank", s.rank}, {"mean", s.mean}, {"std", s.std}, {"max", s.max}});
            levels[l]["lod_errors"] = errors;
        }
    }
    j["levels"] = levels;
    if (bricks) {
        nlohmann::json list = nlohmann::json::array();
        for (std::uint64_t i = 0; i < reader.brick_count(); ++i) {
            const BrickEntry& e = reader.entry(i);
            nlohmann::json b{{"node", i},
                             {"level", e.brick.level},
                             {"position", {e.brick.position[0], e.brick.position[1], e.brick.position[2]}},
                             {"constant", e.is_constant()},
                             {"rank", e.rank},
                             {"bytes", e.size}};
            if (e.is_constant()) b["value"] = e.constant;
            if (e.floor.active) b["floor"] = {{"value", e.floor.value}, {"margin", e.floor.margin}};
            b["lod_errors"] = std::vector<float>(e.lod_errors.begin(), e.lod_errors.begin() + std::ptrdiff_t(h.lod_ranks.size()));
            list.push_back(std::move(b));
        }
        j["bricks"] = list;
    }
    return j.dump(2);
}

}  // namespace tamr
