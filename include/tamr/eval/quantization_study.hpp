#pragma once
// The thesis's quantization study redone (Sec. 5.2.3, Fig. 5.3): the error that each
// quantization setting adds to a whole-volume rank-(I/2) Tucker model and to a bricked model
// (32^3 bricks of rank 16), as SNR and PSNR, and the bytes per voxel of the payloads.

#include <string>
#include <vector>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

struct QuantizationRow {
    std::string scheme;  ///< e.g. "U:16lin B:8log+"
    std::string layout;  ///< "whole" or "bricked"
    double snr_db = 0;
    double psnr_db = 0;
    double bytes_per_voxel = 0;
    double lossless_bytes_per_voxel = 0;  ///< with the zstd stage
};

struct QuantizationStudyOptions {
    std::vector<std::string> schemes;  ///< default: the thesis's grid plus the scale-aware variant
    std::size_t brick = 32;
    std::size_t brick_rank = 16;
    std::size_t hooi_iterations = 3;
    bool whole = true;
    bool bricked = true;
};

/// The schemes of Fig. 5.3 (U:32 B:32; U:8lin and U:16lin with B:8lin, B:8log, B:8log+,
/// B:12log, B:16lin) and the scale-aware U:16lin B:8logs+ and U:8lin B:8logs+.
std::vector<std::string> thesis_quantization_schemes();

/// Runs the study on an X x Y x Z volume: HOOI (random init as the thesis) for the whole
/// volume at ranks ceil(I_n / 2), and per brick at min(rank, brick dims); every scheme encodes,
/// parses and decodes the payloads, and the reconstruction is compared with the volume.
std::vector<QuantizationRow> run_quantization_study(TensorView<const float> volume,
                                                    const QuantizationStudyOptions& options = {});

}  // namespace tamr
