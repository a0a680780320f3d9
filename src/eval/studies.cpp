#include "tamr/eval/studies.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "tamr/api/compress.hpp"
#include "tamr/codec/brick_residual.hpp"
#include "tamr/codec/step_quantizer.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/eval/line_chart.hpp"
#include "tamr/eval/metrics.hpp"
#include "tamr/eval/zfp_codec.hpp"
#include "text_output.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/volume/block_average.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr {

namespace {


std::vector<std::size_t> clipped_ranks(const Shape& dims, std::size_t r) {
    std::vector<std::size_t> k(3);
    for (std::size_t n = 0; n < 3; ++n) k[n] = std::min(r, dims[n]);
    return k;
}

// Whole-volume TA (Alg. 16 from the HOSVD, two sweeps: enough for the figures' precision).
TuckerModel<float> ta_model(TensorView<const float> volume, std::size_t rank) {
    HooiOptions h;
    h.init = Init::hosvd;
    h.max_iterations = 2;
    return hooi<float>(volume, clipped_ranks(volume.shape(), rank), h).model;
}

std::uint64_t tucker_nnc(const TuckerModel<float>& m) {
    std::uint64_t n = m.core.numel();
    for (const auto& f : m.factors) n += f.numel();
    return n;
}

// Bits per kept wavelet coefficient: its float32 value and its index (DESIGN.md: NNC counts).
double wavelet_bits_per_voxel(std::uint64_t nnc, std::uint64_t voxels) {
    const double index_bits = std::ceil(std::log2(double(std::max<std::uint64_t>(2, voxels))));
    return (32.0 + index_bits) * double(nnc) / double(voxels);
}

Tensor<float> wavelet_approximation(const Tensor<double>& coefficients, Wavelet w, std::size_t levels, std::uint64_t nnc) {
    Tensor<double> c = Tensor<double>::from(coefficients.view());
    keep_largest(c, nnc);
    inverse_dwt(c, w, levels);
    return Tensor<float>::from(c.view());
}

// Coefficients a container stores, all levels: model 1 cores and factors, model 2 cores and
// its bases once, one per constant brick.
std::uint64_t container_nnc(const ContainerReader& r) {
    std::uint64_t n = 0;
    for (std::uint64_t i = 0; i < r.brick_count(); ++i) {
        if (r.entry(i).is_constant()) {
            ++n;
            continue;
        }
        const BrickPayload p = BrickPayload::parse(r.payload(i));
        std::uint64_t core = 1;
        for (std::size_t m = 0; m < 3; ++m) core *= p.ranks()[m];
        n += core;
        if (p.kind() == PayloadKind::factors_and_core)
            for (std::size_t m = 0; m < 3; ++m) n += std::uint64_t(p.dims()[m]) * p.ranks()[m];
    }
    if (const GlobalBases* b = r.global_bases())
        for (std::size_t l = 0; l < b->level_count(); ++l)
            for (std::size_t m = 0; m < 3; ++m)
                for (std::size_t i = 0; i < r.octree().grid(l)[m]; ++i) n += b->block(l, m, i).basis.numel();
    return n;
}

RdPoint point(std::string method, std::string param, double bits, std::uint64_t nnc, const ErrorAccumulator& e) {
    return {std::move(method), std::move(param), bits, nnc, e.rmse(), e.psnr_db(), e.max_error()};
}

}  // namespace

