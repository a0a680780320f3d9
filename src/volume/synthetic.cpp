// Generated volumes (docs/synthetic.md). Every sample is a pure function of its voxel position
// and the parameters, noise included, so no slab partition, box or thread count changes a bit.

#include "tamr/volume/synthetic.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"

namespace tamr {

namespace {

constexpr double pi = std::numbers::pi;
constexpr std::uint64_t golden = 0x9e3779b97f4a7c15ULL;

void require_volume(const Shape& dims, const char* what) {
    if (dims.order() != 3) throw InvalidArgument(std::string(what) + ": dims must be X,Y,Z");
    for (std::size_t n = 0; n < 3; ++n)
        if (dims[n] == 0) throw InvalidArgument(std::string(what) + ": zero dim in " + dims.to_string());
}

// Throws InvalidArgument "<what> must be <expected>, got <value>" unless ok.
void require(bool ok, const std::string& what, const std::string& expected, double value) {
    if (!ok) throw InvalidArgument(what + " must be " + expected + ", got " + std::to_string(value));
}

// Sample position of index i on [-1, 1] (the centre for a single sample).
double coordinate(std::size_t i, std::size_t dim) {
    return dim > 1 ? -1.0 + 2.0 * static_cast<double>(i) / static_cast<double>(dim - 1) : 0.0;
}

// ---- Hashing: per-voxel and per-cell randomness without a sequential generator ----

// The splitmix64 finalizer: a bijective 64-bit mixer.
constexpr std::uint64_t mix(std::uint64_t h) {
    h ^= h >> 30;
    h *= 0xbf58476d1ce4e5b9ULL;
    h ^= h >> 27;
    h *= 0x94d049bb133111ebULL;
    h ^= h >> 31;
    return h;
}

std::uint64_t hash(std::uint64_t key, std::int64_t a, std::int64_t b) {
    key = mix(key ^ (static_cast<std::uint64_t>(a) + golden));
    return mix(key ^ (static_cast<std::uint64_t>(b) + golden));
}

std::uint64_t hash(std::uint64_t key, std::int64_t a, std::int64_t b, std::int64_t c) {
    return mix(hash(key, a, b) ^ (static_cast<std::uint64_t>(c) + golden));
}

// Approximately standard normal: the sum of the four 16-bit quarters of h (Irwin-Hall, n = 4),
// centred and scaled to unit variance; bounded by +-2 sqrt(3).
double normal_from_hash(std::uint64_t h) {
    const double sum = static_cast<double>((h & 0xffff) + ((h >> 16) & 0xffff) + ((h >> 32) & 0xffff) + (h >> 48));
    return (sum - 2.0 * 65535.0) * (std::numbers::sqrt3 / 65536.0);
}

// A short stream of uniforms in [0, 1) from one hash (for the parameters of one feature).
struct HashStream {
    std::uint64_t state;
    double uniform() {
        state += golden;
        return static_cast<double>(mix(state) >> 11) * 0x1p-53;
    }
};

// The noise of one row: voxel x of row (y, z) gets normal_from_hash(mix(row ^ x')).
std::uint64_t row_key(std::uint64_t noise_key, std::size_t y, std::size_t z) {
    return hash(noise_key, static_cast<std::int64_t>(y), static_cast<std::int64_t>(z));
}
double row_noise(std::uint64_t row, std::size_t x) { return normal_from_hash(mix(row ^ (x + golden))); }

// cos and sin of phase + x * step for consecutive x: a rotation recurrence, re-anchored on
// exact values at every multiple of 64 so that rounding cannot build up. Visiting x from
// anchor_before(first) on makes sample x the same whatever part of the row is asked for.
class Oscillator {
public:
    static constexpr std::size_t anchor_spacing = 64;
    static std::size_t anchor_before(std::size_t x) { return x - x % anchor_spacing; }

