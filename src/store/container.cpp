#include "tamr/store/container.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>
#include <zstd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <random>

#include "tamr/codec/step_quantizer.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"
#include "tamr/volume/volume_source.hpp"

namespace tamr {

static_assert(std::endian::native == std::endian::little, "the container is little endian");

namespace {

constexpr char kMagic[8] = {'T', 'A', 'M', 'R', 'C', 'O', 'N', '\n'};
constexpr char kFooter[8] = {'T', 'A', 'M', 'R', 'E', 'N', 'D', '\n'};
// Version 2 adds the core step of coded containers (offset 220); version 3 stores the brick
// index zstd-compressed (its 96-byte entries are mostly zeros and implied fields: 96 bytes a
// brick were 2–3.5% of a 1 bit/voxel file); version 4 adds brick floors (entry flag 2, bytes 44
// and 88, reserved before); version 5 adds coded payloads with a residual section (payload flag
// 1: the error-bounded mode), which a reader of version 4 would refuse brick by brick, so it
// refuses the file at once; version 6 codes residuals in richer contexts (payload flag 2), which
// a reader of version 5 would refuse the same way. Versions 1 to 5 still open.
constexpr std::uint32_t kVersion = 6;
constexpr int kIndexZstdLevel = 9;
constexpr std::size_t kHeaderBytes = kContainerHeaderBytes;
constexpr std::size_t kEntryBytes = 96;
constexpr std::size_t kFooterBytes = 16;
// No payload is shorter than the shortest header (docs/format.md, "Brick payload"): a coded
// (version 2) payload's 44 bytes.
constexpr std::uint64_t kMinPayloadBytes = 44;

std::uint64_t hash(const void* data, std::size_t size) { return XXH3_64bits(data, size); }

class Bytes {
public:
    explicit Bytes(std::size_t size) : data_(size, 0) {}
    template <class V>
    void put(std::size_t at, V v) {
        std::memcpy(data_.data() + at, &v, sizeof(V));
    }
    unsigned char* data() { return data_.data(); }
    std::size_t size() const { return data_.size(); }
    const std::vector<unsigned char>& vector() const { return data_; }

private:
    std::vector<unsigned char> data_;
};

template <class V>
V get(const unsigned char* p, std::size_t at) {
    V v;
    std::memcpy(&v, p + at, sizeof(V));
    return v;
}

// Header field offsets (docs/format.md).
namespace field {
constexpr std::size_t magic = 0, version = 8, header_bytes = 12, model = 16, dtype = 17, factor_bits = 18, core_bits = 19,
                      core_kind = 20, hot_corner = 21, dims = 24, spacing = 48, range = 72, inner = 88, border = 92,
                      rank = 96, level_count = 100, lod_count = 104, lod_ranks = 108, brick_count = 140,
                      index_offset = 148, index_bytes = 156, payload_offset = 164, payload_bytes = 172,
                      bases_offset = 180, bases_bytes = 188, bases_checksum = 196, index_checksum = 204,
                      file_size = 212, step = 220, header_checksum = 504;
}

void check_floor(const BrickFloor& f, const std::string& what) {
    if (!f.valid()) throw InvalidArgument(what + ": floor must be finite with a margin >= 0");
}

void encode_entry(const BrickEntry& e, unsigned char* p) {
    auto put = [&](std::size_t at, auto v) { std::memcpy(p + at, &v, sizeof(v)); };
    put(0, e.brick.level);
    put(4, e.flags | (e.floor.active ? BrickEntry::kFloor : 0u));
    for (std::size_t n = 0; n < 3; ++n) put(8 + 4 * n, e.brick.position[n]);
    put(20, e.rank);
    put(24, e.offset);
    put(32, e.size);
    put(40, e.constant);
    put(44, e.floor.active ? e.floor.margin : 0.f);  // reserved (0) without a floor
    put(48, e.checksum);
    for (std::size_t k = 0; k < kMaxLodRanks; ++k) put(56 + 4 * k, e.lod_errors[k]);
    put(88, e.floor.active ? e.floor.value : 0.f);
}

BrickEntry decode_entry(const unsigned char* p) {
    BrickEntry e;
    e.brick.level = get<std::uint32_t>(p, 0);
    e.flags = get<std::uint32_t>(p, 4);
    for (std::size_t n = 0; n < 3; ++n) e.brick.position[n] = get<std::uint32_t>(p, 8 + 4 * n);
    e.rank = get<std::uint32_t>(p, 20);
    e.offset = get<std::uint64_t>(p, 24);
    e.size = get<std::uint64_t>(p, 32);
    e.constant = get<float>(p, 40);
    e.checksum = get<std::uint64_t>(p, 48);
    for (std::size_t k = 0; k < kMaxLodRanks; ++k) e.lod_errors[k] = get<float>(p, 56 + 4 * k);
    // The flag lives in the floor in memory; flags keep the other bits.
    e.floor = {(e.flags & BrickEntry::kFloor) != 0, get<float>(p, 88), get<float>(p, 44)};
    e.flags &= ~BrickEntry::kFloor;
    return e;
}

// The temporary files of the live writers, for the SIGINT/SIGTERM handler: fixed slots of
// fixed buffers, so the handler touches no allocator and calls only unlink (async-signal-safe).
// A writer that finds every slot taken still works; it is just not cleaned on a signal.
constexpr std::size_t kCleanupSlots = 64, kCleanupPath = 4096;
struct CleanupSlot {
    std::atomic<bool> used{false};
    std::atomic<bool> armed{false};
    char path[kCleanupPath];
};
CleanupSlot g_cleanup[kCleanupSlots];
struct sigaction g_previous_int {}, g_previous_term {};

void remove_partial_files(int signal) {
    for (auto& slot : g_cleanup)
        if (slot.armed.load(std::memory_order_acquire)) ::unlink(slot.path);
    // Then die of the signal as before (the previous disposition, usually the default).
    ::sigaction(signal, signal == SIGINT ? &g_previous_int : &g_previous_term, nullptr);
    ::raise(signal);
}

// Installs the handler, at every writer's start, for the signals whose disposition is the
// default at that moment: a program with its own handlers (or that ignores a signal) keeps them.
void install_cleanup_handler() {
    static std::mutex mutex;
    std::lock_guard lock(mutex);
    struct sigaction action {};
    action.sa_handler = remove_partial_files;
    sigemptyset(&action.sa_mask);
    for (const auto& [signal, previous] : {std::pair{SIGINT, &g_previous_int}, std::pair{SIGTERM, &g_previous_term}}) {
        struct sigaction current {};
        if (::sigaction(signal, nullptr, &current) == 0 && current.sa_handler == SIG_DFL && !(current.sa_flags & SA_SIGINFO))
            ::sigaction(signal, &action, previous);
    }
}

// A slot holding `path`, or kCleanupSlots when none is free or the path is too long.
std::size_t arm_cleanup(const std::string& path) {
    install_cleanup_handler();
    if (path.size() >= kCleanupPath) return kCleanupSlots;
    for (std::size_t i = 0; i < kCleanupSlots; ++i) {
        bool expected = false;
        if (g_cleanup[i].used.compare_exchange_strong(expected, true)) {
            std::memcpy(g_cleanup[i].path, path.c_str(), path.size() + 1);
            g_cleanup[i].armed.store(true, std::memory_order_release);
            return i;
        }
    }
    return kCleanupSlots;
}

void disarm_cleanup(std::size_t slot) {
    if (slot >= kCleanupSlots) return;
    g_cleanup[slot].armed.store(false, std::memory_order_release);
    g_cleanup[slot].used.store(false, std::memory_order_release);
}

// The index entries of a container, one at a time: in place (versions 1, 2) or out of one zstd
// frame (versions 3 to 5), decompressed a chunk of entries at a time.
class IndexEntries {
public:
    IndexEntries(const unsigned char* bytes, std::size_t size, bool compressed)
        : bytes_(bytes), size_(size), stream_(compressed ? ZSTD_createDStream() : nullptr) {
        if (compressed && !stream_) throw std::bad_alloc();
        if (compressed) chunk_.resize(1024 * kEntryBytes);
    }
    ~IndexEntries() { ZSTD_freeDStream(stream_); }
    IndexEntries(const IndexEntries&) = delete;
    IndexEntries& operator=(const IndexEntries&) = delete;