std::vector<RdPoint> rd_study(VolumeSource& source, const RdOptions& o) {
    const auto say = [&](const std::string& what) {
        if (o.progress) o.progress(what);
    };
    const Tensor<float> volume = source.read_all();
    const std::uint64_t voxels = volume.numel();
    const std::size_t smallest = *std::min_element(volume.shape().dims().begin(), volume.shape().dims().end());
    std::vector<std::size_t> ranks = o.ta_ranks;
    if (ranks.empty())
        for (const std::size_t r : {8, 16, 32, 64})
            if (r <= smallest) ranks.push_back(r);
    for (const std::size_t r : ranks)
        if (r < 1 || r > smallest) throw InvalidArgument(fmt::format("rd: TA rank {} outside [1, {}]", r, smallest));
    std::vector<RdPoint> points;
    std::vector<std::uint64_t> nncs;
    for (const std::size_t r : ranks) {
        say(fmt::format("ta rank {}", r));
        const TuckerModel<float> m = ta_model(volume.view(), r);
        const std::uint64_t nnc = tucker_nnc(m);
        nncs.push_back(nnc);
        points.push_back(point("ta", std::to_string(r), 32.0 * double(nnc) / double(voxels), nnc,
                               compare(volume.view(), reconstruct(m).view())));
    }
    if (!o.bricked_ranks.empty() || !o.global_ranks.empty() || !o.coded_steps.empty() || !o.global_coded_steps.empty()) {
        if (o.scratch.empty()) throw InvalidArgument("rd: a scratch directory for the containers");
        std::filesystem::create_directories(o.scratch);
    }
    // tamr's containers as stored: built by streaming, read back whole at level 0.
    const auto stored = [&](const std::string& method, std::size_t r, const auto& build_options, const auto& build) {
        say(fmt::format("{} rank {}", method, r));
        const auto path = o.scratch / fmt::format("{}_{}.tamr", method, r);
        {
            ContainerWriter w(path, container_header(source.info(), build_options));
            build(source, w, build_options);
            w.finish();
        }
        const auto reader = ContainerReader::open(path);
        points.push_back(point(method, std::to_string(r), 8.0 * double(reader->file_size()) / double(voxels), container_nnc(*reader),
                               compare(volume.view(), extract_region(*reader, ExtractRequest{}).view())));
        std::filesystem::remove(path);
    };
    for (const std::size_t r : o.bricked_ranks) {
        BrickedBuildOptions b;
        b.rank = r;
        stored("tamr-bricked", r, b, build_bricked);
    }
    const ValueRange range = value_range<float>(volume.view());
    const double span = range.max - range.min;
    for (std::size_t i = 0; i < o.coded_steps.size() && span > 0; ++i) {
        BrickedBuildOptions b;
        b.inner = kCodedBrickEdge - 2 * b.border;  // as `tamr compress --step`
        b.step.step = o.coded_steps[i] * span;
        b.step.deadzone = kCodedDeadzone;
        b.step.rdo = kCodedRdo;
        stored("tamr-bricked-coded", i, b, build_bricked);
        points.back().param = fmt::format("{}", o.coded_steps[i]);
    }
    for (const std::size_t r : o.global_ranks) {
        GlobalBuildOptions b;
        b.rank = r;
        b.lod_ranks = {static_cast<std::uint32_t>(r)};
        stored("tamr-global", r, b, build_global);
    }
    // As `tamr compress --model global --step`: bases spanning every row block at full rank.
    for (std::size_t i = 0; i < o.global_coded_steps.size() && span > 0; ++i) {
        GlobalBuildOptions b;
        b.inner = kCodedGlobalEdge;
        b.border = 2;
        b.rank = global_bases_rank(source.dims(), b.inner + 2 * b.border);
        b.lod_ranks = {static_cast<std::uint32_t>(b.rank)};
        b.step.step = o.global_coded_steps[i] * span;
        b.step.deadzone = kCodedDeadzone;
        b.step.rdo = kCodedRdo;
        stored("tamr-global-coded", i, b, build_global);
        points.back().param = fmt::format("{}", o.global_coded_steps[i]);
    }
    // The error-bounded mode as a user runs it: `tamr compress --max-error E` on the samples in
    // their own type (the step search included), read back whole.
    const DType type = source.info().dtype;
    if (!o.bounded_errors.empty() && !residual_supports(type))
        say(fmt::format("bounded skipped: --max-error does not bound {} samples", dtype_name(type)));
    if (!o.bounded_errors.empty() && residual_supports(type) && span > 0) {
        if (o.scratch.empty()) throw InvalidArgument("rd: a scratch directory for the containers");
        const auto raw = o.scratch / "bounded.raw";
        write_raw(raw, volume.view(), type);
        OpenOptions open;
        open.dims = source.dims();
        open.dtype = type;
        for (const ModelType model : {ModelType::bricked, ModelType::global}) {
            const std::string method = model == ModelType::bricked ? "tamr-bricked-bounded" : "tamr-global-bounded";
            std::vector<double> done;  // integer bounds round down: two fractions may give one
            for (const double f : o.bounded_errors) {
                const double bound = dtype_is_float(type) ? f * span : std::floor(f * span);
                if ((!(bound > 0) && dtype_is_float(type)) || std::find(done.begin(), done.end(), bound) != done.end()) continue;
                done.push_back(bound);
                say(fmt::format("{} max error {:.6g}", method, bound));
                CompressOptions c;
                c.model = model;
                c.max_error = bound;
                const auto path = o.scratch / "bounded.tamr";
                compress(raw.string(), path, c, open);
                const auto reader = ContainerReader::open(path);
                points.push_back(point(method, fmt::format("{:.6g}", bound), 8.0 * double(reader->file_size()) / double(voxels), 0,
                                       compare(volume.view(), extract_region(*reader, ExtractRequest{}).view())));
                std::filesystem::remove(path);
            }
        }
        std::filesystem::remove(raw);
    }
    for (const Wavelet w : o.wavelets) {
        say(wavelet_name(w));
        Tensor<double> c = Tensor<double>::from(volume.view());
        const std::size_t levels = max_dwt_levels(c.shape());
        forward_dwt(c, w, levels);
        for (std::size_t i = 0; i < nncs.size(); ++i)
            points.push_back(point(wavelet_name(w), std::to_string(ranks[i]), wavelet_bits_per_voxel(nncs[i], voxels), nncs[i],
                                   compare(volume.view(), wavelet_approximation(c, w, levels, nncs[i]).view())));
    }
    const bool zfp = zfp_supported();
    if (!zfp && (!o.zfp_rates.empty() || !o.zfp_tolerances.empty()))
        say("zfp skipped: this tamr was built without it (-DTAMR_WITH_ZFP=ON builds it)");
    for (const double rate : zfp ? o.zfp_rates : std::vector<double>{}) {
        say(fmt::format("zfp rate {}", rate));
        const ZfpVolume z = zfp_compress(volume.view(), {ZfpSettings::Mode::rate, rate});
        Tensor<float> back(volume.shape(), uninitialized);
        zfp_decompress(z, back.data());
        points.push_back(point("zfp", fmt::format("{}", rate), z.bits_per_voxel(), static_cast<std::uint64_t>(z.bytes() * 8 / 32),
                               compare(volume.view(), back.view())));
    }
    for (const double tolerance : zfp ? o.zfp_tolerances : std::vector<double>{}) {
        if (!(span > 0)) break;
        say(fmt::format("zfp accuracy {}", tolerance));
        const ZfpVolume z = zfp_compress(volume.view(), {ZfpSettings::Mode::accuracy, tolerance * span});
        Tensor<float> back(volume.shape(), uninitialized);
        zfp_decompress(z, back.data());
        points.push_back(point("zfp-accuracy", fmt::format("{}", tolerance), z.bits_per_voxel(),
                               static_cast<std::uint64_t>(z.bytes() * 8 / 32), compare(volume.view(), back.view())));
    }
    return points;
}