    Oscillator(double phase, double step)
        : phase_(phase), step_(step), cos_step_(std::cos(step)), sin_step_(std::sin(step)) {}
    void advance(std::size_t x) {
        if (x % anchor_spacing == 0) {
            const double phase = phase_ + static_cast<double>(x) * step_;
            cos_ = std::cos(phase);
            sin_ = std::sin(phase);
        } else {
            const double c = cos_ * cos_step_ - sin_ * sin_step_;
            sin_ = sin_ * cos_step_ + cos_ * sin_step_;
            cos_ = c;
        }
    }
    double cos() const { return cos_; }
    double sin() const { return sin_; }

private:
    double phase_, step_, cos_step_, sin_step_, cos_ = 1, sin_ = 0;
};

using Vec3 = std::array<double, 3>;

// std::floor for |v| < 2^52, without the library call that the x86-64 baseline needs.
double floor_of(double v) {
    const double truncated = static_cast<double>(static_cast<std::int64_t>(v));
    return truncated > v ? truncated - 1 : truncated;
}

double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 scaled(const Vec3& a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
Vec3 sum(const Vec3& a, const Vec3& b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec3 normalized(const Vec3& a) { return scaled(a, 1.0 / std::sqrt(dot(a, a))); }
double radians(double degrees) { return degrees * pi / 180.0; }

// ---- The common frame: boxes filled band by band, rows always whole within the box ----

// Samples [begin, end) of a row.
struct Span {
    std::size_t begin, end;
    std::size_t size() const { return end - begin; }
};

VolumeInfo generated_info(const Dims3& dims, const std::string& name, ValueRange range) {
    check_dims(dims, DType::f32, name);
    VolumeInfo info;
    info.dims = dims;
    info.dtype = DType::f32;
    info.format = "synthetic";
    info.range = range;
    return info;
}

// A source that computes its samples: slabs and boxes alike are bands of rows spread over the
// default pool, and a box costs only its own samples. Each sample depends on its position
// only, so neither the partition into bands nor the thread count changes a bit.
class GeneratedSource : public VolumeSource {
protected:
    /// `range`: the generator's analytic bounds of the samples, so that value_range() needs no
    /// pass over a volume that may be terabytes.
    GeneratedSource(const Dims3& dims, const std::string& kind, ValueRange range, std::size_t band_rows)
        : VolumeSource(generated_info(dims, kind + " " + dims_to_string(dims), range),
                       kind + " " + dims_to_string(dims)),
          band_rows_(band_rows) {}

    /// Writes samples `span` of rows [y0, y1) of slice z to out, one row after the other.
    virtual void fill_band(std::size_t z, std::size_t y0, std::size_t y1, Span span, float* out) const = 0;

    void do_read_slab(std::size_t z0, std::size_t depth, float* out) final {
        fill_box(Box{{0, 0, z0}, {info_.dims[0], info_.dims[1], z0 + depth}}, out);
    }
    void do_read_box(const Box& box, float* out) final { fill_box(box, out); }

private:
    void fill_box(const Box& box, float* out) const {
        const Dims3 size = box.size();
        const std::size_t bands = (size[1] + band_rows_ - 1) / band_rows_;
        default_thread_pool().parallel_for(size[2] * bands, [&](std::size_t task) {
            const std::size_t k = task / bands, first = (task % bands) * band_rows_;
            const std::size_t last = std::min(size[1], first + band_rows_);
            fill_band(box.begin[2] + k, box.begin[1] + first, box.begin[1] + last, Span{box.begin[0], box.end[0]},
                      out + size[0] * (first + size[1] * k));
        });
    }

    std::size_t band_rows_;
};

// ---- Marschner-Lobb ----

class MarschnerLobbSource final : public GeneratedSource {
public:
    explicit MarschnerLobbSource(const Dims3& dims) : GeneratedSource(dims, "marschner-lobb", {0.0, 1.0}, 16) {}

protected:
    void fill_band(std::size_t z, std::size_t y0, std::size_t y1, Span span, float* out) const override {
        for (std::size_t y = y0; y < y1; ++y) row(y, z, span, out + span.size() * (y - y0));
    }

private:
    void row(std::size_t y, std::size_t z, Span span, float* out) const {
        constexpr double alpha = 0.25, f_m = 6.0;
        const Dims3& dims = info_.dims;
        const double py = coordinate(y, dims[1]), pz = coordinate(z, dims[2]);
        for (std::size_t x = span.begin; x < span.end; ++x) {
            const double px = coordinate(x, dims[0]);
            const double r = std::sqrt(px * px + py * py);
            const double rho = std::cos(2 * pi * f_m * std::cos(pi * r / 2));
            const double value = (1 - std::sin(pi * pz / 2) + alpha * (1 + rho)) / (2 * (1 + alpha));
            out[x - span.begin] = static_cast<float>(value);
        }
    }
};

// ---- Dental growth structures ----

void check_dental(const DentalParameters& p) {
    const auto positive = [](const char* name, double v) {
        require(v > 0 && std::isfinite(v), std::string("dental ") + name, "> 0", v);
    };
    const auto non_negative = [](const char* name, double v) {
        require(v >= 0 && std::isfinite(v), std::string("dental ") + name, ">= 0", v);
    };
    positive("prism_diameter", p.prism_diameter);
    positive("sheath_width", p.sheath_width);
    positive("daily_period", p.daily_period);
    positive("retzius_period", p.retzius_period);
    positive("retzius_width", p.retzius_width);
    positive("bend_wavelength", p.bend_wavelength);
    non_negative("sheath_contrast", p.sheath_contrast);
    non_negative("prism_variation", p.prism_variation);
    non_negative("daily_contrast", p.daily_contrast);
    non_negative("retzius_contrast", p.retzius_contrast);
    non_negative("bend_amplitude", p.bend_amplitude);
    non_negative("bend_phase_wavelength", p.bend_phase_wavelength);
    non_negative("noise_sigma", p.noise_sigma);
    require(p.retzius_angle_deg > 0 && p.retzius_angle_deg < 90, "dental retzius_angle_deg", "in (0, 90)",
            p.retzius_angle_deg);
    const auto finite = [](const char* name, double v) {
        require(std::isfinite(v), std::string("dental ") + name, "finite", v);
    };
    finite("prism_azimuth_deg", p.prism_azimuth_deg);
    finite("prism_elevation_deg", p.prism_elevation_deg);
    finite("lattice_roll_deg", p.lattice_roll_deg);
    finite("enamel_level", p.enamel_level);
}

// The prism frame: w along the mean prism axis, (u, v) across it (the packing's lattice
// axes), and the Retzius normal, tilted from w by retzius_angle_deg away from b, the direction
// across w in the plane of w and +z (so that the normal is oblique to all three volume axes).
struct DentalFrame {
    Vec3 w, u, v, retzius;
};

DentalFrame dental_frame(const DentalParameters& p) {
    const double azimuth = radians(p.prism_azimuth_deg), elevation = radians(p.prism_elevation_deg);
    const Vec3 w{std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth), std::sin(elevation)};
    const Vec3 a{-std::sin(azimuth), std::cos(azimuth), 0.0};  // horizontal, across the axis
    const Vec3 b = cross(w, a);                                // in the plane of the axis and z
    const double roll = radians(p.lattice_roll_deg), tilt = radians(p.retzius_angle_deg);
    return {w, sum(scaled(a, std::cos(roll)), scaled(b, std::sin(roll))),
            sum(scaled(a, -std::sin(roll)), scaled(b, std::cos(roll))),
            normalized(sum(scaled(w, std::cos(tilt)), scaled(b, -std::sin(tilt))))};
}

// Bounds of the dental samples: every term is bounded (the noise by +-2 sqrt(3) sigma), widened
// by the rounding to float, within the clamp to [0, 1].
ValueRange dental_range(const DentalParameters& p) {
    const double noise = 2 * std::numbers::sqrt3 * p.noise_sigma, rounding = 1e-6;
    const double lo =
        p.enamel_level - p.prism_variation - p.sheath_contrast - p.daily_contrast - p.retzius_contrast - noise;
    const double hi = p.enamel_level + p.prism_variation + p.daily_contrast + noise;
    return {std::clamp(lo - rounding, 0.0, 1.0), std::clamp(hi + rounding, 0.0, 1.0)};
}

class DentalSource final : public GeneratedSource {
public:
    DentalSource(const Dims3& dims, const DentalParameters& parameters)
        : GeneratedSource(dims, "dental", dental_range(parameters), 16),
          p_(parameters),
          frame_(dental_frame(parameters)),
          noise_key_(mix(parameters.seed ^ 0x6e6f697365ULL)),
          prism_key_(mix(parameters.seed ^ 0x707269736dULL)) {}

protected:
    void fill_band(std::size_t z, std::size_t y0, std::size_t y1, Span span, float* out) const override {
        for (std::size_t y = y0; y < y1; ++y) row(y, z, span, out + span.size() * (y - y0));
    }

private:
    void row(std::size_t y, std::size_t z, Span span, float* out) const {
        const double fy = static_cast<double>(y), fz = static_cast<double>(z);
        const auto along = [&](const Vec3& e) { return fy * e[1] + fz * e[2]; };
        const double w0 = along(frame_.w), u0 = along(frame_.u), v0 = along(frame_.v), t0 = along(frame_.retzius);
        const double diameter = p_.prism_diameter, row_height = diameter * std::numbers::sqrt3 / 2;
        const double per_diameter = 1 / diameter, per_row = 1 / row_height, per_sheath = 1 / p_.sheath_width;
        const double per_retzius = 1 / p_.retzius_period;
        const double bend = 2 * pi / p_.bend_wavelength;
        const double bend_phase = p_.bend_phase_wavelength > 0 ? 2 * pi / p_.bend_phase_wavelength : 0.0;
        const double daily = 2 * pi / p_.daily_period;
        const double retzius_scale = -0.5 / (p_.retzius_width * p_.retzius_width);
        const double retzius_reach = 6 * p_.retzius_width;  // exp(-18): below float resolution
        // The phases are linear in x along the row.
        Oscillator bend_u(bend * w0 + bend_phase * v0, bend * frame_.w[0] + bend_phase * frame_.v[0]);
        Oscillator bend_v(bend * w0, bend * frame_.w[0]);
        Oscillator striation(daily * w0, daily * frame_.w[0]);
        const std::uint64_t noise_row = row_key(noise_key_, y, z);
        double prism_i = 0.5, prism_j = 0.5, prism_offset = 0;  // no lattice index is 0.5: computed on first use
        const auto advance = [&](std::size_t x) {
            bend_u.advance(x);
            bend_v.advance(x);
            striation.advance(x);
        };
        for (std::size_t x = Oscillator::anchor_before(span.begin); x < span.begin; ++x) advance(x);
        for (std::size_t x = span.begin; x < span.end; ++x) {
            advance(x);
            const double fx = static_cast<double>(x);
            const double a = u0 + fx * frame_.u[0], b = v0 + fx * frame_.v[0];
            const double t = t0 + fx * frame_.retzius[0];
            // Curved prisms: the packing coordinates shift sideways along the axis (Macho et al.'s
            // sinusoidal courses in two planes), out of step across bundles.
            const double u = a + p_.bend_amplitude * bend_u.sin(), v = b + p_.bend_amplitude * bend_v.cos();
            // Nearest two axes of the hexagonal packing: among the corners of the lattice rhombus.
            const double j_real = v * per_row, i_real = u * per_diameter - 0.5 * j_real;
            const double i0 = floor_of(i_real), j0 = floor_of(j_real);
            double first = 1e300, second = 1e300, first_i = 0, first_j = 0;
            for (int corner = 0; corner < 4; ++corner) {
                const double i = i0 + (corner & 1), j = j0 + (corner >> 1);
                const double du = u - diameter * (i + 0.5 * j), dv = v - row_height * j;
                const double d2 = du * du + dv * dv;
                if (d2 < first) {
                    second = first;
                    first = d2;
                    first_i = i;
                    first_j = j;
                } else if (d2 < second) {
                    second = d2;
                }
            }
            if (first_i != prism_i || first_j != prism_j) {
                prism_i = first_i;
                prism_j = first_j;
                HashStream prism{
                    hash(prism_key_, static_cast<std::int64_t>(first_i), static_cast<std::int64_t>(first_j))};
                prism_offset = p_.prism_variation * (2 * prism.uniform() - 1);
            }
            // Distance to the boundary with the nearest neighbour (its bisector).
            const double edge = (second - first) * (0.5 * per_diameter) * per_sheath;  // in sheath widths
            const double sheath = edge < 1 ? 1 - edge * edge : 0.0;
            const double layer = t - p_.retzius_period * floor_of(t * per_retzius + 0.5);
            const double retzius = std::abs(layer) < retzius_reach ? std::exp(layer * layer * retzius_scale) : 0.0;
            const double value = p_.enamel_level + prism_offset - p_.sheath_contrast * sheath * sheath +
                                 p_.daily_contrast * striation.cos() - p_.retzius_contrast * retzius +
                                 p_.noise_sigma * row_noise(noise_row, x);
            out[x - span.begin] = static_cast<float>(std::clamp(value, 0.0, 1.0));
        }
    }

    DentalParameters p_;
    DentalFrame frame_;
    std::uint64_t noise_key_, prism_key_;
};

// ---- Procedural multiscale structure ----

// Inclusive bounds of a feature's support in voxel coordinates.
struct Bounds {
    Vec3 lo, hi;
};

// Voxel range [first, last] of the real interval [lo, hi] widened by one voxel (rounding
// safety: the feature's value is exactly 0 outside its support anyway), clipped to `span`.
bool voxel_span(double lo, double hi, Span span, std::size_t& first, std::size_t& last) {
    const double a = std::max(static_cast<double>(span.begin), std::floor(lo) - 1);
    const double b = std::min(static_cast<double>(span.end) - 1, std::ceil(hi) + 1);
    if (a > b) return false;
    first = static_cast<std::size_t>(a);
    last = static_cast<std::size_t>(b);
    return true;
}

void keep_max(float& sample, double value) {
    const float f = static_cast<float>(value);
    if (f > sample) sample = f;
}

// An ellipsoid bump amplitude * (1 - q)^3 for q = (p - c)^T M (p - c) < 1.
struct Blob {
    Vec3 centre;
    double xx, yy, zz, xy, xz, yz;  // symmetric M
    double amplitude;
    Bounds bounds;

    void splat(double y, double z, Span span, float* row) const {
        const double dy = y - centre[1], dz = z - centre[2];
        const double linear = 2 * (xy * dy + xz * dz), constant = yy * dy * dy + 2 * yz * dy * dz + zz * dz * dz;
        const double disc = linear * linear - 4 * xx * (constant - 1);
        if (disc < 0) return;
        const double root = std::sqrt(disc);
        std::size_t first, last;
        if (!voxel_span(centre[0] + (-linear - root) / (2 * xx), centre[0] + (-linear + root) / (2 * xx), span, first,
                        last))
            return;
        for (std::size_t x = first; x <= last; ++x) {
            const double dx = static_cast<double>(x) - centre[0];
            const double q = (xx * dx + linear) * dx + constant;
            if (q < 1) keep_max(row[x - span.begin], amplitude * (1 - q) * (1 - q) * (1 - q));
        }
    }
};

// A spherical shell amplitude * (1 - d^2)^2 for d = (|p - c| - radius) / half_thickness in (-1, 1).
struct Shell {
    Vec3 centre;
    double radius, half_thickness, amplitude;
    Bounds bounds;

    void splat(double y, double z, Span span, float* row) const {
        const double dy = y - centre[1], dz = z - centre[2], across = dy * dy + dz * dz;
        const double outer = (radius + half_thickness) * (radius + half_thickness) - across;
        if (outer < 0) return;
        const double reach = std::sqrt(outer);
        const double inner_radius = radius - half_thickness;
        const double inner = inner_radius > 0 ? inner_radius * inner_radius - across : -1.0;
        const double per_thickness = 1 / half_thickness;
        const auto fill = [&](double lo, double hi) {
            std::size_t first, last;
            if (!voxel_span(lo, hi, span, first, last)) return;
            for (std::size_t x = first; x <= last; ++x) {
                const double dx = static_cast<double>(x) - centre[0];
                const double d = (std::sqrt(dx * dx + across) - radius) * per_thickness;
                if (d > -1 && d < 1) keep_max(row[x - span.begin], amplitude * (1 - d * d) * (1 - d * d));
            }
        };
        if (inner <= 4) {  // one interval (the hole is at most a few voxels wide on this row)
            fill(centre[0] - reach, centre[0] + reach);
        } else {
            const double hole = std::sqrt(inner);
            fill(centre[0] - reach, centre[0] - hole);
            fill(centre[0] + hole, centre[0] + reach);
        }
    }
};

// A tube segment amplitude * (1 - d^2 / radius^2)^2 for distance d < radius to the segment
// [start, start + direction]; a fibre is a chain of these.
struct Capsule {
    Vec3 start, direction;
    double length2, radius, amplitude;
    Bounds bounds;

    void splat(double y, double z, Span span, float* row) const {
        // The x range: where the row's projection onto the y-z plane is within `radius` of the
        // segment's projection (a superset of the support: projection shortens distances).
        const double qy = y - start[1], qz = z - start[2];
        const double a = direction[1] * direction[1] + direction[2] * direction[2];
        const double b = qy * direction[1] + qz * direction[2], c = qy * qy + qz * qz - radius * radius;
        double t0 = 0, t1 = 1;
        if (a > 1e-12) {
            const double disc = b * b - a * c;
            if (disc < 0) return;
            const double root = std::sqrt(disc);
            t0 = std::max(0.0, (b - root) / a);
            t1 = std::min(1.0, (b + root) / a);
            if (t0 > t1) return;
        } else if (c > 0) {
            return;
        }
        const double x0 = start[0] + t0 * direction[0], x1 = start[0] + t1 * direction[0];
        std::size_t first, last;
        if (!voxel_span(std::min(x0, x1) - radius, std::max(x0, x1) + radius, span, first, last)) return;
        const double inverse_radius2 = 1 / (radius * radius);
        for (std::size_t x = first; x <= last; ++x) {
            const double qx = static_cast<double>(x) - start[0];
            const double t =
                std::clamp((qx * direction[0] + qy * direction[1] + qz * direction[2]) / length2, 0.0, 1.0);
            const double ex = qx - t * direction[0], ey = qy - t * direction[1], ez = qz - t * direction[2];
            const double d2 = (ex * ex + ey * ey + ez * ez) * inverse_radius2;
            if (d2 < 1) keep_max(row[x - span.begin], amplitude * (1 - d2) * (1 - d2));
        }
    }
};

// The features that may touch one band of rows of one slice.
struct BandFeatures {
    std::vector<Blob> blobs;
    std::vector<Shell> shells;
    std::vector<Capsule> capsules;
    void clear() {
        blobs.clear();
        shells.clear();
        capsules.clear();
    }
};

bool touches_rows(const Bounds& bounds, double z, double y0, double y1) {
    return bounds.lo[2] <= z + 1 && bounds.hi[2] >= z - 1 && bounds.lo[1] <= y1 + 1 && bounds.hi[1] >= y0 - 1;
}

void check_procedural(const ProceduralParameters& p) {
    require(p.finest_cell >= 4, "procedural finest_cell", ">= 4 voxels", static_cast<double>(p.finest_cell));
    require(p.levels >= 1 && p.levels <= 8, "procedural levels", "in [1, 8]", static_cast<double>(p.levels));
    require(p.finest_cell <= (std::size_t{1} << 40) >> (2 * (p.levels - 1)), "procedural finest_cell",
            "small enough that the coarsest cell fits in 2^40 voxels", static_cast<double>(p.finest_cell));
    require(p.feature_probability >= 0 && p.feature_probability <= 1, "procedural feature_probability", "in [0, 1]",
            p.feature_probability);
    require(p.empty_fraction >= 0 && p.empty_fraction <= 1, "procedural empty_fraction", "in [0, 1]", p.empty_fraction);
    for (double share : {p.blob_share, p.shell_share, p.fibre_share})
        require(share >= 0 && std::isfinite(share), "procedural blob_share, shell_share and fibre_share", ">= 0",
                share);
    require(p.blob_share + p.shell_share + p.fibre_share > 0, "procedural shares", "not all 0", 0.0);
    require(p.empty_region >= 1, "procedural empty_region", ">= 1 voxel", static_cast<double>(p.empty_region));
    require(p.noise_sigma >= 0 && std::isfinite(p.noise_sigma), "procedural noise_sigma", ">= 0", p.noise_sigma);
}

class ProceduralSource final : public GeneratedSource {
public:
    ProceduralSource(const Dims3& dims, const ProceduralParameters& parameters)
        : GeneratedSource(dims, "procedural", {0.0, 1.0}, 32),
          p_(parameters),
          noise_key_(mix(parameters.seed ^ 0x6e6f697365ULL)),
          region_key_(mix(parameters.seed ^ 0x656d707479ULL)) {
        for (std::size_t level = 0; level < p_.levels; ++level)
            level_keys_.push_back(mix(parameters.seed ^ (golden * (level + 1))));
    }

protected:
    void fill_band(std::size_t z, std::size_t y0, std::size_t y1, Span span, float* out) const override {
        std::fill(out, out + span.size() * (y1 - y0), 0.0f);
        thread_local BandFeatures features;  // reused: a band's features, not state between calls
        features.clear();
        for (std::size_t level = 0; level < p_.levels; ++level) gather(level, z, y0, y1, span, features);
        const double fz = static_cast<double>(z);
        for (std::size_t y = y0; y < y1; ++y) {
            float* row = out + span.size() * (y - y0);
            const double fy = static_cast<double>(y);
            const auto splat_all = [&](const auto& list) {
                for (const auto& feature : list)
                    if (feature.bounds.lo[1] <= fy + 1 && feature.bounds.hi[1] >= fy - 1)
                        feature.splat(fy, fz, span, row);
            };
            splat_all(features.blobs);
            splat_all(features.shells);
            splat_all(features.capsules);
            if (p_.noise_sigma > 0) {
                const std::uint64_t noise_row = row_key(noise_key_, y, z);
                for (std::size_t x = span.begin; x < span.end; ++x) {
                    float& sample = row[x - span.begin];
                    if (sample > 0)
                        sample = static_cast<float>(
                            std::clamp(sample * (1 + p_.noise_sigma * row_noise(noise_row, x)), 0.0, 1.0));
                }
            }
        }
    }

    double cell_size(std::size_t level) const { return static_cast<double>(p_.finest_cell << (2 * level)); }

    bool region_empty(std::int64_t rx, std::int64_t ry, std::int64_t rz) const {
        return HashStream{hash(region_key_, rx, ry, rz)}.uniform() < p_.empty_fraction;
    }

    // True if the box centre +- extent touches an empty region.
    bool touches_empty_region(const Vec3& centre, double extent) const {
        const double region = static_cast<double>(p_.empty_region);
        std::int64_t lo[3], hi[3];
        for (int n = 0; n < 3; ++n) {
            lo[n] = static_cast<std::int64_t>(std::floor((centre[n] - extent - 1) / region));
            hi[n] = static_cast<std::int64_t>(std::floor((centre[n] + extent + 1) / region));
        }
        for (std::int64_t rz = lo[2]; rz <= hi[2]; ++rz)
            for (std::int64_t ry = lo[1]; ry <= hi[1]; ++ry)
                for (std::int64_t rx = lo[0]; rx <= hi[0]; ++rx)
                    if (region_empty(rx, ry, rz)) return true;
        return false;
    }

    // Every feature of `level` whose support may touch rows [y0, y1) of slice z within `span`. A
    // feature stays within one cell of its own cell, so the cells one ring around suffice.
    void gather(std::size_t level, std::size_t z, std::size_t y0, std::size_t y1, Span span,
                BandFeatures& features) const {
        const std::size_t cell = p_.finest_cell << (2 * level);
        const auto first_cell = [&](std::size_t v) { return static_cast<std::int64_t>(v / cell) - 1; };
        const auto last_cell = [&](std::size_t v) { return static_cast<std::int64_t>(v / cell) + 1; };
        for (std::int64_t k = first_cell(z); k <= last_cell(z); ++k)
            for (std::int64_t j = first_cell(y0); j <= last_cell(y1 - 1); ++j)
                for (std::int64_t i = first_cell(span.begin); i <= last_cell(span.end - 1); ++i)
                    build(level, i, j, k, static_cast<double>(z), static_cast<double>(y0), static_cast<double>(y1 - 1),
                          features);
    }

    // The feature of cell (i, j, k) of `level`, if it has one that may touch the rows; every
    // parameter comes from the cell's hash, drawn in a fixed order.
    void build(std::size_t level, std::int64_t i, std::int64_t j, std::int64_t k, double z, double y0, double y1,
               BandFeatures& features) const {
        HashStream draw{hash(level_keys_[level], i, j, k)};
        if (draw.uniform() >= p_.feature_probability) return;
        const double cell = cell_size(level);
        const bool coarse = cell > static_cast<double>(p_.empty_region);
        const double blob = coarse ? 0.0 : p_.blob_share, total = blob + p_.shell_share + p_.fibre_share;
        if (total <= 0) return;
        const double pick = draw.uniform() * total;
        const Vec3 centre{(static_cast<double>(i) + draw.uniform()) * cell,
                          (static_cast<double>(j) + draw.uniform()) * cell,
                          (static_cast<double>(k) + draw.uniform()) * cell};
        const auto near_rows = [&](double extent) {
            return std::abs(z - centre[2]) <= extent + 1 && centre[1] + extent + 1 >= y0 &&
                   centre[1] - extent - 1 <= y1;
        };
        const auto allowed = [&](double extent) { return coarse || !touches_empty_region(centre, extent); };
        const auto box = [&](double extent) {
            return Bounds{{centre[0] - extent, centre[1] - extent, centre[2] - extent},
                          {centre[0] + extent, centre[1] + extent, centre[2] + extent}};
        };
        if (pick < blob) {
            const Vec3 semi{std::max(1.0, cell * (0.15 + 0.3 * draw.uniform())),
                            std::max(1.0, cell * (0.15 + 0.3 * draw.uniform())),
                            std::max(1.0, cell * (0.15 + 0.3 * draw.uniform()))};
            const double extent = std::max({semi[0], semi[1], semi[2]});
            if (!near_rows(extent) || !allowed(extent)) return;
            // A uniformly random rotation from a unit quaternion (Shoemake 1992).
            const double u1 = draw.uniform(), u2 = 2 * pi * draw.uniform(), u3 = 2 * pi * draw.uniform();
            const double qw = std::sqrt(1 - u1) * std::sin(u2), qx = std::sqrt(1 - u1) * std::cos(u2),
                         qy = std::sqrt(u1) * std::sin(u3), qz = std::sqrt(u1) * std::cos(u3);
            const double r[3][3] = {{1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw)},
                                    {2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw)},
                                    {2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy)}};
            double m[3][3];
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b) {
                    m[a][b] = 0;
                    for (int n = 0; n < 3; ++n) m[a][b] += r[a][n] * r[b][n] / (semi[n] * semi[n]);
                }
            features.blobs.push_back({centre, m[0][0], m[1][1], m[2][2], m[0][1], m[0][2], m[1][2],
                                      0.5 + 0.5 * draw.uniform(), box(extent)});
        } else if (pick < blob + p_.shell_share) {
            const double half_thickness = std::max(1.0, cell * (0.01 + 0.02 * draw.uniform()));
            const double radius = std::min(cell * (0.25 + 0.55 * draw.uniform()), cell - half_thickness);
            const double extent = radius + half_thickness;
            if (!near_rows(extent) || !allowed(extent)) return;
            features.shells.push_back({centre, radius, half_thickness, 0.5 + 0.5 * draw.uniform(), box(extent)});
        } else {
            // A fibre: a straight or arched curve of `segments` capsules through the centre.
            constexpr int segments = 6;
            const double radius = std::max(1.0, cell * (0.04 + 0.06 * draw.uniform()));
            const double arch = draw.uniform() < 0.3 ? 0.0 : cell * 0.15 * draw.uniform();
            const double length = std::min(cell * (0.6 + 0.8 * draw.uniform()), 2 * (cell - arch - radius));
            const double extent = 0.5 * length + arch + radius;
            if (!near_rows(extent) || !allowed(extent)) return;
            const double cos_theta = 2 * draw.uniform() - 1, phi = 2 * pi * draw.uniform(),
                         roll = 2 * pi * draw.uniform();
            const double sin_theta = std::sqrt(std::max(0.0, 1 - cos_theta * cos_theta));
            const Vec3 axis{sin_theta * std::cos(phi), sin_theta * std::sin(phi), cos_theta};
            const Vec3 helper = std::abs(axis[2]) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0};
            const Vec3 side_a = normalized(cross(axis, helper)), side_b = cross(axis, side_a);
            const Vec3 side = sum(scaled(side_a, std::cos(roll)), scaled(side_b, std::sin(roll)));
            const double amplitude = 0.5 + 0.5 * draw.uniform();
            const auto point = [&](int n) {
                const double s = static_cast<double>(n) / segments;
                return sum(centre, sum(scaled(axis, (s - 0.5) * length), scaled(side, arch * std::sin(pi * s))));
            };
            Vec3 previous = point(0);
            for (int n = 1; n <= segments; ++n) {
                const Vec3 next = point(n);
                const Vec3 direction{next[0] - previous[0], next[1] - previous[1], next[2] - previous[2]};
                Bounds bounds;
                for (int c = 0; c < 3; ++c) {
                    bounds.lo[c] = std::min(previous[c], next[c]) - radius;
                    bounds.hi[c] = std::max(previous[c], next[c]) + radius;
                }
                if (touches_rows(bounds, z, y0, y1))
                    features.capsules.push_back(
                        {previous, direction, std::max(dot(direction, direction), 1e-12), radius, amplitude, bounds});
                previous = next;
            }
        }
    }

    ProceduralParameters p_;
    std::uint64_t noise_key_, region_key_;
    std::vector<std::uint64_t> level_keys_;
};

}  // namespace

