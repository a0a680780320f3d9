#pragma once
// The global Tucker decomposition of model 2 (Sec. 4.3, 7.2; Alg. 16), out of core: the source
// is streamed in z-slabs and every quantity HOOI needs is a sum over slabs. One pass with the
// bases U1, U2, U3 of the previous iterate accumulates (float64)
//   Z1 = A x2 U2^T x3 U3^T (I1 x R2 x R3),  Z2 = A x1 U1^T x3 U3^T (R1 x I2 x R3),
//   Z3 = A x1 U1^T x2 U2^T (R1 x R2 x I3, each slab its own z rows),
// and the new U_n are the leading eigenvectors of the Gram of Z_n's mode-n unfolding. All three
// modes update from the same pass (a Jacobi sweep: one read of the source per iteration instead
// of three; docs/decisions.md, "Global HOOI"). Memory: one slab plus the Z_n, independent of Z
// apart from the I3 rows of Z3.
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <tuple>
#include <vector>

#include "tamr/core/communicator.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/tensor.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/volume/volume_source.hpp"

namespace tamr {

struct GlobalHooiOptions {
    /// Passes over the source, each one HOOI iteration from the previous bases. The first
    /// starts from seeded random orthonormal bases, as the thesis does (Sec. 7.2).
    std::size_t iterations = 2;
    std::uint64_t seed = 1;
    /// Init::hosvd: one more pass first, whose Gram matrices of modes 1 and 2 (sums over slabs)
    /// give their HOSVD bases; mode 3 starts random even then (its Z x Z Gram pairs slices of
    /// different slabs, which one streaming pass cannot form).
    Init init = Init::random;
    /// z-slices read at once (memory: X * Y * slab floats, or tile^2 * slab when tiled).
    std::size_t slab = 32;
    /// Memory bounded in X and Y too (issue 18): the plane is read in square tiles of this
    /// edge in voxels, each tile through every slice before the next (a source without random
    /// access is read once per tile), the products summed into Z1, Z2, Z3 tile by tile. 0: the
    /// whole plane at once. The sums' order, so the bases' last bits, depend on the tile. Not
    /// with Init::hosvd (its X x X and Y x Y Grams pair voxels of different tiles).
    std::size_t tile = 0;
    /// A distributed build (issue 18): each rank of the group streams only the z-slices
    /// [slices[0], slices[1]) (the ranks' ranges partition the volume); the products, Gram
    /// matrices and statistics are summed in rank order (sum_in_rank_order), the new bases
    /// computed by rank 0 alone and broadcast, so every rank ends with the same bits and the
    /// result depends on the ranks' count only through the summation order. Null: one process
    /// reading every slice.
    Communicator* communicator = nullptr;
    std::array<std::size_t, 2> slices{0, 0};
    /// Called after every slab with (pass, passes, slices done in this pass, slices; this
    /// rank's in a distributed build).
    std::function<void(std::size_t, std::size_t, std::size_t, std::size_t)> progress;
};

struct GlobalHooiResult {
    std::array<Tensor<double>, 3> factors;       ///< I_n x R_n, orthonormal columns
    std::array<std::vector<double>, 3> energies;  ///< per column: its eigenvalue, descending
    /// fits[i]: fit (Eq. D.2) of the bases that entered HOOI pass i (fits[0]: the start).
    std::vector<double> fits;
    double squared_norm = 0;  ///< ||A||^2
    double mean = 0;          ///< mean of A
    ValueRange range;
    /// Wall seconds "read", "project" (the slab products), "gram" (HOSVD init), "eigen", "total".
    PhaseTimes times;
};

/// The `count` leading eigenpairs of Z_(n) Z_(n)^T, the Gram of `z`'s mode-`mode` unfolding
/// (I_n x P, P the product of the other dims): HOOI's update of U_n. When I_n exceeds P they are
/// the unfolding's leading left singular vectors and squared singular values (svd_left: an
/// I_n x P SVD instead of an I_n x I_n eigenproblem; the 16384 slices of a deep scan at rank 32
/// give P = 1024). 1 <= count <= min(I_n, P).
EigenPairs<double> leading_mode_pairs(const Tensor<double>& z, std::size_t mode, std::size_t count);

/// Throws InvalidArgument unless 1 <= ranks[n] <= dims[n] and ranks[n] <= the product of the
/// other two ranks; whatever the source throws.
GlobalHooiResult global_hooi(VolumeSource& source, const std::array<std::size_t, 3>& ranks,
                             const GlobalHooiOptions& options = {});

/// Global HOOI results of one source kept for the next build of it: a target's search builds
/// model 2 of the same volume at several steps, and the bases do not depend on the step (a
/// third of a coded build's time on the 256 x 256 x 1285 stack). Keyed by everything the
/// result depends on but the source (ranks, iterations, seed, init, slab, tile, slices), so
/// one cache must serve one source. Thread safe.
class GlobalHooiCache {
public:
    /// The cached result for these ranks and options, or global_hooi's (then cached).
    GlobalHooiResult get(VolumeSource& source, const std::array<std::size_t, 3>& ranks, const GlobalHooiOptions& options);
    /// Results computed (misses) so far.
    std::size_t computed() const;

private:
    using Key = std::tuple<std::array<std::size_t, 3>, std::size_t, std::uint64_t, int, std::size_t, std::size_t, std::array<std::size_t, 2>>;
    mutable std::mutex mutex_;
    std::map<Key, GlobalHooiResult> results_;
    std::size_t computed_ = 0;
};

}  // namespace tamr
