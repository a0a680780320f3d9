#include "tamr/hierarchy/bricked_builder.hpp"

#include <algorithm>
#include <atomic>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <span>

#include "level_slices.hpp"
#include "row_ordered_sink.hpp"
#include "tamr/core/communicator.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/min_max.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/hierarchy/octree.hpp"
#include "tamr/codec/brick_residual.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/ttm.hpp"
#include "tamr/tensor/unfolding.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/hosvd.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/volume/block_average.hpp"

namespace tamr {

namespace {

using detail::LevelInput;
using detail::SliceFile;

using Range3 = std::array<std::size_t, 3>;

// Σ v, or Σ (v - centre)² where `squared`, in double with four running sums (so the additions
// do not wait on each other).
double sum_of(std::span<const float> values, bool squared, double centre = 0) {
    double part[4] = {0, 0, 0, 0};
    const auto term = [&](float v) { return squared ? (double(v) - centre) * (double(v) - centre) : double(v); };
    std::size_t i = 0;
    for (; i + 4 <= values.size(); i += 4)
        for (std::size_t k = 0; k < 4; ++k) part[k] += term(values[i + k]);
    for (; i < values.size(); ++i) part[0] += term(values[i]);
    return (part[0] + part[1]) + (part[2] + part[3]);
}

// The rows `rows` of mode a's factor, outside the decomposed block [dlo, dlo + dims of the
// decoded model), fitted by least squares to the brick's samples of those rows over the block's
// rows of the other modes: row ρ minimizes ‖S_ρ − W ×_a u‖ with W = core ×_b U_b ×_c U_c (the
// decoded model without mode a's factor), so u = (W_(a) W_(a)ᵀ)⁺ W_(a) vec(S_ρ). Values rank by
// rank per row. Unlike the inner rows they can exceed 1: an orthonormal column extrapolated.
// docs/decisions.md, "Coded borders".
std::vector<float> fit_border_rows(const TuckerModel<float>& decoded, const Tensor<float>& brick, std::size_t a, const Range3& dlo,
                                   const std::vector<std::size_t>& rows) {
    if (rows.empty()) return {};
    std::vector<TensorView<const float>> matrices(3);
    for (std::size_t b = 0; b < 3; ++b)
        if (b != a) matrices[b] = decoded.factors[b].view();
    const Tensor<float> w = multi_ttm<float>(decoded.core.view(), matrices, Op::none);
    const std::size_t rank = w.dim(a);
    const Tensor<double> inverse = pseudo_inverse<double>(gram<float>(w.view(), a).view());
    std::vector<float> out(rank * rows.size());
    std::vector<double> rhs(rank);
    // rhs = W(a) · the border row's samples, row by row of W along x (both contiguous there):
    // across x the products go to rhs[x] where a = 0, else they add up to one rhs entry (four
    // running sums, so the additions do not wait on each other).
    const std::size_t nx = w.dim(0), ny = w.dim(1), nz = w.dim(2), bx = brick.dim(0), by = brick.dim(1);
    for (std::size_t f = 0; f < rows.size(); ++f) {
        std::fill(rhs.begin(), rhs.end(), 0.0);
        for (std::size_t z = 0; z < nz; ++z)
            for (std::size_t y = 0; y < ny; ++y) {
                const float* v = w.data() + nx * (y + ny * z);
                const std::size_t cy = a == 1 ? rows[f] : dlo[1] + y, cz = a == 2 ? rows[f] : dlo[2] + z;
                const float* b = brick.data() + bx * (cy + by * cz);
                if (a == 0) {
                    const double sample = b[rows[f]];
                    for (std::size_t x = 0; x < nx; ++x) rhs[x] += double(v[x]) * sample;
                    continue;
                }
                b += dlo[0];
                double part[4] = {0, 0, 0, 0};
                std::size_t x = 0;
                for (; x + 4 <= nx; x += 4)
                    for (std::size_t i = 0; i < 4; ++i) part[i] += double(v[x + i]) * double(b[x + i]);
                for (; x < nx; ++x) part[0] += double(v[x]) * double(b[x]);
                rhs[a == 1 ? y : z] += (part[0] + part[1]) + (part[2] + part[3]);
            }
        for (std::size_t r = 0; r < rank; ++r) {
            double u = 0;
            for (std::size_t s = 0; s < rank; ++s) u += inverse(r, s) * rhs[s];
            if (!std::isfinite(u)) throw InvalidArgument("coded brick: a border sample is not finite");
            out[r + rank * f] = float(u);
        }
    }
    return out;
}

// The slices of one level that are still needed, z in [first, first + count), over the
// rectangle [x0, x0 + wx) x [y0, y0 + wy) of the level (the whole plane unless tiled).
struct SliceWindow {
    Dims3 dims;  // the level's
    std::size_t x0 = 0, y0 = 0, wx = 0, wy = 0;
    std::size_t first = 0;
    std::vector<float> data;  // (count) slices of wx * wy

