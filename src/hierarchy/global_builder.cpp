#include "tamr/hierarchy/global_builder.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "level_slices.hpp"
#include "row_ordered_sink.hpp"
#include "slice_ring.hpp"
#include "tamr/codec/brick_residual.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/min_max.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tensor/ttm.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/volume/block_average.hpp"

namespace tamr {

namespace {

using detail::LevelInput;
using detail::SliceFile;
using detail::SliceRing;


// A matrix view of rows [begin, end) of a column-major matrix.
template <class T>
TensorView<const T> rows_of(const Tensor<T>& m, std::size_t begin, std::size_t end) {
    const std::array<std::size_t, 2> strides{1, m.dim(0)};
    return TensorView<const T>(m.data() + begin, Shape{end - begin, m.dim(1)}, strides);
}

// The LOD-error sums of one brick (docs/decisions.md, "LOD errors"), with A' = A - mu.
struct LodSums {
    Tensor<double> c;        // A' x1 Q1^T x2 Q2^T x3 Q3^T
    double squared = 0;      // sum of A'^2
    double sum = 0;          // sum of A'
    std::uint64_t count = 0;
};

// Per-thread work buffers.
struct Workspace {
    Tensor<double> block, result, scratch, truncated, gram_product, gram[3];
    Tensor<float> region, core, core_scratch, reconstruction, inner;
    std::array<Tensor<float>, 3> inner_basis;
};
Workspace& workspace() {
    thread_local Workspace w;
    return w;
}

struct Interpolation {
    Tensor<double> q;     // fine rows x columns: Up P
    Tensor<double> qtq;   // Q^T Q
    std::vector<double> qsum;  // Q^T 1
};

// Ranks of the global bases: R, at most the dims and the product of the other two.
std::array<std::size_t, 3> mode_ranks(const Dims3& d, std::size_t rank) {
    std::array<std::size_t, 3> ranks;
    for (std::size_t n = 0; n < 3; ++n) ranks[n] = std::min(rank, d[n]);
    for (int sweep = 0; sweep < 2; ++sweep)
        for (std::size_t n = 0; n < 3; ++n) ranks[n] = std::min(ranks[n], ranks[(n + 1) % 3] * ranks[(n + 2) % 3]);
    return ranks;
}

// K of a build in tiles of `tile` level-0 columns: levels below it nest in the tiles (2^(K-1)
// divides the tile), the coarsest is built whole.
std::size_t unit_levels(const Octree& octree, std::size_t tile) {
    return std::min<std::size_t>(octree.level_count() - 1, 1 + std::countr_zero(tile));
}

class GlobalBuilder {
public:
    GlobalBuilder(VolumeSource& source, BrickSink& sink, const GlobalBuildOptions& o)
        : source_(source), sink_(sink), options_(o), octree_(source.dims(), o.inner, o.border) {
        if (o.rank < 1 || o.rank > 1024) throw InvalidArgument("rank " + std::to_string(o.rank) + " outside [1, 1024]");
        if (std::isnan(o.step.step) || o.step.step < 0 || !std::isfinite(o.step.step) || !(o.level_step_growth >= 1 && o.level_step_growth <= 16))
            throw InvalidArgument("quantization step " + std::to_string(o.step.step) + " is neither 0 (fixed ranks) nor finite and positive");
        if (o.step.step > 0) check_step_quantization(o.step);
        if (!std::isnan(o.finer_lambda) && !(o.finer_lambda >= 0))
            throw InvalidArgument("finer lambda " + std::to_string(o.finer_lambda) + ": need NaN (one bound) or a slope >= 0");
        if (!(o.coarse_step_cap >= 0) || !std::isfinite(o.coarse_step_cap))
            throw InvalidArgument("coarse step cap " + std::to_string(o.coarse_step_cap) + " is neither 0 (none) nor finite and positive");
        if (o.lod_ranks.size() > kMaxLodRanks) throw InvalidArgument("more than 8 LOD ranks");
        for (std::size_t i = 0; i < o.lod_ranks.size(); ++i) {
            if (o.lod_ranks[i] < 1 || o.lod_ranks[i] > o.rank)
                throw InvalidArgument("LOD rank " + std::to_string(o.lod_ranks[i]) + " outside [1, " + std::to_string(o.rank) + "]");
            if (i && o.lod_ranks[i] <= o.lod_ranks[i - 1]) throw InvalidArgument("LOD ranks must ascend");
        }
        const std::size_t used = global_bases_rank(source.dims(), o.rank);
        if (!o.lod_ranks.empty() && o.lod_ranks.back() > used)
            throw InvalidArgument("LOD rank " + std::to_string(o.lod_ranks.back()) + " above the rank the bases of a " +
                                  dims_to_string(source.dims()) + " volume can have (" + std::to_string(used) + ")");
        for (std::size_t l = 0; l < octree_.level_count(); ++l) {
            rings_.emplace_back(octree_.level_dims(l));
            report_.bricks_per_level.push_back(octree_.brick_count(l));
        }
        next_row_.assign(octree_.level_count(), 0);
        row_errors_.assign(octree_.grid(0)[2], 0.0);
        progress_total_ = octree_.total_bricks();
        next_down_.assign(octree_.level_count(), 0);
        unit_levels_ = octree_.level_count();
        for (std::size_t l = 0; l < octree_.level_count(); ++l) {
            const auto& g = octree_.grid(l);
            columns_.push_back({detail::Range{0, g[0]}, detail::Range{0, g[1]}});
            rows_end_.push_back(g[2]);
            slices_end_.push_back(octree_.level_dims(l)[2]);
        }
        own_plane_ = {detail::Range{0, source.dims()[0]}, detail::Range{0, source.dims()[1]}};
        constants_ = std::vector<std::atomic<std::uint64_t>>(octree_.level_count());
    }

    // One process, all levels at once: the source streamed in z once for the bases' HOOI passes
    // and once more for the bricks, every level averaged on the fly (Alg. 11).
    BuildReport run() {
        Stopwatch total;
        const Dims3 d = source_.dims();
        hooi_and_bases(options_.hooi);

        for (std::size_t z = 0; z < d[2];) {
            const std::size_t n = chunk_at(z, d[2]);
            read_fine(z, n);
            project_fine(z, n);
            accumulate_coarse(z, z + n);
            z += n;
            feed(0);
        }
        for (std::size_t l = 0; l < octree_.level_count(); ++l)
            if (next_row_[l] != octree_.grid(l)[2]) throw Error("global build: level " + std::to_string(l) + " was not completed");
        return finish(total, nullptr);
    }

    // Level by level (issue 18, docs/cluster.md): the group's ranks split every level's rows
    // (detail::level_rows). The global HOOI reads each rank's level-0 slab; level 0 streams it
    // again (plus the borders), summing the LOD sums of every coarser brick over the fine slices
    // it owns and averaging its inner slices into a SliceFile of level 1; the partial LOD sums go
    // to the ranks that build those bricks (merge_lod_sums), and every next level reads its
    // rows' slices from the previous level's files, exchanged across range boundaries.
    //
    // With `tile` (memory bounded in X and Y, as run_tiled): a rank's rows are its range of
    // level K - 1's (K as in run_tiled), which it builds in units of tile x tile columns by
    // tile rows, the HOOI reading its slab in tiles; levels K and up then go as above.
    BuildReport run_levels(Communicator& comm, std::size_t tile = 0) {
        Stopwatch total;
        const Dims3 d = source_.dims();
        const int group = comm.size(), me = comm.rank();
        const std::size_t levels = octree_.level_count(), inner = options_.inner;
        // A parent slice averages a pair of slices: pairs must not straddle two ranks' rows.
        if (group > 1 && levels > 1 && inner % 2)
            throw InvalidArgument("brick inner edge " + std::to_string(inner) +
                                  " is odd: a distributed model-2 build averages slice pairs within each rank's rows; give an even edge");
        if (tile) unit_levels_ = unit_levels(octree_, tile);
        const std::size_t first_level = tile ? unit_levels_ : 0;  // the first level built by rows
        progress_total_ = 0;
        for (std::size_t l = 0; l < levels; ++l) {
            const auto [a, b] = rows_of_rank(l, group, me);
            progress_total_ += std::uint64_t(b - a) * octree_.grid(l)[0] * octree_.grid(l)[1];
        }
        const auto [a0, b0] = rows_of_rank(0, group, me);
        own_ = {std::min(d[2], a0 * inner), std::min(d[2], b0 * inner)};
        const std::array<std::size_t, 3> ranks = mode_ranks(d, options_.rank);
        Stopwatch watch;
        GlobalHooiOptions hooi_options = options_.hooi;
        hooi_options.communicator = &comm;
        hooi_options.slices = {own_.first, own_.second};
        if (tile && hooi_options.tile == 0) hooi_options.tile = tile * inner;
        GlobalHooiResult hooi = hooi_of(ranks, hooi_options);
        report_.times.add("hooi", watch.seconds());
        watch.restart();
        // The bases once, by rank 0 (their SVDs), the same bytes on every rank.
        std::vector<unsigned char> bytes;
        GlobalBases bases;
        if (me == 0) {
            bases = build_bases(hooi);
            bytes = bases.serialize();
        }
        comm.broadcast(bytes, 0);
        if (me != 0) bases = GlobalBases::parse(bytes, octree_, global_bases_rank(d, options_.rank), "the bases rank 0 sent");
        use_bases(hooi, std::move(bases), bytes);
        report_.times.add("bases", watch.seconds());

        std::unique_ptr<SliceFile> input;  // level l's slices this rank's rows of level l - 1 produced
        if (tile) {
            // The levels below K in units over this rank's rows; their level-K slices to `input`.
            const std::size_t k = first_level;
            const auto [ak, bk] = detail::level_rows(octree_.grid(k - 1)[2], group, me);
            const auto [p0, p1] = detail::produced_slices(octree_, k, ak, bk);
            const Dims3& pd = octree_.level_dims(k);
            top_ = std::make_unique<SliceFile>(pd[0], pd[1], p0, p1 - p0);
            for (std::size_t bz = a0; bz < b0; bz += tile) build_band(bz, std::min(bz + tile, b0), tile);
            {
                ScopedPhase p(&report_.times, "lod reduce");
                merge_lod_sums(comm, k);
            }
            input = std::move(top_);
        }
        for (std::size_t l = first_level; l < levels; ++l) {
            const auto [a, b] = detail::level_rows(octree_.grid(l)[2], group, me);
            std::unique_ptr<SliceFile> output;
            if (l + 1 < levels) {
                const auto [p0, p1] = detail::produced_slices(octree_, l + 1, a, b);
                const Dims3& pd = octree_.level_dims(l + 1);
                output = std::make_unique<SliceFile>(pd[0], pd[1], p0, p1 - p0);
            }
            if (l == 0) {
                stream_level(0, a, b, output.get(), nullptr);
                ScopedPhase p(&report_.times, "lod reduce");
                merge_lod_sums(comm, 1);
            } else {
                own_plane_ = {detail::Range{0, d[0]}, detail::Range{0, d[1]}};
                LevelInput in;
                {
                    ScopedPhase p(&report_.times, "exchange");
                    in = detail::exchange_level_slices(comm, octree_, l, *input);
                }
                stream_level(l, a, b, output.get(), &in);
            }
            input = std::move(output);
        }
        return finish(total, &comm);
    }

