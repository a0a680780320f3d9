// The extension module tamr._tamr (docs/python.md): tamr's facade (tamr/tamr.hpp) for numpy.
// Arrays are made here and filled by the facade in place, with the GIL released; the package
// around it (python/tamr/__init__.py) checks and converts arguments, slices and documents.
// Shapes and arrays here are numpy's (z, y, x); boxes, dims and spacings the facade's (x, y, z).

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/tamr.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/blas_kernel.hpp"
#include "tamr/volume/array_source.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/volume_sink.hpp"

namespace py = pybind11;

namespace {

// ---- Exceptions ---------------------------------------------------------------------------

// The Python classes of tamr's errors, made once at import (owned by the module).
struct ExceptionTypes {
    PyObject* error = nullptr;
    PyObject* invalid_argument = nullptr;
    PyObject* format_error = nullptr;
    PyObject* io_error = nullptr;
    PyObject* missing_file = nullptr;
    PyObject* numerical_error = nullptr;
    PyObject* unsupported = nullptr;
};
ExceptionTypes exception_types;

PyObject* add_exception(py::module_& m, const char* name, const char* doc, std::initializer_list<PyObject*> bases) {
    py::tuple base_tuple(bases.size());
    std::size_t i = 0;
    for (PyObject* b : bases) base_tuple[i++] = py::reinterpret_borrow<py::object>(b);
    const std::string qualified = std::string("tamr.") + name;
    PyObject* type = PyErr_NewExceptionWithDoc(qualified.c_str(), doc, base_tuple.ptr(), nullptr);
    if (!type) throw py::error_already_set();
    m.add_object(name, py::reinterpret_borrow<py::object>(type));
    return type;  // the module keeps a reference, and this one is never released
}

void raise_os_error(PyObject* type, int error_number, const char* message) {
    py::object args = error_number ? py::object(py::make_tuple(error_number, message)) : py::object(py::make_tuple(message));
    PyErr_SetObject(type, args.ptr());
}

void translate_exception(std::exception_ptr thrown) {
    const ExceptionTypes& t = exception_types;
    try {
        if (thrown) std::rethrow_exception(thrown);
    } catch (const tamr::InvalidArgument& e) {
        PyErr_SetString(t.invalid_argument, e.what());
    } catch (const tamr::FormatError& e) {
        PyErr_SetString(t.format_error, e.what());
    } catch (const tamr::NotFound& e) {
        raise_os_error(t.missing_file, ENOENT, e.what());
    } catch (const tamr::IoError& e) {
        raise_os_error(t.io_error, 0, e.what());
    } catch (const tamr::NumericalError& e) {
        PyErr_SetString(t.numerical_error, e.what());
    } catch (const tamr::Unsupported& e) {
        PyErr_SetString(t.unsupported, e.what());
    } catch (const tamr::Error& e) {
        PyErr_SetString(t.error, e.what());
    } catch (const std::filesystem::filesystem_error& e) {
        const int code = e.code().category() == std::generic_category() || e.code().category() == std::system_category()
                             ? e.code().value()
                             : 0;
        raise_os_error(code == ENOENT ? t.missing_file : t.io_error, code, e.what());
    }
}

// ---- The worker pool ----------------------------------------------------------------------

// tamr's process-wide worker pool may only be replaced while no call uses it (thread_pool.hpp):
// every call into tamr from here holds this shared, a change of the thread count exclusively.
std::shared_mutex& pool_guard() {
    static std::shared_mutex guard;
    return guard;
}

// Compresses run one at a time: the pool runs one loop at a time anyway, and a second build
// beside it would run on its caller's thread with the process's BLAS thread count changing
// under it (results a few units off a lone build's).
std::mutex& compress_mutex() {
    static std::mutex m;
    return m;
}

// True on a thread running a compress callback: a compress from there would wait for itself.
thread_local bool in_callback = false;

// Sets the pool to `threads` workers (0: leave it) for one compress, and back after it.
class ScopedThreadCount {
public:
    explicit ScopedThreadCount(std::size_t threads) {
        if (threads == 0) return;
        std::unique_lock lock(pool_guard());
        const std::size_t pool = tamr::default_thread_pool().size();
        if (threads != pool) tamr::set_default_thread_count(threads);  // may throw: nothing changed
        previous_ = pool;
    }
    ~ScopedThreadCount() {
        if (!previous_) return;
        std::unique_lock lock(pool_guard());
        try {
            if (tamr::default_thread_pool().size() != previous_) tamr::set_default_thread_count(previous_);
        } catch (const std::exception&) {
            // The pool stays at this call's size: slower or faster, never wrong.
        }
    }
    ScopedThreadCount(const ScopedThreadCount&) = delete;
    ScopedThreadCount& operator=(const ScopedThreadCount&) = delete;

private:
    std::size_t previous_ = 0;
};

// OpenBLAS's thread count is one setting of the process (numpy's too), which tamr saves, sets
// to 1 and restores around its parallel loops (ScopedBlasThreads). Calls from several threads
// interleave those: the count ends at 1 for good, and a decode may run on many BLAS threads
// (last-bit differences between equal reads). So while any read runs it stays 1; a compress
// alone gets its `threads` (or the count from before); the last call out restores the count
// from before the first one came in.
class BlasThreads {
public:
    static BlasThreads read() { return BlasThreads(true, 0); }
    static BlasThreads compress(std::size_t threads) { return BlasThreads(false, int(threads)); }
    ~BlasThreads() {
        std::lock_guard lock(state().mutex);
        State& s = state();
        if (read_) --s.reads;
        else --s.compresses;
        tamr::set_blas_threads(s.reads ? 1 : s.compresses ? s.compress_threads : s.before);
    }
    BlasThreads(const BlasThreads&) = delete;
    BlasThreads& operator=(const BlasThreads&) = delete;

private:
    BlasThreads(bool read, int compress_threads) : read_(read) {
        std::lock_guard lock(state().mutex);
        State& s = state();
        if (s.reads == 0 && s.compresses == 0) s.before = tamr::blas_threads();
        if (read) {
            ++s.reads;
        } else {
            ++s.compresses;
            s.compress_threads = compress_threads ? compress_threads : s.before;
        }
        tamr::set_blas_threads(s.reads ? 1 : s.compress_threads);
    }
    struct State {
        std::mutex mutex;
        int reads = 0, compresses = 0, before = 1, compress_threads = 1;
    };
    static State& state() {
        static State s;
        return s;
    }
    bool read_;
};

// ---- Sample types and arrays ----------------------------------------------------------------

py::dtype numpy_dtype(tamr::DType type) {
    switch (type) {
    case tamr::DType::u8: return py::dtype::of<std::uint8_t>();
    case tamr::DType::i8: return py::dtype::of<std::int8_t>();
    case tamr::DType::u16: return py::dtype::of<std::uint16_t>();
    case tamr::DType::i16: return py::dtype::of<std::int16_t>();
    case tamr::DType::u32: return py::dtype::of<std::uint32_t>();
    case tamr::DType::i32: return py::dtype::of<std::int32_t>();
    case tamr::DType::f32: return py::dtype::of<float>();
    case tamr::DType::f64: return py::dtype::of<double>();
    }
    throw tamr::InvalidArgument("unknown sample type");
}

tamr::DType dtype_of(const std::string& name) { return tamr::parse_dtype(name); }

// A new C-order array of shape (z, y, x) for `dims` X, Y, Z.
py::array new_volume_array(tamr::DType type, const tamr::Dims3& dims) {
    return py::array(numpy_dtype(type), std::vector<py::ssize_t>{py::ssize_t(dims[2]), py::ssize_t(dims[1]), py::ssize_t(dims[0])});
}

// The caller's 3-D array (z, y, x) in place: element strides mapped to x, y, z. `type` is the
// package's name for the array's dtype (it refused the others and non-native byte orders).
tamr::ArrayView array_view(const py::array& array, tamr::DType type, const std::array<double, 3>& spacing) {
    if (array.ndim() != 3) throw tamr::InvalidArgument("a volume array has 3 dimensions (z, y, x), not " + std::to_string(array.ndim()));
    const auto item = py::ssize_t(tamr::dtype_size(type));
    if (array.itemsize() != item) throw tamr::InvalidArgument("array items of " + std::to_string(array.itemsize()) + " bytes for " +
                                                              std::string(tamr::dtype_name(type)));
    tamr::ArrayView view;
    view.data = array.data();
    view.dtype = type;
    for (std::size_t n = 0; n < 3; ++n) {
        const py::ssize_t axis = 2 - py::ssize_t(n);  // numpy axis of x, y, z
        if (array.strides(axis) % item != 0)
            throw tamr::InvalidArgument("array strides of " + std::to_string(array.strides(axis)) + " bytes are not whole " +
                                        std::string(tamr::dtype_name(type)) + " samples");
        view.dims[n] = std::size_t(array.shape(axis));
        view.strides[n] = array.strides(axis) / item;
    }
    view.spacing = spacing;
    return view;
}

// ---- Options --------------------------------------------------------------------------------

tamr::NonFinite nonfinite_of(const std::string& name) {
    if (name == "error") return tamr::NonFinite::error;
    if (name == "zero") return tamr::NonFinite::zero;
    if (name == "clamp") return tamr::NonFinite::clamp;
    throw tamr::InvalidArgument("nonfinite '" + name + "' is none of error, zero, clamp");
}

const char* nonfinite_name(tamr::NonFinite policy) {
    switch (policy) {
    case tamr::NonFinite::error: return "error";
    case tamr::NonFinite::zero: return "zero";
    case tamr::NonFinite::clamp: return "clamp";
    }
    return "error";
}

const char* model_name(tamr::ModelType model) { return model == tamr::ModelType::global ? "global" : "bricked"; }

tamr::ModelType model_of(const std::string& name) {
    if (name == "bricked") return tamr::ModelType::bricked;
    if (name == "global") return tamr::ModelType::global;
    throw tamr::InvalidArgument("model '" + name + "' is neither bricked nor global");
}

// ---- Callbacks during a compress -----------------------------------------------------------

// Thrown through tamr to stop a compress whose Python callback raised (or was interrupted).
struct CallbackAborted {};

// The Python side of one compress: its callbacks, and what one of them raised, kept until the
// C++ call has unwound. Touched only with the GIL held.
struct CompressCallbacks {
    py::object progress;  // progress(phase, done, total) or None
    py::object message;   // message(text) or None
    std::optional<py::error_already_set> failure;
    // The builders count bricks before they take the lock they report under: a count can come
    // after a larger one, and is dropped so that done only grows within a phase.
    std::string phase;
    std::uint64_t done = 0;