    /// The next entry's 96 bytes, or null when there is none (or the frame is corrupt).
    const unsigned char* next() {
        if (!stream_) {
            if (size_ - at_ < kEntryBytes) return nullptr;
            at_ += kEntryBytes;
            return bytes_ + at_ - kEntryBytes;
        }
        if (used_ + kEntryBytes > filled_) {
            // Keep the partial entry, then decompress more behind it.
            const std::size_t left = filled_ - used_;
            std::memmove(chunk_.data(), chunk_.data() + used_, left);
            filled_ = left, used_ = 0;
            while (filled_ < kEntryBytes && !ended_) {
                ZSTD_inBuffer in{bytes_, size_, at_};
                ZSTD_outBuffer out{chunk_.data(), chunk_.size(), filled_};
                const std::size_t r = ZSTD_decompressStream(stream_, &out, &in);
                if (ZSTD_isError(r)) return nullptr;
                if (out.pos == filled_ && in.pos == at_ && r != 0) return nullptr;  // no progress: truncated
                at_ = in.pos, filled_ = out.pos;
                ended_ = r == 0;
            }
            if (filled_ < kEntryBytes) return nullptr;
        }
        used_ += kEntryBytes;
        return chunk_.data() + used_ - kEntryBytes;
    }
    /// True when every byte was an entry: the frame (or region) ended with the last one.
    bool finished() {
        if (!stream_) return at_ == size_;
        if (used_ != filled_) return false;
        if (!ended_) {  // the frame's end may still be pending: it must add no bytes
            ZSTD_inBuffer in{bytes_, size_, at_};
            ZSTD_outBuffer out{chunk_.data(), chunk_.size(), 0};
            const std::size_t r = ZSTD_decompressStream(stream_, &out, &in);
            if (ZSTD_isError(r) || r != 0 || out.pos != 0) return false;
            at_ = in.pos;
        }
        return at_ == size_;
    }

private:
    const unsigned char* bytes_;
    std::size_t size_, at_ = 0;
    ZSTD_DStream* stream_;
    std::vector<unsigned char> chunk_;
    std::size_t filled_ = 0, used_ = 0;
    bool ended_ = false;
};

// Every block of the bases has orthonormal columns (Alg. 9's SVD; inner-row bases over their
// decomposed rows): a cheap check that the numbers behind a valid checksum are bases at all (a
// value of 1e30 passes every size check).
void check_orthonormal_columns(const GlobalBases& bases, const Octree& octree, const std::string& name) {
    for (std::size_t level = 0; level < bases.level_count(); ++level)
        for (std::size_t mode = 0; mode < 3; ++mode)
            for (std::size_t index = 0; index < octree.grid(level)[mode]; ++index) {
                const RowBlock& block = bases.block(level, mode, index);
                const Tensor<float>& basis = block.basis;
                const std::size_t from = block.decomposed[0], to = block.decomposed[1];
                for (std::size_t column = 0; column < basis.dim(1); ++column) {
                    double norm = 0;
                    for (std::size_t row = from; row < to; ++row) norm += double(basis(row, column)) * basis(row, column);
                    // Coded bases (version 5): each value within half its column's step of an
                    // orthonormal one, so the norm within sqrt(rows) half steps of 1.
                    const double slack = block.steps.empty() ? 0.0 : 0.5 * std::sqrt(double(to - from)) * factor_step(block.steps[column]);
                    if (!(std::abs(norm - 1) <= 1e-3 + slack * (2 + slack)))
                        throw FormatError(name + ": bases section: level " + std::to_string(level) + " mode " +
                                          std::to_string(mode + 1) + " block " + std::to_string(index) + " column " +
                                          std::to_string(column) + " has squared norm " + std::to_string(norm) +
                                          ", not 1 (not an orthonormal basis)");
                }
            }
}

void check_header(const ContainerHeader& h) {
    if (h.inner < 1 || h.inner > 65535 || h.border > 64) throw InvalidArgument("container: brick inner/border out of range");
    if (h.rank < 1 || h.rank > h.inner + 2 * h.border) throw InvalidArgument("container: rank outside [1, brick size]");
    if (h.lod_ranks.size() > kMaxLodRanks) throw InvalidArgument("container: more than 8 LOD ranks");
    for (std::size_t k = 0; k < h.lod_ranks.size(); ++k)
        if (h.lod_ranks[k] < 1 || h.lod_ranks[k] > h.rank || (k && h.lod_ranks[k] <= h.lod_ranks[k - 1]))
            throw InvalidArgument("container: LOD rank " + std::to_string(h.lod_ranks[k]) + " is not in [1, rank " +
                                  std::to_string(h.rank) + "] or the LOD ranks do not ascend");
    // Model 1 bricks overlap: parents average their children and the renderer samples across
    // brick faces, so a bricked container without a border was not written by tamr.
    if (h.model == ModelType::bricked && h.border < 1) throw InvalidArgument("container: model 1 needs a border of at least 1");
    // Written so that NaN fails: the renderer and the u16 output normalize by this range.
    if (!(h.range.min <= h.range.max) || !(std::abs(h.range.min) <= kLargestSample) || !(std::abs(h.range.max) <= kLargestSample))
        throw InvalidArgument("container: value range [" + std::to_string(h.range.min) + ", " + std::to_string(h.range.max) +
                              "] is not finite and ordered");
    check_dims(h.dims, h.dtype, "container");
}

}  // namespace

ContainerWriter::ContainerWriter(std::filesystem::path path, ContainerHeader header)
    : path_(std::move(path)), header_((check_header(header), std::move(header))), octree_(header_.octree()) {
    fd_ = create_temporary_file(path_, temporary_);
    cleanup_slot_ = arm_cleanup(temporary_.string());
    try {
        end_ = kHeaderBytes;
        entries_.resize(octree_.total_bricks());
        present_.assign(entries_.size(), false);
        // A zero header until finish(): a file cut short is never mistaken for a complete one.
        const std::vector<unsigned char> zeros(kHeaderBytes, 0);
        write_at(0, zeros.data(), zeros.size());
    } catch (...) {
        // No destructor runs for a constructor that throws.
        ::close(fd_);
        ::unlink(temporary_.c_str());
        disarm_cleanup(cleanup_slot_);
        throw;
    }
}

ContainerWriter::~ContainerWriter() {
    if (fd_ >= 0) ::close(fd_);
    if (!finished_) {
        std::error_code ignored;
        std::filesystem::remove(temporary_, ignored);
    }
    disarm_cleanup(cleanup_slot_);
}

void ContainerWriter::write_at(std::uint64_t offset, const void* data, std::size_t size) {
    write_fully_at(fd_, data, size, offset, temporary_.string());
}

void ContainerWriter::add_brick(const BrickId& brick, std::span<const unsigned char> payload, std::uint32_t rank,
                                const std::array<float, kMaxLodRanks>& lod_errors, const BrickFloor& floor) {
    const std::uint64_t id = octree_.node_id(brick);
    check_floor(floor, "container: brick " + std::to_string(id));
    std::uint64_t offset;
    {
        std::lock_guard lock(mutex_);
        if (present_[id]) throw InvalidArgument("container: brick " + std::to_string(id) + " added twice");
        present_[id] = true;
        offset = end_;
        end_ += payload.size();
        payload_bytes_ += payload.size();
    }
    // Payloads of different bricks go to disjoint ranges: written outside the lock.
    write_at(offset, payload.data(), payload.size());
    BrickEntry& e = entries_[id];
    e.brick = brick;
    e.rank = rank;
    e.offset = offset;
    e.size = payload.size();
    e.checksum = hash(payload.data(), payload.size());
    e.lod_errors = lod_errors;
    e.floor = floor;
}

void ContainerWriter::add_constant_brick(const BrickId& brick, float value,
                                         const std::array<float, kMaxLodRanks>& lod_errors) {
    const std::uint64_t id = octree_.node_id(brick);
    std::lock_guard lock(mutex_);
    if (present_[id]) throw InvalidArgument("container: brick " + std::to_string(id) + " added twice");
    present_[id] = true;
    BrickEntry& e = entries_[id];
    e.brick = brick;
    e.flags = BrickEntry::kConstant;
    e.constant = value;
    e.lod_errors = lod_errors;
}

void ContainerWriter::place_payloads(std::uint64_t bytes) {
    std::lock_guard lock(mutex_);
    if (end_ != kHeaderBytes) throw InvalidArgument("container: payloads placed after bricks were added");
    end_ += bytes;
    payload_bytes_ = bytes;
}

void ContainerWriter::add_placed_brick(const BrickEntry& entry) {
    const std::uint64_t id = octree_.node_id(entry.brick);
    std::lock_guard lock(mutex_);
    if (present_[id]) throw InvalidArgument("container: brick " + std::to_string(id) + " added twice");
    if (!entry.is_constant() && (entry.offset < kHeaderBytes || entry.size > end_ || entry.offset > end_ - entry.size))
        throw InvalidArgument("container: brick " + std::to_string(id) + " placed outside the payloads");
    check_floor(entry.floor, "container: brick " + std::to_string(id));
    if (entry.floor.active && entry.is_constant())
        throw InvalidArgument("container: brick " + std::to_string(id) + ": a constant brick has no floor");
    present_[id] = true;
    entries_[id] = entry;
}

void ContainerWriter::set_bases(std::span<const unsigned char> bases) { bases_.assign(bases.begin(), bases.end()); }

void ContainerWriter::finish() {
    if (header_.model == ModelType::global && bases_.empty()) throw InvalidArgument("container: model 2 needs its global bases");
    if (header_.model == ModelType::bricked && !bases_.empty()) throw InvalidArgument("container: model 1 has no global bases");
    check_header(header_);  // the range arrived after the constructor's check
    std::lock_guard lock(mutex_);
    if (finished_) return;
    for (std::size_t i = 0; i < present_.size(); ++i)
        if (!present_[i]) throw InvalidArgument("container: brick " + std::to_string(i) + " was never added");
    const std::uint64_t payload_end = end_;
    // The index as one zstd frame, a chunk of entries at a time, straight to the file: memory
    // beyond the entries themselves stays a chunk, however many bricks there are.
    const std::uint64_t index_offset = payload_end;
    std::uint64_t index_size = 0;
    std::unique_ptr<ZSTD_CCtx, std::size_t (*)(ZSTD_CCtx*)> cctx(ZSTD_createCCtx(), ZSTD_freeCCtx);
    std::unique_ptr<XXH3_state_t, XXH_errorcode (*)(XXH3_state_t*)> digest(XXH3_createState(), XXH3_freeState);
    if (!cctx || !digest) throw std::bad_alloc();
    XXH3_64bits_reset(digest.get());
    const auto check = [&](std::size_t r) {
        if (ZSTD_isError(r)) throw IoError(path_.string() + ": compressing the brick index: " + ZSTD_getErrorName(r));
        return r;
    };
    check(ZSTD_CCtx_setParameter(cctx.get(), ZSTD_c_compressionLevel, kIndexZstdLevel));
    check(ZSTD_CCtx_setPledgedSrcSize(cctx.get(), entries_.size() * kEntryBytes));
    constexpr std::size_t kChunk = 1024;
    Bytes chunk(kChunk * kEntryBytes), packed(ZSTD_CStreamOutSize());
    for (std::size_t first = 0, n = 0; first < entries_.size(); first += n) {
        n = std::min(kChunk, entries_.size() - first);
        for (std::size_t i = 0; i < n; ++i) encode_entry(entries_[first + i], chunk.data() + i * kEntryBytes);
        const bool last = first + n == entries_.size();
        ZSTD_inBuffer in{chunk.data(), n * kEntryBytes, 0};
        // Until this chunk is in (the last one: until the frame is flushed and closed).
        for (bool done = false; !done;) {
            ZSTD_outBuffer out{packed.data(), packed.size(), 0};
            const std::size_t left = check(ZSTD_compressStream2(cctx.get(), &out, &in, last ? ZSTD_e_end : ZSTD_e_continue));
            write_at(index_offset + index_size, packed.data(), out.pos);
            XXH3_64bits_update(digest.get(), packed.data(), out.pos);
            index_size += out.pos;
            done = last ? left == 0 : in.pos == in.size;
        }
    }
    const std::uint64_t index_checksum = XXH3_64bits_digest(digest.get());
    const std::uint64_t bases_offset = index_offset + index_size;
    if (!bases_.empty()) write_at(bases_offset, bases_.data(), bases_.size());
    const std::uint64_t footer_offset = bases_offset + bases_.size();
    const std::uint64_t file_size = footer_offset + kFooterBytes;
    Bytes footer(kFooterBytes);
    std::memcpy(footer.data(), kFooter, 8);
    footer.put(8, file_size);
    write_at(footer_offset, footer.data(), footer.size());

    Bytes h(kHeaderBytes);
    std::memcpy(h.data(), kMagic, 8);
    h.put(field::version, kVersion);
    h.put(field::header_bytes, static_cast<std::uint32_t>(kHeaderBytes));
    h.put(field::model, static_cast<std::uint8_t>(header_.model));
    h.put(field::dtype, static_cast<std::uint8_t>(header_.dtype));
    h.put(field::factor_bits, static_cast<std::uint8_t>(header_.quantization.factor_bits));
    h.put(field::core_bits, static_cast<std::uint8_t>(header_.quantization.core_bits));
    h.put(field::core_kind, static_cast<std::uint8_t>(header_.quantization.core));
    h.put(field::hot_corner, static_cast<std::uint8_t>(header_.quantization.hot_corner));
    for (std::size_t n = 0; n < 3; ++n) {
        h.put(field::dims + 8 * n, static_cast<std::uint64_t>(header_.dims[n]));
        h.put(field::spacing + 8 * n, header_.spacing[n]);
    }
    h.put(field::range, header_.range.min);
    h.put(field::range + 8, header_.range.max);
    h.put(field::inner, header_.inner);
    h.put(field::border, header_.border);
    h.put(field::rank, header_.rank);
    h.put(field::level_count, static_cast<std::uint32_t>(octree_.level_count()));
    h.put(field::lod_count, static_cast<std::uint32_t>(header_.lod_ranks.size()));
    for (std::size_t k = 0; k < header_.lod_ranks.size(); ++k) h.put(field::lod_ranks + 4 * k, header_.lod_ranks[k]);
    h.put(field::brick_count, static_cast<std::uint64_t>(entries_.size()));
    h.put(field::index_offset, index_offset);
    h.put(field::index_bytes, index_size);
    h.put(field::payload_offset, static_cast<std::uint64_t>(kHeaderBytes));
    h.put(field::payload_bytes, payload_end - kHeaderBytes);
    h.put(field::bases_offset, bases_offset);
    h.put(field::bases_bytes, static_cast<std::uint64_t>(bases_.size()));
    h.put(field::bases_checksum, hash(bases_.data(), bases_.size()));
    h.put(field::index_checksum, index_checksum);
    h.put(field::file_size, file_size);
    h.put(field::step, header_.step);
    h.put(field::header_checksum, hash(h.data(), field::header_checksum));
    // Everything else is on disk before the header that makes the file valid.
    if (::fsync(fd_) != 0) throw IoError("cannot flush " + temporary_.string() + ": " + std::strerror(errno));
    write_at(0, h.data(), h.size());
    if (::fsync(fd_) != 0) throw IoError("cannot flush " + temporary_.string() + ": " + std::strerror(errno));
    ::close(fd_);
    fd_ = -1;
    std::error_code ec;
    std::filesystem::rename(temporary_, path_, ec);
    if (ec) throw IoError("cannot rename " + temporary_.string() + " to " + path_.string() + ": " + ec.message());
    finished_ = true;
    disarm_cleanup(cleanup_slot_);
    cleanup_slot_ = kCleanupSlots;
    sync_parent_directory(path_);
}

bool is_container(const std::filesystem::path& path) {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return false;
    char magic[8] = {};
    const bool ok = std::fread(magic, 1, 8, f) == 8 && std::memcmp(magic, kMagic, 8) == 0;
    std::fclose(f);
    return ok;
}

std::shared_ptr<const ContainerReader> ContainerReader::open(const std::filesystem::path& path) {
    const std::string name = path.string();
    auto fail = [&](const std::string& why) -> void { throw FormatError(name + ": " + why); };
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        if (errno == ENOENT) throw NotFound("cannot open " + name + ": " + std::strerror(errno));
        throw IoError("cannot open " + name + ": " + std::strerror(errno));
    }
    struct stat st {};
    if (::fstat(fd, &st) != 0) {
        ::close(fd);
        throw IoError("cannot stat " + name);
    }
    const auto size = static_cast<std::uint64_t>(st.st_size);
    const unsigned char* map = nullptr;
    if (size > 0) {
        void* m = ::mmap(nullptr, size, PROT_READ, MAP_SHARED, fd, 0);
        if (m == MAP_FAILED) {
            ::close(fd);
            throw IoError("cannot map " + name);
        }
        map = static_cast<const unsigned char*>(m);
    }
    // Owns the mapping from here, so every failure below unmaps it.
    struct Mapping {
        int fd;
        const unsigned char* map;
        std::uint64_t size;
        ~Mapping() {
            if (map) ::munmap(const_cast<unsigned char*>(map), size);
            if (fd >= 0) ::close(fd);
        }
    } mapping{fd, map, size};

