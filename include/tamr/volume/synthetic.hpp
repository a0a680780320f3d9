#pragma once
// Deterministic generated volumes (no disk needed): tests, the demo, benchmarks.
//
// The sources below generate any slab on demand. Every sample is a function of its integer
// position (x, y, z) and the parameters only (noise included: it is a hash of seed and
// position), so a volume reads bit-identically whatever the slab partition and the thread
// count, and a volume of any size streams slab by slab. Lengths are in voxels, positions count
// from voxel (0, 0, 0), so a smaller volume is a crop of a larger one with the same parameters
// (the Marschner-Lobb signal excepted: it is defined on [-1, 1]^3 whatever the dims).
// docs/synthetic.md describes the generators and their parameters at length.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/volume_info.hpp"
#include "tamr/volume/volume_source.hpp"

namespace tamr {

/// The Marschner-Lobb test signal (Marschner & Lobb 1994) sampled on [-1, 1]^3, values in
/// [0, 1]; alpha = 0.25, f_M = 6 as in the original paper. dims must be order 3.
/// Throws InvalidArgument for another order or a zero dim.
Tensor<float> marschner_lobb(const Shape& dims);

/// Smooth multiscale structure for demos and benchmarks: seeded Gaussian blobs of several
/// sizes, a spherical shell and mild noise, values roughly in [0, 1]. dims must be order 3.
/// Throws InvalidArgument for another order or a zero dim.
Tensor<float> blobs_volume(const Shape& dims, std::uint64_t seed = 7);

/// The samples of marschner_lobb() as a source: voxel i of an axis of n samples sits at
/// -1 + 2 i / (n - 1) (at 0 when n = 1). info().range is the signal's bound [0, 1].
/// Throws InvalidArgument for a zero dim.
std::unique_ptr<VolumeSource> make_marschner_lobb_source(const Dims3& dims);

/// Dental enamel growth structures after Macho et al. 2003, as the thesis uses them (Sec. 2.2,
/// Fig. 2.1b, Fig. 6.4): densely packed curved prisms along a tilted mean axis, daily
/// cross-striations along the prisms, oblique Retzius layers, darker prism sheaths and noise.
/// Lengths in voxels, angles in degrees, intensities in the [0, 1] sample scale.
struct DentalParameters {
    double prism_diameter = 6.0;          ///< voxels between the axes of neighbouring prisms (hexagonal packing)
    double sheath_width = 1.0;            ///< voxels: half width of the darker boundary (sheath) of a prism
    double sheath_contrast = 0.2;         ///< intensity drop on a prism boundary
    double prism_variation = 0.04;        ///< each prism's brightness is offset by up to +- this (hashed per prism)
    double daily_period = 4.0;            ///< voxels along the prism axis between two daily cross-striations
    double daily_contrast = 0.08;         ///< amplitude of the cosine cross-striations
    double retzius_period = 28.0;         ///< voxels between Retzius layers along their normal (7 daily periods)
    double retzius_width = 1.5;           ///< voxels: Gaussian sigma of the profile of one Retzius layer
    double retzius_contrast = 0.25;       ///< intensity drop at the centre of a Retzius layer
    double retzius_angle_deg = 45.0;      ///< between Retzius normal and prism axis, in (0, 90); tilted away from +z
    double prism_azimuth_deg = 30.0;      ///< mean prism axis: angle from +x within the x-y plane
    double prism_elevation_deg = 20.0;    ///< mean prism axis: angle above the x-y plane
    double lattice_roll_deg = 15.0;       ///< rotation of the prism packing about the prism axis
    double bend_amplitude = 3.0;          ///< voxels: sideways sinusoidal excursion of a prism from a straight line
    double bend_wavelength = 64.0;        ///< voxels along the prism axis per bend cycle
    double bend_phase_wavelength = 48.0;  ///< voxels across the prisms over which the bend phase turns a full
                                          ///< cycle, so neighbouring bundles bend out of step (0: all in step)
    double enamel_level = 0.65;           ///< intensity of a prism's interior before the other terms
    double noise_sigma = 0.03;            ///< standard deviation of the additive noise (sum of 4 uniforms)
    std::uint64_t seed = 1;               ///< seeds the noise and the per-prism brightness
};

/// Directions of a dental volume as unit vectors in (x, y, z) components.
struct DentalAxes {
    std::array<double, 3> prism{};           ///< the mean prism axis, along which the daily increments repeat
    std::array<double, 3> retzius_normal{};  ///< the normal of the Retzius layers
};

/// The axes of the volume make_dental_source() generates for `parameters`. Throws
/// InvalidArgument for parameters make_dental_source() refuses.
DentalAxes dental_axes(const DentalParameters& parameters);

/// A dental growth-structure volume; samples clamped to [0, 1], mean about 0.55 with the
/// defaults. info().range is the analytic bound of the terms (the noise is bounded by
/// +-2 sqrt(3) noise_sigma) within [0, 1]: [0, 0.874] with the defaults. Throws
/// InvalidArgument naming the parameter for a non-positive length or period, a negative
/// contrast or sigma, a Retzius angle outside (0, 90) or a non-finite angle, and for a zero dim.
std::unique_ptr<VolumeSource> make_dental_source(const Dims3& dims, const DentalParameters& parameters = {});

/// Structure at many scales in empty space, for out-of-core tests from megabytes to terabytes.
/// Level l (0 = finest) tiles space with cubic cells of finest_cell * 4^l voxels; a cell holds
/// at most one feature (an ellipsoidal blob, a spherical shell or a curved fibre) within one
/// cell of itself, so a voxel sees a bounded number of candidates whatever the volume size.
/// Features combine by maximum; the background is exactly 0 (70 to 90% of the voxels with the
/// defaults). Features of levels whose cells are at most empty_region voxels never touch an
/// empty region; coarser levels hold only shells and fibres, which cross empty regions.
/// Samples in [0, 1], the range info() states.
struct ProceduralParameters {
    std::size_t finest_cell = 8;       ///< voxels: cell edge of level 0, at least 4
    std::size_t levels = 4;            ///< feature levels, 1 to 8 (defaults: cells of 8, 32, 128, 512)
    double feature_probability = 0.7;  ///< chance that a cell holds a feature, in [0, 1]
    double blob_share = 0.5;           ///< relative frequency of blobs (levels with cells <= empty_region)
    double shell_share = 0.2;          ///< relative frequency of spherical shells
    double fibre_share = 0.3;          ///< relative frequency of fibres
    std::size_t empty_region = 64;     ///< voxels: edge of the cubic regions that may be empty as a whole
    double empty_fraction = 0.25;      ///< chance that a region is empty, in [0, 1]
    double noise_sigma = 0.02;         ///< relative noise inside features: f * (1 + sigma * n), n about N(0, 1)
    std::uint64_t seed = 1;            ///< seeds the features and the noise
};

/// A procedural multiscale volume. Throws InvalidArgument naming the parameter for a
/// finest_cell below 4, levels outside [1, 8], a probability or fraction outside [0, 1],
/// negative or all-zero shares, a zero empty_region or a negative sigma, and for a zero dim.
std::unique_ptr<VolumeSource> make_procedural_source(const Dims3& dims, const ProceduralParameters& parameters = {});

}  // namespace tamr