    // One process, memory bounded in X and Y too (issue 18, docs/decisions.md, "Tiled model-2
    // builds"): the global HOOI reads the plane in tiles of `tile` level-0 brick columns; the
    // bricks of levels below K = 1 + (the power of two in `tile`) are built in units of tile x
    // tile columns by `tile` rows, each a run() over its box of the volume with the borders
    // and averages its levels need, so their LOD sums are complete inside the unit; the units'
    // level-K slices go to a SliceFile, and levels K and up are built from it by streaming, band
    // of units by band, their LOD sums summed over the units.
    BuildReport run_tiled(std::size_t tile) {
        Stopwatch total;
        if (options_.inner % 2) throw InvalidArgument("brick inner edge " + std::to_string(options_.inner) +
                                                      " is odd: a tiled model-2 build needs an even one (or more --memory)");
        const std::size_t levels = octree_.level_count();
        const std::size_t k = unit_levels_ = unit_levels(octree_, tile);
        GlobalHooiOptions hooi_options = options_.hooi;
        if (hooi_options.tile == 0) hooi_options.tile = tile * options_.inner;  // unless the options say
        hooi_and_bases(hooi_options);

        const Dims3& top_dims = octree_.level_dims(k);
        top_ = std::make_unique<SliceFile>(top_dims[0], top_dims[1], 0, top_dims[2]);
        const auto& grid = octree_.grid(0);
        std::size_t top_end = 0;  // level-K slices handed to the top levels
        for (std::size_t bz = 0; bz < grid[2]; bz += tile) {
            build_band(bz, std::min<std::size_t>(bz + tile, grid[2]), tile);
            // The band's level-K slices, through the levels above.
            const std::size_t band_end = bz + tile >= grid[2] ? top_dims[2] : ((bz + tile) * options_.inner) >> k;
            SliceRing& ring = rings_[k];
            while (top_end < band_end) {
                const std::size_t n = std::min<std::size_t>(16, band_end - top_end);
                {
                    ScopedPhase p(&report_.times, "read");
                    for (std::size_t s = 0; s < n; ++s) top_->read_rect(top_end + s, 0, 0, top_dims[0], top_dims[1], ring.append());
                }
                top_end += n;
                feed(k);
            }
        }
        top_.reset();
        for (std::size_t l = 0; l < levels; ++l)
            if (next_row_[l] != octree_.grid(l)[2]) throw Error("global build: level " + std::to_string(l) + " was not completed");
        return finish(total, nullptr);
    }

private:
    // The global HOOI, or the cache's where options_.hooi_cache has it.
    GlobalHooiResult hooi_of(const std::array<std::size_t, 3>& ranks, const GlobalHooiOptions& hooi_options) {
        return options_.hooi_cache ? options_.hooi_cache->get(source_, ranks, hooi_options) : global_hooi(source_, ranks, hooi_options);
    }

    // The global HOOI of one process and the bases from it.
    void hooi_and_bases(const GlobalHooiOptions& hooi_options) {
        Stopwatch watch;
        GlobalHooiResult hooi = hooi_of(mode_ranks(source_.dims(), options_.rank), hooi_options);
        report_.times.add("hooi", watch.seconds());
        watch.restart();
        GlobalBases bases = build_bases(hooi);
        const std::vector<unsigned char> bytes = bases.serialize();
        use_bases(hooi, std::move(bases), bytes);
        report_.times.add("bases", watch.seconds());
    }

    // The units of level-0 rows [z0, z1): every tile of the plane, in (y, x) order.
    void build_band(std::size_t z0, std::size_t z1, std::size_t tile) {
        const auto& grid = octree_.grid(0);
        for (std::size_t by = 0; by < grid[1]; by += tile)
            for (std::size_t bx = 0; bx < grid[0]; bx += tile)
                build_unit({detail::Range{bx, std::min<std::size_t>(bx + tile, grid[0])},
                            detail::Range{by, std::min<std::size_t>(by + tile, grid[1])}, detail::Range{z0, z1}});
    }

    // The levels below K of one unit (run_tiled): level-0 bricks `bricks` (per axis, each
    // start a multiple of 2^(K-1)).
    void build_unit(const std::array<detail::Range, 3>& bricks) {
        const std::size_t k = unit_levels_, inner = options_.inner;
        const Dims3& d = octree_.dims();
        // Per level, the bricks (rows in z) of the unit; the unit's own voxels at level 0 and K.
        std::array<detail::Range, 3> own, own_k;
        for (std::size_t n = 0; n < 3; ++n) {
            own[n] = {bricks[n].first * inner, std::min(d[n], bricks[n].second * inner)};
            own_k[n] = {own[n].first >> k, own[n].second == d[n] ? octree_.level_dims(k)[n] : own[n].second >> k};
        }
        std::vector<std::array<detail::Range, 3>> mine(k), window(k + 1);
        for (std::size_t l = 0; l < k; ++l)
            for (std::size_t n = 0; n < 3; ++n) {
                const std::size_t end = octree_.grid(l)[n];
                mine[l][n] = {bricks[n].first >> l, bricks[n].second == octree_.grid(0)[n] ? end : bricks[n].second >> l};
            }
        // Windows, coarsest first: the voxels a level's bricks read (borders included) and what
        // the next level averages from it, widened to multiples of 2^(K - l) so that every
        // level's window halves into the next one's.
        window[k] = own_k;
        for (std::size_t l = k; l-- > 0;)
            for (std::size_t n = 0; n < 3; ++n) {
                const std::size_t size = octree_.level_dims(l)[n], align = std::size_t(1) << (k - l);
                const auto first = GlobalBases::block_rows(octree_, l, n, mine[l][n].first);
                const auto last = GlobalBases::block_rows(octree_, l, n, mine[l][n].second - 1);
                const std::size_t a = std::min(first[0], 2 * window[l + 1][n].first);
                const std::size_t b = std::max(last[1], std::min(size, 2 * window[l + 1][n].second));
                window[l][n] = {a / align * align, std::min(size, (b + align - 1) / align * align)};
            }
        for (std::size_t l = 1; l < k; ++l)
            for (std::size_t n = 0; n < 3; ++n) window[l][n] = {window[l - 1][n].first / 2, (window[l - 1][n].second + 1) / 2};
        for (std::size_t l = 0; l < k; ++l) {
            rings_[l].set_window(window[l][0].first, window[l][1].first, window[l][0].second - window[l][0].first,
                                 window[l][1].second - window[l][1].first);
            rings_[l].reset(window[l][2].first);
            columns_[l] = {mine[l][0], mine[l][1]};
            next_row_[l] = mine[l][2].first;
            rows_end_[l] = mine[l][2].second;
            next_down_[l] = window[l][2].first / 2;
            slices_end_[l] = window[l][2].second;
        }
        own_plane_ = {own[0], own[1]};
        own_top_ = own_k;
        for (std::size_t z = window[0][2].first; z < window[0][2].second;) {
            const std::size_t n = chunk_at(z, window[0][2].second);
            read_fine(z, n);
            // A chunk ends at a brick row: it is inside the unit's own slices or outside.
            if (z >= own[2].first && z + n <= own[2].second) {
                project_fine(z, n);
                accumulate_coarse(z, z + n);
            }
            z += n;
            feed(0);
        }
        for (std::size_t l = 0; l < k; ++l)
            if (next_row_[l] != rows_end_[l]) throw Error("global build: a unit's rows of level " + std::to_string(l) + " were not completed");
    }

