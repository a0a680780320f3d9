// Raw samples: memory-mapped files (raw, and the uncompressed data of NRRD, NIfTI, MetaImage),
// gzip streams of samples, and the raw writer.

#include "tamr/volume/raw.hpp"

#include "tamr/config.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#if TAMR_WITH_ZLIB
#include <zlib.h>
#endif

#include "formats.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"

namespace tamr {

namespace detail {

namespace {

std::string os_error(const std::string& what, const std::filesystem::path& path) {
    return what + " " + path.string() + ": " + std::strerror(errno);
}

class MappedRawSource final : public VolumeSource {
public:
    MappedRawSource(const std::filesystem::path& path, VolumeInfo info, std::size_t offset, bool big_endian, bool exact)
        : VolumeSource(std::move(info), path.string()), offset_(offset), big_endian_(big_endian) {
        check_dims(info_.dims, info_.dtype, name_);
        fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
        if (fd_ < 0) {
            if (errno == ENOENT) throw NotFound(os_error("cannot open", path));
            throw IoError(os_error("cannot open", path));
        }
        struct stat st {};
        if (::fstat(fd_, &st) != 0) throw IoError(os_error("cannot stat", path));
        size_ = static_cast<std::uint64_t>(st.st_size);
        const std::uint64_t need = offset_ + info_.bytes();
        if (exact ? size_ != need : size_ < need)
            throw FormatError(name_ + " has " + std::to_string(size_) + " bytes, but dims " + dims_to_string(info_.dims) +
                              " of " + std::string(dtype_name(info_.dtype)) +
                              (offset_ ? " after " + std::to_string(offset_) + " header bytes" : std::string()) +
                              " need " + std::to_string(need));
        if (size_ > 0) {
            map_ = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE, fd_, 0);
            if (map_ == MAP_FAILED) throw IoError(os_error("cannot map", path));
        }
    }
    ~MappedRawSource() override {
        if (map_ && map_ != MAP_FAILED) ::munmap(map_, size_);
        if (fd_ >= 0) ::close(fd_);
    }

protected:
    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        const std::size_t sample = dtype_size(info_.dtype);
        const std::uint64_t first = offset_ + info_.slice_voxels() * z0 * sample;
        const std::uint64_t count = info_.slice_voxels() * depth;
        decode_samples(bytes() + first, count, info_.dtype, big_endian_, out);
        // The pages just decoded leave this process's resident set (they stay in the page
        // cache), so streaming a file of any size keeps the RSS at one slab.
        const std::uint64_t page = static_cast<std::uint64_t>(::sysconf(_SC_PAGESIZE));
        const std::uint64_t begin = (first + page - 1) / page * page, end = (first + count * sample) / page * page;
        if (end > begin) ::madvise(static_cast<unsigned char*>(map_) + begin, end - begin, MADV_DONTNEED);
    }
    void do_read_box(const Box& box, float* out) override {
        // Random access: decode only the rows of the box.
        const std::size_t sample = dtype_size(info_.dtype);
        const Dims3 size = box.size();
        for (std::size_t z = 0; z < size[2]; ++z)
            for (std::size_t y = 0; y < size[1]; ++y) {
                const std::uint64_t index =
                    box.begin[0] + info_.dims[0] * (std::uint64_t(box.begin[1] + y) + info_.dims[1] * std::uint64_t(box.begin[2] + z));
                decode_samples(bytes() + offset_ + index * sample, size[0], info_.dtype, big_endian_,
                               out + size[0] * (y + size[1] * z));
            }
    }

private:
    const unsigned char* bytes() const { return static_cast<const unsigned char*>(map_); }
    int fd_ = -1;
    void* map_ = nullptr;
    std::uint64_t size_ = 0;
    std::size_t offset_;
    bool big_endian_;
};

#if TAMR_WITH_ZLIB
// Sequential gzip stream; reading backwards restarts from the beginning of the stream.
class GzipRawSource final : public VolumeSource {
public:
    GzipRawSource(const std::filesystem::path& path, VolumeInfo info, std::size_t offset, std::size_t skip,
                  bool big_endian)
        : VolumeSource(std::move(info), path.string()), path_(path), offset_(offset), skip_(skip), big_endian_(big_endian) {
        check_dims(info_.dims, info_.dtype, name_);
        restart();
    }
    ~GzipRawSource() override {
        if (file_) std::fclose(file_);
        if (open_) inflateEnd(&stream_);
    }

protected:
    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        const std::size_t sample = dtype_size(info_.dtype);
        const std::uint64_t slice_bytes = info_.slice_voxels() * sample;
        const std::uint64_t want = skip_ + slice_bytes * z0;
        if (want < position_) restart();
        skip(want - position_);
        buffer_.resize(slice_bytes * depth);
        inflate_into(buffer_.data(), buffer_.size());
        decode_samples(buffer_.data(), info_.slice_voxels() * depth, info_.dtype, big_endian_, out);
    }

private:
    void restart() {
        if (file_) std::fclose(file_);
        if (open_) inflateEnd(&stream_);
        open_ = false;
        file_ = std::fopen(path_.c_str(), "rb");
        if (!file_) throw IoError(os_error("cannot open", path_));
        if (std::fseek(file_, static_cast<long>(offset_), SEEK_SET) != 0) throw IoError(os_error("cannot seek in", path_));
        stream_ = z_stream{};
        // 15 + 32: zlib or gzip header, detected automatically.
        if (inflateInit2(&stream_, 15 + 32) != Z_OK) throw IoError(name_ + ": cannot start zlib");
        open_ = true;
        position_ = 0;
        input_.resize(1 << 16);
    }
    void skip(std::uint64_t count) {
        std::vector<unsigned char> sink(std::min<std::uint64_t>(count, 1 << 20));
        while (count > 0) {
            const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(count, sink.size()));
            inflate_into(sink.data(), n);
            count -= n;
        }
    }
    void inflate_into(unsigned char* out, std::size_t count) {
        stream_.next_out = out;
        stream_.avail_out = static_cast<uInt>(0);
        std::size_t remaining = count;
        while (remaining > 0) {
            const std::size_t chunk = std::min<std::size_t>(remaining, std::numeric_limits<uInt>::max() / 2);
            stream_.next_out = out + (count - remaining);
            stream_.avail_out = static_cast<uInt>(chunk);
            while (stream_.avail_out > 0) {
                if (stream_.avail_in == 0) {
                    const std::size_t got = std::fread(input_.data(), 1, input_.size(), file_);
                    if (got == 0)
                        throw FormatError(name_ + ": compressed data ends after " +
                                          std::to_string(position_ + (chunk - stream_.avail_out) + (count - remaining)) +
                                          " of " + std::to_string(skip_ + info_.bytes()) + " bytes (truncated gzip)");
                    stream_.next_in = input_.data();
                    stream_.avail_in = static_cast<uInt>(got);
                }
                const int rc = inflate(&stream_, Z_NO_FLUSH);
                if (rc == Z_STREAM_END && stream_.avail_out > 0)
                    throw FormatError(name_ + ": compressed data holds fewer than the " + std::to_string(info_.bytes()) +
                                      " bytes the dims need");
                if (rc != Z_OK && rc != Z_STREAM_END && rc != Z_BUF_ERROR)
                    throw FormatError(name_ + ": corrupt compressed data (zlib: " +
                                      (stream_.msg ? stream_.msg : std::to_string(rc)) + ")");
            }
            remaining -= chunk;
        }
        position_ += count;
    }

    std::filesystem::path path_;
    std::size_t offset_;
    std::size_t skip_;
    bool big_endian_;
    std::FILE* file_ = nullptr;
    z_stream stream_{};
    bool open_ = false;
    std::uint64_t position_ = 0;
    std::vector<unsigned char> input_;
    std::vector<unsigned char> buffer_;
};
#endif