    std::size_t slice() const { return wx * wy; }
    std::size_t count() const { return data.size() / std::max<std::size_t>(1, slice()); }
    // Room for the most slices a window holds (a row's inner + 2 border, plus a slab appended
    // before the row is processed), at most `depth`: appending then never reallocates, so the
    // window never needs twice its memory (bricked_window_bytes counts this).
    void reserve(std::size_t depth) {
        data.clear();
        data.shrink_to_fit();
        data.reserve(std::min(depth, 2 * max_inner + 2 * max_border) * slice());
    }
    std::size_t max_inner = 0, max_border = 0;
    std::size_t end() const { return first + count(); }
    void append(const float* slices, std::size_t n) {
        if (n) data.insert(data.end(), slices, slices + n * slice());
    }
    void drop_below(std::size_t z) {
        if (z <= first) return;
        const std::size_t n = std::min(z - first, count());
        data.erase(data.begin(), data.begin() + static_cast<std::ptrdiff_t>(n * slice()));
        first += n;
    }
    // The size^3 block at `origin` (may leave the level: clamp to edge, a sample outside
    // repeats the nearest one), x fastest, row by row. The clamped block lies in the window.
    void gather(const std::array<std::int64_t, 3>& origin, std::size_t size, float* out) const {
        const auto clamp = [](std::int64_t v, std::size_t n) {
            return static_cast<std::size_t>(std::clamp<std::int64_t>(v, 0, std::int64_t(n) - 1));
        };
        // The x range inside the level, and how many samples repeat on each side.
        const std::int64_t x_begin = std::max<std::int64_t>(origin[0], 0);
        const std::int64_t x_end = std::min<std::int64_t>(origin[0] + std::int64_t(size), std::int64_t(dims[0]));
        const auto before = static_cast<std::size_t>(x_begin - origin[0]);
        const auto inside = static_cast<std::size_t>(std::max<std::int64_t>(0, x_end - x_begin));
        for (std::size_t z = 0; z < size; ++z)
            for (std::size_t y = 0; y < size; ++y) {
                const std::size_t cy = clamp(origin[1] + std::int64_t(y), dims[1]);
                const std::size_t cz = clamp(origin[2] + std::int64_t(z), dims[2]);
                assert(cy >= y0 && cy < y0 + wy && cz >= first && cz < end());
                const float* row = data.data() + wx * (cy - y0 + wy * (cz - first)) - x0;  // indexed by level x
                float* o = out + size * (y + size * z);
                std::fill(o, o + before, row[x_begin]);
                std::copy_n(row + x_begin, inside, o + before);
                std::fill(o + before + inside, o + size, row[x_end - 1]);
            }
    }
};

// A brick-aligned rectangle of one level: brick columns [bx0, bx1) x [by0, by1).
struct Tile {
    std::size_t bx0 = 0, bx1 = 0, by0 = 0, by1 = 0;
};

class Builder {
public:
    Builder(VolumeSource& source, BrickSink& sink, const BrickedBuildOptions& o)
        : source_(source), options_(o), octree_(source.dims(), o.inner, o.border), writer_(&sink) {
        check_bricked_options(source.dims(), o);
        for (std::size_t l = 0; l < octree_.level_count(); ++l) {
            SliceWindow w;
            w.dims = octree_.level_dims(l);
            w.max_inner = o.inner;
            w.max_border = o.border;
            w.wx = w.dims[0];
            w.wy = w.dims[1];
            windows_.push_back(std::move(w));
            next_row_.push_back(0);
            report_.bricks_per_level.push_back(octree_.brick_count(l));
            report_.constant_per_level.push_back(0);
        }
        constants_ = std::vector<std::atomic<std::uint64_t>>(octree_.level_count());
        row_errors_.assign(octree_.grid(0)[2], 0.0);
        progress_total_ = octree_.total_bricks();
    }

    // One process, all levels at once: level 0 in z-slabs, every row as soon as its slices are
    // in, its averaged reconstruction straight into the next level's window (memory: a few
    // slices of every level's whole plane).
    BuildReport run() {
        Stopwatch total;
        const Dims3 d = source_.dims();
        const std::size_t chunk = std::max<std::size_t>(1, options_.inner);
        const std::size_t slice = d[0] * d[1];
        // The whole-plane windows of every level, reserved here, not for a tiled build: their
        // room for a wide plane is what tiling avoids (a 16384^2 plane: 64 GB of level 0 alone).
        for (SliceWindow& level : windows_) level.reserve(level.dims[2]);
        SliceWindow& w = windows_[0];
        for (std::size_t z = 0; z < d[2]; z += chunk) {
            const std::size_t n = std::min(chunk, d[2] - z);
            read_source(w, z, n, slice);
            feed(0, nullptr, 0);
        }
        for (std::size_t l = 0; l < octree_.level_count(); ++l)
            if (next_row_[l] != octree_.grid(l)[2]) throw Error("bricked build: level " + std::to_string(l) + " was not completed");
        report_.range = {lo_, hi_};
        writer_->set_range(report_.range);
        finish_report(total);
        return report_;
    }

