#pragma once
// The global mipmapped TA bases of model 2 (Sec. 4.3, 6.3, 7.3.1; Alg. 9; Suter et al. 2013).
// The global factor matrices U(n) are mipmapped per octree level by averaging row pairs
// (Fig. 4.5; an odd last row stays as it is, the same rule that averages the data). At every
// level, for every mode and every brick index i along it, the row block that covers the brick's
// inner rows plus its borders, [max(0, i B - W), min(I, (i + 1) B + W)), is re-orthonormalized
// by an SVD (Alg. 9, line 9; Fig. 6.8): its left singular vectors, ordered by singular value,
// span the block's columns and make every brick core the orthogonal projection of its region,
// so a core truncates to any leading rank. Stored once in the container ("Global bases" in
// docs/format.md), as float32; in the rate–distortion mode as integer codes at a step per column,
// entropy coded, the columns then orthonormal to within their steps and the cores least-squares
// projections (quantize_coded).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "tamr/hierarchy/octree.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// One re-orthonormalized row block: rows [first, first + basis.dim(0)) of a level's mipmapped
/// factor matrix, basis.dim(1) = min(rank, rows) orthonormal columns (with inner_rows: at most
/// the decomposed rows, orthonormal over those, the border rows their least-squares extension).
struct RowBlock {
    std::uint32_t first = 0;
    Tensor<float> basis;
    /// The basis rows [decomposed[0], decomposed[1]) (block-local) the columns are orthonormal
    /// over: all rows, or with inner_rows GlobalBases::decomposed_rows.
    std::array<std::uint32_t, 2> decomposed{0, 0};
    /// Built only: the singular value of each column in the block's (weighted) global factor
    /// rows, the data energy its direction holds there (the steps of quantize_coded follow it).
    std::vector<double> weights;
    /// Coded bases (section version 5): column j's values are codes[r + rows·j] times
    /// 2^(-steps[j] / 4) (factor_step, as model 1's factor columns), in float; both empty
    /// otherwise. The codes are what is stored.
    std::vector<std::uint8_t> steps;
    std::vector<std::int32_t> codes;
};

struct GlobalBasesOptions {
    /// Weight the columns of U(n) by the square roots of their global mode energies before the
    /// block SVD, so the leading columns of a block carry the most data energy there
    /// (docs/decisions.md, "Row-block order"); false: the thesis's plain SVD of the block.
    bool weighted = true;
    /// The rate–distortion mode: each block's columns are orthonormal over its decomposed rows
    /// only (decomposed_rows: the inner rows), and its border rows extend them by least squares
    /// (docs/decisions.md, "Coded borders"), so a core holds the inner voxels' coefficients only.
    bool inner_rows = false;
};

class GlobalBases {
public:
    GlobalBases() = default;
    /// Alg. 9 from the global factors (I_n x R_n, orthonormal) and their energies (R_n each,
    /// used when options.weighted). Throws InvalidArgument when the factors do not fit the octree.
    static GlobalBases build(const Octree& octree, std::span<const Tensor<double>, 3> factors,
                             std::span<const std::vector<double>, 3> energies, const GlobalBasesOptions& options = {});
    /// Reads a bases section and checks it against the octree and rank of its header: levels,
    /// blocks per mode, every block's rows and columns, finite values. Throws FormatError naming
    /// `what` and the field.
    static GlobalBases parse(std::span<const unsigned char> bytes, const Octree& octree, std::size_t rank,
                             const std::string& what = "bases section");
    std::vector<unsigned char> serialize() const;

    /// Rounds every basis value to 16 bits (v = code / 32767: the columns are unit vectors, so
    /// every value lies in [-1, 1]; error <= 1.5e-5) and stores them so: half the float32 bytes.
    /// With inner_rows (section version 4) each column has two power-of-two scales, one for its
    /// decomposed rows and one for its border rows, v = code / 32767 * 2^e, so the extended
    /// border rows keep values beyond +-1 without coarsening the orthonormal part.
    /// The rate–distortion mode does this before any core is projected, so the cores fit the
    /// bases the decoder gets (docs/decisions.md, "Model-2 bases at 16 bits").
    void quantize(const Octree& octree);
    /// The rate–distortion mode's bases (section version 5): column j of a level-L block is
    /// rounded to a step of 0.05 · factor_scale · step_L · 2^L / s_j (step_L = step ·
    /// level_growth^L, s_j its weight: an error e in it costs about ‖e‖² s_j² / 4^L over the slab's
    /// bricks; the 0.05 is measured), as a quarter-octave exponent, and the codes are entropy
    /// coded as model 1's factor columns (encode_columns). The columns are then orthonormal only
    /// to within their steps: cores are projected by least squares (the pseudo-inverse). Needs
    /// bases built with inner_rows (their weights). docs/decisions.md, "Model-2 bases coded at
    /// their columns' steps".
    /// `coarse_cap` > 0: levels 1 and coarser at min(step, coarse_cap) (GlobalBuildOptions::coarse_step_cap).
    void quantize_coded(const Octree& octree, double step, double level_growth, double factor_scale = 1, double coarse_cap = 0);
    bool quantized() const { return quantized_; }
    /// Section version 5: quantize_coded's steps, the codes entropy coded.
    bool coded() const { return coded_; }
    /// Built with GlobalBasesOptions::inner_rows (section version 3, 4 with column scales, 5 coded):
    /// columns orthonormal over each block's decomposed_rows, not over all its rows.
    bool inner_rows() const { return inner_rows_; }
    /// Section version 4: power-of-two scales per column (quantize() of inner-row bases).
    bool scaled() const { return scaled_; }

    std::size_t level_count() const { return levels_.size(); }
    std::size_t rank() const { return rank_; }
    const RowBlock& block(std::size_t level, std::size_t mode, std::size_t index) const {
        return levels_.at(level)[mode].at(index);
    }
    /// The block's factor as the decoder needs it: the stored rows of the brick (inner +- border,
    /// samples outside the level repeating the edge, as Octree::stored_origin lays them out),
    /// brick_size x columns. Built at parse time.
    const Tensor<float>& decode_factor(std::size_t level, std::size_t mode, std::size_t index) const {
        return decode_.at(level)[mode].at(index);
    }
    /// The rows of brick index `index` along `mode` at `level` that its block covers.
    static std::array<std::size_t, 2> block_rows(const Octree& octree, std::size_t level, std::size_t mode,
                                                 std::size_t index);
    /// The rows a rate–distortion brick of either model is decomposed from (model 1's coded
    /// bricks; model 2's cores with GlobalBasesOptions::inner_rows): the brick's inner rows
    /// [inner·index, inner·(index + 1)) inside the level, or all its block rows when fewer than
    /// 4·border inner rows lie inside.
    static std::array<std::size_t, 2> decomposed_rows(const Octree& octree, std::size_t level, std::size_t mode,
                                                      std::size_t index);
    /// Bytes the section takes.
    std::size_t bytes() const;

private:
    void make_decode_factors(const Octree& octree);
    std::size_t rank_ = 0;
    bool quantized_ = false;
    bool inner_rows_ = false;
    bool scaled_ = false;  // version 4: power-of-two scales per column of each block
    bool coded_ = false;   // version 5: steps per column, codes entropy coded
    std::vector<std::array<std::vector<RowBlock>, 3>> levels_;
    std::vector<std::array<std::vector<Tensor<float>>, 3>> decode_;
};

/// Fig. 4.5: row i of the result averages rows 2i and 2i + 1 (an odd last row stays).
Tensor<double> mipmap_rows(const Tensor<double>& factor);

}  // namespace tamr