    // At most 16 slices from z, never across a brick row of level 0 (nor, so, of any level).
    std::size_t chunk_at(std::size_t z, std::size_t end) const {
        return std::min({std::size_t(16), end - z, (z / options_.inner + 1) * options_.inner - z});
    }

    GlobalBases build_bases(const GlobalHooiResult& hooi) const {
        // One BLAS thread: the block SVDs must not depend on the thread count (issue 18).
        ScopedBlasThreads single(1);
        GlobalBasesOptions o = options_.bases;
        o.inner_rows = options_.step.step > 0;  // the rate–distortion mode's cores hold inner voxels only
        GlobalBases bases = GlobalBases::build(octree_, hooi.factors, hooi.energies, o);
        // The rate–distortion mode codes the bases at a step per column: quantized before any
        // core is projected onto them, so cores and LOD errors are those of the bases decoded.
        if (options_.step.step > 0) bases.quantize_coded(octree_, options_.step.step, options_.level_step_growth, options_.step.factor_scale,
                                                          options_.coarse_step_cap);
        return bases;
    }

    void use_bases(const GlobalHooiResult& hooi, GlobalBases bases, const std::vector<unsigned char>& bytes) {
        report_.fits = hooi.fits;
        mu_ = hooi.mean;
        bases_ = std::move(bases);
        sink_.set_bases(bytes);
        // A residual's base is reconstructed from the bases as a reader parses them.
        if (options_.max_error >= 0)
            residual_bases_.emplace(GlobalBases::parse(bytes, octree_, global_bases_rank(source_.dims(), options_.rank), "bases"));
        prepare_interpolation();
        prepare_duals();
        for (std::size_t n = 0; n < 3; ++n) factors_[n] = Tensor<float>::from(hooi.factors[n].view());
        factors_z_ = Tensor<double>::from(hooi.factors[2].view());
        squared_norm_ = hooi.squared_norm;
        range_ = hooi.range;
        global_core_ = Tensor<double>(Shape{factors_[0].dim(1), factors_[1].dim(1), factors_[2].dim(1)});
    }

    // Coded bases are orthonormal only to within their columns' steps: a core is then the
    // least-squares one, projected by each block's pseudo-inverse over its decomposed rows
    // (kept transposed, rows x columns, as multi_ttm takes the basis), so that an error in a
    // column costs what its own coefficients weigh, not what the whole brick does
    // (docs/decisions.md, "Model-2 bases coded at their columns' steps"). Singular values below
    // 1e-6 of the largest count as zero: coarse columns that round to near-copies of each other
    // must not blow the core up. One per block, before any brick; none for orthonormal bases.
    void prepare_duals() {
        duals_.assign(octree_.level_count(), {});
        if (!bases_.coded()) return;
        ScopedBlasThreads single(1);  // the same bits whatever the thread count (issue 18)
        for (std::size_t level = 0; level < octree_.level_count(); ++level)
            for (std::size_t n = 0; n < 3; ++n)
                for (std::size_t i = 0; i < octree_.grid(level)[n]; ++i) {
                    const RowBlock& block = bases_.block(level, n, i);
                    const std::size_t from = block.decomposed[0], rows = block.decomposed[1] - from, cols = block.basis.dim(1);
                    Tensor<double> q(Shape{rows, cols}, uninitialized);
                    for (std::size_t c = 0; c < cols; ++c)
                        for (std::size_t r = 0; r < rows; ++r) q(r, c) = block.basis(from + r, c);
                    const Svd<double> svd = tamr::svd<double>(q.view());
                    Tensor<float> dual(Shape{rows, cols});
                    for (std::size_t k = 0; k < svd.s.size(); ++k) {
                        if (!(svd.s[k] > 1e-6 * svd.s[0])) continue;
                        for (std::size_t c = 0; c < cols; ++c)
                            for (std::size_t r = 0; r < rows; ++r) dual(r, c) += static_cast<float>(svd.u(r, k) * svd.vt(k, c) / svd.s[k]);
                    }
                    duals_[level][n].push_back(std::move(dual));
                }
    }

    // Slices [z, z + n) of the source appended to ring 0.
    void read_fine(std::size_t z, std::size_t n) {
        ScopedPhase p(&report_.times, "read");
        SliceRing& fine = rings_[0];
        const Dims3& w = fine.dims();
        const bool whole = w[0] == source_.dims()[0] && w[1] == source_.dims()[1];
        for (std::size_t s = 0; s < n; ++s) {
            const std::span<float> out(fine.append(), fine.slice_size());
            if (whole)
                source_.read_slab(z + s, 1, out);
            else
                source_.read_box(Box{{fine.x0(), fine.y0(), z + s}, {fine.x0() + w[0], fine.y0() + w[1], z + s + 1}}, out);
        }
        bytes_read_ += fine.slice_size() * n * dtype_size(source_.info().dtype);
    }

    // The final bases' global core, summed over the slices [z, z + n) of ring 0 (for their fit).
    void project_fine(std::size_t z, std::size_t n) {
        ScopedPhase p(&report_.times, "global core");
        const auto& [x, y] = own_plane_;
        const SliceRing& fine = rings_[0];
        const std::size_t r01 = global_core_.dim(0) * global_core_.dim(1);
        const std::size_t wx = x.second - x.first, wy = y.second - y.first;
        const bool whole = wx == fine.dims()[0] && wy == fine.dims()[1];
        for (std::size_t s = 0; s < n; ++s) {
            // The plane's part this process (or unit) owns, over its rows of U1 and U2.
            const float* own = fine.voxel(x.first, y.first, z + s);
            if (!whole) {
                owned_.resize(Shape{wx, wy});
                for (std::size_t j = 0; j < wy; ++j) std::copy_n(fine.voxel(x.first, y.first + j, z + s), wx, owned_.data() + wx * j);
                own = owned_.data();
            }
            const TensorView<const float> a(own, Shape{wx, wy});
            projected_ = ttm<float>(ttm<float>(a, 0, rows_of(factors_[0], x.first, x.second), Op::transpose).view(), 1,
                                    rows_of(factors_[1], y.first, y.second), Op::transpose);
            for (std::size_t c = 0; c < global_core_.dim(2); ++c) {
                const double w = factors_z_(z + s, c);
                double* g = global_core_.data() + r01 * c;
                for (std::size_t i = 0; i < r01; ++i) g[i] += w * double(projected_.data()[i]);
            }
        }
    }

    // Rows [a, b) of level l from its slices (the source's at level 0, else `input`'s), the
    // rows' inner slices averaged into `output` (the next level's; null at the root).
    void stream_level(std::size_t l, std::size_t a, std::size_t b, SliceFile* output, LevelInput* input) {
        if (a >= b) return;
        SliceRing& ring = rings_[l];
        const Dims3& d = ring.dims();
        const auto [z0, z1] = detail::needed_slices(octree_, l, a, b);
        const std::size_t own_end = std::min(d[2], b * options_.inner);  // this rank's inner slices: [a inner, own_end)
        ring.reset(z0);
        next_row_[l] = a;
        next_down_[l] = a * options_.inner / 2;
        std::vector<float> parent(output ? octree_.level_dims(l + 1)[0] * octree_.level_dims(l + 1)[1] : 0);
        for (std::size_t z = z0; z < z1;) {
            const std::size_t n = chunk_at(z, z1);
            if (l == 0) {
                read_fine(z, n);
                // Fine slices this rank owns (a chunk never straddles the range: both ends are
                // brick rows): the fit's core and the coarse bricks' LOD sums.
                if (z >= own_.first && z + n <= own_.second) {
                    project_fine(z, n);
                    accumulate_coarse(z, z + n);
                }
            } else {
                ScopedPhase p(&report_.times, "read");
                for (std::size_t s = 0; s < n; ++s) input->read_rect(z + s, 0, 0, d[0], d[1], ring.append());
            }
            z += n;
            // The next level's slices from pairs of this rank's inner slices.
            if (output)
                average_pairs(l, own_end, [&] { return parent.data(); }, [&](std::size_t k) {
                    output->write_rect(k, 0, 0, octree_.level_dims(l + 1)[0], octree_.level_dims(l + 1)[1], parent.data());
                });
            complete_rows(l, b, output != nullptr);
        }
        if (next_row_[l] != b) throw Error("global build: rows of level " + std::to_string(l) + " were not completed");
        ring.release();
    }