    // Level by level (issue 18, docs/cluster.md): the group's ranks split every level's rows
    // (detail::level_rows), and each rank builds its rows in tiles of `tile` x `tile` brick columns
    // (0: the whole plane). Level 0 reads the source box by box; a rank writes its rows'
    // averaged reconstructions into a SliceFile of the next level, and before that level starts
    // the ranks exchange the slices their neighbours' rows need. Every brick sees exactly the
    // samples of run(); the sink gets the bricks in tile order (DistributedContainerWriter
    // places them as run() does).
    BuildReport run_levels(Communicator& comm, std::size_t tile) {
        Stopwatch total;
        const std::size_t levels = octree_.level_count();
        const int ranks = comm.size(), me = comm.rank();
        progress_total_ = 0;
        for (std::size_t l = 0; l < levels; ++l) {
            const auto [a, b] = detail::level_rows(octree_.grid(l)[2], ranks, me);
            progress_total_ += std::uint64_t(b - a) * octree_.grid(l)[0] * octree_.grid(l)[1];
        }
        const auto [a0, b0] = detail::level_rows(octree_.grid(0)[2], ranks, me);
        level0_errors_.assign((b0 - a0) * std::size_t(octree_.grid(0)[0]) * octree_.grid(0)[1], 0.0);
        level0_first_row_ = a0;
        std::unique_ptr<SliceFile> input;  // level l's slices this rank produced (l >= 1)
        for (std::size_t l = 0; l < levels; ++l) {
            const auto [a, b] = detail::level_rows(octree_.grid(l)[2], ranks, me);
            // The slices the next level gets from these rows.
            output_.reset();
            if (l + 1 < levels) {
                const auto [p0, p1] = detail::produced_slices(octree_, l + 1, a, b);
                const Dims3& pd = octree_.level_dims(l + 1);
                output_ = std::make_unique<SliceFile>(pd[0], pd[1], p0, p1 - p0);
            }
            LevelInput source;
            if (l > 0) source = detail::exchange_level_slices(comm, octree_, l, *input);
            const auto& grid = octree_.grid(l);
            const std::size_t step = tile ? tile : std::max<std::size_t>(grid[0], grid[1]);
            for (std::size_t by = 0; by < grid[1]; by += step)
                for (std::size_t bx = 0; bx < grid[0]; bx += step)
                    build_tile(l, a, b, Tile{bx, std::min<std::size_t>(bx + step, grid[0]), by, std::min<std::size_t>(by + step, grid[1])},
                               l == 0 ? nullptr : &source);
            input = std::move(output_);
        }
        double range[2] = {lo_, -hi_};
        comm.min(range);
        report_.range = {range[0], -range[1]};
        writer_->set_range(report_.range);
        std::vector<std::uint64_t> counts(levels + 2);
        for (std::size_t l = 0; l < levels; ++l) counts[l] = constants_[l].load();
        counts[levels] = payload_bytes_.load();
        counts[levels + 1] = rank_sum_.load();
        comm.sum(counts);
        for (std::size_t l = 0; l < levels; ++l) constants_[l] = counts[l];
        payload_bytes_ = counts[levels];
        rank_sum_ = counts[levels + 1];
        // Row sums in position order, as run() adds them; each row has one owner, so the sum
        // over ranks is exact.
        const std::size_t per_row = std::size_t(octree_.grid(0)[0]) * octree_.grid(0)[1];
        for (std::size_t i = 0; i < level0_errors_.size(); ++i) row_errors_[a0 + i / per_row] += level0_errors_[i];
        comm.sum(row_errors_);
        if (options_.finer_lambda >= 0) gather_finer_trades(comm, report_.finer_trades);
        finish_report(total);
        return report_;
    }

private:
    bool coded() const { return options_.step.step > 0; }

    void finish_report(const Stopwatch& total) {
        for (std::size_t l = 0; l < octree_.level_count(); ++l) report_.constant_per_level[l] = constants_[l].load();
        report_.payload_bytes = payload_bytes_.load();
        report_.level0_squared_error = 0;
        for (double e : row_errors_) report_.level0_squared_error += e;
        report_.rank_sum = rank_sum_.load();
        report_.source_voxels = source_.info().voxels();
        report_.times.add("decompose", thread_seconds_[0]);
        report_.times.add("encode", thread_seconds_[1]);
        report_.times.add("reconstruct", thread_seconds_[2]);
        report_.times.add("total", total.seconds());
    }

    // Slices [z, z + n) of the source's window rectangle appended to the level-0 window.
    void read_source(SliceWindow& w, std::size_t z, std::size_t n, std::size_t slice) {
        ScopedPhase p(&report_.times, "read");
        const std::size_t at = w.data.size();
        w.data.resize(at + slice * n);
        const std::span<float> into = std::span(w.data).subspan(at);
        if (w.wx == w.dims[0] && w.wy == w.dims[1])
            source_.read_slab(z, n, into);
        else
            source_.read_box(Box{{w.x0, w.y0, z}, {w.x0 + w.wx, w.y0 + w.wy, z + n}}, into);
        const auto [mn, mx] = std::minmax_element(into.begin(), into.end());
        lo_ = std::min(lo_, double(*mn));
        hi_ = std::max(hi_, double(*mx));
        bytes_read_ += slice * n * dtype_size(source_.info().dtype);
    }

