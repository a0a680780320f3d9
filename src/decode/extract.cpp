#include "tamr/decode/extract.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/codec/brick_residual.hpp"
#include "tamr/decode/brick_decoder.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/store/payload_check.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr {

namespace {

// Validates a node's entry and payload and hands them to the matching decoder call:
// to.constant(value), to.model1(decoder, payload, k, floor) or to.model2(decoder, payload, rank,
// bases, floor); the floor (the entry's, often inactive) is applied to every decoded voxel.
// decode_parsed: the same for a payload parsed (and checked against its entry) already.
template <class To>
void decode_parsed(const ContainerReader& reader, std::uint64_t node_id, const BrickPayload& payload, std::size_t rank, To&& to);

template <class To>
void decode_node(const ContainerReader& reader, std::uint64_t node_id, std::size_t rank, To&& to) {
    const BrickEntry& e = reader.entry(node_id);
    if (e.is_constant()) return to.constant(e.constant);
    PayloadLimits limits;
    limits.max_edge = static_cast<std::uint32_t>(reader.octree().brick_size());
    limits.shells = rank;
    const BrickPayload payload = BrickPayload::parse(reader.payload(node_id), reader.name() + " brick " + std::to_string(node_id), limits);
    check_payload_fits_entry(reader, node_id, payload);
    decode_parsed(reader, node_id, payload, rank, to);
}

template <class To>
void decode_parsed(const ContainerReader& reader, std::uint64_t node_id, const BrickPayload& payload, std::size_t rank, To&& to) {
    const BrickEntry& e = reader.entry(node_id);
    const std::size_t size = reader.octree().brick_size();
    const auto& dims = payload.dims();
    const auto& ranks = payload.ranks();
    // One decoder per thread: its work buffers are reused from brick to brick.
    thread_local BrickDecoder decoder;
    if (const GlobalBases* bases = reader.global_bases()) {
        const BrickId id = reader.octree().brick(node_id);
        if (payload.kind() != PayloadKind::core_only || !(payload.base() == BaseReference{id.level, id.position}))
            throw FormatError(reader.name() + " brick " + std::to_string(node_id) + ": not a model-2 core of this brick");
        std::array<TensorView<const float>, 3> factors;
        for (std::size_t n = 0; n < 3; ++n) {
            const auto rows = GlobalBases::block_rows(reader.octree(), id.level, n, id.position[n]);
            const Tensor<float>& f = bases->decode_factor(id.level, n, id.position[n]);
            if (dims[n] != rows[1] - rows[0] || ranks[n] > f.dim(1) || (!payload.coded() && ranks[n] != f.dim(1)))
                throw FormatError(reader.name() + " brick " + std::to_string(node_id) + ": core does not fit its bases");
            factors[n] = f.view();
        }
        return to.model2(decoder, payload, rank, factors, e.floor);
    }
    if (payload.kind() != PayloadKind::factors_and_core || dims[0] != size || dims[1] != size || dims[2] != size)
        throw FormatError(reader.name() + " brick " + std::to_string(node_id) + ": payload does not fit a " +
                          std::to_string(size) + "^3 model-1 brick");
    // A request above a brick's own ranks (they vary per brick in coded containers) is its full rank.
    to.model1(decoder, payload, std::min<std::size_t>(rank, *std::max_element(ranks.begin(), ranks.end())), e.floor);
}

// Float voxels: at full rank with the payload's residual (brick_residual.hpp), which makes the
// inner voxels those the encoder bounded.
struct ToFloat {
    float* out;
    const ContainerReader& reader;
    std::uint64_t node;
    std::size_t edge() const { return reader.octree().brick_size(); }
    std::size_t voxels() const { return edge() * edge() * edge(); }
    void constant(float v) { std::fill(out, out + voxels(), v); }
    void model1(BrickDecoder& d, const BrickPayload& p, std::size_t k, const BrickFloor& floor) {
        d.decode(p, k, out);
        apply_floor(floor, out, voxels());
        residual(p, k, {}, floor);
    }
    void model2(BrickDecoder& d, const BrickPayload& p, std::size_t k, std::span<const TensorView<const float>, 3> f,
                const BrickFloor& floor) {
        d.decode(p, k, f, out);
        apply_floor(floor, out, voxels());
        residual(p, k, f, floor);
    }
    void residual(const BrickPayload& p, std::size_t k, std::span<const TensorView<const float>> f, const BrickFloor& floor) {
        if (residual_applies(p, k))
            apply_brick_residual(p, f, floor, reader.header().dtype, out, edge(), reader.name() + " brick " + std::to_string(node));
    }
};

// 16-bit codes over the volume's range (a renderer's atlas). A brick whose residual applies goes
// through float voxels with it (as ToFloat), so the atlas shows what extraction writes; the others
// convert as they are reconstructed.
struct ToU16 {
    std::uint16_t* out;
    ToFloat exact;  // its `out`: this thread's scratch cube, for bricks whose residual applies
    float lo, scale;
    void constant(float v) {
        std::uint16_t code;
        to_u16(&v, 1, lo, scale, &code);
        std::fill(out, out + exact.voxels(), code);
    }
    void model1(BrickDecoder& d, const BrickPayload& p, std::size_t k, const BrickFloor& floor) {
        if (!residual_applies(p, k)) return d.decode_u16(p, k, lo, scale, out, floor);
        through_float([&] { exact.model1(d, p, k, floor); });
    }
    void model2(BrickDecoder& d, const BrickPayload& p, std::size_t k, std::span<const TensorView<const float>, 3> f,
                const BrickFloor& floor) {
        if (!residual_applies(p, k)) return d.decode_u16(p, k, f, lo, scale, out, floor);
        through_float([&] { exact.model2(d, p, k, f, floor); });
    }
    template <class Decode>
    void through_float(Decode&& decode) {
        thread_local std::vector<float> cube;
        cube.resize(exact.voxels());
        exact.out = cube.data();
        decode();
        to_u16(cube.data(), cube.size(), lo, scale, out);
    }
};

}  // namespace

