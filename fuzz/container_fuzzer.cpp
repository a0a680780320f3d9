// libFuzzer target for the .tamr reader and the brick payload parser: any bytes must either open
// and decode or be refused with a tamr::Error; never a crash, leak or undefined behaviour (built
// with ASan + UBSan). `make test-fuzz` runs it briefly; inputs that once broke it are kept in
// tests/store/regressions/ and replayed by the unit test Container.MutatedFilesNeverCrashTheReader.
//
// Random bytes stop at the checksums, so the custom mutator below edits the fields of a valid
// container (header, index entries, bases, payload headers) and re-seals every XXH3 checksum
// (tests/support/container_bytes.hpp): the reader's field checks are what gets fuzzed.
// TAMR_FUZZ_REGRESSIONS=<dir> writes one re-sealed input per reader bug of issue 16 and exits.

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <type_traits>

#include "support/container_bytes.hpp"

#include "tamr/codec/brick_payload.hpp"
#include "tamr/codec/brick_residual.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/store/container.hpp"
#include "tamr/store/payload_check.hpp"
#include "tamr/tensor/lapack.hpp"

namespace {

// A small valid container for the seed corpus: TAMR_FUZZ_SEED=<file> writes it and exits.
void write_seed(const char* path) {
    tamr::ContainerHeader h;
    h.dims = {40, 20, 10};
    h.rank = 4;
    tamr::ContainerWriter w(path, h);
    const tamr::Octree o = h.octree();
    for (std::uint64_t id = 0; id < o.total_bricks(); ++id) {
        tamr::TuckerModel<float> m;
        m.core = tamr::Tensor<float>(tamr::Shape{4, 4, 4});
        m.core(0, 0, 0) = 10.f + float(id);
        m.core(1, 2, 3) = -1.f;
        for (int n = 0; n < 3; ++n) {
            m.factors.emplace_back(tamr::Shape{32, 4});
            for (std::size_t i = 0; i < 4; ++i) m.factors.back()(i, i) = 1.f;
        }
        if (id % 2)
            w.add_constant_brick(o.brick(id), 2.f);
        else
            w.add_brick(o.brick(id), tamr::encode_brick(m, tamr::default_quantization_scheme(), {id % 4 == 0, 3}), 4, {});
    }
    w.finish();
}

// A small valid coded container (the rate–distortion payloads, version 2, brick floors and
// residual sections):
// beside the first seed.
void write_coded_seed(const std::string& path) {
    tamr::ContainerHeader h;
    h.dims = {40, 20, 10};
    h.rank = 32;
    h.quantization = tamr::coded_quantization_scheme();
    h.step = 0.5;
    tamr::ContainerWriter w(path, h);
    const tamr::Octree o = h.octree();
    for (std::uint64_t id = 0; id < o.total_bricks(); ++id) {
        tamr::QuantizedTucker q;
        q.dims = {32, 32, 32};
        q.ranks = {3, 2, 4};
        q.allocate();
        q.core[0] = 40 + int(id);
        q.core[5] = -3;
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t c = 0; c < q.ranks[n]; ++c) {
                q.factor_exponents[n][c] = static_cast<std::uint8_t>(20 + c);
                for (std::size_t row = 0; row < 32; ++row) q.factors[n][row + 32 * c] = int((row * 7 + c * 3) % 11) - 5;
            }
        // Every other brick with a floor (container version 4), every third a residual: coded as
        // version 5 wrote them (every sixth) or as version 6 does.
        const tamr::BrickFloor floor{id % 2 == 0, -1.f, 2.5f};
        std::vector<unsigned char> payload = tamr::encode_coded(q, 0.5f, {32, 32, 32});
        if (id % 3 == 0) {
            const tamr::ResidualBox box{{2, 2, 2}, {28, 16, 6}};
            std::vector<float> base;
            tamr::residual_base(tamr::BrickPayload::parse(payload), {}, box, floor, tamr::DType::f32, base);
            std::vector<std::int32_t> codes(box.voxels());
            for (std::size_t i = 0; i < codes.size(); ++i) codes[i] = i % 7 == 0 ? int(i % 5) - 2 : 0;
            const auto coding = id % 6 == 0 ? tamr::ResidualCoding::v1 : tamr::ResidualCoding::v2;
            const std::vector<unsigned char> stream = tamr::encode_residual(codes, box.size, base, floor, 0.25f, coding);
            tamr::attach_residual(payload, 0.25f, box, stream, coding);
        }
        w.add_brick(o.brick(id), payload, 4, {}, floor);
    }
    w.finish();
}