    // Calls `f` with the GIL; a Python exception (or a pending Ctrl-C) aborts the compress.
    template <class F>
    void call(F&& f) {
        py::gil_scoped_acquire gil;
        if (failure) throw CallbackAborted{};
        try {
            if (PyErr_CheckSignals() != 0) throw py::error_already_set();  // only the main thread sees signals
            in_callback = true;
            struct Reset {
                ~Reset() { in_callback = false; }
            } reset;
            f();
        } catch (py::error_already_set& e) {
            failure = std::move(e);
            throw CallbackAborted{};
        }
    }

    void install(tamr::CompressOptions& o) {
        o.progress = [this](const tamr::CompressProgress& p) {
            call([&] {
                if (p.phase == phase && p.done < done) return;
                phase = p.phase;
                done = p.done;
                if (!progress.is_none()) progress(p.phase, p.done, p.total);
            });
        };
        o.message = [this](const std::string& text) {
            call([&] {
                if (!message.is_none()) message(text);
            });
        };
    }
};

py::dict report_dict(const tamr::CompressReport& r, const std::filesystem::path& output, bool coded) {
    const tamr::ContainerHeader& h = r.header;
    const double voxels = double(h.dims[0]) * double(h.dims[1]) * double(h.dims[2]);
    const double span = h.range.max - h.range.min;
    auto psnr = [&](double rmse) { return rmse > 0 ? 20 * std::log10(span / rmse) : INFINITY; };
    py::dict d;
    d["path"] = output;
    d["model"] = model_name(h.model);
    d["shape"] = py::make_tuple(h.dims[2], h.dims[1], h.dims[0]);
    d["dtype"] = std::string(tamr::dtype_name(h.dtype));
    d["levels"] = r.build.bricks_per_level.size();
    d["rank"] = h.rank;
    d["lod_ranks"] = h.lod_ranks;
    d["quantization"] = h.quantization.name();
    d["step"] = h.step;
    d["value_range"] = py::make_tuple(h.range.min, h.range.max);
    d["file_bytes"] = r.file_bytes;
    d["bits_per_voxel"] = 8.0 * double(r.file_bytes) / voxels;
    d["seconds"] = r.seconds;
    d["total_seconds"] = r.total_seconds;
    d["bricks_per_level"] = r.build.bricks_per_level;
    d["constant_per_level"] = r.build.constant_per_level;
    d["times"] = r.build.times.all();
    d["fits"] = r.build.fits;
    d["level0_rmse"] = coded ? py::object(py::float_(r.level0_rmse)) : py::object(py::none());
    d["level0_psnr"] = coded ? py::object(py::float_(r.level0_psnr)) : py::object(py::none());
    d["max_error"] = std::isnan(r.max_error) ? py::object(py::none()) : py::object(py::float_(r.max_error));
    py::list trials;
    for (const tamr::StepTrial& t : r.trials)
        trials.append(py::dict(py::arg("step") = t.step, py::arg("rmse") = t.rmse, py::arg("psnr") = psnr(t.rmse),
                               py::arg("bits_per_voxel") = t.bits_per_voxel,
                               py::arg("max_error") = std::isnan(t.max_error) ? py::object(py::none()) : py::object(py::float_(t.max_error)),
                               py::arg("finer_lambda") =
                                   std::isnan(t.finer_lambda) ? py::object(py::none()) : py::object(py::float_(t.finer_lambda))));
    d["trials"] = trials;
    d["kept"] = coded ? py::object(py::int_(r.kept)) : py::object(py::none());
    d["target"] = r.target.empty() ? py::object(py::none()) : py::object(py::str(r.target));
    d["target_met"] = r.target_met;
    // The brick probe's other builds (model 1 with a target and no brick edge), else empty.
    py::list probes;
    for (const auto& p : r.probes)
        probes.append(py::dict(py::arg("brick") = p.edge, py::arg("psnr") = p.psnr, py::arg("bits_per_voxel") = p.bits_per_voxel));
    d["brick_probes"] = probes;
    // A target's trials on a sample of the slabs (CompressOptions::trial_sample), else empty.
    py::list sample;
    for (const tamr::StepTrial& t : r.sample_trials)
        sample.append(py::dict(py::arg("step") = t.step, py::arg("rmse") = t.rmse, py::arg("psnr") = psnr(t.rmse),
                               py::arg("bits_per_voxel") = t.bits_per_voxel));
    d["sample_trials"] = sample;
    d["sample_stride"] = r.sample_stride;
    return d;
}

// One compress of `open` into `output`: the GIL released, the pool held, callbacks installed.
py::dict run_compress(const tamr::SourceFactory& open, const std::filesystem::path& output, tamr::CompressOptions options,
                      CompressCallbacks& callbacks) {
    if (in_callback) throw tamr::Error("compress: cannot be called from a compress callback");
    callbacks.install(options);
    const std::size_t threads = options.threads;
    options.threads = 0;  // set here, around the call, not by the facade for the whole process
    std::optional<tamr::CompressReport> report;
    try {
        py::gil_scoped_release release;
        std::lock_guard one_at_a_time(compress_mutex());
        ScopedThreadCount scoped(threads);
        const BlasThreads blas = BlasThreads::compress(threads);
        std::shared_lock lock(pool_guard());
        report = tamr::compress(open, output, options);
    } catch (const CallbackAborted&) {
        if (callbacks.failure) throw *callbacks.failure;
        throw tamr::Error("compress: aborted by a callback");
    }
    return report_dict(*report, output, options.coded());
}

py::dict compress_array(const py::array& array, const std::filesystem::path& output, const tamr::CompressOptions& options,
                        const std::string& type, const std::array<double, 3>& spacing, const std::string& nonfinite,
                        const py::object& progress, const py::object& message) {
    const tamr::ArrayView view = array_view(array, dtype_of(type), spacing);
    const tamr::NonFinite policy = nonfinite_of(nonfinite);
    tamr::make_array_source(view);  // refuses a bad view before anything is written
    CompressCallbacks callbacks{progress, message, std::nullopt, {}, 0};
    // `array` stays referenced by the caller's frame for the whole (synchronous) call.
    return run_compress([&] {
        auto source = tamr::make_array_source(view);
        source->set_nonfinite(policy);
        return source;
    }, output, options, callbacks);
}

py::dict compress_path(const std::string& input, const std::filesystem::path& output, const tamr::CompressOptions& options,
                       const tamr::OpenOptions& open, const py::object& progress, const py::object& message) {
    CompressCallbacks callbacks{progress, message, std::nullopt, {}, 0};
    return run_compress([&] { return tamr::open_volume(input, open); }, output, options, callbacks);
}

// ---- Containers -----------------------------------------------------------------------------

py::array read_region(const tamr::Container& c, std::size_t level, std::size_t rank, const std::array<std::size_t, 6>& box,
                      const std::string& type_name) {
    const tamr::Region region{level, rank, tamr::Box{{box[0], box[1], box[2]}, {box[3], box[4], box[5]}}};
    const tamr::DType type = dtype_of(type_name);
    const tamr::Dims3 dims = c.region_dims(region);
    py::array out = new_volume_array(type, dims);
    const std::size_t voxels = dims[0] * dims[1] * dims[2];
    void* data = out.mutable_data();
    {
        py::gil_scoped_release release;
        std::shared_lock lock(pool_guard());
        const BlasThreads blas = BlasThreads::read();
        if (type == tamr::DType::f32) c.read(region, std::span(static_cast<float*>(data), voxels));
        else c.read(region, type, std::span(static_cast<std::byte*>(data), voxels * tamr::dtype_size(type)));
    }
    return out;
}

py::list lod_errors(const tamr::Container& c, std::size_t level) {
    py::list out;
    for (const tamr::LodErrorStats& s : c.lod_errors(level))
        out.append(py::dict(py::arg("rank") = s.rank, py::arg("mean") = s.mean, py::arg("std") = s.std, py::arg("max") = s.max));
    return out;
}

// ---- Volume files ---------------------------------------------------------------------------

constexpr std::size_t kSlabBytes = std::size_t{64} << 20;  // float staging per slab

py::array read_volume(const std::string& spec, const tamr::OpenOptions& options) {
    std::unique_ptr<tamr::VolumeSource> source;
    {
        py::gil_scoped_release release;
        std::shared_lock lock(pool_guard());
        source = tamr::open_volume(spec, options);
    }
    const tamr::VolumeInfo info = source->info();
    py::array out = new_volume_array(info.dtype, info.dims);
    auto* data = static_cast<unsigned char*>(out.mutable_data());
    {
        py::gil_scoped_release release;
        std::shared_lock lock(pool_guard());
        const std::size_t slice = info.dims[0] * info.dims[1], depth_total = info.dims[2];
        if (info.dtype == tamr::DType::f32) {
            source->read_slab(0, depth_total, std::span(reinterpret_cast<float*>(data), slice * depth_total));
        } else {
            // Sources give floats: converted back one slab at a time (exact up to 24-bit integers).
            const std::size_t depth = std::min(depth_total, source->slab_depth_for(kSlabBytes));
            std::vector<float> slab(slice * depth);
            for (std::size_t z = 0; z < depth_total; z += depth) {
                const std::size_t d = std::min(depth, depth_total - z);
                source->read_slab(z, d, std::span(slab.data(), slice * d));
                tamr::encode_samples(std::span<const float>(slab.data(), slice * d), info.dtype, data + z * slice * tamr::dtype_size(info.dtype));
            }
        }
    }
    return out;
}

py::dict volume_info(const std::string& spec, const tamr::OpenOptions& options) {
    std::unique_ptr<tamr::VolumeSource> source;
    {
        py::gil_scoped_release release;
        std::shared_lock lock(pool_guard());
        source = tamr::open_volume(spec, options);
    }
    const tamr::VolumeInfo& info = source->info();
    py::dict d;
    d["shape"] = py::make_tuple(info.dims[2], info.dims[1], info.dims[0]);
    d["dtype"] = std::string(tamr::dtype_name(info.dtype));
    d["spacing"] = py::make_tuple(info.spacing[2], info.spacing[1], info.spacing[0]);
    d["format"] = info.format;
    d["value_range"] = info.range ? py::object(py::make_tuple(info.range->min, info.range->max)) : py::object(py::none());
    d["name"] = source->name();
    return d;
}

void write_volume(const std::filesystem::path& path, const py::array& array, const std::string& type,
                  const std::array<double, 3>& spacing) {
    const tamr::ArrayView view = array_view(array, dtype_of(type), spacing);
    auto source = tamr::make_array_source(view);
    tamr::VolumeInfo info;
    info.dims = view.dims;
    info.dtype = view.dtype;
    info.spacing = spacing;
    py::gil_scoped_release release;
    std::shared_lock lock(pool_guard());
    auto sink = tamr::create_volume(path, info);
    const std::size_t slice = info.dims[0] * info.dims[1], depth = std::min(info.dims[2], source->slab_depth_for(kSlabBytes));
    std::vector<float> slab(slice * depth);
    for (std::size_t z = 0; z < info.dims[2]; z += depth) {
        const std::size_t d = std::min(depth, info.dims[2] - z);
        source->read_slab(z, d, std::span(slab.data(), slice * d));
        sink->write_slab(z, d, std::span<const float>(slab.data(), slice * d));
    }
    sink->commit();
}

// The BLAS kernel in use, the best one for this CPU, and whether the one in use is a generic
// fallback (the test of tamr::prepare_blas, which a Python process cannot re-execute for).
py::tuple blas_kernel() {
    const std::string current = tamr::blas_kernel_name();
    const char* best = tamr::best_blas_kernel();
    const bool fallback = best && (current == "Prescott" || current == "Core2" || current == "Penryn" || current == "Dunnington" ||
                                   current == "Nehalem" || current == "Atom" || (current == "Sandybridge" && std::string(best) != "Sandybridge"));
    return py::make_tuple(current, best ? py::object(py::str(best)) : py::object(py::none()), fallback);
}

}  // namespace