class RawSink final : public VolumeSink {
public:
    RawSink(const std::filesystem::path& path, const VolumeInfo& info) : VolumeSink(info, path) {
        std::filesystem::path temporary;
        const int fd = create_temporary_file(path, temporary);
        file_ = ::fdopen(fd, "wb");
        if (!file_) {
            ::close(fd);
            std::filesystem::remove(temporary);
            throw IoError(os_error("cannot create", temporary));
        }
        add_output(temporary, path);
    }
    ~RawSink() override {
        if (file_) std::fclose(file_);
    }

protected:
    void do_write_slab(std::size_t, std::size_t, std::span<const unsigned char> bytes) override {
        if (std::fwrite(bytes.data(), 1, bytes.size(), file_) != bytes.size())
            throw IoError(os_error("cannot write", temporary_path(0)));
    }
    void do_finish() override {
        if (std::fflush(file_) != 0 || ::fsync(fileno(file_)) != 0) throw IoError(os_error("cannot flush", temporary_path(0)));
        std::fclose(file_);
        file_ = nullptr;
    }

private:
    std::FILE* file_ = nullptr;
};

}  // namespace

std::unique_ptr<VolumeSource> open_raw(const std::filesystem::path& path, VolumeInfo info, std::size_t offset,
                                       bool big_endian, bool exact) {
    return std::make_unique<MappedRawSource>(path, std::move(info), offset, big_endian, exact);
}