// A small valid model-2 container (global bases, a few cores): written beside the first seed;
// `coded`: the rate–distortion mode's (bases section version 5, coded cores; level 0's with
// residual sections).
void write_global_seed(const std::string& path, bool coded = false) {
    tamr::ContainerHeader h;
    h.model = tamr::ModelType::global;
    if (coded) {
        h.quantization = tamr::coded_quantization_scheme();
        h.step = 0.5;
    }
    h.dims = {40, 20, 10};
    h.inner = 16;
    h.border = 3;
    h.rank = 4;
    h.lod_ranks = {2, 4};
    const tamr::Octree o = h.octree();
    std::array<tamr::Tensor<double>, 3> f;
    std::array<std::vector<double>, 3> e;
    for (std::size_t n = 0; n < 3; ++n) {
        f[n] = tamr::random_orthonormal<double>(h.dims[n], 4, n + 1);
        e[n] = {4, 3, 2, 1};
    }
    tamr::GlobalBasesOptions options;
    options.inner_rows = coded;
    tamr::GlobalBases bases = tamr::GlobalBases::build(o, f, e, options);
    if (coded) bases.quantize_coded(o, 0.05, 2);
    tamr::ContainerWriter w(path, h);
    w.set_bases(bases.serialize());
    for (std::uint64_t id = 0; id < o.total_bricks(); ++id) {
        const tamr::BrickId b = o.brick(id);
        std::array<std::uint32_t, 3> dims{};
        std::array<std::size_t, 3> ranks{};
        for (std::size_t n = 0; n < 3; ++n) {
            const auto rows = tamr::GlobalBases::block_rows(o, b.level, n, b.position[n]);
            dims[n] = static_cast<std::uint32_t>(rows[1] - rows[0]);
            ranks[n] = bases.block(b.level, n, b.position[n]).basis.dim(1);
        }
        if (id % 2) {
            w.add_constant_brick(b, 2.f, {0.5f, 0.25f});
            continue;
        }
        const tamr::BaseReference base{b.level, b.position};
        if (coded) {
            tamr::QuantizedTucker q;
            for (std::size_t n = 0; n < 3; ++n) q.ranks[n] = static_cast<std::uint32_t>(std::min<std::size_t>(ranks[n], 2));
            q.allocate();
            q.core[0] = 20 + int(id);
            q.core.back() = -3;
            const std::uint32_t rank = *std::max_element(q.ranks.begin(), q.ranks.end());
            std::vector<unsigned char> payload = tamr::encode_coded(q, 0.5f, dims, base);
            if (b.level == 0) {
                // A residual over the inner box, in the decoded cube's coordinates (from the border on).
                const tamr::Box inner = o.inner_box(b);
                tamr::ResidualBox box;
                std::array<tamr::TensorView<const float>, 3> factors;
                for (std::size_t n = 0; n < 3; ++n) {
                    box.begin[n] = h.border;
                    box.size[n] = static_cast<std::uint32_t>(inner.size()[n]);
                    factors[n] = bases.decode_factor(0, n, b.position[n]).view();
                }
                std::vector<float> values;
                tamr::residual_base(tamr::BrickPayload::parse(payload), factors, box, {}, tamr::DType::f32, values);
                std::vector<std::int32_t> codes(box.voxels());
                for (std::size_t i = 0; i < codes.size(); i += 5) codes[i] = int(i % 3) - 1;
                tamr::attach_residual(payload, 0.125f, box, tamr::encode_residual(codes, box.size, values, {}, 0.125f));
            }
            w.add_brick(b, payload, rank, {0.5f, 0.25f});
            continue;
        }
        tamr::Tensor<float> core(tamr::Shape{ranks[0], ranks[1], ranks[2]});
        core(0, 0, 0) = 10.f + float(id);
        core(1, 1, 1) = -1.f;
        w.add_brick(b, tamr::encode_core(core, dims, tamr::default_quantization_scheme(), base, {id % 4 == 0, 3}), 4,
                    {0.5f, 0.25f});
    }
    w.finish();
}

