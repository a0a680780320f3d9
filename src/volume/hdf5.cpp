// HDF5 datasets of rank 3 through the HDF5 C API, read by hyperslabs straight into floats.

#include <hdf5.h>

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "formats.hpp"
#include "tamr/core/error.hpp"

namespace tamr::detail {

namespace {

// Turns off HDF5's automatic printing of its error stack while alive; the stack is still kept,
// and error_message() reads it for our exceptions.
class QuietErrors {
public:
    QuietErrors() {
        H5Eget_auto2(H5E_DEFAULT, &function_, &data_);
        H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    }
    ~QuietErrors() { H5Eset_auto2(H5E_DEFAULT, function_, data_); }
    QuietErrors(const QuietErrors&) = delete;
    QuietErrors& operator=(const QuietErrors&) = delete;

private:
    H5E_auto2_t function_ = nullptr;
    void* data_ = nullptr;
};

// The most specific message of HDF5's error stack (then cleared), e.g. "unable to open file".
std::string error_message() {
    std::string message;
    H5Ewalk2(
        H5E_DEFAULT, H5E_WALK_UPWARD,
        [](unsigned n, const H5E_error2_t* error, void* data) -> herr_t {
            if (n == 0 && error->desc) *static_cast<std::string*>(data) = error->desc;
            return 0;
        },
        &message);
    H5Eclear2(H5E_DEFAULT);
    return message.empty() ? std::string("HDF5 gave no reason") : message;
}

// An HDF5 identifier that closes itself.
class Handle {
public:
    Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
    ~Handle() {
        if (id_ >= 0) close_(id_);
    }
    Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, H5I_INVALID_HID)), close_(other.close_) {}
    Handle& operator=(Handle&&) = delete;
    Handle(const Handle&) = delete;

    hid_t get() const { return id_; }
    bool valid() const { return id_ >= 0; }

private:
    hid_t id_;
    herr_t (*close_)(hid_t);
};

// Up to `limit` dataset paths of a file, for the message about a dataset that is not there.
std::vector<std::string> dataset_paths(hid_t file, std::size_t limit) {
    struct Visit {
        std::vector<std::string> paths;
        std::size_t limit;
    } visit{{}, limit};
    H5Lvisit(
        file, H5_INDEX_NAME, H5_ITER_INC,
        [](hid_t group, const char* name, const H5L_info_t*, void* data) -> herr_t {
            auto& v = *static_cast<Visit*>(data);
            const hid_t object = H5Oopen(group, name, H5P_DEFAULT);
            if (object >= 0) {
                if (H5Iget_type(object) == H5I_DATASET) v.paths.push_back(std::string(1, '/').append(name));
                H5Oclose(object);
            }
            return v.paths.size() >= v.limit ? 1 : 0;  // positive: stop early
        },
        &visit);
    H5Eclear2(H5E_DEFAULT);
    return visit.paths;
}

std::string class_name(H5T_class_t type_class) {
    switch (type_class) {
        case H5T_INTEGER: return "integer";
        case H5T_FLOAT: return "float";
        case H5T_STRING: return "string";
        case H5T_COMPOUND: return "compound";
        case H5T_ENUM: return "enum";
        case H5T_ARRAY: return "array";
        case H5T_VLEN: return "variable-length";
        case H5T_OPAQUE: return "opaque";
        case H5T_BITFIELD: return "bitfield";
        case H5T_REFERENCE: return "reference";
        case H5T_TIME: return "time";
        default: return "unknown";
    }
}