    if (size < kHeaderBytes + kFooterBytes) fail("file of " + std::to_string(size) + " bytes is too small for a container");
    if (std::memcmp(map, kMagic, 8) != 0) {
        if (std::all_of(map, map + 8, [](unsigned char c) { return c == 0; }))
            fail("the header is empty: the file was not completely written");
        fail("not a tamr container (bad magic)");
    }
    if (get<std::uint64_t>(map, field::header_checksum) != hash(map, field::header_checksum)) fail("header checksum mismatch: the header is corrupt");
    const auto version = get<std::uint32_t>(map, field::version);
    if (version < 1 || version > kVersion)
        fail("container version " + std::to_string(version) + ", this tamr reads versions 1 to " + std::to_string(kVersion) + " (a newer tamr wrote it)");
    if (get<std::uint32_t>(map, field::header_bytes) != kHeaderBytes) fail("unexpected header size");
    if (get<std::uint64_t>(map, field::file_size) != size)
        fail("file has " + std::to_string(size) + " bytes, its header says " + std::to_string(get<std::uint64_t>(map, field::file_size)) +
             " (truncated or appended to)");
    if (std::memcmp(map + size - kFooterBytes, kFooter, 8) != 0 || get<std::uint64_t>(map, size - 8) != size) fail("bad footer");