using tamr::test::ContainerBytes;

std::string read_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_file(const std::filesystem::path& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Values that sit on the edges of the checks: zero, one, the type's extremes, and for floats
// NaN, infinities, huge and tiny ones.
template <class V>
V interesting(std::mt19937_64& rng) {
    if constexpr (std::is_floating_point_v<V>) {
        const V values[] = {0, 1, -1, 2, 0.5, std::numeric_limits<V>::quiet_NaN(), std::numeric_limits<V>::infinity(),
                            -std::numeric_limits<V>::infinity(), V(1e30), V(-1e30), std::numeric_limits<V>::max(),
                            std::numeric_limits<V>::denorm_min()};
        return rng() % 4 == 0 ? static_cast<V>(std::uniform_real_distribution<double>(-4, 4)(rng))
                              : values[rng() % std::size(values)];
    } else {
        const V values[] = {V(0), V(1), V(2), V(-1), std::numeric_limits<V>::max(), V(std::numeric_limits<V>::max() / 2),
                            V(100000), V(7), V(8), V(32)};
        return rng() % 4 == 0 ? static_cast<V>(rng()) : values[rng() % std::size(values)];
    }
}

template <class V>
void put_interesting(ContainerBytes& c, std::size_t at, std::mt19937_64& rng) {
    if (at + sizeof(V) <= c.bytes.size()) c.put(at, interesting<V>(rng));
}

// One structured edit of a valid container; the caller re-seals. Field offsets: docs/format.md.
void edit_container(ContainerBytes& c, std::mt19937_64& rng) {
    const std::size_t size = c.bytes.size();
    switch (rng() % 5) {
        case 0: {  // a header field
            struct Field {
                std::size_t at;
                char type;  // b u8, u u32, q u64, d f64
            };
            static const Field fields[] = {{16, 'b'}, {17, 'b'}, {18, 'b'}, {19, 'b'}, {20, 'b'}, {21, 'b'}, {24, 'q'},
                                           {32, 'q'}, {40, 'q'}, {48, 'd'}, {56, 'd'}, {64, 'd'}, {72, 'd'}, {80, 'd'},
                                           {88, 'u'}, {92, 'u'}, {96, 'u'}, {100, 'u'}, {104, 'u'}, {108, 'u'}, {112, 'u'},
                                           {116, 'u'}, {140, 'q'}, {148, 'q'}, {156, 'q'}, {164, 'q'}, {172, 'q'},
                                           {180, 'q'}, {188, 'q'}, {212, 'q'}};
            const Field f = fields[rng() % std::size(fields)];
            if (f.type == 'b') put_interesting<std::uint8_t>(c, f.at, rng);
            else if (f.type == 'u') put_interesting<std::uint32_t>(c, f.at, rng);
            else if (f.type == 'q') put_interesting<std::uint64_t>(c, f.at, rng);
            else put_interesting<double>(c, f.at, rng);
            break;
        }
        case 1: {  // an index entry field, or (1 in 4) a byte of the stored zstd frame itself
            if (rng() % 4 == 0 && c.index_inside() && c.get<std::uint64_t>(ContainerBytes::kIndexBytes) > 0) {
                std::string stored = c.bytes.substr(static_cast<std::size_t>(c.get<std::uint64_t>(ContainerBytes::kIndexOffset)),
                                                    static_cast<std::size_t>(c.get<std::uint64_t>(ContainerBytes::kIndexBytes)));
                if (rng() % 2) stored[rng() % stored.size()] ^= static_cast<char>(1 + rng() % 255);
                else stored.resize(rng() % stored.size());  // truncated
                c.replace_index(stored);  // kept as edited: reseal() then seals it as it is
                break;
            }
            const std::uint64_t count = c.brick_count();
            if (count == 0 || !c.index_inside()) break;
            const std::uint64_t e = rng() % count;
            static const std::size_t u32_fields[] = {0, 4, 8, 12, 16, 20};
            static const std::size_t float_fields[] = {40, 44, 88};  // constant, floor margin, floor value
            switch (rng() % 5) {
                case 0: c.entry_put(e, u32_fields[rng() % std::size(u32_fields)], interesting<std::uint32_t>(rng)); break;
                case 1: c.entry_put(e, rng() % 2 ? 24 : 32, interesting<std::uint64_t>(rng)); break;
                case 2: c.entry_put(e, float_fields[rng() % std::size(float_fields)], interesting<float>(rng)); break;
                case 3:  // a floor switched on or off (entry flag 2)
                    c.entry_put(e, ContainerBytes::kEntryFlags, c.entry_get<std::uint32_t>(e, ContainerBytes::kEntryFlags) ^ 2u);
                    break;
                default: c.entry_put(e, 56 + 4 * (rng() % 8), interesting<float>(rng));
            }
            break;
        }
        case 2: {  // a value or block field of the bases section
            const auto at = c.get<std::uint64_t>(ContainerBytes::kBasesOffset), bytes = c.get<std::uint64_t>(ContainerBytes::kBasesBytes);
            if (bytes < 8 || at > size || bytes > size - at) break;
            const std::size_t where = static_cast<std::size_t>(at + 4 * (rng() % (bytes / 4)));
            if (rng() % 2) put_interesting<float>(c, where, rng);
            else put_interesting<std::uint32_t>(c, where, rng);
            break;
        }
        default: {  // a field of a payload's header, or a byte of its body
            const std::uint64_t count = c.brick_count();
            if (count == 0 || !c.index_inside()) break;
            const std::uint64_t id = rng() % count;
            if (c.constant(id)) break;
            const auto offset = c.entry_get<std::uint64_t>(id, ContainerBytes::kEntryOffset), bytes = c.entry_get<std::uint64_t>(id, ContainerBytes::kEntrySize);
            if (bytes < 4 || offset > size || bytes > size - offset) break;
            if (rng() % 3 == 0) {
                c.bytes[static_cast<std::size_t>(offset + rng() % bytes)] ^= static_cast<char>(1 + rng() % 255);
            } else {
                const std::size_t field = static_cast<std::size_t>(offset + 4 * (rng() % std::min<std::uint64_t>(20, bytes / 4)));
                switch (rng() % 4) {
                    case 0: put_interesting<std::uint8_t>(c, field, rng); break;
                    case 1: put_interesting<std::uint16_t>(c, field, rng); break;
                    case 2: put_interesting<std::uint32_t>(c, field, rng); break;
                    default: put_interesting<float>(c, field, rng);
                }
            }
        }
    }
}

// One input per reader bug of issue 16, each a re-sealed edit of a seed: kept in
// tests/store/regressions/ and replayed by Container.MutatedFilesNeverCrashTheReader.
void write_regressions(const std::filesystem::path& dir) {
    std::filesystem::create_directories(dir);
    const auto scratch = std::filesystem::temp_directory_path() / ("tamr_fuzz_seed_" + std::to_string(::getpid()));
    write_seed((scratch.string() + ".tamr").c_str());
    write_global_seed(scratch.string() + "_global.tamr");
    const std::string model1 = read_file(scratch.string() + ".tamr"), model2 = read_file(scratch.string() + "_global.tamr");
    std::filesystem::remove(scratch.string() + ".tamr");
    std::filesystem::remove(scratch.string() + "_global.tamr");
    auto first_payload = [](ContainerBytes& c) {
        for (std::uint64_t id = 0; id < c.brick_count(); ++id)
            if (!c.constant(id)) return id;
        return std::uint64_t{0};
    };
    const auto make = [&](const std::string& name, const std::string& seed, auto edit) {
        ContainerBytes c{seed};
        edit(c);
        c.reseal();
        write_file(dir / name, c.bytes);
    };
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    make("issue16-range-nan.tamr", model1, [&](ContainerBytes& c) { c.put(ContainerBytes::kRange, nan); });
    make("issue16-range-inf.tamr", model1, [&](ContainerBytes& c) { c.put(ContainerBytes::kRange + 8, inf); });
    make("issue16-lod-rank-0.tamr", model2, [](ContainerBytes& c) { c.put(ContainerBytes::kLodRanks, std::uint32_t{0}); });
    make("issue16-lod-rank-100000.tamr", model2, [](ContainerBytes& c) { c.put(ContainerBytes::kLodRanks + 4, std::uint32_t{100000}); });
    make("issue16-border-0.tamr", model1, [](ContainerBytes& c) { c.put(ContainerBytes::kBorder, std::uint32_t{0}); });
    make("issue16-payload-1-byte.tamr", model1,
         [&](ContainerBytes& c) { c.entry_put(first_payload(c), ContainerBytes::kEntrySize, std::uint64_t{1}); });
    make("issue16-entry-rank-differs.tamr", model1,
         [&](ContainerBytes& c) { c.entry_put(first_payload(c), ContainerBytes::kEntryRank, std::uint32_t{3}); });
    make("issue16-entry-rank-differs-global.tamr", model2,
         [&](ContainerBytes& c) { c.entry_put(first_payload(c), ContainerBytes::kEntryRank, std::uint32_t{3}); });
    make("issue16-bases-1e30.tamr", model2, [](ContainerBytes& c) {
        c.put(static_cast<std::size_t>(c.get<std::uint64_t>(ContainerBytes::kBasesOffset)) + 32, 1e30f);
    });
}

}  // namespace

