#include "tamr/render/gpu_reconstruct.hpp"

#include <epoxy/gl.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <string>

#include "gl_program.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/hierarchy/global_bases.hpp"

namespace tamr {

namespace {

// The fields of one brick's record in the item buffer (32-bit words; floats as their bits).
enum Field : std::uint32_t {
    core_byte = 0,   // byte offset of the core codes in the code buffer
    core_bits = 1,   // 8, 12, 16 (codes through the table) or 32 (floats)
    table_word = 2,  // word offset of the code -> value table
    ranks = 3,       // 3 words: the stored ranks R_n (the core's layout)
    used = 6,        // 3 words: the ranks used, k_n <= R_n
    size = 9,        // the brick edge S (with borders)
    factor_bits = 10,   // 8 or 16 (linear codes), 32 (floats), 0 (the global bases buffer)
    factor_at = 11,     // 3 words: byte offset of U_n's codes, or float index into the bases
    factor_min = 14, factor_step = 15,
    hot_flag = 16, hot_value = 17,
    first_at = 18, second_at = 19,  // float offsets of the two intermediate products
    origin = 20,                    // 3 words: the slot's first texel in the atlas
    lo = 23, inverse_range = 24,    // normalization to [0, 1]
    floor_value = 25, floor_limit = 26,  // the entry's floor: below the limit (-inf: none) the value
};

// The record's layout in GLSL, from the enum (one definition of the fields).
std::string field_constants() {
    const std::pair<const char*, std::uint32_t> fields[] = {
        {"CORE_BYTE", core_byte}, {"CORE_BITS", core_bits}, {"TABLE_WORD", table_word}, {"RANKS", ranks}, {"USED", used},
        {"SIZE", size}, {"FACTOR_BITS", factor_bits}, {"FACTOR_AT", factor_at}, {"FACTOR_MIN", factor_min},
        {"FACTOR_STEP", factor_step}, {"HOT_FLAG", hot_flag}, {"HOT_VALUE", hot_value}, {"FIRST_AT", first_at},
        {"SECOND_AT", second_at}, {"ORIGIN", origin}, {"LO", lo}, {"INVERSE_RANGE", inverse_range},
        {"FLOOR_VALUE", floor_value}, {"FLOOR_LIMIT", floor_limit}};
    std::string out;
    for (const auto& [name, index] : fields) out += "const uint " + std::string(name) + " = " + std::to_string(index) + "u;\n";
    return out;
}

// What the three passes share: the buffers, code unpacking (docs/format.md "Brick payload"),
// dequantization of cores and factors as they are read.
const char* kCommon = R"(
layout(local_size_x = 256) in;
layout(std430, binding = 0) readonly buffer Codes { uint words[]; };
layout(std430, binding = 1) readonly buffer Items { uint items[]; };
layout(std430, binding = 2) readonly buffer Bases { float bases[]; };
layout(std430, binding = 3) buffer Scratch { float scratch[]; };
layout(std430, binding = 4) buffer Ranges { uint ranges[]; };
layout(r16, binding = 0) uniform writeonly image3D atlas;

uint item_base;
uint I(uint f) { return items[item_base + f]; }
float F(uint f) { return uintBitsToFloat(items[item_base + f]); }
uint byte_at(uint o) { return (words[o >> 2u] >> ((o & 3u) * 8u)) & 0xffu; }
uint word_at(uint o) {  // four bytes at any byte offset, little endian
    uint w = o >> 2u, s = (o & 3u) * 8u;
    return s == 0u ? words[w] : (words[w] >> s) | (words[w + 1u] << (32u - s));
}
uint code_at(uint at, uint i, uint bits) {
    if (bits == 8u) return byte_at(at + i);
    if (bits == 16u) {
        uint o = at + 2u * i;
        if ((o & 1u) == 0u) return (words[o >> 2u] >> ((o & 2u) * 8u)) & 0xffffu;  // within one word
        return byte_at(o) | (byte_at(o + 1u) << 8u);  // after an odd count of 8-bit factor codes
    }
    uint p = at + 3u * (i >> 1u);  // 12 bits: two codes in three bytes, the first in the low bits
    uint w = byte_at(p) | (byte_at(p + 1u) << 8u) | (byte_at(p + 2u) << 16u);
    return (i & 1u) == 0u ? (w & 0xfffu) : (w >> 12u);
}
float core_value(uint m) {
    if (m == 0u && I(HOT_FLAG) != 0u) return F(HOT_VALUE);  // the hot corner, kept as float
    uint bits = I(CORE_BITS);
    if (bits == 32u) return uintBitsToFloat(word_at(I(CORE_BYTE) + 4u * m));
    return uintBitsToFloat(words[I(TABLE_WORD) + code_at(I(CORE_BYTE), m, bits)]);
}
float factor(uint n, uint i, uint a) {
    uint index = i + I(SIZE) * a;  // column-major, S rows
    uint bits = I(FACTOR_BITS);
    if (bits == 0u) return bases[I(FACTOR_AT + n) + index];
    if (bits == 32u) return uintBitsToFloat(word_at(I(FACTOR_AT + n) + 4u * index));
    return F(FACTOR_MIN) + F(FACTOR_STEP) * float(code_at(I(FACTOR_AT + n), index, bits));
}
)";

// Each pass first stages its factor U_n (S x k_n), dequantized, in shared memory when it fits:
// every invocation of the group reads it k_n times.
const char* kStaging = R"(
shared float staged[4096];
bool stage(uint n, uint S, uint k) {
    bool fits = S * k <= 4096u;
    if (fits)
        for (uint t = gl_LocalInvocationIndex; t < S * k; t += 256u) staged[t] = factor(n, t % S, t / S);
    barrier();
    return fits;
}
)";