    ContainerHeader h;
    const auto model = map[field::model];
    if (model != 1 && model != 2) fail("unknown model " + std::to_string(model));
    h.model = static_cast<ModelType>(model);
    if (map[field::dtype] > static_cast<unsigned char>(DType::f64)) fail("unknown sample type");
    h.dtype = static_cast<DType>(map[field::dtype]);
    const unsigned fb = map[field::factor_bits], cb = map[field::core_bits], ck = map[field::core_kind];
    if ((fb != 8 && fb != 16 && fb != 32) || (cb != 8 && cb != 12 && cb != 16 && cb != 32) || ck > 4 || (version == 1 && ck == 4))
        fail("invalid quantization settings");
    h.quantization.factor_bits = fb;
    h.quantization.core_bits = cb;
    h.quantization.core = static_cast<CoreQuantization>(ck);
    h.quantization.hot_corner = map[field::hot_corner] != 0;
    h.step = version >= 2 ? get<double>(map, field::step) : 0.0;
    if (h.quantization.core == CoreQuantization::coded ? !(h.step > 0 && std::isfinite(h.step)) : h.step != 0)
        fail("core step " + std::to_string(h.step) + " does not fit the quantization");
    for (std::size_t n = 0; n < 3; ++n) {
        const auto d = get<std::uint64_t>(map, field::dims + 8 * n);
        if (d == 0 || d > (std::uint64_t{1} << 32)) fail("dim " + std::to_string(d) + " out of range");
        h.dims[n] = static_cast<std::size_t>(d);
        h.spacing[n] = get<double>(map, field::spacing + 8 * n);
        if (!(h.spacing[n] > 0) || !std::isfinite(h.spacing[n])) fail("spacing is not positive");
    }
    h.range = {get<double>(map, field::range), get<double>(map, field::range + 8)};
    h.inner = get<std::uint32_t>(map, field::inner);
    h.border = get<std::uint32_t>(map, field::border);
    h.rank = get<std::uint32_t>(map, field::rank);
    const auto lod_count = get<std::uint32_t>(map, field::lod_count);
    if (lod_count > kMaxLodRanks) fail("more than 8 LOD ranks");
    for (std::uint32_t k = 0; k < lod_count; ++k) h.lod_ranks.push_back(get<std::uint32_t>(map, field::lod_ranks + 4 * k));
    try {
        check_header(h);
    } catch (const InvalidArgument& e) {
        fail(std::string("invalid header: ") + e.what());
    }
    Octree octree = h.octree();
    if (get<std::uint32_t>(map, field::level_count) != octree.level_count())
        fail("level count " + std::to_string(get<std::uint32_t>(map, field::level_count)) + " does not match dims and brick size (" +
             std::to_string(octree.level_count()) + ")");
    const auto count = get<std::uint64_t>(map, field::brick_count);
    if (count != octree.total_bricks())
        fail("brick count " + std::to_string(count) + ", the octree has " + std::to_string(octree.total_bricks()));
    const auto index_offset = get<std::uint64_t>(map, field::index_offset), index_bytes = get<std::uint64_t>(map, field::index_bytes);
    const auto payload_offset = get<std::uint64_t>(map, field::payload_offset), payload_bytes = get<std::uint64_t>(map, field::payload_bytes);
    const auto bases_offset = get<std::uint64_t>(map, field::bases_offset), bases_bytes = get<std::uint64_t>(map, field::bases_bytes);
    auto inside = [&](std::uint64_t offset, std::uint64_t bytes) { return offset <= size && bytes <= size - offset; };
    // Versions 1 and 2 store the index as it is, versions 3 to 5 zstd-compressed.
    if (!inside(index_offset, index_bytes) || (version < 3 && (count > size / kEntryBytes || index_bytes != count * kEntryBytes)))
        fail("brick index outside the file");
    if (payload_offset != kHeaderBytes || !inside(payload_offset, payload_bytes) || payload_offset + payload_bytes > index_offset)
        fail("payload region outside the file");
    if (!inside(bases_offset, bases_bytes) || bases_offset < index_offset + index_bytes) fail("bases section outside the file");
    if (get<std::uint64_t>(map, field::index_checksum) != hash(map + index_offset, index_bytes)) fail("brick index checksum mismatch");
    // Version 3: one zstd frame that says it holds exactly the entries, decompressed a chunk at a
    // time, each entry checked as it arrives: memory grows only with entries that are valid, so
    // a small file that claims a huge octree is refused, not allocated for (no decompression bomb).
    IndexEntries source(map + index_offset, index_bytes, version >= 3);
    if (version >= 3) {
        if (ZSTD_findFrameCompressedSize(map + index_offset, index_bytes) != index_bytes)
            fail("brick index is not one zstd frame (corrupt)");
        const unsigned long long content = ZSTD_getFrameContentSize(map + index_offset, index_bytes);
        if (count > std::numeric_limits<std::uint64_t>::max() / kEntryBytes || content != count * kEntryBytes)
            fail("brick index does not hold " + std::to_string(count) + " entries (corrupt zstd frame)");
    }