    // Rows [a, b) of level l over one tile, streamed in z from the source (level 0) or `input`.
    void build_tile(std::size_t l, std::size_t a, std::size_t b, const Tile& tile, LevelInput* input) {
        if (a >= b) return;
        const std::size_t inner = options_.inner, border = options_.border;
        SliceWindow& w = windows_[l];
        const Dims3& d = w.dims;
        w.data.clear();
        w.x0 = tile.bx0 * inner > border ? tile.bx0 * inner - border : 0;
        w.y0 = tile.by0 * inner > border ? tile.by0 * inner - border : 0;
        w.wx = std::min(d[0], tile.bx1 * inner + border) - w.x0;
        w.wy = std::min(d[1], tile.by1 * inner + border) - w.y0;
        tile_ = tile;
        const auto [z0, z1] = detail::needed_slices(octree_, l, a, b);
        w.first = z0;
        w.reserve(z1 - z0);
        next_row_[l] = a;
        const std::size_t chunk = std::max<std::size_t>(1, inner);
        for (std::size_t z = z0; z < z1; z += chunk) {
            const std::size_t n = std::min(chunk, z1 - z);
            if (!input) {
                read_source(w, z, n, w.slice());
            } else {
                ScopedPhase p(&report_.times, "read");
                const std::size_t at = w.data.size();
                w.data.resize(at + n * w.slice());
                for (std::size_t k = 0; k < n; ++k) input->read_rect(z + k, w.x0, w.y0, w.wx, w.wy, w.data.data() + at + k * w.slice());
            }
            while (next_row_[l] < b) {
                const std::size_t row = next_row_[l];
                if (w.end() < std::min(d[2], (row + 1) * inner + border)) break;
                process_row(l, row);
                ++next_row_[l];
                w.drop_below((row + 1) * inner >= border ? (row + 1) * inner - border : 0);
            }
        }
        if (next_row_[l] != b) throw Error("bricked build: level " + std::to_string(l) + " rows were not completed");
        w.data.clear();
        w.data.shrink_to_fit();
        tile_.reset();
    }