// Pass 1: T1(i, b, c) = sum_a U1(i, a) B(a, b, c), S x k2 x k3.
const char* kFirst = R"(
void main() {
    item_base = gl_WorkGroupID.y * ITEM_WORDS;
    uint idx = gl_GlobalInvocationID.x, S = I(SIZE), k1 = I(USED), k2 = I(USED + 1u), k3 = I(USED + 2u);
    bool fits = stage(0u, S, k1);
    if (idx >= S * k2 * k3) return;
    uint i = idx % S, b = (idx / S) % k2, c = idx / (S * k2), r1 = I(RANKS), r2 = I(RANKS + 1u);
    uint row = r1 * (b + r2 * c);
    float sum = 0.0;
    if (fits)
        for (uint a = 0u; a < k1; ++a) sum += staged[i + S * a] * core_value(a + row);
    else
        for (uint a = 0u; a < k1; ++a) sum += factor(0u, i, a) * core_value(a + row);
    scratch[I(FIRST_AT) + idx] = sum;
}
)";

// Pass 2: T2(i, j, c) = sum_b U2(j, b) T1(i, b, c), S x S x k3.
const char* kSecond = R"(
void main() {
    item_base = gl_WorkGroupID.y * ITEM_WORDS;
    uint idx = gl_GlobalInvocationID.x, S = I(SIZE), k2 = I(USED + 1u), k3 = I(USED + 2u);
    bool fits = stage(1u, S, k2);
    if (idx >= S * S * k3) return;
    uint i = idx % S, j = (idx / S) % S, c = idx / (S * S), first = I(FIRST_AT) + i + S * k2 * c;
    float sum = 0.0;
    if (fits)
        for (uint b = 0u; b < k2; ++b) sum += staged[j + S * b] * scratch[first + S * b];
    else
        for (uint b = 0u; b < k2; ++b) sum += factor(1u, j, b) * scratch[first + S * b];
    scratch[I(SECOND_AT) + idx] = sum;
}
)";