    // Rows of level l that rank `me` of `group` builds: level_rows, but in a tiled build the
    // levels below K follow its rows of level K - 1 (so that its units nest).
    detail::Range rows_of_rank(std::size_t l, int group, int me) const {
        const std::size_t k = unit_levels_;
        if (k == octree_.level_count() || l >= k) return detail::level_rows(octree_.grid(l)[2], group, me);
        const auto [a, b] = detail::level_rows(octree_.grid(k - 1)[2], group, me);
        const std::size_t shift = k - 1 - l, rows = octree_.grid(l)[2];
        return {std::min<std::size_t>(rows, a << shift), b == octree_.grid(k - 1)[2] ? rows : std::min<std::size_t>(rows, b << shift)};
    }

    // The partial LOD sums of bricks of levels `first` and up (each rank's over the fine slices
    // it owns) to the rank that builds the brick, which adds them in rank order (collective).
    void merge_lod_sums(Communicator& comm, std::size_t first) {
        const int group = comm.size(), me = comm.rank();
        const std::size_t levels = octree_.level_count();
        const auto fine_of = [&](int q) {
            const auto [a, b] = rows_of_rank(0, group, q);
            const std::size_t depth = octree_.dims()[2];
            return detail::Range{std::min(depth, a * options_.inner), std::min(depth, b * options_.inner)};
        };
        const auto meets = [](detail::Range x, std::array<std::size_t, 2> y) {
            return std::max(x.first, y[0]) < std::min(x.second, y[1]);
        };
        // Bricks of rows of level >= 1 that rank `owner` builds and rank `from` has sums for,
        // in (level, row, y, x) order, with their sizes in doubles.
        const auto listing = [&](int owner, int from) {
            std::vector<std::pair<BrickId, std::size_t>> out;
            const detail::Range fine = fine_of(from);
            for (std::size_t l = first; l < levels; ++l) {
                const auto& grid = octree_.grid(l);
                const auto [a, b] = detail::level_rows(grid[2], group, owner);
                for (std::size_t row = a; row < b; ++row) {
                    if (!meets(fine, brick_fine_rows(octree_, l, 2, row))) continue;
                    for (std::uint32_t by = 0; by < grid[1]; ++by)
                        for (std::uint32_t bx = 0; bx < grid[0]; ++bx) {
                            const BrickId id{static_cast<std::uint32_t>(l), {bx, by, static_cast<std::uint32_t>(row)}};
                            out.push_back({id, lod_shape(id).numel() + 3});
                        }
                }
            }
            return out;
        };
        const auto take = [&](const BrickId& id) -> LodSums& {
            const auto it = pending_.find(octree_.node_id(id));
            if (it == pending_.end()) throw Error("global build: a rank has no LOD sums for a brick its slices reach");
            return it->second;
        };
        const auto group_size = static_cast<std::size_t>(group);
        std::vector<std::vector<double>> outgoing(group_size), incoming(group_size);
        std::vector<std::vector<std::pair<BrickId, std::size_t>>> from(group_size);
        std::vector<std::span<const unsigned char>> send(group_size);
        std::vector<std::span<unsigned char>> receive(group_size);
        for (int q = 0; q < group; ++q) {
            if (q == me) continue;
            const std::size_t k = std::size_t(q);
            for (const auto& [id, size] : listing(q, me)) {
                LodSums& s = take(id);
                if (s.c.numel() + 3 != size) throw Error("global build: LOD sums of an unexpected size");
                outgoing[k].insert(outgoing[k].end(), s.c.data(), s.c.data() + s.c.numel());
                outgoing[k].push_back(s.squared);
                outgoing[k].push_back(s.sum);
                outgoing[k].push_back(double(s.count));
                pending_.erase(octree_.node_id(id));
            }
            from[k] = listing(me, q);
            std::size_t total = 0;
            for (const auto& entry : from[k]) total += entry.second;
            incoming[k].resize(total);
            send[k] = {reinterpret_cast<const unsigned char*>(outgoing[k].data()), outgoing[k].size() * sizeof(double)};
            receive[k] = {reinterpret_cast<unsigned char*>(incoming[k].data()), incoming[k].size() * sizeof(double)};
        }
        comm.exchange(send, receive);
        outgoing.clear();
        // Every brick this rank builds: its ranks' sums added in rank order.
        std::map<std::uint64_t, LodSums> merged;
        std::vector<std::size_t> cursor(group_size, 0);
        from[std::size_t(me)] = listing(me, me);
        for (int p = 0; p < group; ++p) {
            const std::size_t k = std::size_t(p);
            for (const auto& [id, size] : from[k]) {
                LodSums& into = merged[octree_.node_id(id)];
                if (p == me) {
                    LodSums& s = take(id);
                    add_lod_sums(into, s.c.data(), s.c.shape(), s.squared, s.sum, double(s.count));
                } else {
                    const double* v = incoming[k].data() + cursor[k];
                    const std::size_t c = size - 3;
                    add_lod_sums(into, v, lod_shape(id), v[c], v[c + 1], v[c + 2]);
                    cursor[k] += size;
                }
            }
        }
        pending_ = std::move(merged);
    }

    // The shape of a brick's LOD sum tensor C (docs/decisions.md, "LOD errors"): its blocks' columns.
    Shape lod_shape(const BrickId& id) const {
        return Shape{interp(id.level, 0, id.position[0]).q.dim(1), interp(id.level, 1, id.position[1]).q.dim(1),
                     interp(id.level, 2, id.position[2]).q.dim(1)};
    }

    static void add_lod_sums(LodSums& into, const double* c, const Shape& shape, double squared, double sum, double count) {
        if (into.c.numel() == 0) {
            into.c = Tensor<double>(shape, uninitialized);
            std::copy_n(c, into.c.numel(), into.c.data());
        } else {
            for (std::size_t i = 0; i < into.c.numel(); ++i) into.c.data()[i] += c[i];
        }
        into.squared += squared;
        into.sum += sum;
        into.count += static_cast<std::uint64_t>(count);
    }

    // The report, reduced over the ranks of `comm` (null: one process).
    BuildReport finish(const Stopwatch& total, Communicator* comm) {
        const std::size_t levels = octree_.level_count();
        std::vector<std::uint64_t> counts(levels + 2);
        for (std::size_t l = 0; l < levels; ++l) counts[l] = constants_[l].load();
        counts[levels] = payload_bytes_.load();
        counts[levels + 1] = rank_sum_.load();
        if (comm) {
            comm->sum(counts);
            comm->sum(row_errors_);  // each row has one owner: exact
            if (options_.finer_lambda >= 0) gather_finer_trades(*comm, report_.finer_trades);
            sum_in_rank_order(*comm, std::span(global_core_.data(), global_core_.numel()));
        }
        report_.fits.push_back(tucker_fit(squared_norm_, squared_norm<double>(global_core_.view())));
        report_.range = range_;  // the HOOI's (over every rank's slab in a distributed build)
        sink_.set_range(report_.range);
        for (std::size_t l = 0; l < levels; ++l) report_.constant_per_level.push_back(counts[l]);
        report_.payload_bytes = counts[levels];
        report_.source_voxels = source_.info().voxels();
        report_.level0_squared_error = 0;
        for (const double e : row_errors_) report_.level0_squared_error += e;
        report_.rank_sum = counts[levels + 1];
        report_.times.add("cores", thread_seconds_[0]);
        report_.times.add("encode", thread_seconds_[1]);
        report_.times.add("lod", thread_seconds_[2]);
        report_.times.add("total", total.seconds());
        return report_;
    }

    void prepare_interpolation() {
        interpolation_.resize(octree_.level_count());
        for (std::size_t l = 0; l < octree_.level_count(); ++l)
            for (std::size_t n = 0; n < 3; ++n)
                for (std::size_t i = 0; i < octree_.grid(l)[n]; ++i) {
                    Interpolation in;
                    in.q = lod_interpolation(octree_, bases_, l, n, i);
                    const std::size_t cols = in.q.dim(1);
                    in.qtq = Tensor<double>(Shape{cols, cols});
                    syrk<double>(Op::transpose, 1.0, in.q.view(), 0.0, in.qtq.view());
                    for (std::size_t a = 0; a < cols; ++a)  // syrk fills the upper triangle
                        for (std::size_t b = 0; b < a; ++b) in.qtq(a, b) = in.qtq(b, a);
                    in.qsum.assign(cols, 0.0);
                    for (std::size_t a = 0; a < cols; ++a)
                        for (std::size_t r = 0; r < in.q.dim(0); ++r) in.qsum[a] += in.q(r, a);
                    interpolation_[l][n].push_back(std::move(in));
                }
    }

    const Interpolation& interp(std::size_t level, std::size_t mode, std::size_t index) const {
        return interpolation_[level][mode][index];
    }

