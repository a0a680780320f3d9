#pragma once
// The evaluation's studies (Chap. 6; DESIGN.md, "Evaluation"): rate-distortion of TA, tamr's two
// models as stored, three wavelets at equal coefficient counts and ZFP (Fig. 6.7); the feature
// panels of Figs. 6.4-6.6; progressive truncation against direct decompositions (Fig. 6.2).
// In core: the volume must fit in memory (the containers are still built by streaming).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "tamr/eval/metrics.hpp"
#include "tamr/eval/wavelet.hpp"
#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/volume_source.hpp"

namespace tamr {

/// One point of a rate-distortion curve.
struct RdPoint {
    std::string method;  ///< ta, tamr-bricked, tamr-global, tamr-*-coded, tamr-*-bounded, haar, d4, cdf97, zfp, zfp-accuracy
    std::string param;   ///< rank, rate, ...
    double bits_per_voxel = 0;
    std::uint64_t nnc = 0;  ///< coefficients kept (zfp: its bits / 32, a float-equivalent count)
    double rmse = 0, psnr_db = 0, max_error = 0;
};

struct RdOptions {
    std::vector<std::size_t> ta_ranks;  ///< whole-volume TA ranks; empty: 8, 16, 32, 64 up to the dims
    std::vector<std::size_t> bricked_ranks{6, 10, 16};  ///< model 1 (32^3 bricks) as stored
    std::vector<std::size_t> global_ranks{16, 24, 32};  ///< model 2 (64 inner) as stored
    std::vector<Wavelet> wavelets{Wavelet::haar, Wavelet::d4, Wavelet::cdf97};
    std::vector<double> zfp_rates{0.25, 0.5, 1, 2, 4, 8};
    /// Model 1 in its rate–distortion mode (64^3 bricks): core steps as fractions of the value range.
    std::vector<double> coded_steps{0.0015, 0.003, 0.006, 0.012, 0.024, 0.048, 0.096};
    /// Model 2 in its rate–distortion mode (64 inner, border 2, bases at full rank), the same way.
    std::vector<double> global_coded_steps{0.0015, 0.003, 0.006, 0.012, 0.024, 0.048, 0.096};
    /// ZFP's error-bounded (fixed-accuracy) mode: tolerances as fractions of the value range.
    std::vector<double> zfp_tolerances{1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3};
    /// tamr's error-bounded mode, both models, as `tamr compress --max-error E` (its step search
    /// included): bounds as fractions f of the value range, E = f·range (integer volumes:
    /// floor(f·range), 0 lossless; float volumes skip 0). Volumes of a type the mode refuses skip it.
    std::vector<double> bounded_errors{0, 0.002, 0.004, 0.008, 0.016, 0.03, 0.06};
    std::filesystem::path scratch;  ///< where the containers are built (required when ranks are given)
    std::function<void(const std::string&)> progress;  ///< called with each step's name
};

/// Every method's points, in the order above. Throws InvalidArgument for a rank above the dims.
std::vector<RdPoint> rd_study(VolumeSource& source, const RdOptions& options);
/// DIR/rd.csv (method,param,bits_per_voxel,nnc,rmse,psnr_db,max_error), DIR/rd_rmse_nnc.svg
/// (Fig. 6.7) and DIR/rd_psnr_bpv.svg.
void write_rd(const std::vector<RdPoint>& points, const std::filesystem::path& dir, const std::string& name);

struct FeatureOptions {
    std::vector<std::size_t> ranks{128, 64, 32, 16};  ///< TA ranks, each clipped to the dims
    std::vector<Wavelet> wavelets{Wavelet::haar, Wavelet::d4, Wavelet::cdf97};
    /// The feature's value interval; default the top quarter of the original's range.
    std::optional<std::pair<double, double>> range;
    std::optional<std::size_t> slice;  ///< z of the slice panels; default the middle
};

struct FeaturePanel {
    std::string method;
    std::size_t rank = 0;  ///< the TA rank this panel's NNC matches
    std::uint64_t nnc = 0;
    double rmse = 0, feature_rmse = 0;
    std::string slice_png, mip_png;  ///< file names inside the study's directory
};

/// Figs. 6.4-6.6: a z-slice and the maximum-intensity projection of the original, of TA at
/// every rank (one HOOI at the largest rank, truncated: Sec. 3.5) and of each wavelet at the
/// same NNC, as PNGs in `dir`, with features.csv and features.md (the panels as a table).
std::vector<FeaturePanel> feature_study(TensorView<const float> volume, const FeatureOptions& options,
                                        const std::filesystem::path& dir);

struct TruncationRow {
    std::size_t rank = 0;
    double rmse_truncated = 0, rmse_direct = 0;
    double psnr_truncated_db = 0, psnr_direct_db = 0;
};

/// Fig. 6.2: one rank-(min dim / 2) HOOI truncated to each rank, against a direct HOOI at that
/// rank; truncation.csv, truncation.md and slice PNGs of both in `dir`. Empty ranks: base/2,
/// base/4, ... down to 4.
std::vector<TruncationRow> truncation_study(TensorView<const float> volume, std::vector<std::size_t> ranks,
                                            const std::filesystem::path& dir);

struct MipmapRow {
    std::size_t level = 0;
    Dims3 dims{};            ///< the level's dims (2x2x2 means of the one below)
    std::size_t rank = 0;
    ErrorAccumulator mipmapped, direct;
};

/// Fig. 4.7: level L from the mipmapped global factors (row pairs averaged L times, Sec. 4.2)
/// and the global core of one rank-`rank` HOOI of `volume`, against a direct HOOI of the averaged
/// data at the same rank, for levels 0 .. levels - 1 (fewer where a dim falls below 2).
std::vector<MipmapRow> mipmap_study(TensorView<const float> volume, std::size_t rank, std::size_t levels);

}  // namespace tamr