void decode_brick_into(const ContainerReader& reader, std::uint64_t node_id, std::size_t rank, float* out) {
    decode_node(reader, node_id, rank, ToFloat{out, reader, node_id});
}

Tensor<float> decode_brick(const ContainerReader& reader, std::uint64_t node_id, std::size_t rank) {
    const std::size_t size = reader.octree().brick_size();
    Tensor<float> out(Shape{size, size, size}, uninitialized);
    decode_brick_into(reader, node_id, rank, out.data());
    return out;
}

namespace {

void check_batch(const ContainerReader& reader, std::span<const std::uint64_t> nodes, std::size_t rank, std::size_t outputs) {
    const std::size_t size = reader.octree().brick_size();
    if (outputs != nodes.size() * size * size * size)
        throw InvalidArgument("decode_bricks: the output holds " + std::to_string(outputs) + " values, " +
                              std::to_string(nodes.size()) + " bricks need " + std::to_string(nodes.size() * size * size * size));
    if (rank > reader.header().rank)
        throw InvalidArgument("rank " + std::to_string(rank) + " exceeds the stored rank " + std::to_string(reader.header().rank));
    for (const std::uint64_t n : nodes)
        if (n >= reader.brick_count()) throw InvalidArgument("decode_bricks: no brick " + std::to_string(n));
}

}  // namespace

void decode_bricks(const ContainerReader& reader, std::span<const std::uint64_t> nodes, std::size_t rank, std::span<float> out) {
    check_batch(reader, nodes, rank, out.size());
    const std::size_t voxels = reader.octree().brick_size() * reader.octree().brick_size() * reader.octree().brick_size();
    ScopedBlasThreads single(1);
    default_thread_pool().parallel_for(nodes.size(), [&](std::size_t i) {
        decode_brick_into(reader, nodes[i], rank, out.data() + i * voxels);
    });
}

void decode_bricks(const ContainerReader& reader, std::span<const std::uint64_t> nodes, std::size_t rank,
                   std::span<std::uint16_t> out) {
    check_batch(reader, nodes, rank, out.size());
    const std::size_t voxels = reader.octree().brick_size() * reader.octree().brick_size() * reader.octree().brick_size();
    const double lo = reader.header().range.min, hi = reader.header().range.max;
    const float scale = hi > lo ? float(65535.0 / (hi - lo)) : 0.f;
    ScopedBlasThreads single(1);
    default_thread_pool().parallel_for(nodes.size(), [&](std::size_t i) {
        decode_node(reader, nodes[i], rank, ToU16{out.data() + i * voxels, ToFloat{nullptr, reader, nodes[i]}, float(lo), scale});
    });
}

void decode_parsed_brick(const ContainerReader& reader, std::uint64_t node_id, const BrickPayload& payload, std::size_t rank,
                         std::span<std::uint16_t> out) {
    check_batch(reader, std::span(&node_id, 1), rank, out.size());
    if (reader.entry(node_id).is_constant()) throw InvalidArgument("decode_parsed_brick: brick " + std::to_string(node_id) + " is constant");
    const double lo = reader.header().range.min, hi = reader.header().range.max;
    const float scale = hi > lo ? float(65535.0 / (hi - lo)) : 0.f;
    ScopedBlasThreads single(1);  // as decode_bricks: the caller's threads decode bricks side by side
    decode_parsed(reader, node_id, payload, rank, ToU16{out.data(), ToFloat{nullptr, reader, node_id}, float(lo), scale});
}