    // Adds the fine voxels x x y x [za, zb) of the brick's (held by ring 0) to the LOD sums of a
    // brick of `level` (one thread per `into`).
    void accumulate(const BrickId& id, detail::Range x, detail::Range y_range, std::size_t za, std::size_t zb, LodSums& into) {
        const std::size_t ya = y_range.first, yb = y_range.second;
        const std::size_t level = id.level;
        const auto fx = brick_fine_rows(octree_, level, 0, id.position[0]);
        const auto fy = brick_fine_rows(octree_, level, 1, id.position[1]);
        const auto fz = brick_fine_rows(octree_, level, 2, id.position[2]);
        const Interpolation& qx = interp(level, 0, id.position[0]);
        const Interpolation& qy = interp(level, 1, id.position[1]);
        const Interpolation& qz = interp(level, 2, id.position[2]);
        Workspace& w = workspace();
        const std::size_t nx = x.second - x.first, ny = yb - ya, nz = zb - za;
        w.block.resize(Shape{nx, ny, nz});
        // Eight independent partial sums: the loop vectorizes (one chain would be latency bound).
        double squared8[8] = {}, sum8[8] = {};
        const SliceRing& fine = rings_[0];
        for (std::size_t z = 0; z < nz; ++z)
            for (std::size_t y = 0; y < ny; ++y) {
                const float* row = fine.voxel(x.first, ya + y, za + z);
                double* out = w.block.data() + nx * (y + ny * z);
                std::size_t x = 0;
                for (; x + 8 <= nx; x += 8)
                    for (std::size_t l = 0; l < 8; ++l) {
                        const double v = double(row[x + l]) - mu_;
                        out[x + l] = v;
                        squared8[l] += v * v;
                        sum8[l] += v;
                    }
                for (; x < nx; ++x) {
                    const double v = double(row[x]) - mu_;
                    out[x] = v;
                    squared8[0] += v * v;
                    sum8[0] += v;
                }
            }
        double squared = 0, sum = 0;
        for (std::size_t l = 0; l < 8; ++l) squared += squared8[l], sum += sum8[l];
        const std::array<TensorView<const double>, 3> m{rows_of(qx.q, x.first - fx[0], x.second - fx[0]), rows_of(qy.q, ya - fy[0], yb - fy[0]),
                                                        rows_of(qz.q, za - fz[0], zb - fz[0])};
        multi_ttm<double>(w.block.view(), m, Op::transpose, w.result, w.scratch);
        if (into.c.numel() == 0) into.c = Tensor<double>(w.result.shape());
        for (std::size_t i = 0; i < w.result.numel(); ++i) into.c.data()[i] += w.result.data()[i];
        into.squared += squared;
        into.sum += sum;
        into.count += nx * ny * nz;
    }

    // The fine slices [za, zb) of own_plane_ into the LOD sums of the bricks of every level
    // above 0. A brick's y range goes in chunks of 32 rows, in order; where a level's row has
    // few bricks (the coarsest: one brick over the whole plane) each brick's chunks are cut into
    // up to 8 stripes that run in parallel into their own sums, then added to the brick's in
    // stripe order. The stripes follow from the octree alone: the sums do not depend on the
    // threads or ranks.
    void accumulate_coarse(std::size_t za, std::size_t zb) {
        struct Task {
            BrickId id;
            LodSums* sums;
            detail::Range x;
            std::size_t ya, yb;
        };
        const auto& [own_x, own_y] = own_plane_;
        std::vector<Task> tasks;
        std::deque<LodSums> stripes;                             // the partial sums of stripes 1, 2, ...
        std::vector<std::pair<LodSums*, LodSums*>> merges;      // (brick, stripe), in order
        for (std::size_t level = 1; level < octree_.level_count(); ++level) {
            // The level's bricks that meet own_plane_, and the part of their inner region inside it.
            const std::size_t footprint = octree_.inner() << level;
            const std::size_t bx0 = own_x.first / footprint, bx1 = (own_x.second + footprint - 1) / footprint;
            const std::size_t by0 = own_y.first / footprint, by1 = (own_y.second + footprint - 1) / footprint;
            const std::size_t bricks = (bx1 - bx0) * (by1 - by0);
            const std::size_t cuts = std::clamp<std::size_t>(16 / bricks, 1, 8);
            const auto row = static_cast<std::uint32_t>(za / footprint);
            for (auto by = static_cast<std::uint32_t>(by0); by < by1; ++by)
                for (auto bx = static_cast<std::uint32_t>(bx0); bx < bx1; ++bx) {
                    BrickId id{static_cast<std::uint32_t>(level), {bx, by, row}};
                    LodSums* sums = &pending_[octree_.node_id(id)];
                    const auto fx = brick_fine_rows(octree_, level, 0, bx), fy0 = brick_fine_rows(octree_, level, 1, by);
                    const detail::Range x{std::max(fx[0], own_x.first), std::min(fx[1], own_x.second)};
                    const std::array<std::size_t, 2> fy{std::max(fy0[0], own_y.first), std::min(fy0[1], own_y.second)};
                    const std::size_t chunks = (fy[1] - fy[0] + 31) / 32, parts = std::min(cuts, chunks);
                    for (std::size_t k = 0; k < parts; ++k) {
                        LodSums* into = sums;
                        if (k > 0) {
                            into = &stripes.emplace_back();
                            merges.push_back({sums, into});
                        }
                        const std::size_t c0 = chunks * k / parts, c1 = chunks * (k + 1) / parts;
                        tasks.push_back({id, into, x, fy[0] + 32 * c0, std::min(fy[1], fy[0] + 32 * c1)});
                    }
                }
        }
        Stopwatch watch;
        ScopedBlasThreads single(1);
        default_thread_pool().parallel_for(tasks.size(), [&](std::size_t t) {
            const Task& task = tasks[t];
            for (std::size_t y = task.ya; y < task.yb; y += 32) accumulate(task.id, task.x, {y, std::min(task.yb, y + 32)}, za, zb, *task.sums);
        });
        for (const auto& [brick, stripe] : merges)
            add_lod_sums(*brick, stripe->c.data(), stripe->c.shape(), stripe->squared, stripe->sum, double(stripe->count));
        thread_seconds_[2] += watch.seconds() * double(default_thread_pool().size());
    }

    void feed(std::size_t level) {
        const bool parent = level + 1 < octree_.level_count();
        if (parent && level + 1 == unit_levels_) {
            // A unit's last level: the parent slices' own part to the top levels' file.
            const SliceRing& ring = rings_[level];
            const std::size_t px = ring.x0() / 2, py = ring.y0() / 2, pw = (ring.dims()[0] + 1) / 2;
            // Not structured bindings: lambdas capture them only from C++20 compilers on (clang 16).
            const detail::Range &ox = own_top_[0], &oy = own_top_[1], &oz = own_top_[2];
            std::vector<float> rect((ox.second - ox.first) * (oy.second - oy.first));
            parent_.resize(pw * ((ring.dims()[1] + 1) / 2));
            average_pairs(level, slices_end_[level], [&] { return parent_.data(); }, [&](std::size_t z) {
                if (z < oz.first || z >= oz.second) return;
                for (std::size_t y = oy.first; y < oy.second; ++y)
                    std::copy_n(parent_.data() + (ox.first - px) + pw * (y - py), ox.second - ox.first,
                                rect.data() + (ox.second - ox.first) * (y - oy.first));
                top_->write_rect(z, ox.first, oy.first, ox.second - ox.first, oy.second - oy.first, rect.data());
            });
        } else if (parent) {
            SliceRing& next = rings_[level + 1];
            if (average_pairs(level, slices_end_[level], [&] { return next.append(); }, [](std::size_t) {})) feed(level + 1);
        }
        complete_rows(level, rows_end_[level], parent);
    }

    // Level + 1 slices from 2x2x2 averages of this level's slices below `end` (Sec. 5.2; odd
    // edges averaged alone), as soon as both slices of a pair are in: each into target(), then
    // done(its index). Returns whether it made any.
    template <class Target, class Done>
    bool average_pairs(std::size_t level, std::size_t end, Target&& target, Done&& done) {
        const SliceRing& ring = rings_[level];
        const Dims3& d = ring.dims();
        const std::size_t parent_size = ((d[0] + 1) / 2) * ((d[1] + 1) / 2);  // the window's, halved
        bool produced = false;
        for (;;) {
            const std::size_t z0 = 2 * next_down_[level];
            if (z0 >= end) break;
            const std::size_t z1 = std::min(z0 + 1, d[2] - 1);
            if (ring.end() <= z1) break;
            const std::array<const float*, 2> pair{ring.slice(z0), ring.slice(z1)};
            block_average(std::span(pair).first(z1 > z0 ? 2 : 1), d[0], d[1], 2, std::span(target(), parent_size));
            done(next_down_[level]++);
            produced = true;
        }
        return produced;
    }

    // The rows of `level` below `end` whose slices (borders included) are in, in order; then the
    // slices no later row needs, nor (with `averaged`) a pair not yet averaged, are dropped.
    void complete_rows(std::size_t level, std::size_t end, bool averaged) {
        SliceRing& ring = rings_[level];
        const std::size_t inner = options_.inner, border = options_.border, depth = ring.dims()[2];
        while (next_row_[level] < end) {
            const std::size_t row = next_row_[level];
            if (ring.end() < std::min(depth, (row + 1) * inner + border)) break;
            process_row(level, row);
            ++next_row_[level];
            std::size_t keep = (row + 1) * inner >= border ? (row + 1) * inner - border : 0;
            if (averaged) keep = std::min(keep, 2 * next_down_[level]);
            ring.drop_below(keep);
        }
    }