void write_rd(const std::vector<RdPoint>& points, const std::filesystem::path& dir, const std::string& name) {
    std::filesystem::create_directories(dir);
    std::string csv = "method,param,bits_per_voxel,nnc,rmse,psnr_db,max_error\n";
    for (const RdPoint& p : points)
        csv += fmt::format("{},{},{:.6f},{},{:.6g},{:.4f},{:.6g}\n", p.method, p.param, p.bits_per_voxel, p.nnc, p.rmse, p.psnr_db,
                           p.max_error);
    detail::write_text_file(dir / "rd.csv", csv);
    LineChart nnc_chart{name + ": RMSE against the number of coefficients (Fig. 6.7)", "NNC", "RMSE", true, true, {}};
    LineChart bpv_chart{name + ": PSNR against bits per voxel", "bits per voxel", "PSNR (dB)", true, false, {}};
    std::vector<std::string> methods;
    for (const RdPoint& p : points)
        if (std::find(methods.begin(), methods.end(), p.method) == methods.end()) methods.push_back(p.method);
    for (const std::string& m : methods) {
        LineSeries by_nnc{m, {}, {}}, by_bits{m, {}, {}};
        std::vector<RdPoint> mine;
        for (const RdPoint& p : points)
            if (p.method == m) mine.push_back(p);
        std::sort(mine.begin(), mine.end(), [](const RdPoint& a, const RdPoint& b) { return a.bits_per_voxel < b.bits_per_voxel; });
        for (const RdPoint& p : mine) {
            if (p.rmse > 0 && p.nnc > 0) by_nnc.x.push_back(double(p.nnc)), by_nnc.y.push_back(p.rmse);
            if (std::isfinite(p.psnr_db)) by_bits.x.push_back(p.bits_per_voxel), by_bits.y.push_back(p.psnr_db);
        }
        if (m != "zfp") nnc_chart.series.push_back(by_nnc);  // zfp keeps no coefficients to count
        bpv_chart.series.push_back(by_bits);
    }
    write_svg(nnc_chart, dir / "rd_rmse_nnc.svg");
    write_svg(bpv_chart, dir / "rd_psnr_bpv.svg");
}