    // A coded brick (rate–distortion mode): full-rank HOSVD, one core step, entropy coded.
    // Returns false when the brick is constant to within the step (its mean is then `mean`).
    bool encode_coded_brick(const BrickId& id, const Tensor<float>& brick, Tensor<float>* back, double& seconds_decompose,
                            double& seconds_encode, double& seconds_reconstruct, float& mean) {
        // Only the brick's inner samples inside the level are decomposed (docs/decisions.md,
        // "Coded borders"): extraction reads inner voxels only, and the border (the apron of
        // rendering) repeats the neighbours' inner samples, so decomposing it spent (64/60)³ =
        // 1.21 times the coefficients on the same voxels. The factors' rows of the border are
        // then fitted to the border's samples by least squares (`fit_border_rows`); rows outside
        // the volume (the clamp of gather) repeat the nearest inside row, so the decoded brick
        // clamps as gather does. The format and every decoder are unchanged: a payload still
        // holds `size` rows per factor.
        const std::size_t size = octree_.brick_size();
        const auto origin = octree_.stored_origin(id);
        const Dims3& dims = octree_.level_dims(id.level);
        // [lo, hi): the cube's rows inside the level; [dlo, dhi): the decomposed ones, its inner
        // rows, or all of [lo, hi) where the level's end leaves too few inner rows to extrapolate
        // from (GlobalBases::decomposed_rows: one rule for both models' coded bricks).
        Range3 lo{}, hi{}, dlo{}, dhi{};
        for (std::size_t a = 0; a < 3; ++a) {
            lo[a] = std::size_t(std::clamp<std::int64_t>(-origin[a], 0, std::int64_t(size) - 1));
            hi[a] = std::size_t(std::clamp<std::int64_t>(std::int64_t(dims[a]) - origin[a], std::int64_t(lo[a]) + 1, std::int64_t(size)));
            const auto d = GlobalBases::decomposed_rows(octree_, id.level, a, id.position[a]);
            dlo[a] = std::size_t(std::int64_t(d[0]) - origin[a]), dhi[a] = std::size_t(std::int64_t(d[1]) - origin[a]);
        }
        Tensor<float> block(Shape{dhi[0] - dlo[0], dhi[1] - dlo[1], dhi[2] - dlo[2]}, uninitialized);
        for (std::size_t z = dlo[2]; z < dhi[2]; ++z)
            for (std::size_t y = dlo[1]; y < dhi[1]; ++y)
                for (std::size_t x = dlo[0]; x < dhi[0]; ++x) block(x - dlo[0], y - dlo[1], z - dlo[2]) = brick(x, y, z);
        const double n = double(block.numel());
        mean = float(sum_of(block.values(), false) / n);
        const double squares = sum_of(block.values(), true, mean);
        StepQuantization quantization = options_.step;
        quantization.step = coded_level_step(quantization.step, options_.coarse_step_cap, options_.level_step_growth, id.level);
        quantization = for_samples(quantization, source_.info().dtype);
        const double step = quantization.step;
        // With an error bound a brick is constant only where its mean holds the bound.
        const bool bounded = options_.max_error >= 0 && id.level == 0;
        // A bounded constant brick holds its mean as the sample type does, so that float reads
        // are within the bound too.
        if (bounded) mean = float(as_sample(mean, source_.info().dtype));
        const auto constant_allowed = [&] { return !bounded || constant_within_bound(id, brick, mean); };
        if (squares / n <= step * step / 12 && constant_allowed()) return false;
        Stopwatch watch;
        // HOEIGS at full rank: the factors only rotate the block, the step decides what is kept.
        std::vector<std::size_t> full(3);
        for (std::size_t a = 0; a < 3; ++a) full[a] = dhi[a] - dlo[a];
        const TuckerModel<float> model = hosvd<float>(block.view(), full, ModeSolver::eig);
        seconds_decompose += watch.seconds();
        watch.restart();
        // Quantized (and its ranks chosen) on the inner rows; then the border rows are fitted
        // to what the decoder will see and quantized at their column's step.
        QuantizedTucker q = quantize_with_step(model, quantization);
        if (q.ranks[0] == 0) {
            if (constant_allowed()) return false;
            // Nothing above the step, yet the bound needs more than a constant: a zero rank-1
            // Tucker part, and the residual holds the brick.
            for (std::size_t a = 0; a < 3; ++a) q.dims[a] = static_cast<std::uint32_t>(dhi[a] - dlo[a]), q.ranks[a] = 1;
            q.allocate();
        }
        const TuckerModel<float> decoded = dequantize(q, float(step));
        for (std::size_t a = 0; a < 3; ++a) {
            const std::size_t rows = dhi[a] - dlo[a], rank = q.ranks[a];
            std::vector<std::size_t> fitted;
            for (std::size_t row = lo[a]; row < hi[a]; ++row)
                if (row < dlo[a] || row >= dhi[a]) fitted.push_back(row);
            const std::vector<float> values = fit_border_rows(decoded, brick, a, dlo, fitted);
            std::vector<std::int32_t> extended(size * rank), codes(size);
            for (std::size_t c = 0; c < rank; ++c) {
                const double inverse_step = 1.0 / double(factor_step(q.factor_exponents[a][c]));
                for (std::size_t f = 0; f < fitted.size(); ++f)
                    codes[fitted[f]] = static_cast<std::int32_t>(std::clamp<double>(std::round(double(values[c + rank * f]) * inverse_step),
                                                                                     -double(kMaxCoefficientCode), double(kMaxCoefficientCode)));
                for (std::size_t row = dlo[a]; row < dhi[a]; ++row) codes[row] = q.factors[a][row - dlo[a] + rows * c];
                for (std::size_t row = 0; row < size; ++row) extended[row + size * c] = codes[std::clamp(row, lo[a], hi[a] - 1)];
            }
            q.factors[a] = std::move(extended);
            q.dims[a] = static_cast<std::uint32_t>(size);
        }
        const auto edge = static_cast<std::uint32_t>(size);
        auto payload = encode_coded(q, float(step), {edge, edge, edge});
        const std::uint32_t rank = *std::max_element(q.ranks.begin(), q.ranks.end());
        seconds_encode += watch.seconds();
        watch.restart();
        const BrickPayload parsed = BrickPayload::parse(payload);
        *back = reconstruct(parsed.model());
        // The floor is chosen for the inner voxels (what extraction writes; the renderer takes the
        // border from the neighbours), and holds for the next level's averages as every decoder
        // applies it to the whole cube.
        const Box box = octree_.inner_box(id);
        const std::size_t border = options_.border;
        std::array<std::array<std::size_t, 2>, 3> inner;
        for (std::size_t a = 0; a < 3; ++a) inner[a] = {border, border + box.size()[a]};
        const BrickFloor floor = choose_floor(brick.view(), back->view(), inner, source_.info().dtype);
        apply_floor(floor, back->data(), back->numel());
        if (bounded) add_residual(box, brick, parsed, floor, payload, *back);
        ordered_.add_brick(id, payload, rank, {}, floor);
        payload_bytes_ += payload.size();
        rank_sum_ += rank;
        seconds_reconstruct += watch.seconds();
        return true;
    }

    // Whether a constant brick at `mean` keeps every inner voxel within the error bound.
    bool constant_within_bound(const BrickId& id, const Tensor<float>& brick, float mean) const {
        const Box box = octree_.inner_box(id);
        const std::size_t border = options_.border;
        const double value = as_sample(mean, source_.info().dtype);
        for (std::size_t z = 0; z < box.size()[2]; ++z)
            for (std::size_t y = 0; y < box.size()[1]; ++y)
                for (std::size_t x = 0; x < box.size()[0]; ++x)
                    if (std::abs(double(brick(x + border, y + border, z + border)) - value) > options_.max_error) return false;
        return true;
    }