#if TAMR_WITH_ZLIB
std::unique_ptr<VolumeSource> open_gzip_raw(const std::filesystem::path& path, VolumeInfo info, std::size_t offset,
                                            std::size_t skip, bool big_endian) {
    return std::make_unique<GzipRawSource>(path, std::move(info), offset, skip, big_endian);
}
#endif

bool split_header_line(const std::string& text, char separator, std::string& key, std::string& value) {
    const std::size_t at = text.find(separator);
    if (at == std::string::npos) return false;
    auto trim = [](std::string s) {
        const auto first = s.find_first_not_of(" \t\r");
        if (first == std::string::npos) return std::string();
        const auto last = s.find_last_not_of(" \t\r");
        return s.substr(first, last - first + 1);
    };
    key = trim(text.substr(0, at));
    value = trim(text.substr(at + 1));
    return true;
}

std::vector<double> parse_numbers(const std::string& value, const std::string& field, const std::string& file) {
    std::vector<double> numbers;
    std::size_t at = 0;
    while (at < value.size()) {
        while (at < value.size() && (value[at] == ' ' || value[at] == '\t')) ++at;
        if (at >= value.size()) break;
        std::size_t used = 0;
        double v = 0;
        try {
            v = std::stod(value.substr(at), &used);
        } catch (const std::exception&) {
            throw FormatError(file + ": field '" + field + "' has '" + value + "', expected numbers");
        }
        numbers.push_back(v);
        at += used;
    }
    return numbers;
}

long long parse_integer(const std::string& value, const std::string& field, const std::string& file, long long min,
                        long long max) {
    long long v = 0;
    const char* end = value.data() + value.size();
    const auto [ptr, ec] = std::from_chars(value.data(), end, v);
    if (value.empty() || ec != std::errc() || ptr != end || v < min || v > max)
        throw FormatError(file + ": field '" + field + "' has '" + value + "', expected an integer from " +
                          std::to_string(min) + " to " + std::to_string(max));
    return v;
}

std::unique_ptr<VolumeSink> create_raw(const std::filesystem::path& path, const VolumeInfo& info) {
    return std::make_unique<RawSink>(path, info);
}

}  // namespace detail

Tensor<float> read_raw(const std::filesystem::path& path, const Shape& dims, DType type, std::size_t header_bytes) {
    if (dims.order() != 3) throw InvalidArgument("raw volume " + path.string() + ": dims must be X,Y,Z");
    OpenOptions options;
    options.dims = Dims3{dims[0], dims[1], dims[2]};
    options.dtype = type;
    options.header_bytes = header_bytes;
    VolumeInfo info;
    info.dims = *options.dims;
    info.dtype = type;
    info.format = "raw";
    check_dims(info.dims, type, path.string());
    return detail::open_raw(path, info, header_bytes, false, true)->read_all();
}

void write_raw(const std::filesystem::path& path, TensorView<const float> volume, DType type) {
    if (volume.order() != 3) throw InvalidArgument("write_raw " + path.string() + ": volume must be X x Y x Z");
    Tensor<float> dense;
    if (!volume.is_contiguous()) {
        dense = Tensor<float>::from(volume);
        volume = dense.view();
    }
    VolumeInfo info;
    info.dims = {volume.dim(0), volume.dim(1), volume.dim(2)};
    info.dtype = type;
    auto sink = detail::create_raw(path, info);
    sink->write_slab(0, info.dims[2], std::span(volume.data(), volume.numel()));
    sink->commit();
}

template <class T>
ValueRange value_range(TensorView<const T> volume) {
    if (volume.empty()) return {};
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    volume.for_each([&](const T& x) {
        lo = std::min(lo, static_cast<double>(x));
        hi = std::max(hi, static_cast<double>(x));
    });
    return {lo, hi};
}

template ValueRange value_range(TensorView<const float>);
template ValueRange value_range(TensorView<const double>);

}  // namespace tamr