std::vector<FeaturePanel> feature_study(TensorView<const float> volume, const FeatureOptions& o, const std::filesystem::path& dir) {
    if (volume.order() != 3) throw InvalidArgument("features: an order-3 volume");
    std::filesystem::create_directories(dir);
    const Tensor<float> original = Tensor<float>::from(volume);
    ErrorAccumulator stats = compare(original.view(), original.view());
    const double lo = stats.value_min(), hi = stats.value_max();
    const auto [flo, fhi] = o.range ? *o.range : std::pair<double, double>{lo + 0.75 * (hi - lo), hi};
    const std::size_t z = o.slice ? *o.slice : volume.dim(2) / 2;
    if (z >= volume.dim(2)) throw InvalidArgument(fmt::format("features: slice {} outside [0, {})", z, volume.dim(2)));
    std::vector<FeaturePanel> panels;
    const auto add = [&](const std::string& method, std::size_t rank, std::uint64_t nnc, const Tensor<float>& approx) {
        const std::string stem = rank ? fmt::format("{}_{}", method, rank) : method;
        FeaturePanel p{method, rank, nnc, 0, 0, stem + "_slice.png", stem + "_mip.png"};
        const ErrorAccumulator e = compare(original.view(), approx.view(), flo, fhi);
        p.rmse = e.rmse();
        p.feature_rmse = e.feature_rmse();
        write_png(dir / p.slice_png, volume_slice(approx.view(), z).view(), float(lo), float(hi));
        write_png(dir / p.mip_png, max_projection(approx.view()).view(), float(lo), float(hi));
        panels.push_back(p);
    };
    add("original", 0, original.numel(), original);
    std::vector<std::size_t> ranks = o.ranks;
    std::sort(ranks.rbegin(), ranks.rend());
    if (ranks.empty()) throw InvalidArgument("features: no ranks");
    // One decomposition at the largest rank, truncated to the others (the multiscale use, Sec. 3.5).
    const TuckerModel<float> top = ta_model(original.view(), ranks.front());
    std::vector<std::uint64_t> nncs;
    for (const std::size_t r : ranks) {
        const TuckerModel<float> m = top.truncated(clipped_ranks(original.shape(), r));
        nncs.push_back(tucker_nnc(m));
        add("ta", r, nncs.back(), reconstruct(m));
    }
    for (const Wavelet w : o.wavelets) {
        Tensor<double> c = Tensor<double>::from(original.view());
        const std::size_t levels = max_dwt_levels(c.shape());
        forward_dwt(c, w, levels);
        for (std::size_t i = 0; i < ranks.size(); ++i) add(wavelet_name(w), ranks[i], nncs[i], wavelet_approximation(c, w, levels, nncs[i]));
    }
    std::string csv = "method,rank,nnc,rmse,feature_rmse,slice_png,mip_png\n";
    std::string md = fmt::format("Slice z = {} and maximum-intensity projection along z; feature range [{:.4g}, {:.4g}].\n\n"
                                 "| method | rank (NNC) | RMSE | feature RMSE | slice | MIP |\n|---|---|---|---|---|---|\n",
                                 z, flo, fhi);
    for (const FeaturePanel& p : panels) {
        csv += fmt::format("{},{},{},{:.6g},{:.6g},{},{}\n", p.method, p.rank, p.nnc, p.rmse, p.feature_rmse, p.slice_png, p.mip_png);
        md += fmt::format("| {} | {} ({}) | {:.4g} | {:.4g} | ![]({}) | ![]({}) |\n", p.method, p.rank, p.nnc, p.rmse, p.feature_rmse,
                          p.slice_png, p.mip_png);
    }
    detail::write_text_file(dir / "features.csv", csv);
    detail::write_text_file(dir / "features.md", md);
    return panels;
}