    // The residual of a level-0 brick's inner voxels (brick_residual.hpp): appended to its
    // payload, and the decoded inner voxels (within the bound) written into `back`, so that the
    // reported error and the parent level see what extraction will write.
    void add_residual(const Box& box, const Tensor<float>& brick, const BrickPayload& parsed, const BrickFloor& floor,
                      std::vector<unsigned char>& payload, Tensor<float>& back) {
        const auto border = static_cast<std::uint32_t>(options_.border);
        ResidualBox rbox;
        for (std::size_t a = 0; a < 3; ++a) rbox.begin[a] = border, rbox.size[a] = static_cast<std::uint32_t>(box.size()[a]);
        std::vector<float> original;
        original.reserve(rbox.voxels());
        for (std::size_t z = 0; z < rbox.size[2]; ++z)
            for (std::size_t y = 0; y < rbox.size[1]; ++y)
                for (std::size_t x = 0; x < rbox.size[0]; ++x) original.push_back(brick(x + border, y + border, z + border));
        const CodedResidual r = code_residual(parsed, {}, rbox, floor, source_.info().dtype, options_.max_error, original, options_.finer_lambda);
        attach_residual(payload, r.step, rbox, r.stream, r.coding);
        if (options_.finer_lambda >= 0) {
            std::lock_guard lock(trades_mutex_);
            report_.finer_trades.push_back({r.finer_saved, r.finer_bits});
        }
        std::size_t i = 0;
        for (std::size_t z = 0; z < rbox.size[2]; ++z)
            for (std::size_t y = 0; y < rbox.size[1]; ++y)
                for (std::size_t x = 0; x < rbox.size[0]; ++x) back(x + border, y + border, z + border) = r.decoded[i++];
    }

    // Level 0: the squared error of the brick's inner voxels as extraction writes them.
    double inner_squared_error(const BrickId& id, const Tensor<float>& original, const Tensor<float>& back) const {
        const Box box = octree_.inner_box(id);
        const std::size_t border = options_.border;
        const DType type = source_.info().dtype;
        const std::size_t n = back.dim(0), nx = box.size()[0];
        double sum = 0;
        for (std::size_t k = border; k < border + box.size()[2]; ++k)
            for (std::size_t j = border; j < border + box.size()[1]; ++j) {
                const std::size_t row = border + n * (j + n * k);
                const float *b = back.data() + row, *o = original.data() + row;
                for (std::size_t i = 0; i < nx; ++i) {
                    const double e = as_sample(b[i], type) - double(o[i]);
                    sum += e * e;
                }
            }
        return sum;
    }

    void feed(std::size_t level, const float* slices, std::size_t n) {
        SliceWindow& w = windows_[level];
        w.append(slices, n);
        const std::size_t inner = options_.inner, border = options_.border;
        while (next_row_[level] < octree_.grid(level)[2]) {
            const std::size_t row = next_row_[level];
            const std::size_t need = std::min(w.dims[2], (row + 1) * inner + border);
            if (w.end() < need) break;
            process_row(level, row);
            ++next_row_[level];
            const std::size_t keep = (row + 1) * inner >= border ? (row + 1) * inner - border : 0;
            w.drop_below(keep);
        }
    }