    // The row's bricks in columns_[level] (the whole plane, or a unit's).
    void process_row(std::size_t level, std::size_t row) {
        const detail::Range &cx = columns_[level][0], &cy = columns_[level][1];  // captured below: no bindings
        const std::size_t across = cx.second - cx.first, count = across * (cy.second - cy.first);
        // Level 0's squared errors by brick, summed in position order: the same total whatever
        // the threads or ranks.
        std::vector<double> errors(level == 0 ? count : 0);
        {
            ScopedBlasThreads single(1);
            default_thread_pool().parallel_for(count, [&](std::size_t b) {
                BrickId id;
                id.level = static_cast<std::uint32_t>(level);
                id.position = {static_cast<std::uint32_t>(cx.first + b % across), static_cast<std::uint32_t>(cy.first + b / across),
                               static_cast<std::uint32_t>(row)};
                process_brick(id, level == 0 ? &errors[b] : nullptr);
            });
        }
        ordered_.flush();
        for (const double e : errors) row_errors_[row] += e;
    }

    void process_brick(const BrickId& id, double* level0_squared_error) {
        const std::size_t level = id.level;
        const SliceRing& ring = rings_[level];
        Workspace& w = workspace();
        std::array<std::array<std::size_t, 2>, 3> rows;
        for (std::size_t n = 0; n < 3; ++n) rows[n] = GlobalBases::block_rows(octree_, level, n, id.position[n]);
        const std::size_t jx = rows[0][1] - rows[0][0], jy = rows[1][1] - rows[1][0], jz = rows[2][1] - rows[2][0];
        Stopwatch watch;
        // Alg. 10: the brick with its borders.
        w.region.resize(Shape{jx, jy, jz});
        for (std::size_t z = 0; z < jz; ++z)
            for (std::size_t y = 0; y < jy; ++y)
                std::copy_n(ring.voxel(rows[0][0], rows[1][0] + y, rows[2][0] + z), jx, w.region.data() + jx * (y + jy * z));
        const auto [mn, mx] = min_max(w.region.values());
        bool constant = mn == mx;
        float value = mn;
        const bool coded = options_.step.step > 0;
        StepQuantization quantization = options_.step;
        quantization.step = coded_level_step(quantization.step, options_.coarse_step_cap, options_.level_step_growth, level);
        quantization = for_samples(quantization, source_.info().dtype);
        // The rate–distortion mode projects the decomposed (inner) rows only, on bases
        // orthonormal over them (GlobalBasesOptions::inner_rows; docs/decisions.md, "Coded
        // borders"); the fixed-rank mode the whole block.
        const Tensor<float>* projected = &w.region;
        const bool inner_rows = bases_.inner_rows();
        if (inner_rows) {
            std::array<std::array<std::size_t, 2>, 3> d;
            for (std::size_t n = 0; n < 3; ++n) {
                d[n] = GlobalBases::decomposed_rows(octree_, level, n, id.position[n]);
                d[n] = {d[n][0] - rows[n][0], d[n][1] - rows[n][0]};  // block-relative
            }
            w.inner.resize(Shape{d[0][1] - d[0][0], d[1][1] - d[1][0], d[2][1] - d[2][0]});
            for (std::size_t z = d[2][0]; z < d[2][1]; ++z)
                for (std::size_t y = d[1][0]; y < d[1][1]; ++y)
                    std::copy_n(w.region.data() + d[0][0] + jx * (y + jy * z), d[0][1] - d[0][0],
                                w.inner.data() + (d[0][1] - d[0][0]) * (y - d[1][0] + (d[1][1] - d[1][0]) * (z - d[2][0])));
            // Coded bases project by their duals (prepare_duals), used in place below.
            for (std::size_t n = 0; n < 3 && !bases_.coded(); ++n) {
                const Tensor<float>& basis = bases_.block(level, n, id.position[n]).basis;
                Tensor<float>& out = w.inner_basis[n];
                out.resize(Shape{d[n][1] - d[n][0], basis.dim(1)});
                for (std::size_t c = 0; c < basis.dim(1); ++c)
                    for (std::size_t r = d[n][0]; r < d[n][1]; ++r) out(r - d[n][0], c) = basis(r, c);
            }
            projected = &w.inner;
        }
        if (coded && !constant) {
            // Below the step's own noise (variance step²/12) a brick is its mean.
            double sum = 0, squares = 0;
            for (float v : projected->values()) sum += v;
            const double n = double(projected->numel());
            for (float v : projected->values()) squares += (v - sum / n) * (v - sum / n);
            if (squares / n <= quantization.step * quantization.step / 12 && constant_allowed(id, rows, float(sum / n)))
                constant = true, value = bounded_constant(id, float(sum / n));
        }
        double core_seconds = 0, encode_seconds = 0;
        std::vector<unsigned char> payload;
        Tensor<float> core;
        std::uint32_t stored_rank = 0;
        if (!constant) {
            std::array<TensorView<const float>, 3> m;
            for (std::size_t n = 0; n < 3; ++n)
                m[n] = bases_.coded() ? duals_[level][n][id.position[n]].view()
                       : inner_rows   ? w.inner_basis[n].view()
                                      : bases_.block(level, n, id.position[n]).basis.view();
            multi_ttm<float>(projected->view(), m, Op::transpose, w.core, w.core_scratch);
            core_seconds = watch.seconds();
            watch.restart();
            const BaseReference base{static_cast<std::uint32_t>(level), id.position};
            const std::array<std::uint32_t, 3> dims{static_cast<std::uint32_t>(jx), static_cast<std::uint32_t>(jy),
                                                    static_cast<std::uint32_t>(jz)};
            if (coded) {
                TuckerModel<float> m;
                m.core = w.core;
                QuantizedTucker q = quantize_with_step(m, quantization);
                double sum = 0;
                if (q.ranks[0] == 0)
                    for (float v : projected->values()) sum += v;
                if (q.ranks[0] == 0 && !constant_allowed(id, rows, float(sum / double(projected->numel())))) {
                    // Nothing above the step, yet the bound needs more than a constant: a zero
                    // rank-1 core, and the residual holds the brick.
                    q.ranks = {1, 1, 1};
                    q.allocate();
                }
                if (q.ranks[0] == 0) {
                    constant = true;
                    value = bounded_constant(id, float(sum / double(projected->numel())));
                } else {
                    payload = encode_coded(q, float(quantization.step), dims, base);
                }
            } else {
                payload = encode_core(w.core, dims, options_.quantization, base, options_.payload);
            }
            if (!constant) {
                // The errors are those of what is stored: the dequantized core.
                core = BrickPayload::parse(payload).model().core;
                stored_rank = static_cast<std::uint32_t>(std::max({core.dim(0), core.dim(1), core.dim(2)}));
            }
            encode_seconds = watch.seconds();
            watch.restart();
        }
        // The rate–distortion mode's floor, chosen on what the block decodes to (as model 1's), at
        // every level: each level is extracted on its own.
        BrickFloor floor;
        Tensor<float>* back = nullptr;
        if (!constant && (coded || level == 0)) back = &reconstruct_block(id, core);
        if (back && coded) {
            const Box box = octree_.inner_box(id);
            std::array<std::array<std::size_t, 2>, 3> inner;
            for (std::size_t n = 0; n < 3; ++n) inner[n] = {box.begin[n] - rows[n][0], box.end[n] - rows[n][0]};
            floor = choose_floor(w.region.view(), back->view(), inner, source_.info().dtype);
            apply_floor(floor, back->data(), back->numel());
            if (level == 0 && options_.max_error >= 0) add_residual(id, rows, floor, payload, *back);
        }
        if (level == 0) *level0_squared_error = level0_error(id, rows, back, value);
        // LOD sums: level 0 from its own slices now; coarser levels were summed as the fine
        // slices went by.
        LodSums sums;
        if (level == 0) {
            const auto fy = brick_fine_rows(octree_, 0, 1, id.position[1]);
            const auto fz = brick_fine_rows(octree_, 0, 2, id.position[2]);
            const auto fx = brick_fine_rows(octree_, 0, 0, id.position[0]);
            accumulate(id, {fx[0], fx[1]}, {fy[0], fy[1]}, fz[0], fz[1], sums);
        } else {
            std::lock_guard lock(lod_mutex_);
            const auto it = pending_.find(octree_.node_id(id));
            if (it == pending_.end()) throw Error("global build: no LOD sums for a brick of level " + std::to_string(level));
            sums = std::move(it->second);
            pending_.erase(it);
        }
        std::uint64_t expected = 1;
        for (std::size_t n = 0; n < 3; ++n) {
            const auto f = brick_fine_rows(octree_, level, n, id.position[n]);
            expected *= f[1] - f[0];
        }
        if (sums.count != expected) throw Error("global build: LOD sums of a brick are incomplete");
        const auto errors = lod_errors(id, sums, constant ? nullptr : &core, value);
        const double lod_seconds = watch.seconds();
        if (constant) {
            ordered_.add_constant_brick(id, value, errors);
            constants_[level]++;
        } else {
            ordered_.add_brick(id, payload, stored_rank, errors, floor);
            payload_bytes_ += payload.size();
            rank_sum_ += stored_rank;
        }
        // Counted under the lock that reports: the counts a callback sees only grow.
        std::lock_guard lock(progress_mutex_);
        const std::uint64_t done = ++bricks_done_;
        thread_seconds_[0] += core_seconds;
        thread_seconds_[1] += encode_seconds;
        thread_seconds_[2] += lod_seconds;
        if (options_.progress) options_.progress(done, progress_total_, bytes_read_);
    }