PYBIND11_MODULE(_tamr, m) {
    m.doc() = "tamr's C++ facade (tamr/tamr.hpp); use the package tamr, which wraps this module.";

    ExceptionTypes& t = exception_types;
    t.error = add_exception(m, "Error", "Base of every error tamr raises.", {PyExc_Exception});
    t.invalid_argument = add_exception(m, "InvalidArgument",
                                       "A parameter out of its range or inconsistent with others (also a ValueError).",
                                       {t.error, PyExc_ValueError});
    t.format_error = add_exception(m, "FormatError", "A file whose contents do not follow its format (a corrupt container).", {t.error});
    t.io_error = add_exception(m, "IoError", "The operating system refused a read or write (also an OSError).", {t.error, PyExc_OSError});
    t.missing_file = add_exception(m, "MissingFileError", "An input file that does not exist (also a FileNotFoundError).",
                                   {t.io_error, PyExc_FileNotFoundError});
    t.numerical_error = add_exception(m, "NumericalError", "A numerical routine (LAPACK) failed (also an ArithmeticError).",
                                      {t.error, PyExc_ArithmeticError});
    t.unsupported = add_exception(m, "Unsupported", "A feature this build of tamr was configured without.", {t.error});
    py::register_exception_translator(&translate_exception);

    py::class_<tamr::CompressOptions>(m, "CompressOptions")
        .def(py::init<>())
        .def_property("model", [](const tamr::CompressOptions& o) { return model_name(o.model); },
                      [](tamr::CompressOptions& o, const std::string& name) { o.model = model_of(name); })
        .def_readwrite("brick", &tamr::CompressOptions::brick)
        .def_readwrite("rank", &tamr::CompressOptions::rank)
        .def_readwrite("border", &tamr::CompressOptions::border)
        .def_readwrite("border_given", &tamr::CompressOptions::border_given)
        .def_readwrite("lod_ranks", &tamr::CompressOptions::lod_ranks)
        .def_readwrite("weighted_blocks", &tamr::CompressOptions::weighted_blocks)
        .def_readwrite("quant", &tamr::CompressOptions::quant)
        .def_readwrite("zstd", &tamr::CompressOptions::zstd)
        .def_readwrite("threads", &tamr::CompressOptions::threads)
        .def_readwrite("iterations", &tamr::CompressOptions::iterations)
        .def_readwrite("seed", &tamr::CompressOptions::seed)
        .def_readwrite("hosvd_init", &tamr::CompressOptions::hosvd_init)
        .def_readwrite("psnr", &tamr::CompressOptions::psnr)
        .def_readwrite("rmse", &tamr::CompressOptions::rmse)
        .def_readwrite("bits_per_voxel", &tamr::CompressOptions::bits_per_voxel)
        .def_readwrite("step", &tamr::CompressOptions::step)
        .def_readwrite("max_error", &tamr::CompressOptions::max_error)
        .def_readwrite("try_error_bounded", &tamr::CompressOptions::try_error_bounded)
        .def_readwrite("factor_scale", &tamr::CompressOptions::factor_scale)
        .def_readwrite("deadzone", &tamr::CompressOptions::deadzone)
        .def_readwrite("rdo", &tamr::CompressOptions::rdo)
        .def_readwrite("level_growth", &tamr::CompressOptions::level_growth)
        .def_readwrite("max_trials", &tamr::CompressOptions::max_trials)
        .def_readwrite("trial_sample", &tamr::CompressOptions::trial_sample)
        .def_readwrite("memory", &tamr::CompressOptions::memory);

    py::class_<tamr::OpenOptions>(m, "OpenOptions")
        .def(py::init<>())
        .def_readwrite("dims", &tamr::OpenOptions::dims)
        .def_property("dtype",
                      [](const tamr::OpenOptions& o) { return o.dtype ? py::object(py::str(std::string(tamr::dtype_name(*o.dtype)))) : py::object(py::none()); },
                      [](tamr::OpenOptions& o, const std::optional<std::string>& name) {
                          o.dtype = name ? std::optional(dtype_of(*name)) : std::nullopt;
                      })
        .def_readwrite("header_bytes", &tamr::OpenOptions::header_bytes)
        .def_readwrite("big_endian", &tamr::OpenOptions::big_endian)
        .def_property("nonfinite", [](const tamr::OpenOptions& o) { return nonfinite_name(o.nonfinite); },
                      [](tamr::OpenOptions& o, const std::string& name) { o.nonfinite = nonfinite_of(name); });

    py::class_<tamr::Container>(m, "Container")
        .def_static("open", [](const std::filesystem::path& path, std::size_t cache_bytes) {
            py::gil_scoped_release release;
            std::shared_lock lock(pool_guard());
            return tamr::Container::open(path, cache_bytes);
        }, py::arg("path"), py::arg("cache_bytes"))
        .def_property_readonly("path", &tamr::Container::path)
        .def_property_readonly("model", [](const tamr::Container& c) { return model_name(c.model()); })
        .def_property_readonly("levels", &tamr::Container::levels)
        .def("dims", &tamr::Container::dims, py::arg("level"))
        .def("spacing", &tamr::Container::spacing, py::arg("level"))
        .def_property_readonly("dtype", [](const tamr::Container& c) { return std::string(tamr::dtype_name(c.dtype())); })
        .def_property_readonly("value_range", [](const tamr::Container& c) {
            const tamr::ValueRange r = c.value_range();
            return py::make_tuple(r.min, r.max);
        })
        .def_property_readonly("rank", &tamr::Container::rank)
        .def_property_readonly("lod_ranks", &tamr::Container::lod_ranks)
        .def("lod_errors", &lod_errors, py::arg("level"))
        .def_property_readonly("file_bytes", &tamr::Container::file_bytes)
        .def("info_json", &tamr::Container::info_json, py::arg("bricks"))
        .def("read", &read_region, py::arg("level"), py::arg("rank"), py::arg("box"), py::arg("dtype"));

    m.def("compress_array", &compress_array, py::arg("array"), py::arg("output"), py::arg("options"), py::arg("dtype"),
          py::arg("spacing"), py::arg("nonfinite"), py::arg("progress"), py::arg("message"));
    m.def("compress_path", &compress_path, py::arg("input"), py::arg("output"), py::arg("options"), py::arg("open_options"),
          py::arg("progress"), py::arg("message"));
    m.def("read_volume", &read_volume, py::arg("path"), py::arg("open_options"));
    m.def("volume_info", &volume_info, py::arg("path"), py::arg("open_options"));
    m.def("write_volume", &write_volume, py::arg("path"), py::arg("array"), py::arg("dtype"), py::arg("spacing"));
    m.def("blas_kernel", &blas_kernel);
    m.attr("version") = tamr::kVersion;
    py::dict components;
    components["gl"] = bool(TAMR_WITH_GL);
    components["hdf5"] = bool(TAMR_WITH_HDF5);
    components["tiff"] = bool(TAMR_WITH_TIFF);
    components["zfp"] = bool(TAMR_WITH_ZFP);
    components["png"] = bool(TAMR_WITH_PNG);
    components["zlib"] = bool(TAMR_WITH_ZLIB);
    m.attr("components") = components;
}
