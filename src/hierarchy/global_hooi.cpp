#include "tamr/hierarchy/global_hooi.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "tamr/core/error.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tensor/ttm.hpp"
#include "tamr/tensor/unfolding.hpp"
#include "tamr/tucker/hooi.hpp"

namespace tamr {

namespace {

void add_into(const Tensor<float>& from, double* to) {
    const float* f = from.data();
    for (std::size_t i = 0, n = from.numel(); i < n; ++i) to[i] += double(f[i]);
}

// to(offset + i, offset1 + j, k) += from(i, j, k): a tile's part of a 3-way sum.
void add_into(const Tensor<float>& from, Tensor<double>& to, std::size_t offset0, std::size_t offset1) {
    const std::size_t n0 = from.dim(0), n1 = from.dim(1), n2 = from.dim(2);
    for (std::size_t k = 0; k < n2; ++k)
        for (std::size_t j = 0; j < n1; ++j) {
            const float* f = from.data() + n0 * (j + n1 * k);
            double* t = &to(offset0, offset1 + j, k);
            for (std::size_t i = 0; i < n0; ++i) t[i] += double(f[i]);
        }
}

// Rows [begin, begin + count) of a column-major matrix.
TensorView<const float> rows_of(const Tensor<float>& m, std::size_t begin, std::size_t count) {
    const std::array<std::size_t, 2> strides{1, m.dim(0)};
    return TensorView<const float>(m.data() + begin, Shape{count, m.dim(1)}, strides);
}

}  // namespace

EigenPairs<double> leading_mode_pairs(const Tensor<double>& z, std::size_t mode, std::size_t count) {
    const std::size_t rows = z.dim(mode), cols = z.numel() / std::max<std::size_t>(1, rows);
    if (rows <= cols) {
        const Tensor<double> g = gram<double>(z.view(), mode);
        return symmetric_eigen_top<double>(g.view(), count);
    }
    // The Gram's eigenvectors are the unfolding's left singular vectors, its eigenvalues their
    // squares: a rows x cols SVD, O(rows cols^2), instead of a rows x rows eigenproblem.
    const Tensor<double> a = unfold<double>(z.view(), mode);
    SingularVectors<double> svd = svd_left<double>(a.view(), count);
    EigenPairs<double> out;
    out.vectors = std::move(svd.left);
    for (const double s : svd.values) out.values.push_back(s * s);
    return out;
}

GlobalHooiResult global_hooi(VolumeSource& source, const std::array<std::size_t, 3>& ranks, const GlobalHooiOptions& options) {
    const Dims3 d = source.dims();
    for (std::size_t n = 0; n < 3; ++n) {
        const std::size_t others = ranks[(n + 1) % 3] * ranks[(n + 2) % 3];
        if (ranks[n] < 1 || ranks[n] > d[n] || ranks[n] > others)
            throw InvalidArgument("global HOOI: rank " + std::to_string(ranks[n]) + " of mode " + std::to_string(n + 1) +
                                  " outside [1, min(" + std::to_string(d[n]) + ", " + std::to_string(others) + ")]");
    }
    if (options.iterations < 1) throw InvalidArgument("global HOOI: at least one iteration");
    const bool tiled = options.tile > 0 && (options.tile < d[0] || options.tile < d[1]);
    if (tiled && options.init == Init::hosvd)
        throw InvalidArgument("the HOSVD start needs the whole " + std::to_string(d[0]) + " x " + std::to_string(d[1]) +
                              " plane at once (its Gram matrices pair voxels of different tiles): start from random bases, "
                              "or give a --memory budget the plane fits");
    // The plane's tiles, in (y, x) order: {x0, y0, wx, wy}.
    std::vector<std::array<std::size_t, 4>> tiles;
    const std::size_t edge = tiled ? options.tile : std::max(d[0], d[1]);
    for (std::size_t y = 0; y < d[1]; y += edge)
        for (std::size_t x = 0; x < d[0]; x += edge) tiles.push_back({x, y, std::min(edge, d[0] - x), std::min(edge, d[1] - y)});
    const std::size_t slab = std::max<std::size_t>(1, options.slab);
    const std::size_t r1 = ranks[0], r2 = ranks[1], r3 = ranks[2];
    Stopwatch total;
    GlobalHooiResult result;
    Communicator* comm = options.communicator;
    const bool root = !comm || comm->rank() == 0;
    // The slices this process reads.
    const std::size_t z_begin = comm ? options.slices[0] : 0, z_end = comm ? options.slices[1] : d[2];
    if (z_begin > z_end || z_end > d[2]) throw InvalidArgument("global HOOI: slice range outside the volume");
    const std::size_t mine = z_end - z_begin;
    // Factors (and energies) computed by rank 0, the same bits on every rank.
    const auto share_factors = [&](std::size_t n, bool with_energies) {
        if (!comm) return;
        broadcast_values(*comm, std::span(result.factors[n].data(), result.factors[n].numel()), 0);
        if (with_energies) {
            result.energies[n].resize(result.factors[n].dim(1));
            broadcast_values(*comm, result.energies[n], 0);
        }
    };
    const auto sum_over_ranks = [&](std::span<double> v) {
        if (comm) sum_in_rank_order(*comm, v);
    };
    for (std::size_t n = 0; n < 3; ++n) {
        result.factors[n] = random_orthonormal<double>(d[n], ranks[n], options.seed + n);
        share_factors(n, false);
    }

    std::vector<float> data(std::min(edge, d[0]) * std::min(edge, d[1]) * std::min(slab, std::max<std::size_t>(1, mine)));
    bool have_statistics = false;
    double squared = 0, sum = 0;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    // ||A||^2, the sum and the range, from the first pass that reads the source.
    const auto statistics = [&](std::size_t count) {
        if (have_statistics) return;
        double squared8[8] = {}, sum8[8] = {};  // independent partial sums: the loop vectorizes
        std::size_t i = 0;
        for (; i + 8 <= count; i += 8)
            for (std::size_t l = 0; l < 8; ++l) {
                const double v = data[i + l];
                squared8[l] += v * v;
                sum8[l] += v;
            }
        for (; i < count; ++i) squared8[0] += double(data[i]) * data[i], sum8[0] += data[i];
        for (std::size_t l = 0; l < 8; ++l) squared += squared8[l], sum += sum8[l];
        const auto [mn, mx] = std::minmax_element(data.begin(), data.begin() + std::ptrdiff_t(count));
        lo = std::min(lo, double(*mn));
        hi = std::max(hi, double(*mx));
    };
    const auto finish_statistics = [&] {
        if (have_statistics) return;
        have_statistics = true;
        double sums[2] = {squared, sum}, range[2] = {lo, -hi};
        sum_over_ranks(sums);
        if (comm) comm->min(range);
        result.squared_norm = sums[0];
        result.mean = sums[1] / double(d[0] * d[1] * d[2]);
        result.range = {range[0], -range[1]};
    };
    const std::size_t passes = options.iterations + (options.init == Init::hosvd ? 1 : 0);
    if (options.init == Init::hosvd) {
        Tensor<double> g1(Shape{d[0], d[0]}), g2(Shape{d[1], d[1]});
        for (std::size_t z = z_begin; z < z_end; z += slab) {
            const std::size_t c = std::min(slab, z_end - z);
            {
                ScopedPhase p(&result.times, "read");
                source.read_slab(z, c, std::span(data).first(d[0] * d[1] * c));
            }
            ScopedPhase p(&result.times, "gram");
            ScopedBlasThreads single(1);  // as below: bits independent of the thread count
            statistics(d[0] * d[1] * c);
            const TensorView<const float> a(data.data(), Shape{d[0], d[1], c});
            const Tensor<double> s1 = gram<float>(a, 0), s2 = gram<float>(a, 1);
            for (std::size_t i = 0; i < g1.numel(); ++i) g1.data()[i] += s1.data()[i];
            for (std::size_t i = 0; i < g2.numel(); ++i) g2.data()[i] += s2.data()[i];
            if (options.progress) options.progress(1, passes, z + c - z_begin, mine);
        }
        finish_statistics();
        sum_over_ranks(std::span(g1.data(), g1.numel()));
        sum_over_ranks(std::span(g2.data(), g2.numel()));
        ScopedPhase p(&result.times, "eigen");
        ScopedBlasThreads single(1);  // as below: bits independent of the thread count
        if (root) {
            result.factors[0] = symmetric_eigen_top<double>(g1.view(), r1).vectors;
            result.factors[1] = symmetric_eigen_top<double>(g2.view(), r2).vectors;
        }
        share_factors(0, false);
        share_factors(1, false);
    }
    const std::size_t first_pass = passes - options.iterations;
    Tensor<float> xy_r2, r1_y, part;
    for (std::size_t pass = 0; pass < options.iterations; ++pass) {
        std::array<Tensor<float>, 3> u;
        for (std::size_t n = 0; n < 3; ++n) u[n] = Tensor<float>::from(result.factors[n].view());
        Tensor<double> z1(Shape{d[0], r2, r3}), z2(Shape{r1, d[1], r3}), z3(Shape{r1, r2, d[2]});
        for (std::size_t t = 0; t < tiles.size(); ++t) {
            const auto [x0, y0, wx, wy] = tiles[t];
            for (std::size_t z = z_begin; z < z_end; z += slab) {
                const std::size_t c = std::min(slab, z_end - z);
                {
                    ScopedPhase p(&result.times, "read");
                    const std::span<float> out = std::span(data).first(wx * wy * c);
                    if (tiled)
                        source.read_box(Box{{x0, y0, z}, {x0 + wx, y0 + wy, z + c}}, out);
                    else
                        source.read_slab(z, c, out);
                }
                ScopedPhase p(&result.times, "project");
                const TensorView<const float> a(data.data(), Shape{wx, wy, c});
                statistics(wx * wy * c);
                // The slab's z rows of U3 (c x R3, leading dimension I3).
                const std::array<std::size_t, 2> strides{1, d[2]};
                const TensorView<const float> u3(u[2].data() + z, Shape{c, r3}, strides);
                // Z1 += (A x2 U2^T) x3 U3s^T, Z2 += (A x1 U1^T) x3 U3s^T, Z3(:, :, slab) += (A x1 U1^T) x2 U2^T,
                // over the tile's rows of U1 and U2.
                xy_r2 = ttm<float>(a, 1, rows_of(u[1], y0, wy), Op::transpose);
                r1_y = ttm<float>(a, 0, rows_of(u[0], x0, wx), Op::transpose);
                part = ttm<float>(r1_y.view(), 1, rows_of(u[1], y0, wy), Op::transpose);
                if (!tiled) {
                    add_into(ttm<float>(xy_r2.view(), 2, u3, Op::transpose), z1.data());
                    add_into(ttm<float>(r1_y.view(), 2, u3, Op::transpose), z2.data());
                    for (std::size_t i = 0; i < part.numel(); ++i) z3.data()[r1 * r2 * z + i] = part.data()[i];
                } else {
                    add_into(ttm<float>(xy_r2.view(), 2, u3, Op::transpose), z1, x0, 0);
                    add_into(ttm<float>(r1_y.view(), 2, u3, Op::transpose), z2, 0, y0);
                    for (std::size_t i = 0; i < part.numel(); ++i) z3.data()[r1 * r2 * z + i] += part.data()[i];
                }
                if (options.progress)
                    options.progress(first_pass + pass + 1, passes, (z + c - z_begin + t * mine) / tiles.size(), mine);
            }
        }
        finish_statistics();
        {
            ScopedPhase p(&result.times, "reduce");
            // Z3's rows have one rank each: its sum is exact; Z1 and Z2 in rank order.
            sum_over_ranks(std::span(z1.data(), z1.numel()));
            sum_over_ranks(std::span(z2.data(), z2.numel()));
            sum_over_ranks(std::span(z3.data(), z3.numel()));
        }
        // The fit of the bases that entered this pass: the core is Z3 x3 U3^T.
        const Tensor<double> core = ttm<double>(z3.view(), 2, result.factors[2].view(), Op::transpose);
        result.fits.push_back(tucker_fit(result.squared_norm, squared_norm<double>(core.view())));
        ScopedPhase p(&result.times, "eigen");
        // One BLAS thread: threaded reductions (LAPACK's, OpenBLAS's gemv) change the last bits
        // with the thread count, and the bases must not depend on it (issue 18).
        ScopedBlasThreads single(1);
        const Tensor<double>* zs[3] = {&z1, &z2, &z3};
        for (std::size_t n = 0; n < 3; ++n) {
            if (root) {
                EigenPairs<double> pairs = leading_mode_pairs(*zs[n], n, ranks[n]);
                result.factors[n] = std::move(pairs.vectors);
                result.energies[n] = std::move(pairs.values);
            }
            share_factors(n, true);
        }
    }
    result.times.add("total", total.seconds());
    return result;
}

GlobalHooiResult GlobalHooiCache::get(VolumeSource& source, const std::array<std::size_t, 3>& ranks, const GlobalHooiOptions& options) {
    const Key key{ranks, options.iterations, options.seed, int(options.init), options.slab, options.tile, options.slices};
    {
        std::lock_guard lock(mutex_);
        if (const auto it = results_.find(key); it != results_.end()) return it->second;
    }
    GlobalHooiResult result = global_hooi(source, ranks, options);
    std::lock_guard lock(mutex_);
    ++computed_;
    return results_.emplace(key, std::move(result)).first->second;
}

std::size_t GlobalHooiCache::computed() const {
    std::lock_guard lock(mutex_);
    return computed_;
}

}  // namespace tamr
