// libFuzzer target for the .tamr reader and the brick payload parser: any bytes must either open
// and decode or be refused with a tamr::Error; never a crash, leak or undefined behaviour (built
// with ASan + UBSan). `make test-fuzz` runs it briefly; inputs that once broke it are kept in
// tests/store/regressions/ and replayed by the unit test Container.MutatedFilesNeverCrashTheReader.

#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/store/container.hpp"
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

// A small valid model-2 container (global bases, a few cores): written beside the first seed.
void write_global_seed(const std::string& path) {
    tamr::ContainerHeader h;
    h.model = tamr::ModelType::global;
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
    const tamr::GlobalBases bases = tamr::GlobalBases::build(o, f, e);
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
        tamr::Tensor<float> core(tamr::Shape{ranks[0], ranks[1], ranks[2]});
        core(0, 0, 0) = 10.f + float(id);
        core(1, 1, 1) = -1.f;
        const tamr::BaseReference base{b.level, b.position};
        w.add_brick(b, tamr::encode_core(core, dims, tamr::default_quantization_scheme(), base, {id % 4 == 0, 3}), 4,
                    {0.5f, 0.25f});
    }
    w.finish();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
    if (const char* seed = std::getenv("TAMR_FUZZ_SEED")) {
        write_seed(seed);
        write_global_seed(std::filesystem::path(seed).replace_extension("").string() + "_global.tamr");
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