extern "C" std::size_t LLVMFuzzerMutate(std::uint8_t* data, std::size_t size, std::size_t max_size);

// Mostly structured edits of a container, re-sealed; sometimes libFuzzer's own byte mutations
// (which also find the checksum and size checks themselves).
extern "C" std::size_t LLVMFuzzerCustomMutator(std::uint8_t* data, std::size_t size, std::size_t max_size, unsigned int seed) {
    std::mt19937_64 rng(seed);
    if (size < 512 + 16 || std::memcmp(data, "TAMRCON\n", 8) != 0 || rng() % 5 == 0)
        return LLVMFuzzerMutate(data, size, max_size);
    ContainerBytes c{std::string(reinterpret_cast<const char*>(data), size)};
    for (int edits = 1 + int(rng() % 3); edits > 0; --edits) edit_container(c, rng);
    c.reseal();  // the index may change size (zstd): the file with it
    if (c.bytes.size() > max_size) return LLVMFuzzerMutate(data, size, max_size);
    std::memcpy(data, c.bytes.data(), c.bytes.size());
    return c.bytes.size();
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
    if (const char* dir = std::getenv("TAMR_FUZZ_REGRESSIONS")) {
        write_regressions(dir);
        std::exit(0);
    }
    if (const char* seed = std::getenv("TAMR_FUZZ_SEED")) {
        write_seed(seed);
        write_global_seed(std::filesystem::path(seed).replace_extension("").string() + "_global.tamr");
        write_coded_seed(std::filesystem::path(seed).replace_extension("").string() + "_coded.tamr");
        write_global_seed(std::filesystem::path(seed).replace_extension("").string() + "_global_coded.tamr", true);
        std::exit(0);
    }
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    // The reader maps files: hand it an in-memory file.
    const int fd = memfd_create("tamr-fuzz", 0);
    if (fd < 0) return 0;
    for (std::size_t done = 0; done < size;) {
        const ssize_t n = write(fd, data + done, size - done);
        if (n <= 0) break;
        done += static_cast<std::size_t>(n);
    }
    try {
        const auto reader = tamr::ContainerReader::open("/proc/self/fd/" + std::to_string(fd));
        for (std::uint64_t id = 0; id < reader->brick_count(); ++id) {
            if (reader->entry(id).is_constant()) continue;
            const tamr::BrickPayload p = tamr::BrickPayload::parse(reader->payload(id));
            tamr::check_payload_fits_entry(*reader, id, p);
            (void)p.model();
            (void)tamr::decode_brick(*reader, id, 0);  // both models' decoders on what passed validation
        }
    } catch (const tamr::Error&) {
        // refused with a message: fine
    }
    // Raw payload bytes too: the parser must hold on its own.
    try {
        (void)tamr::BrickPayload::parse(std::span(data, size)).model();
    } catch (const tamr::Error&) {
    }
    // And as a bases section of a small octree (behind the container's checksums the reader
    // only ever parses authentic sections; the parser must hold on its own too).
    try {
        static const tamr::Octree octree({40, 20, 10}, 16, 3);
        (void)tamr::GlobalBases::parse(std::span(data, size), octree, 4);
    } catch (const tamr::Error&) {
    }
    close(fd);
    return 0;
}