// The DType of an HDF5 sample type (by class, size and sign), or FormatError naming it.
DType sample_dtype(hid_t type, const std::string& name) {
    const H5T_class_t type_class = H5Tget_class(type);
    const std::size_t size = H5Tget_size(type);
    if (type_class == H5T_INTEGER) {
        const bool is_signed = H5Tget_sign(type) == H5T_SGN_2;
        switch (size) {
            case 1: return is_signed ? DType::i8 : DType::u8;
            case 2: return is_signed ? DType::i16 : DType::u16;
            case 4: return is_signed ? DType::i32 : DType::u32;
            default: break;
        }
    } else if (type_class == H5T_FLOAT) {
        if (size == 4) return DType::f32;
        if (size == 8) return DType::f64;
    }
    const bool numeric = type_class == H5T_INTEGER || type_class == H5T_FLOAT;
    throw FormatError(name + ": samples of type " + (numeric ? std::to_string(8 * size) + "-bit " : std::string()) +
                      class_name(type_class) + " are not supported (8, 16, 32-bit integers or 32, 64-bit floats)");
}

// Enough chunk cache for one layer of chunks across a slice (capped at 256 MiB), so that
// reading slabs thinner than a chunk decompresses each chunk once rather than once per slab.
Handle slab_access_list(hid_t dataset, std::size_t sample_bytes) {
    Handle access(H5Pcreate(H5P_DATASET_ACCESS), H5Pclose);
    Handle creation(H5Dget_create_plist(dataset), H5Pclose);
    Handle space(H5Dget_space(dataset), H5Sclose);
    hsize_t chunk[3] = {0, 0, 0}, dims[3] = {0, 0, 0};
    if (!access.valid() || !creation.valid() || H5Pget_layout(creation.get()) != H5D_CHUNKED ||
        H5Pget_chunk(creation.get(), 3, chunk) != 3 || H5Sget_simple_extent_dims(space.get(), dims, nullptr) != 3 ||
        chunk[0] == 0 || chunk[1] == 0 || chunk[2] == 0)
        return access;
    const std::uint64_t chunks = ((dims[1] + chunk[1] - 1) / chunk[1]) * ((dims[2] + chunk[2] - 1) / chunk[2]);
    const std::uint64_t layer = chunks * chunk[0] * chunk[1] * chunk[2] * sample_bytes;
    constexpr std::uint64_t default_bytes = 1 << 20, cap = std::uint64_t{256} << 20;
    if (layer > default_bytes)
        H5Pset_chunk_cache(access.get(), static_cast<std::size_t>(std::max<std::uint64_t>(521, 4 * chunks + 1)),
                           static_cast<std::size_t>(std::min(layer, cap)), H5D_CHUNK_CACHE_W0_DEFAULT);
    return access;
}

class Hdf5Source final : public VolumeSource {
public:
    Hdf5Source(VolumeInfo info, std::string name, Handle file, Handle dataset)
        : VolumeSource(std::move(info), std::move(name)), file_(std::move(file)), dataset_(std::move(dataset)) {}

protected:
    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        read_hyperslab({0, 0, z0}, {info_.dims[0], info_.dims[1], depth}, out);
    }
    void do_read_box(const Box& box, float* out) override { read_hyperslab(box.begin, box.size(), out); }

private:
    // The box at `begin` of `size` (x, y, z) into out, x fastest; HDF5 converts to float.
    void read_hyperslab(const Dims3& begin, const Dims3& size, float* out) {
        QuietErrors quiet;
        const hsize_t start[3] = {begin[2], begin[1], begin[0]};
        const hsize_t count[3] = {size[2], size[1], size[0]};
        Handle file_space(H5Dget_space(dataset_.get()), H5Sclose);
        Handle memory_space(H5Screate_simple(3, count, nullptr), H5Sclose);
        if (!file_space.valid() || !memory_space.valid() ||
            H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0 ||
            H5Dread(dataset_.get(), H5T_NATIVE_FLOAT, memory_space.get(), file_space.get(), H5P_DEFAULT, out) < 0)
            throw FormatError(name_ + ": cannot read " + dims_to_string(size) + " voxels at (" + std::to_string(begin[0]) +
                              ", " + std::to_string(begin[1]) + ", " + std::to_string(begin[2]) + ") (" + error_message() +
                              ")");
    }

    Handle file_;
    Handle dataset_;
};

}  // namespace