    // The bricks of one row over the current tile (run(): the whole plane).
    void process_row(std::size_t level, std::size_t row) {
        const SliceWindow& w = windows_[level];
        const auto& grid = octree_.grid(level);
        const Tile tile = tile_.value_or(Tile{0, grid[0], 0, grid[1]});
        const std::size_t inner = options_.inner, size = octree_.brick_size();
        const std::size_t z0 = row * inner, depth = std::min(inner, w.dims[2] - z0);
        const bool root = level + 1 == octree_.level_count();
        // The tile's inner rectangle: its reconstruction goes to the parent level.
        const std::size_t rx0 = tile.bx0 * inner, ry0 = tile.by0 * inner;
        const std::size_t rwx = std::min(w.dims[0], tile.bx1 * inner) - rx0, rwy = std::min(w.dims[1], tile.by1 * inner) - ry0;
        std::vector<float> reconstructed(root ? 0 : rwx * rwy * depth);
        const std::size_t across = tile.bx1 - tile.bx0, count = across * (tile.by1 - tile.by0);
        // Level 0's squared errors by brick, summed in position order: the same total whatever
        // the threads, tiles or ranks.
        std::vector<double> brick_errors(level == 0 ? count : 0);
        {
            ScopedBlasThreads single(1);
            default_thread_pool().parallel_for(count, [&](std::size_t b) {
                BrickId id;
                id.level = static_cast<std::uint32_t>(level);
                id.position = {static_cast<std::uint32_t>(tile.bx0 + b % across), static_cast<std::uint32_t>(tile.by0 + b / across),
                               static_cast<std::uint32_t>(row)};
                const auto origin = octree_.stored_origin(id);
                Tensor<float> brick(Shape{size, size, size}, uninitialized);
                w.gather(origin, size, brick.data());
                const auto [mn, mx] = min_max(brick.values());
                Tensor<float> back;
                float mean = mn;
                double seconds[3] = {0, 0, 0};
                const bool needs_back = !root || level == 0;
                if (coded() && (mn == mx || !encode_coded_brick(id, brick, &back, seconds[0], seconds[1], seconds[2], mean))) {
                    ordered_.add_constant_brick(id, mean);
                    constants_[level]++;
                    if (needs_back) back = Tensor<float>(Shape{size, size, size}), back.fill(mean);
                } else if (coded()) {
                    std::lock_guard lock(progress_mutex_);
                    for (int t = 0; t < 3; ++t) thread_seconds_[t] += seconds[t];
                } else if (mn == mx) {
                    // An empty (constant) brick: the value, no coefficients.
                    ordered_.add_constant_brick(id, mn);
                    constants_[level]++;
                    if (needs_back) back = Tensor<float>(Shape{size, size, size}), back.fill(mn);
                } else {
                    HooiOptions h;
                    h.max_iterations = options_.hooi_iterations;
                    h.init = Init::hosvd;
                    Stopwatch watch;
                    const TuckerModel<float> model =
                        hooi<float>(brick.view(), std::vector<std::size_t>(3, options_.rank), h).model;
                    const double decompose = watch.seconds();
                    watch.restart();
                    const auto payload = encode_brick(model, options_.quantization, options_.payload);
                    ordered_.add_brick(id, payload, static_cast<std::uint32_t>(options_.rank));
                    payload_bytes_ += payload.size();
                    rank_sum_ += options_.rank;
                    const double encode = watch.seconds();
                    watch.restart();
                    if (needs_back) back = reconstruct(BrickPayload::parse(payload).model());
                    std::lock_guard lock(progress_mutex_);
                    thread_seconds_[0] += decompose;
                    thread_seconds_[1] += encode;
                    thread_seconds_[2] += watch.seconds();
                }
                if (level == 0) brick_errors[b] = inner_squared_error(id, brick, back);
                if (!root) {
                    // The inner part goes to this row's slab of reconstructed slices.
                    const Box box = octree_.inner_box(id);
                    const std::size_t border = options_.border;
                    for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
                        for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                            std::memcpy(&reconstructed[box.begin[0] - rx0 + rwx * (y - ry0 + rwy * (z - z0))],
                                        back.data() + border + size * (y - box.begin[1] + border + size * (z - box.begin[2] + border)),
                                        box.size()[0] * sizeof(float));
                }
                // Counted under the lock that reports: the counts a callback sees only grow.
                std::lock_guard lock(progress_mutex_);
                const std::uint64_t done = ++bricks_done_;
                if (options_.progress) options_.progress(done, progress_total_, bytes_read_);
            });
        }
        ordered_.flush();
        if (level == 0 && tile_) {
            const std::size_t per_row = std::size_t(grid[0]) * grid[1];
            for (std::size_t b = 0; b < count; ++b)
                level0_errors_[(row - level0_first_row_) * per_row + (tile.by0 + b / across) * grid[0] + tile.bx0 + b % across] =
                    brick_errors[b];
        } else {
            for (double e : brick_errors) row_errors_[row] += e;
        }
        if (root) return;
        // Level + 1 from 2x2x2 averages of the reconstruction (Sec. 4.2), odd edges averaged
        // alone; a tile starts at an even x and y (inner is even), so its averages are the
        // whole plane's.
        const std::size_t parent_depth = (depth + 1) / 2, pwx = (rwx + 1) / 2, pwy = (rwy + 1) / 2;
        std::vector<float> parent(pwx * pwy * parent_depth);
        std::vector<const float*> slices(depth);
        for (std::size_t z = 0; z < depth; ++z) slices[z] = reconstructed.data() + rwx * rwy * z;
        block_average(slices, rwx, rwy, 2, parent);
        if (!tile_) return feed(level + 1, parent.data(), parent_depth);
        for (std::size_t z = 0; z < parent_depth; ++z)
            output_->write_rect(z0 / 2 + z, rx0 / 2, ry0 / 2, pwx, pwy, parent.data() + pwx * pwy * z);
    }