namespace {

// The request's box (the whole level when it is empty), checked before anything is allocated.
Box checked_box(const ContainerReader& reader, const ExtractRequest& request) {
    const Octree& octree = reader.octree();
    if (request.level >= octree.level_count())
        throw InvalidArgument("level " + std::to_string(request.level) + " outside [0, " + std::to_string(octree.level_count() - 1) + "]");
    if (request.rank > reader.header().rank)
        throw InvalidArgument("rank " + std::to_string(request.rank) + " exceeds the stored rank " + std::to_string(reader.header().rank));
    const Dims3& dims = octree.level_dims(request.level);
    Box box = request.box;
    if (box.end == Dims3{0, 0, 0}) box = Box{{0, 0, 0}, dims};
    for (std::size_t n = 0; n < 3; ++n)
        if (box.begin[n] >= box.end[n] || box.end[n] > dims[n])
            throw InvalidArgument("box is empty or leaves level " + std::to_string(request.level) + " of dims " + dims_to_string(dims));
    return box;
}

// Decodes a brick into this thread's buffer (one per thread, whatever calls it): no allocation
// and no first-touch page faults per brick.
const float* decode_into_scratch(const ContainerReader& reader, std::uint64_t node, std::size_t rank) {
    thread_local std::vector<float> scratch;
    const std::size_t edge = reader.octree().brick_size();
    scratch.resize(edge * edge * edge);
    decode_brick_into(reader, node, rank, scratch.data());
    return scratch.data();
}

// The box's slabs of bricks along z and where each slab's voxels go: `target` gives the first
// voxel of the slab starting at box z index z (size[0] x size[1] x depth, x fastest), `done` is
// told when a slab is complete. Every voxel of the box lies in exactly one brick's inner box, so
// nothing is zero-filled first.
template <class Target, class Done>
void extract_slabs(const ContainerReader& reader, const ExtractRequest& request, const Box& box, DecodedBrickCache* cache,
                   Target&& target, Done&& done) {
    const Octree& octree = reader.octree();
    const Dims3 size = box.size();
    const std::size_t inner = octree.inner(), border = octree.border(), edge = octree.brick_size();
    const std::size_t bx0 = box.begin[0] / inner, bx1 = (box.end[0] - 1) / inner;
    const std::size_t by0 = box.begin[1] / inner, by1 = (box.end[1] - 1) / inner;
    for (std::size_t bz = box.begin[2] / inner; bz <= (box.end[2] - 1) / inner; ++bz) {
        const std::size_t z0 = std::max(box.begin[2], bz * inner), z1 = std::min(box.end[2], (bz + 1) * inner);
        float* const slab = target(z0 - box.begin[2], z1 - z0);
        const std::size_t nx = bx1 - bx0 + 1, ny = by1 - by0 + 1;
        ScopedBlasThreads single(1);
        default_thread_pool().parallel_for(nx * ny, [&](std::size_t i) {
            BrickId id;
            id.level = static_cast<std::uint32_t>(request.level);
            id.position = {static_cast<std::uint32_t>(bx0 + i % nx), static_cast<std::uint32_t>(by0 + i / nx),
                           static_cast<std::uint32_t>(bz)};
            const std::uint64_t node = octree.node_id(id);
            DecodedBrickCache::Brick cached;
            if (cache)
                cached = cache->get({node, static_cast<std::uint32_t>(request.rank)},
                                    [&] { return decode_brick(reader, node, request.rank); });
            const float* brick = cache ? cached->data() : decode_into_scratch(reader, node, request.rank);
            const Box in = octree.inner_box(id);
            const std::size_t x0 = std::max(box.begin[0], in.begin[0]), x1 = std::min(box.end[0], in.end[0]);
            const std::size_t y0 = std::max(box.begin[1], in.begin[1]), y1 = std::min(box.end[1], in.end[1]);
            for (std::size_t z = z0; z < z1; ++z)
                for (std::size_t y = y0; y < y1; ++y) {
                    const std::size_t bx = x0 - in.begin[0] + border, by = y - in.begin[1] + border, bzz = z - in.begin[2] + border;
                    std::memcpy(slab + (x0 - box.begin[0]) + size[0] * ((y - box.begin[1]) + size[1] * (z - z0)),
                                brick + bx + edge * (by + edge * bzz), (x1 - x0) * sizeof(float));
                }
        });
        done(z0 - box.begin[2], z1 - z0, slab);
    }
}

}  // namespace

void extract(const ContainerReader& reader, const ExtractRequest& request,
             const std::function<void(std::size_t, std::size_t, std::span<const float>)>& slab, DecodedBrickCache* cache) {
    const Box box = checked_box(reader, request);
    const std::size_t plane = box.size()[0] * box.size()[1];
    std::vector<float> rows;  // one slab at a time, handed over when complete
    extract_slabs(
        reader, request, box, cache,
        [&](std::size_t, std::size_t depth) {
            rows.resize(plane * depth);
            return rows.data();
        },
        [&](std::size_t z, std::size_t depth, const float* data) { slab(z, depth, std::span<const float>(data, plane * depth)); });
}

Tensor<float> extract_region(const ContainerReader& reader, const ExtractRequest& request, DecodedBrickCache* cache) {
    const Box box = checked_box(reader, request);
    const Dims3 size = box.size();
    Tensor<float> out(Shape{size[0], size[1], size[2]}, uninitialized);
    // Slabs land in the output directly.
    extract_slabs(reader, request, box, cache, [&](std::size_t z, std::size_t) { return out.data() + size[0] * size[1] * z; },
                  [](std::size_t, std::size_t, const float*) {});
    return out;
}

}  // namespace tamr