// Pass 3: X(i, j, l) = sum_c U3(l, c) T2(i, j, c), the entry's floor applied, normalized into the
// atlas slot; the range of the codes written, reduced per work group before one atomic per group.
const char* kThird = R"(
shared uint group_min, group_max;
void main() {
    item_base = gl_WorkGroupID.y * ITEM_WORDS;
    if (gl_LocalInvocationIndex == 0u) { group_min = 0xffffffffu; group_max = 0u; }
    uint idx = gl_GlobalInvocationID.x, S = I(SIZE), k3 = I(USED + 2u);
    bool fits = stage(2u, S, k3);  // its barrier also publishes the range's start
    if (idx < S * S * S) {
        uint i = idx % S, j = (idx / S) % S, l = idx / (S * S), second = I(SECOND_AT) + i + S * j;
        float sum = 0.0;
        if (fits)
            for (uint c = 0u; c < k3; ++c) sum += staged[l + S * c] * scratch[second + S * S * c];
        else
            for (uint c = 0u; c < k3; ++c) sum += factor(2u, l, c) * scratch[second + S * S * c];
        if (sum < F(FLOOR_LIMIT)) sum = F(FLOOR_VALUE);
        float v = clamp((sum - F(LO)) * F(INVERSE_RANGE), 0.0, 1.0);
        imageStore(atlas, ivec3(I(ORIGIN), I(ORIGIN + 1u), I(ORIGIN + 2u)) + ivec3(i, j, l), vec4(v));
        uint code = uint(v * 65535.0 + 0.5);
        atomicMin(group_min, code);
        atomicMax(group_max, code);
    }
    barrier();
    if (gl_LocalInvocationIndex == 0u && group_max >= group_min) {
        atomicMin(ranges[2u * gl_WorkGroupID.y], group_min);
        atomicMax(ranges[2u * gl_WorkGroupID.y + 1u], group_max);
    }
}
)";

std::uint32_t bits_of(float v) { return std::bit_cast<std::uint32_t>(v); }

}  // namespace

GpuReconstructor::GpuReconstructor(const ContainerReader& reader) : reader_(reader) {
    const char* passes[3] = {kFirst, kSecond, kThird};
    for (std::size_t p = 0; p < 3; ++p)
        programs_[p] = detail::compile_compute("#version 450\nconst uint ITEM_WORDS = " + std::to_string(kItemWords) + "u;\n" +
                                                   field_constants() + kCommon + kStaging + passes[p],
                                               "GPU reconstruction pass " + std::to_string(p + 1));
    // Model 2: every decode factor (brick_size x R, column-major) once, as floats.
    std::vector<float> all;
    if (const GlobalBases* bases = reader.global_bases()) {
        const Octree& octree = reader.octree();
        base_offsets_.resize(octree.level_count());
        for (std::size_t level = 0; level < octree.level_count(); ++level)
            for (std::size_t mode = 0; mode < 3; ++mode)
                for (std::size_t index = 0; index < octree.grid(level)[mode]; ++index) {
                    const Tensor<float>& f = bases->decode_factor(level, mode, index);
                    base_offsets_[level][mode].push_back(static_cast<std::uint32_t>(all.size()));
                    all.insert(all.end(), f.data(), f.data() + f.numel());
                }
    }
    if (all.empty()) all.push_back(0.f);
    glCreateBuffers(1, &bases_);
    glNamedBufferStorage(bases_, GLsizeiptr(all.size() * sizeof(float)), all.data(), 0);
    if (glGetError() != GL_NO_ERROR) throw Error("GPU reconstruction: the bases buffer could not be created");
}

GpuReconstructor::~GpuReconstructor() {
    for (unsigned p : programs_)
        if (p) glDeleteProgram(p);
    for (unsigned b : {coeffs_, items_buffer_, bases_, scratch_, ranges_})
        if (b) glDeleteBuffers(1, &b);
}

double GpuReconstructor::flops(std::size_t size, std::size_t k) {
    const double s = double(size), r = double(k);
    return 2 * s * r * r * r + 2 * s * s * r * r + 2 * s * s * s * r;
}