    // A constant brick's value under the error bound (level 0): as the sample type holds it, so
    // that float reads are within the bound too.
    float bounded_constant(const BrickId& id, float value) const {
        return options_.max_error >= 0 && id.level == 0 ? float(as_sample(value, source_.info().dtype)) : value;
    }

    // Whether a level-0 brick may be the constant `value` under the error bound (always without
    // one, and at coarser levels): every inner voxel within it, as extraction writes `value`.
    bool constant_allowed(const BrickId& id, const std::array<std::array<std::size_t, 2>, 3>& rows, float value) {
        if (!(options_.max_error >= 0) || id.level != 0) return true;
        const Workspace& w = workspace();
        const Box box = octree_.inner_box(id);
        const std::size_t jx = rows[0][1] - rows[0][0], jy = rows[1][1] - rows[1][0];
        const double v = as_sample(value, source_.info().dtype);
        for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
            for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) {
                    const std::size_t at = (x - rows[0][0]) + jx * ((y - rows[1][0]) + jy * (z - rows[2][0]));
                    if (std::abs(double(w.region.data()[at]) - v) > options_.max_error) return false;
                }
        return true;
    }

    // The residual of a level-0 brick's inner voxels (brick_residual.hpp), as model 1's: appended
    // to its payload, and the decoded inner voxels written into `back` (block rows), so that the
    // reported error is what extraction writes. The residual's box is in the decoded cube's
    // coordinates (its origin: the brick's stored origin), the base from the parsed bases.
    void add_residual(const BrickId& id, const std::array<std::array<std::size_t, 2>, 3>& rows, const BrickFloor& floor,
                      std::vector<unsigned char>& payload, Tensor<float>& back) {
        const Workspace& w = workspace();
        const DType type = source_.info().dtype;
        const Box box = octree_.inner_box(id);
        const auto origin = octree_.stored_origin(id);
        ResidualBox rbox;
        std::array<TensorView<const float>, 3> factors;
        for (std::size_t n = 0; n < 3; ++n) {
            rbox.begin[n] = static_cast<std::uint32_t>(std::int64_t(box.begin[n]) - origin[n]);
            rbox.size[n] = static_cast<std::uint32_t>(box.size()[n]);
            factors[n] = residual_bases_->decode_factor(0, n, id.position[n]).view();
        }
        const std::size_t jx = rows[0][1] - rows[0][0], jy = rows[1][1] - rows[1][0];
        const auto block_index = [&](std::size_t x, std::size_t y, std::size_t z) {
            return (x - rows[0][0]) + jx * ((y - rows[1][0]) + jy * (z - rows[2][0]));
        };
        std::vector<float> original;
        original.reserve(rbox.voxels());
        for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
            for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) original.push_back(w.region.data()[block_index(x, y, z)]);
        const CodedResidual r =
            code_residual(BrickPayload::parse(payload), factors, rbox, floor, type, options_.max_error, original, options_.finer_lambda);
        attach_residual(payload, r.step, rbox, r.stream, r.coding);
        if (options_.finer_lambda >= 0) {
            std::lock_guard lock(trades_mutex_);
            report_.finer_trades.push_back({r.finer_saved, r.finer_bits});
        }
        std::size_t i = 0;
        for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
            for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) back.data()[block_index(x, y, z)] = r.decoded[i++];
    }

    // The brick's block at full rank from its stored core, into this thread's workspace.
    Tensor<float>& reconstruct_block(const BrickId& id, const Tensor<float>& core) {
        Workspace& w = workspace();
        std::array<TensorView<const float>, 3> m;
        for (std::size_t n = 0; n < 3; ++n) {
            const Tensor<float>& basis = bases_.block(id.level, n, id.position[n]).basis;
            m[n] = TensorView<const float>(basis.data(), Shape{basis.dim(0), core.dim(n)});
        }
        multi_ttm<float>(core.view(), m, Op::none, w.reconstruction, w.core_scratch);
        return w.reconstruction;
    }

    // Level 0 at full rank (`back`, the block reconstructed; null: the constant `value`) against
    // the source over the brick's inner voxels, rounded to the source's sample type as extraction
    // writes it (BuildReport::level0_squared_error).
    double level0_error(const BrickId& id, const std::array<std::array<std::size_t, 2>, 3>& rows, const Tensor<float>* back,
                        float value) {
        Workspace& w = workspace();
        const DType type = source_.info().dtype;
        std::array<std::array<std::size_t, 2>, 3> inner;
        for (std::size_t n = 0; n < 3; ++n) inner[n] = brick_fine_rows(octree_, 0, n, id.position[n]);
        const std::size_t jx = rows[0][1] - rows[0][0], jy = rows[1][1] - rows[1][0];
        double sum = 0;
        for (std::size_t z = inner[2][0]; z < inner[2][1]; ++z)
            for (std::size_t y = inner[1][0]; y < inner[1][1]; ++y)
                for (std::size_t x = inner[0][0]; x < inner[0][1]; ++x) {
                    const std::size_t at = (x - rows[0][0]) + jx * ((y - rows[1][0]) + jy * (z - rows[2][0]));
                    const double e = as_sample(back ? back->data()[at] : value, type) - double(w.region.data()[at]);
                    sum += e * e;
                }
        return sum;
    }

    // RMSE per LOD rank from the sums (decisions.md, "LOD errors"): with A' = A - mu and R the
    // interpolated rank-K reconstruction,
    //   ||A' - (R - mu)||^2 = S' - 2 (<C', B_K> - mu sum A') + ||R||^2 - 2 mu sum R + N mu^2.
    std::array<float, kMaxLodRanks> lod_errors(const BrickId& id, const LodSums& s, const Tensor<float>* core, float value) {
        std::array<float, kMaxLodRanks> out{};
        const double n = double(s.count);
        const Interpolation* q[3] = {&interp(id.level, 0, id.position[0]), &interp(id.level, 1, id.position[1]),
                                     &interp(id.level, 2, id.position[2])};
        Workspace& w = workspace();
        for (std::size_t r = 0; r < options_.lod_ranks.size(); ++r) {
            double inner = 0, sum_r = 0, norm_r = 0;
            if (!core) {
                inner = value * s.sum;
                sum_r = n * value;
                norm_r = n * double(value) * value;
            } else {
                std::array<std::size_t, 3> k;
                for (std::size_t m = 0; m < 3; ++m) k[m] = std::min<std::size_t>(options_.lod_ranks[r], core->dim(m));
                w.truncated.resize(Shape{k[0], k[1], k[2]});
                for (std::size_t c = 0; c < k[2]; ++c)
                    for (std::size_t b = 0; b < k[1]; ++b)
                        for (std::size_t a = 0; a < k[0]; ++a) {
                            const double v = (*core)(a, b, c);
                            w.truncated(a, b, c) = v;
                            inner += s.c(a, b, c) * v;
                            sum_r += v * q[0]->qsum[a] * q[1]->qsum[b] * q[2]->qsum[c];
                        }
                std::array<TensorView<const double>, 3> g;
                for (std::size_t m = 0; m < 3; ++m) {
                    const Tensor<double>& full = q[m]->qtq;
                    w.gram[m].resize(Shape{k[m], k[m]});
                    for (std::size_t b = 0; b < k[m]; ++b)
                        for (std::size_t a = 0; a < k[m]; ++a) w.gram[m](a, b) = full(a, b);
                    g[m] = w.gram[m].view();
                }
                multi_ttm<double>(w.truncated.view(), g, Op::none, w.gram_product, w.scratch);
                for (std::size_t i = 0; i < w.truncated.numel(); ++i) norm_r += w.truncated.data()[i] * w.gram_product.data()[i];
            }
            const double e2 = s.squared - 2 * (inner - mu_ * s.sum) + norm_r - 2 * mu_ * sum_r + n * mu_ * mu_;
            out[r] = static_cast<float>(std::sqrt(std::max(0.0, e2) / n));
        }
        return out;
    }

    VolumeSource& source_;
    BrickSink& sink_;
    detail::RowOrderedSink ordered_{sink_};
    GlobalBuildOptions options_;
    Octree octree_;
    GlobalBases bases_;
    std::optional<GlobalBases> residual_bases_;  // the error-bounded mode: bases_ as parsed from their bytes
    std::vector<std::array<std::vector<Interpolation>, 3>> interpolation_;
    std::vector<std::array<std::vector<Tensor<float>>, 3>> duals_;  // coded bases: prepare_duals
    double mu_ = 0;
    std::vector<SliceRing> rings_;
    std::vector<std::size_t> next_row_, next_down_;
    // What feed() builds per level: the bricks' columns (x, y), the rows below rows_end_, the
    // slices averaged below slices_end_; the whole level but in a unit of run_tiled().
    std::vector<std::array<detail::Range, 2>> columns_;
    std::vector<std::size_t> rows_end_, slices_end_;
    std::size_t unit_levels_ = 0;              // levels built in units (run_tiled) or all
    std::array<detail::Range, 2> own_plane_;   // the fine x, y the fit's core and LOD sums count
    std::array<detail::Range, 3> own_top_;     // a unit's own slices of level K
    std::unique_ptr<SliceFile> top_;           // run_tiled(): level K, written by the units
    std::vector<float> parent_;                // a slice being averaged
    std::map<std::uint64_t, LodSums> pending_;
    std::mutex lod_mutex_, progress_mutex_, trades_mutex_;
    std::vector<std::atomic<std::uint64_t>> constants_;
    std::vector<double> row_errors_;  // level 0's squared error by row
    detail::Range own_{0, 0};          // run_levels(): the fine slices this rank owns
    std::array<Tensor<float>, 3> factors_;  // the global factors (the fit's core)
    Tensor<double> factors_z_;              // U3 in double
    Tensor<double> global_core_;
    Tensor<float> projected_, owned_;
    double squared_norm_ = 0;
    ValueRange range_;
    std::uint64_t progress_total_ = 0;  // the bricks this process builds
    std::atomic<std::uint64_t> rank_sum_{0};
    std::atomic<std::uint64_t> payload_bytes_{0}, bricks_done_{0};
    std::uint64_t bytes_read_ = 0;
    double thread_seconds_[3] = {0, 0, 0};
    BuildReport report_;
};

}  // namespace