    VolumeSource& source_;
    BrickedBuildOptions options_;
    Octree octree_;
    BrickSink* writer_;
    detail::RowOrderedSink ordered_{*writer_};
    std::atomic<std::uint64_t> payload_bytes_{0};
    std::atomic<std::uint64_t> rank_sum_{0};
    std::uint64_t progress_total_ = 0;  // the bricks this process builds
    std::vector<double> row_errors_;    // level 0's squared error by row
    // run_levels(): level 0's squared error by brick of this rank's rows, from its first row.
    std::vector<double> level0_errors_;
    std::size_t level0_first_row_ = 0;
    std::optional<Tile> tile_;             // run_levels(): the tile being built
    std::unique_ptr<SliceFile> output_;    // run_levels(): the next level's slices
    double lo_ = std::numeric_limits<double>::infinity(), hi_ = -std::numeric_limits<double>::infinity();
    double thread_seconds_[3] = {0, 0, 0};
    std::vector<SliceWindow> windows_;
    std::vector<std::size_t> next_row_;
    std::vector<std::atomic<std::uint64_t>> constants_;
    std::atomic<std::uint64_t> bricks_done_{0};
    std::uint64_t bytes_read_ = 0;
    std::mutex progress_mutex_;
    std::mutex trades_mutex_;
    BuildReport report_;
};

}  // namespace

void gather_finer_trades(Communicator& comm, std::vector<std::array<double, 2>>& trades) {
    if (comm.size() == 1) return;
    constexpr std::size_t kTrade = sizeof(std::array<double, 2>);
    std::vector<unsigned char> all;
    const std::vector<std::vector<unsigned char>> parts =
        comm.gather(std::span(reinterpret_cast<const unsigned char*>(trades.data()), trades.size() * kTrade), 0);
    for (const auto& part : parts) all.insert(all.end(), part.begin(), part.end());
    comm.broadcast(all, 0);
    if (all.size() % kTrade) throw Error("finer trades: a rank sent a partial trade");
    trades.resize(all.size() / kTrade);
    std::memcpy(trades.data(), all.data(), all.size());
}

void check_bricked_options(const Dims3& dims, const BrickedBuildOptions& o) {
    const Octree octree(dims, o.inner, o.border);
    const bool coded = o.step.step > 0;
    if (std::isnan(o.step.step) || o.step.step < 0)
        throw InvalidArgument("quantization step " + std::to_string(o.step.step) + " is neither 0 (fixed ranks) nor positive");
    if (coded) check_step_quantization(o.step);
    if (!std::isnan(o.finer_lambda) && !(o.finer_lambda >= 0))
        throw InvalidArgument("finer lambda " + std::to_string(o.finer_lambda) + ": need NaN (one bound) or a slope >= 0");
    if (coded && !(o.level_step_growth >= 1 && o.level_step_growth <= 16))
        throw InvalidArgument("level step growth " + std::to_string(o.level_step_growth) + " outside [1, 16]");
    if (!(o.coarse_step_cap >= 0) || !std::isfinite(o.coarse_step_cap))
        throw InvalidArgument("coarse step cap " + std::to_string(o.coarse_step_cap) + " is neither 0 (none) nor finite and positive");
    if (!coded && (o.rank < 1 || o.rank > octree.brick_size()))
        throw InvalidArgument("rank " + std::to_string(o.rank) + " outside [1, " + std::to_string(octree.brick_size()) +
                              "] (the brick size)");
    // A parent slice averages two slices of one row: an odd row would pair slices across rows.
    if (octree.level_count() > 1 && o.inner % 2)
        throw InvalidArgument("brick inner edge " + std::to_string(o.inner) +
                              " is odd: model 1 averages slices in pairs, give an even edge");
}

BuildReport build_bricked(VolumeSource& source, BrickSink& sink, const BrickedBuildOptions& options) {
    check_max_error(options.max_error, options.step.step > 0, source.info().dtype);
    Builder builder(source, sink, options);
    const std::size_t tile = bricked_tile_bricks(Octree(source.dims(), options.inner, options.border), options);
    if (options.communicator) return builder.run_levels(*options.communicator, tile);
    if (tile == 0) return builder.run();
    SerialCommunicator one;
    return builder.run_levels(one, tile);
}

std::size_t bricked_window_bytes(std::size_t width, std::size_t height, const BrickedBuildOptions& options) {
    // Per sample of a tile's plane: the window (up to inner + 2 border slices kept plus inner
    // read), the row's reconstruction (inner) and its averages (inner / 8), in floats; and the
    // bricks in flight (a few brick-sized tensors per thread).
    const std::size_t inner = options.inner, border = options.border;
    const std::size_t per_sample = sizeof(float) * (3 * inner + 2 * border + inner / 8 + 1);
    const std::size_t edge = inner + 2 * border;
    return width * height * per_sample + default_thread_pool().size() * 8 * edge * edge * edge * sizeof(float);
}

std::size_t bricked_tile_bricks(const Octree& octree, const BrickedBuildOptions& options) {
    if (options.memory == 0) return 0;
    const Dims3& d = octree.dims();
    if (bricked_window_bytes(d[0], d[1], options) <= options.memory) return 0;
    // The largest square tile of brick columns whose window fits (its border included).
    std::size_t tile = 1;
    while (true) {
        const std::size_t next = tile + 1, edge = next * options.inner + 2 * options.border;
        if (next >= std::max(octree.grid(0)[0], octree.grid(0)[1]) || bricked_window_bytes(edge, edge, options) > options.memory) break;
        tile = next;
    }
    return tile;
}

std::vector<RowId> bricked_row_order(const Octree& octree) {
    // The single-process builder's order (Builder::feed): level 0 in slabs of `inner` slices,
    // a row as soon as its slices (borders included) are in, its parent slices passed up at once.
    const std::size_t levels = octree.level_count(), inner = octree.inner(), border = octree.border();
    std::vector<std::size_t> end(levels, 0), next(levels, 0);
    std::vector<RowId> order;
    std::function<void(std::size_t, std::size_t)> feed = [&](std::size_t l, std::size_t n) {
        end[l] += n;
        const std::size_t depth = octree.level_dims(l)[2];
        while (next[l] < octree.grid(l)[2]) {
            const std::size_t row = next[l];
            if (end[l] < std::min(depth, (row + 1) * inner + border)) break;
            order.push_back({static_cast<std::uint32_t>(l), static_cast<std::uint32_t>(row)});
            if (l + 1 < levels) feed(l + 1, (std::min(inner, depth - row * inner) + 1) / 2);
            ++next[l];
        }
    };
    const std::size_t depth = octree.dims()[2];
    for (std::size_t z = 0; z < depth; z += inner) feed(0, std::min(inner, depth - z));
    return order;
}

}  // namespace tamr