void GpuReconstructor::add(std::uint64_t node, const BrickPayload& payload, std::size_t k, std::uint32_t slot) {
    const Octree& octree = reader_.octree();
    const BrickId id = octree.brick(node);
    const std::size_t S = octree.brick_size();
    const auto& r = payload.ranks();
    const std::string what = reader_.name() + " brick " + std::to_string(node);
    std::array<std::uint32_t, 3> kn{};
    std::uint32_t item[kItemWords] = {};
    const std::size_t body_byte = 4 * words_.size();
    const auto body = payload.raw_body();
    const QuantizationScheme& q = payload.scheme();
    if (reader_.global_bases()) {
        if (payload.kind() != PayloadKind::core_only || !(payload.base() == BaseReference{id.level, id.position}))
            throw FormatError(what + ": not a model-2 core of this brick");
        for (std::size_t n = 0; n < 3; ++n) {
            const Tensor<float>& f = reader_.global_bases()->decode_factor(id.level, n, id.position[n]);
            if (f.dim(0) != S || f.dim(1) < r[n] || (!payload.coded() && f.dim(1) != r[n]))
                throw FormatError(what + ": core does not fit its bases");
            kn[n] = std::uint32_t(k == 0 ? r[n] : std::min<std::size_t>(k, r[n]));
            item[factor_at + n] = base_offsets_[id.level][n][id.position[n]];
        }
        item[factor_bits] = 0;
    } else {
        if (payload.kind() != PayloadKind::factors_and_core || payload.dims() != std::array<std::uint32_t, 3>{std::uint32_t(S), std::uint32_t(S), std::uint32_t(S)})
            throw FormatError(what + ": payload does not fit a " + std::to_string(S) + "^3 model-1 brick");
        // As the CPU decoder: min(k, R_n) columns per mode, all of them when k is 0.
        std::size_t first = 0;  // code index of U_n's first coefficient
        for (std::size_t n = 0; n < 3; ++n) {
            kn[n] = std::uint32_t(k == 0 ? r[n] : std::min<std::size_t>(k, r[n]));
            item[factor_at + n] = std::uint32_t(body_byte + first * (q.factor_bits / 8));
            first += std::size_t(payload.dims()[n]) * r[n];
        }
        item[factor_bits] = q.factor_bits;
        const LinearQuantizer& fq = payload.factor_quantizer();
        item[factor_min] = bits_of(fq.min);
        item[factor_step] = bits_of(static_cast<float>(fq.step()));
    }
    // The body, padded to whole words (one more word: word_at may read past the last byte).
    const std::size_t body_words = (body.size() + 3) / 4 + 1;
    words_.resize(words_.size() + body_words, 0);
    std::memcpy(words_.data() + body_byte / 4, body.data(), body.size());
    item[core_byte] = std::uint32_t(body_byte + payload.core_offset());
    item[core_bits] = q.core == CoreQuantization::float32 ? 32 : q.core_bits;
    if (item[core_bits] != 32) {
        item[table_word] = std::uint32_t(words_.size());
        for (std::uint32_t c = 0; c < (std::uint32_t{1} << q.core_bits); ++c) words_.push_back(bits_of(payload.core_value(c)));
    }
    if (words_.size() >= (std::size_t{1} << 30)) throw InvalidArgument("GPU reconstruction: batch too large (flush sooner)");
    for (std::size_t n = 0; n < 3; ++n) item[ranks + n] = r[n], item[used + n] = kn[n];
    item[size] = std::uint32_t(S);
    item[hot_flag] = q.hot_corner ? 1 : 0;
    item[hot_value] = bits_of(payload.hot_corner());
    item[first_at] = std::uint32_t(scratch_floats_);
    scratch_floats_ += S * kn[1] * kn[2];
    item[second_at] = std::uint32_t(scratch_floats_);
    scratch_floats_ += S * S * kn[2];
    const auto& range = reader_.header().range;
    item[lo] = bits_of(float(range.min));
    item[inverse_range] = bits_of(range.max > range.min ? float(1.0 / (range.max - range.min)) : 0.f);
    const BrickFloor& floor = reader_.entry(node).floor;
    item[floor_value] = bits_of(floor.value);
    item[floor_limit] = bits_of(floor.limit());
    slots_.push_back(slot);  // the origin is filled in by run(), which knows the atlas
    items_.insert(items_.end(), item, item + kItemWords);
    max_count_[0] = std::max(max_count_[0], S * kn[1] * kn[2]);
    max_count_[1] = std::max(max_count_[1], S * S * kn[2]);
    max_count_[2] = std::max(max_count_[2], S * S * S);
}