std::unique_ptr<VolumeSource> open_hdf5(const std::filesystem::path& file, const std::string& dataset,
                                        const OpenOptions& options) {
    const std::string name = file.string() + ":" + dataset;
    std::error_code ec;
    if (!std::filesystem::is_regular_file(file, ec))
        throw NotFound("cannot open HDF5 file " + file.string() + ": no such file");
    if (dataset.empty()) throw InvalidArgument(file.string() + ": no dataset given (name it as file.h5:/path/to/dataset)");
    QuietErrors quiet;
    if (H5Fis_hdf5(file.c_str()) <= 0) throw FormatError(file.string() + ": not an HDF5 file");
    Handle h5_file(H5Fopen(file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!h5_file.valid()) throw IoError("cannot open HDF5 file " + file.string() + " (" + error_message() + ")");

    Handle h5_dataset(H5Dopen2(h5_file.get(), dataset.c_str(), H5P_DEFAULT), H5Dclose);
    if (!h5_dataset.valid()) {
        H5Eclear2(H5E_DEFAULT);
        Handle object(H5Oopen(h5_file.get(), dataset.c_str(), H5P_DEFAULT), H5Oclose);
        if (object.valid())
            throw FormatError(file.string() + ": \"" + dataset + "\" is a " +
                              (H5Iget_type(object.get()) == H5I_GROUP ? "group" : "named type") + ", not a dataset");
        H5Eclear2(H5E_DEFAULT);
        constexpr std::size_t listed = 10;
        const std::vector<std::string> paths = dataset_paths(h5_file.get(), listed + 1);
        std::string known = paths.empty() ? "the file holds no datasets" : "datasets in the file:";
        for (std::size_t i = 0; i < std::min(paths.size(), listed); ++i) known += (i ? ", " : " ") + paths[i];
        if (paths.size() > listed) known += ", ...";
        throw FormatError(file.string() + ": no dataset \"" + dataset + "\" (" + known + ")");
    }

    Handle space(H5Dget_space(h5_dataset.get()), H5Sclose);
    const int rank = space.valid() ? H5Sget_simple_extent_ndims(space.get()) : -1;
    if (rank != 3) {
        std::string shape;
        if (rank > 0) {
            std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
            H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
            for (std::size_t n = 0; n < dims.size(); ++n) shape += (n ? "x" : " (dims ") + std::to_string(dims[n]);
            shape += ")";
        }
        throw FormatError(name + ": dataset of rank " + std::to_string(rank) + shape +
                          "; a volume needs rank 3 (z, y, x in C order)");
    }
    hsize_t dims[3] = {0, 0, 0};
    H5Sget_simple_extent_dims(space.get(), dims, nullptr);

    VolumeInfo info;
    info.dims = {static_cast<std::size_t>(dims[2]), static_cast<std::size_t>(dims[1]), static_cast<std::size_t>(dims[0])};
    {
        Handle type(H5Dget_type(h5_dataset.get()), H5Tclose);
        if (!type.valid()) throw FormatError(name + ": cannot read the sample type (" + error_message() + ")");
        info.dtype = sample_dtype(type.get(), name);
    }
    info.format = "hdf5";
    check_dims(info.dims, info.dtype, name);

    // Reopened with a chunk cache sized for slabs (the access list is fixed at open).
    Handle access = slab_access_list(h5_dataset.get(), dtype_size(info.dtype));
    Handle reopened(H5Dopen2(h5_file.get(), dataset.c_str(), access.get()), H5Dclose);
    if (!reopened.valid()) throw FormatError(name + ": cannot open the dataset (" + error_message() + ")");

    auto source = std::make_unique<Hdf5Source>(std::move(info), name, std::move(h5_file), std::move(reopened));
    source->set_nonfinite(options.nonfinite);
    return source;
}

}  // namespace tamr::detail