    std::shared_ptr<ContainerReader> reader(new ContainerReader(name, h, octree));
    reader->entries_.reserve(version >= 3 ? std::min<std::uint64_t>(count, 1u << 16) : count);
    for (std::uint64_t i = 0; i < count; ++i) {
        const unsigned char* entry = source.next();
        if (!entry) fail("brick index is truncated or corrupt (zstd)");
        BrickEntry e = decode_entry(entry);
        const std::string where = "brick " + std::to_string(i);
        if (!(e.brick == octree.brick(i))) fail(where + ": index entry names another brick");
        if (version < 4 && e.floor.active)
            fail(where + ": a brick floor (flag 2) in a version-" + std::to_string(version) + " container (floors came with version 4)");
        if (e.flags & ~BrickEntry::kConstant) fail(where + ": unknown flags");
        if (!e.floor.valid() || (e.floor.active && e.is_constant()))
            fail(where + ": bad floor (value " + std::to_string(e.floor.value) + ", margin " + std::to_string(e.floor.margin) + ")");
        if (!e.floor.active) e.floor = {};  // versions 1-3: bytes 44 and 88 were reserved
        if (e.is_constant()) {
            if (!std::isfinite(e.constant) || e.size != 0) fail(where + ": bad constant brick");
        } else {
            if (e.size == 0 || e.offset < payload_offset || e.offset - payload_offset > payload_bytes ||
                e.size > payload_bytes - (e.offset - payload_offset))
                fail(where + ": payload outside the payload region");
            if (e.size < kMinPayloadBytes)
                fail(where + ": payload of " + std::to_string(e.size) + " bytes, shorter than a payload's " +
                     std::to_string(kMinPayloadBytes) + "-byte header");
            if (e.rank < 1 || e.rank > h.rank)
                fail(where + ": rank " + std::to_string(e.rank) + " outside [1, " + std::to_string(h.rank) + "] (the header's rank)");
        }
        for (std::size_t k = 0; k < h.lod_ranks.size(); ++k)
            if (!std::isfinite(e.lod_errors[k]) || e.lod_errors[k] < 0) fail(where + ": bad LOD error");
        reader->entries_.push_back(e);
    }
    if (!source.finished()) fail("brick index is corrupt (zstd): bytes after its entries");
    reader->bases_offset_ = bases_offset;
    reader->bases_size_ = bases_bytes;
    reader->bases_checksum_ = get<std::uint64_t>(map, field::bases_checksum);
    reader->fd_ = mapping.fd;
    reader->map_ = mapping.map;
    reader->size_ = size;
    mapping.fd = -1;
    mapping.map = nullptr;
    if (h.model == ModelType::global) {
        // A model-2 container decodes only with its bases: they must fit the header exactly.
        if (bases_bytes == 0) fail("a model-2 container without its global bases");
        reader->global_bases_ = std::make_shared<const GlobalBases>(
            GlobalBases::parse(reader->bases(), octree, h.rank, name + ": bases section"));
        check_orthonormal_columns(*reader->global_bases_, octree, name);
    } else if (bases_bytes != 0) {
        fail("a model-1 container with a bases section");
    }
    return reader;
}

ContainerReader::~ContainerReader() {
    if (map_) ::munmap(const_cast<unsigned char*>(map_), size_);
    if (fd_ >= 0) ::close(fd_);
}

std::span<const unsigned char> ContainerReader::payload(std::uint64_t node_id) const {
    const BrickEntry& e = entries_.at(node_id);
    if (e.is_constant()) throw InvalidArgument(name_ + ": brick " + std::to_string(node_id) + " is constant, it has no payload");
    const std::span<const unsigned char> bytes(map_ + e.offset, e.size);
    if (hash(bytes.data(), bytes.size()) != e.checksum)
        throw FormatError(name_ + ": brick " + std::to_string(node_id) + " payload checksum mismatch (corrupt file)");
    return bytes;
}

std::span<const unsigned char> ContainerReader::bases() const {
    const std::span<const unsigned char> bytes(map_ + bases_offset_, bases_size_);
    if (hash(bytes.data(), bytes.size()) != bases_checksum_) throw FormatError(name_ + ": bases checksum mismatch");
    return bytes;
}

}  // namespace tamr