std::vector<std::uint32_t> default_lod_ranks(std::size_t rank) {
    std::vector<std::uint32_t> out;
    for (const std::uint32_t r : kDefaultLodRanks)
        if (r <= rank) out.push_back(r);
    if ((out.empty() || out.back() != rank) && out.size() < kMaxLodRanks) out.push_back(static_cast<std::uint32_t>(rank));
    return out;
}

Tensor<double> lod_interpolation(const Octree& octree, const GlobalBases& bases, std::size_t level, std::size_t mode,
                                 std::size_t index) {
    const LodTaps t = lod_taps(octree, level, mode, index);
    const Tensor<float>& p = bases.block(level, mode, index).basis;
    const std::size_t cols = p.dim(1), rows = t.lo.size();
    Tensor<double> q(Shape{rows, cols}, uninitialized);
    for (std::size_t j = 0; j < cols; ++j)
        for (std::size_t r = 0; r < rows; ++r)
            q(r, j) = (1 - t.weight[r]) * double(p(t.lo[r], j)) + t.weight[r] * double(p(t.hi[r], j));
    return q;
}


std::size_t global_bases_rank(const Dims3& dims, std::size_t rank) {
    const auto r = mode_ranks(dims, rank);
    return *std::max_element(r.begin(), r.end());
}

BuildReport build_global(VolumeSource& source, BrickSink& sink, const GlobalBuildOptions& options) {
    check_max_error(options.max_error, options.step.step > 0, source.info().dtype);
    GlobalBuilder builder(source, sink, options);
    // A group of one streams, as one process: the same bytes (DistributedGlobalBuild.*), and
    // the coarse bricks' LOD sums are dropped as their rows complete instead of held until
    // level 0 ends.
    const std::size_t tile = global_tile_bricks(Octree(source.dims(), options.inner, options.border), options);
    if (options.communicator && options.communicator->size() > 1) return builder.run_levels(*options.communicator, tile);
    return tile ? builder.run_tiled(tile) : builder.run();
}

namespace {

// global_window_bytes with `below` more slices kept at level 0 (a unit's z halo, held until its
// first row completes; 1/2^l of it at level l).
double window_bytes(const Dims3& dims, std::size_t width, std::size_t height, const GlobalBuildOptions& options, std::size_t below) {
    // Per sample of the plane: every level's slices kept (a row's with its borders, and a
    // chunk read; 4/3 for the coarser levels) in floats, and two rows of LOD sums per coarser
    // level (C^3 doubles a brick of (inner 2^l)^2 columns); the bricks in flight (a few
    // brick-sized tensors per thread). The global HOOI's Z1 and Z2 and slab before that.
    const std::size_t inner = options.inner, edge = inner + 2 * options.border;
    const double c = double(std::min(options.rank, edge));
    const double slices = double(std::min(dims[2], inner + 2 * options.border + 17 + below));
    const double per_sample = sizeof(float) * slices * 4 / 3 + 2 * sizeof(double) * c * c * c / (3.0 * double(inner * inner));
    const double bricks = double(default_thread_pool().size() * 8 * edge * edge * edge * sizeof(double));
    const double build = double(width) * double(height) * per_sample + bricks;
    const double hooi = sizeof(double) * c * c * double(dims[0] + dims[1]) +
                        sizeof(float) * double(width) * double(height) * double(std::min(dims[2], options.hooi.slab));
    return std::max(build, hooi);
}

}  // namespace

std::size_t global_window_bytes(const Dims3& dims, std::size_t width, std::size_t height, const GlobalBuildOptions& options) {
    return static_cast<std::size_t>(window_bytes(dims, width, height, options, 0));
}

std::size_t global_tiled_bytes(const Octree& octree, const GlobalBuildOptions& options, std::size_t tile) {
    // A unit's windows: its columns and the borders of its coarsest level, 2^(K-1) border
    // voxels, aligned to 2^K (GlobalBuilder::build_unit), in x, y and z; the levels from K up,
    // whole, with the LOD sums of every level-K row a band of units reaches (tile / 2^K rows,
    // and the one whose borders wait for the next band).
    const Dims3& d = octree.dims();
    const std::size_t k = unit_levels(octree, tile);
    const std::size_t halo = (options.border << (k - 1)) + (std::size_t(1) << k);
    const std::size_t wx = std::min(d[0], tile * options.inner + 2 * halo), wy = std::min(d[1], tile * options.inner + 2 * halo);
    const Dims3& top = octree.level_dims(k);
    const auto& grid = octree.grid(k);
    const double c = double(std::min(options.rank, options.inner + 2 * options.border));
    const double rows = double(std::min<std::size_t>(grid[2], (tile >> k) + 2));
    const double top_lod = rows * double(grid[0]) * double(grid[1]) * sizeof(double) * c * c * c;
    return static_cast<std::size_t>(window_bytes(d, wx, wy, options, halo) + window_bytes(top, top[0], top[1], options, 0) + top_lod);
}

std::size_t global_tile_bricks(const Octree& octree, const GlobalBuildOptions& options) {
    if (options.memory == 0) return 0;
    const Dims3& d = octree.dims();
    if (global_window_bytes(d, d[0], d[1], options) <= options.memory) return 0;
    // The largest tile that fits; where none does, the one that needs least.
    const std::size_t across = std::max(octree.grid(0)[0], octree.grid(0)[1]);
    if (across < 2) return 0;  // one brick column: nothing to tile
    std::size_t best = 0, least = 1;
    for (std::size_t tile = 1; tile < across; ++tile) {
        const std::size_t bytes = global_tiled_bytes(octree, options, tile);
        if (bytes <= options.memory) best = tile;
        if (bytes < global_tiled_bytes(octree, options, least)) least = tile;
    }
    return best ? best : least;
}

std::vector<RowId> global_row_order(const Octree& octree) {
    // GlobalBuilder::run's order: level 0 in chunks (chunk_at), then feed(0); feed(l) first
    // averages every pair that is in (feeding level l + 1 when it made any), then completes the
    // rows of level l whose slices are in.
    const std::size_t levels = octree.level_count(), inner = octree.inner(), border = octree.border();
    std::vector<std::size_t> end(levels, 0), next_row(levels, 0), next_down(levels, 0);
    std::vector<RowId> order;
    std::function<void(std::size_t)> feed = [&](std::size_t l) {
        const std::size_t depth = octree.level_dims(l)[2];
        if (l + 1 < levels) {
            bool produced = false;
            for (;;) {
                const std::size_t z0 = 2 * next_down[l];
                if (z0 >= depth || end[l] <= std::min(z0 + 1, depth - 1)) break;
                ++end[l + 1];
                ++next_down[l];
                produced = true;
            }
            if (produced) feed(l + 1);
        }
        while (next_row[l] < octree.grid(l)[2] && end[l] >= std::min(depth, (next_row[l] + 1) * inner + border))
            order.push_back({static_cast<std::uint32_t>(l), static_cast<std::uint32_t>(next_row[l]++)});
    };
    const std::size_t depth = octree.dims()[2];
    for (std::size_t z = 0; z < depth;) {
        const std::size_t n = std::min({std::size_t(16), depth - z, (z / inner + 1) * inner - z});
        end[0] += n;
        z += n;
        feed(0);
    }
    return order;
}

}  // namespace tamr