std::vector<TruncationRow> truncation_study(TensorView<const float> volume, std::vector<std::size_t> ranks,
                                            const std::filesystem::path& dir) {
    if (volume.order() != 3) throw InvalidArgument("truncation: an order-3 volume");
    std::filesystem::create_directories(dir);
    const Tensor<float> original = Tensor<float>::from(volume);
    const std::size_t smallest = std::min({volume.dim(0), volume.dim(1), volume.dim(2)});
    const std::size_t base = std::max<std::size_t>(1, smallest / 2);
    if (ranks.empty())
        for (std::size_t r = base / 2; r >= 4; r /= 2) ranks.push_back(r);
    for (const std::size_t r : ranks)
        if (r < 1 || r > base) throw InvalidArgument(fmt::format("truncation: rank {} outside [1, {}]", r, base));
    const TuckerModel<float> top = ta_model(original.view(), base);
    const ErrorAccumulator stats = compare(original.view(), original.view());
    const float lo = float(stats.value_min()), hi = float(stats.value_max());
    const std::size_t z = volume.dim(2) / 2;
    write_png(dir / "original_slice.png", volume_slice(original.view(), z).view(), lo, hi);
    std::vector<TruncationRow> rows;
    std::string csv = "rank,rmse_truncated,rmse_direct,psnr_truncated_db,psnr_direct_db\n";
    std::string md = fmt::format("Rank-{} HOOI truncated (Sec. 3.5) against a direct rank-R HOOI; slice z = {}.\n\n"
                                 "| rank | RMSE truncated | RMSE direct | truncated | direct |\n|---|---|---|---|---|\n",
                                 base, z);
    for (const std::size_t r : ranks) {
        const Tensor<float> truncated = reconstruct(top.truncated(clipped_ranks(original.shape(), r)));
        const Tensor<float> direct = reconstruct(ta_model(original.view(), r));
        const ErrorAccumulator et = compare(original.view(), truncated.view()), ed = compare(original.view(), direct.view());
        rows.push_back({r, et.rmse(), ed.rmse(), et.psnr_db(), ed.psnr_db()});
        const std::string t = fmt::format("truncated_{}_slice.png", r), d = fmt::format("direct_{}_slice.png", r);
        write_png(dir / t, volume_slice(truncated.view(), z).view(), lo, hi);
        write_png(dir / d, volume_slice(direct.view(), z).view(), lo, hi);
        csv += fmt::format("{},{:.6g},{:.6g},{:.4f},{:.4f}\n", r, et.rmse(), ed.rmse(), et.psnr_db(), ed.psnr_db());
        md += fmt::format("| {} | {:.4g} | {:.4g} | ![]({}) | ![]({}) |\n", r, et.rmse(), ed.rmse(), t, d);
    }
    detail::write_text_file(dir / "truncation.csv", csv);
    detail::write_text_file(dir / "truncation.md", md);
    return rows;
}

std::vector<MipmapRow> mipmap_study(TensorView<const float> volume, std::size_t rank, std::size_t levels) {
    if (rank == 0) throw InvalidArgument("mipmap study: rank 0");
    HooiOptions h;
    h.init = Init::hosvd;
    h.max_iterations = 3;
    const auto ranks_for = [&](const Tensor<float>& t) {
        std::vector<std::size_t> k(3);
        for (std::size_t n = 0; n < 3; ++n) k[n] = std::min(rank, t.dim(n));
        return k;
    };
    Tensor<float> level = Tensor<float>::from(volume);
    const TuckerModel<float> global = hooi<float>(level.view(), ranks_for(level), h).model;
    std::array<Tensor<double>, 3> factors;
    for (std::size_t n = 0; n < 3; ++n) factors[n] = Tensor<double>::from(global.factors[n].view());
    std::vector<MipmapRow> rows;
    for (std::size_t l = 0; l < levels; ++l) {
        if (l > 0) {
            level = block_average(level.view());
            for (auto& f : factors) f = mipmap_rows(f);
        }
        if (level.dim(0) < 2 || level.dim(1) < 2 || level.dim(2) < 2) break;
        TuckerModel<float> mip;
        mip.core = global.core;
        for (std::size_t n = 0; n < 3; ++n) mip.factors.push_back(Tensor<float>::from(factors[n].view()));
        MipmapRow row;
        row.level = l;
        row.dims = {level.dim(0), level.dim(1), level.dim(2)};
        row.rank = rank;
        row.mipmapped = compare(level.view(), reconstruct(mip).view());
        const TuckerModel<float> direct = hooi<float>(level.view(), ranks_for(level), h).model;
        row.direct = compare(level.view(), reconstruct(direct).view());
        rows.push_back(row);
    }
    return rows;
}

}  // namespace tamr