Tensor<float> marschner_lobb(const Shape& dims) {
    require_volume(dims, "marschner_lobb");
    return make_marschner_lobb_source({dims[0], dims[1], dims[2]})->read_all();
}

Tensor<float> blobs_volume(const Shape& dims, std::uint64_t seed) {
    require_volume(dims, "blobs_volume");
    struct Blob {
        double x, y, z, radius, weight;
    };
    std::mt19937_64 engine(seed);
    std::uniform_real_distribution<double> position(-0.8, 0.8), unit(0.0, 1.0);
    std::vector<Blob> blobs;
    // Three scales of structure: few large, more medium, many small blobs.
    for (auto [count, radius] : {std::pair{4, 0.35}, std::pair{12, 0.12}, std::pair{40, 0.04}})
        for (int i = 0; i < count; ++i)
            blobs.push_back({position(engine), position(engine), position(engine), radius * (0.6 + 0.8 * unit(engine)),
                             0.3 + 0.7 * unit(engine)});
    Tensor<float> v(dims);
    // One task per z slice, each with its own noise stream so the result is independent of
    // the thread count.
    default_thread_pool().parallel_for(dims[2], [&](std::size_t z) {
        std::mt19937_64 slice_engine(seed * 1000003 + z);
        std::normal_distribution<double> noise(0.0, 0.01);
        for (std::size_t y = 0; y < dims[1]; ++y)
            for (std::size_t x = 0; x < dims[0]; ++x) {
                const double px = coordinate(x, dims[0]), py = coordinate(y, dims[1]), pz = coordinate(z, dims[2]);
                double value = 0;
                for (const Blob& b : blobs) {
                    const double d2 = (px - b.x) * (px - b.x) + (py - b.y) * (py - b.y) + (pz - b.z) * (pz - b.z);
                    value += b.weight * std::exp(-d2 / (2 * b.radius * b.radius));
                }
                // A thin spherical shell of radius 0.9.
                const double r = std::sqrt(px * px + py * py + pz * pz);
                value += 0.5 * std::exp(-(r - 0.9) * (r - 0.9) / (2 * 0.02 * 0.02));
                v(x, y, z) = static_cast<float>(value + noise(slice_engine));
            }
    });
    return v;
}

std::unique_ptr<VolumeSource> make_marschner_lobb_source(const Dims3& dims) {
    return std::make_unique<MarschnerLobbSource>(dims);
}

DentalAxes dental_axes(const DentalParameters& parameters) {
    check_dental(parameters);
    const DentalFrame frame = dental_frame(parameters);
    return {frame.w, frame.retzius};
}

std::unique_ptr<VolumeSource> make_dental_source(const Dims3& dims, const DentalParameters& parameters) {
    check_dental(parameters);
    return std::make_unique<DentalSource>(dims, parameters);
}

std::unique_ptr<VolumeSource> make_procedural_source(const Dims3& dims, const ProceduralParameters& parameters) {
    check_procedural(parameters);
    return std::make_unique<ProceduralSource>(dims, parameters);
}

}  // namespace tamr
