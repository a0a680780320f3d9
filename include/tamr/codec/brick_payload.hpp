#pragma once
// The per-brick payload: a self-describing, versioned, little-endian byte string holding one
// brick's quantized Tucker coefficients (format: docs/format.md, "Brick payload"). Model 1
// stores the factor matrices and the core; model 2 stores the core and a reference to the
// global bases. An optional lossless zstd stage covers the quantized bytes.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "tamr/codec/brick_residual.hpp"
#include "tamr/codec/coefficient_coder.hpp"
#include "tamr/codec/linear_quantizer.hpp"
#include "tamr/codec/log_quantizer.hpp"
#include "tamr/codec/quantization_scheme.hpp"
#include "tamr/tucker/tucker_model.hpp"

namespace tamr {

enum class PayloadKind : std::uint8_t {
    factors_and_core = 1,  ///< model 1: U_1..U_3 and B
    core_only = 2,         ///< model 2: B; the factors are global bases
};

/// Which global bases a model-2 core was projected on: octree level and the row block of
/// each mode.
struct BaseReference {
    std::uint32_t level = 0;
    std::array<std::uint32_t, 3> blocks{0, 0, 0};
    friend bool operator==(const BaseReference&, const BaseReference&) = default;
};

struct PayloadOptions {
    /// zstd over the quantized bytes (kept only where it saves bytes).
    bool lossless = false;
    /// zstd level; low levels decode fastest (measured in docs/results/quantization.md).
    int zstd_level = 3;
};

/// Encodes a model-1 brick (order 3). The factor matrices share one min/max pair (Eq. 5.1).
/// Throws InvalidArgument for dims or ranks above 65535 or an order other than 3.
std::vector<unsigned char> encode_brick(const TuckerModel<float>& model, const QuantizationScheme& scheme,
                                        const PayloadOptions& options = {});

/// Encodes a model-2 core; `brick_dims` (with borders) is recorded for validation.
std::vector<unsigned char> encode_core(const Tensor<float>& core, const std::array<std::uint32_t, 3>& brick_dims,
                                       const QuantizationScheme& scheme, const BaseReference& base,
                                       const PayloadOptions& options = {});

/// Encodes integer coefficients at core step `step` as a coded payload (version 2: the
/// rate–distortion payload, docs/format.md). Model 1 (q has factors): `brick_dims` must be
/// q.dims; model 2: the brick's dims (with borders) and its base reference.
std::vector<unsigned char> encode_coded(const QuantizedTucker& q, float step, const std::array<std::uint32_t, 3>& brick_dims,
                                        const BaseReference& base = {});

/// A coded payload's residual (payload version 2, flag bit 0 or 1; docs/format.md, "Residual
/// section"): its step, the box of the stored cube it covers, how its codes are coded (the flag
/// bit) and the entropy-coded codes (brick_residual.hpp).
struct ResidualSection {
    float step = 0;
    ResidualBox box;
    ResidualCoding coding = ResidualCoding::v2;
    std::span<const unsigned char> bytes;
};
/// Appends a residual section to a coded payload that has none. Throws InvalidArgument for
/// another payload, an empty box or one beyond 65535, or a step that is not finite and positive.
/// The box is in the decoded cube's coordinates (parse checks it against PayloadLimits::max_edge,
/// the decoder against the cube).
void attach_residual(std::vector<unsigned char>& payload, float step, const ResidualBox& box, std::span<const unsigned char> stream,
                     ResidualCoding coding = ResidualCoding::v2);

/// Where a coded payload's bytes go: its fixed header, and its entropy-coded body split by
/// what each decision codes (CodedBits).
struct CodedPayloadParts {
    std::size_t header_bytes = 0, body_bytes = 0;
    std::size_t residual_bytes = 0;  ///< the residual section, its header included (inside neither of the above)
    CodedBits bits;
};
/// For a coded (version 2) payload, its parts; none for the other versions. Throws FormatError
/// naming `what` when the payload is corrupt.
std::optional<CodedPayloadParts> coded_payload_parts(std::span<const unsigned char> bytes, const std::string& what = "brick payload");

/// What a reader expects of a payload before it allocates anything for it.
struct PayloadLimits {
    /// Largest dim and rank a payload may claim: the container's brick edge (a claimed size
    /// beyond it is refused before any allocation: no decompression bomb).
    std::uint32_t max_edge = 65535;
    /// Coded payloads: decode only the shells below this rank (0: all); a decoder then asks
    /// for rank <= shells only.
    std::size_t shells = 0;
};

/// A parsed and validated payload. Dequantizes on demand into caller buffers, so the decoder
/// writes coefficients straight into its product inputs (no float copy of the payload).
class BrickPayload {
public:
    /// Validates every field, length and value range; throws FormatError naming `what` and
    /// the field on anything that does not fit. The bytes must outlive the payload unless
    /// the zstd stage was used (then the decompressed bytes are owned).
    /// Coded payloads (version 2) are entropy-decoded here into float factors and core; for
    /// them scheme() is "U:32 B:32", the layout of raw_body(), and coded() is true.
    static BrickPayload parse(std::span<const unsigned char> bytes, const std::string& what = "brick payload",
                              const PayloadLimits& limits = {});
    /// A temporary byte vector would die before the payload that points into it.
    static BrickPayload parse(std::vector<unsigned char>&& bytes, const std::string& what = "brick payload",
                              const PayloadLimits& limits = {}) = delete;