std::vector<GpuReconstructor::Result> GpuReconstructor::run(BrickAtlas& atlas, double* upload_ms, double* gpu_ms) {
    const std::size_t n = pending();
    std::vector<Result> out;
    if (n == 0) return out;
    if (atlas.slot_size() != reader_.octree().brick_size()) throw InvalidArgument("GPU reconstruction: atlas slots differ from the bricks");
    Stopwatch watch;
    for (std::size_t i = 0; i < n; ++i) {
        const auto p = atlas.slot_position(slots_[i]);
        for (std::size_t a = 0; a < 3; ++a) items_[i * kItemWords + origin + a] = std::uint32_t(p[a] * atlas.slot_size());
    }
    std::vector<std::uint32_t> ranges(2 * n);
    for (std::size_t i = 0; i < n; ++i) ranges[2 * i] = 0xffffffffu, ranges[2 * i + 1] = 0;
    detail::ensure_buffer(coeffs_, coeffs_capacity_, 4 * words_.size());
    detail::ensure_buffer(items_buffer_, items_capacity_, 4 * items_.size());
    detail::ensure_buffer(scratch_, scratch_capacity_, 4 * scratch_floats_);
    detail::ensure_buffer(ranges_, ranges_capacity_, 4 * ranges.size());
    glNamedBufferSubData(coeffs_, 0, GLsizeiptr(4 * words_.size()), words_.data());
    glNamedBufferSubData(items_buffer_, 0, GLsizeiptr(4 * items_.size()), items_.data());
    glNamedBufferSubData(ranges_, 0, GLsizeiptr(4 * ranges.size()), ranges.data());
    if (upload_ms) *upload_ms = watch.seconds() * 1e3;
    watch.restart();
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, coeffs_);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, items_buffer_);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, bases_);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 3, scratch_);
    glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 4, ranges_);
    glBindImageTexture(0, atlas.texture(), 0, GL_TRUE, 0, GL_WRITE_ONLY, GL_R16);
    for (std::size_t p = 0; p < 3; ++p) {
        glUseProgram(programs_[p]);
        glDispatchCompute(GLuint((max_count_[p] + 255) / 256), GLuint(n), 1);
        glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT | GL_SHADER_IMAGE_ACCESS_BARRIER_BIT | GL_TEXTURE_FETCH_BARRIER_BIT |
                        GL_BUFFER_UPDATE_BARRIER_BIT);
    }
    glGetNamedBufferSubData(ranges_, 0, GLsizeiptr(4 * ranges.size()), ranges.data());  // waits for the passes
    if (gpu_ms) *gpu_ms = watch.seconds() * 1e3;
    if (const GLenum e = glGetError(); e != GL_NO_ERROR) throw Error("GPU reconstruction: GL error " + std::to_string(e));
    for (std::size_t i = 0; i < n; ++i)
        out.push_back({slots_[i], std::uint16_t(std::min<std::uint32_t>(ranges[2 * i], 65535)), std::uint16_t(std::min<std::uint32_t>(ranges[2 * i + 1], 65535))});
    words_.clear(), items_.clear(), slots_.clear();
    scratch_floats_ = 0;
    max_count_[0] = max_count_[1] = max_count_[2] = 0;
    return out;
}

}  // namespace tamr