    PayloadKind kind() const { return kind_; }
    const QuantizationScheme& scheme() const { return scheme_; }
    const std::array<std::uint32_t, 3>& dims() const { return dims_; }
    const std::array<std::uint32_t, 3>& ranks() const { return ranks_; }
    const BaseReference& base() const { return base_; }
    bool lossless() const { return lossless_; }
    float hot_corner() const { return hot_corner_; }
    /// A coded (rate–distortion) payload, and its core step.
    bool coded() const { return coded_; }
    float step() const { return step_; }
    /// A coded payload with a residual section, and the section (its bytes point into the
    /// parsed bytes).
    bool has_residual() const { return residual_.step > 0; }
    const ResidualSection& residual() const { return residual_; }

    /// The first `columns` columns of factor `mode` (dims()[mode] x columns, column-major) into
    /// out. Model 1 only (throws InvalidArgument otherwise).
    void factor(std::size_t mode, std::size_t columns, float* out) const;
    /// The leading k[0] x k[1] x k[2] block of the core (k[n] <= ranks()[n]) into out.
    void core(const std::array<std::size_t, 3>& k, float* out) const;
    /// All of it as a float model (model 1: factors and core; model 2: core only, no factors).
    TuckerModel<float> model() const;

    // For decoders that dequantize elsewhere (the GPU reconstruction): the raw body as
    // docs/format.md lays it out (after the zstd stage), where its core codes start, the value
    // of a core code and the factors' quantizer (factor_bits 8 or 16).
    std::span<const unsigned char> raw_body() const { return {body(), body_size_}; }
    std::size_t core_offset() const { return core_offset_; }
    float core_value(std::uint32_t code) const;
    const LinearQuantizer& factor_quantizer() const { return factor_q_; }

private:
    PayloadKind kind_ = PayloadKind::factors_and_core;
    QuantizationScheme scheme_;
    std::array<std::uint32_t, 3> dims_{};
    std::array<std::uint32_t, 3> ranks_{};
    BaseReference base_;
    bool lossless_ = false;
    LinearQuantizer factor_q_;
    LinearQuantizer core_linear_;
    LogQuantizer core_log_;
    float hot_corner_ = 0;
    bool coded_ = false;
    float step_ = 0;
    ResidualSection residual_;
    std::vector<float> core_table_;  // code -> value for 8 and 12-bit cores
    const unsigned char* body() const { return owned_.empty() ? external_ : owned_.data(); }
    std::vector<unsigned char> owned_;     // the decompressed body when the zstd stage was used
    const unsigned char* external_ = nullptr;  // else the body inside the caller's bytes
    std::size_t core_offset_ = 0;          // where the core codes start in the body
    std::size_t body_size_ = 0;            // raw body bytes
};

}  // namespace tamr
