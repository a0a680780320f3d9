// TIFF volumes through libtiff: multi-page files (one page per z slice), stacks of single-page
// files (one file per slice), and the multi-page writer.

#include <tiffio.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "formats.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"

namespace tamr::detail {

namespace {

// One libtiff handle whose messages are captured instead of printed. libtiff reports through a
// C callback, which must not throw through libtiff's frames, so the handle keeps the last error
// and the caller throws once the libtiff call has returned.
class TiffFile {
public:
    /// Opens `path` in libtiff `mode` ("r", "wl", "w8l"). Throws IoError if a file to read is
    /// missing, FormatError (with libtiff's message) if libtiff refuses it.
    TiffFile(const std::filesystem::path& path, const char* mode) : path_(path.string()) {
        const bool reading = mode[0] == 'r';
        std::error_code ec;
        if (reading && !std::filesystem::is_regular_file(path, ec))
            throw NotFound("cannot open TIFF file " + path.string() + ": no such file");
        TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
        TIFFOpenOptionsSetErrorHandlerExtR(options, &TiffFile::on_error, this);
        TIFFOpenOptionsSetWarningHandlerExtR(options, &TiffFile::on_warning, this);
        tif_ = TIFFOpenExt(path.c_str(), mode, options);
        TIFFOpenOptionsFree(options);
        if (!tif_) {
            const std::string message = path.string() + ": " + (reading ? "not a readable TIFF file" : "cannot create") +
                                        " (" + last_error() + ")";
            if (reading) throw FormatError(message);
            throw IoError(message);
        }
    }
    ~TiffFile() { close(); }
    TiffFile(const TiffFile&) = delete;
    TiffFile& operator=(const TiffFile&) = delete;

    TIFF* get() const { return tif_; }
    void close() {
        if (tif_) TIFFClose(tif_);
        tif_ = nullptr;
    }
    /// libtiff's last error message, or a placeholder when it gave none.
    std::string last_error() const { return last_error_.empty() ? std::string("libtiff gave no reason") : last_error_; }

private:
    static int on_error(TIFF*, void* user, const char* module, const char* format, va_list args) {
        auto* self = static_cast<TiffFile*>(user);
        char text[512];
        std::vsnprintf(text, sizeof text, format, args);
        // libtiff often names the file as the module; our messages name it already.
        const bool named = module && *module && self->path_ != module;
        self->last_error_ = (named ? std::string(module) + ": " : std::string()) + text;
        return 1;  // handled: libtiff prints nothing
    }
    // Warnings (unknown tags, odd but readable fields) do not stop reading and are not shown.
    static int on_warning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

    std::string path_;
    TIFF* tif_ = nullptr;
    std::string last_error_;
};

// What must agree between the pages of a volume.
struct PageLayout {
    std::uint32_t width = 0;
    std::uint32_t height = 0;
    std::uint16_t bits = 0;
    std::uint16_t sample_format = SAMPLEFORMAT_UINT;
    std::uint16_t samples = 1;
};

std::string sample_format_name(std::uint16_t format) {
    switch (format) {
        case SAMPLEFORMAT_UINT: return "unsigned integer";
        case SAMPLEFORMAT_INT: return "signed integer";
        case SAMPLEFORMAT_IEEEFP: return "floating point";
        case SAMPLEFORMAT_VOID: return "untyped";
        case SAMPLEFORMAT_COMPLEXINT: return "complex integer";
        case SAMPLEFORMAT_COMPLEXIEEEFP: return "complex floating point";
        default: return "sample format " + std::to_string(format);
    }
}

// The layout of the current directory; `where` names the file and page for messages.
PageLayout read_layout(const TiffFile& file, const std::string& where) {
    TIFF* tif = file.get();
    PageLayout layout;
    if (!TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &layout.width) || !TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &layout.height))
        throw FormatError(where + ": no ImageWidth or ImageLength tag");
    TIFFGetFieldDefaulted(tif, TIFFTAG_BITSPERSAMPLE, &layout.bits);
    TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLEFORMAT, &layout.sample_format);
    TIFFGetFieldDefaulted(tif, TIFFTAG_SAMPLESPERPIXEL, &layout.samples);
    std::uint32_t depth = 1;
    TIFFGetFieldDefaulted(tif, TIFFTAG_IMAGEDEPTH, &depth);
    if (layout.width == 0 || layout.height == 0)
        throw FormatError(where + ": empty page (" + std::to_string(layout.width) + "x" + std::to_string(layout.height) + ")");
    if (layout.samples != 1)
        throw FormatError(where + ": " + std::to_string(layout.samples) +
                          " samples per pixel (RGB or multi-channel); a volume needs 1 sample per pixel");
    if (depth != 1) throw FormatError(where + ": ImageDepth " + std::to_string(depth) + " (3-D tiles) is not supported");
    return layout;
}

// The sample type of a layout, or FormatError naming what is unsupported.
DType layout_dtype(const PageLayout& layout, const std::string& where) {
    const std::uint16_t format = layout.sample_format == SAMPLEFORMAT_VOID ? SAMPLEFORMAT_UINT : layout.sample_format;
    if (format == SAMPLEFORMAT_UINT || format == SAMPLEFORMAT_INT) {
        const bool is_signed = format == SAMPLEFORMAT_INT;
        switch (layout.bits) {
            case 8: return is_signed ? DType::i8 : DType::u8;
            case 16: return is_signed ? DType::i16 : DType::u16;
            case 32: return is_signed ? DType::i32 : DType::u32;
            default: break;
        }
    } else if (format == SAMPLEFORMAT_IEEEFP) {
        if (layout.bits == 32) return DType::f32;
        if (layout.bits == 64) return DType::f64;
    }
    throw FormatError(where + ": " + std::to_string(layout.bits) + "-bit " + sample_format_name(layout.sample_format) +
                      " samples are not supported (8, 16, 32-bit integers or 32, 64-bit floats)");
}

// "" when the layouts agree, otherwise what differs ("width 8 instead of 7").
std::string layout_difference(const PageLayout& got, const PageLayout& want) {
    std::string difference;
    const auto differ = [&](const char* what, const std::string& a, const std::string& b) {
        if (a == b) return;
        if (!difference.empty()) difference += ", ";
        difference += std::string(what) + " " + a + " instead of " + b;
    };
    differ("width", std::to_string(got.width), std::to_string(want.width));
    differ("height", std::to_string(got.height), std::to_string(want.height));
    differ("bits per sample", std::to_string(got.bits), std::to_string(want.bits));
    differ("sample format", sample_format_name(got.sample_format), sample_format_name(want.sample_format));
    return difference;
}

// Spacing from XResolution / YResolution (pixels per unit) when present and positive.
std::array<double, 3> read_spacing(const TiffFile& file) {
    std::array<double, 3> spacing{1.0, 1.0, 1.0};
    float resolution = 0;
    if (TIFFGetField(file.get(), TIFFTAG_XRESOLUTION, &resolution) && std::isfinite(resolution) && resolution > 0)
        spacing[0] = 1.0 / resolution;
    if (TIFFGetField(file.get(), TIFFTAG_YRESOLUTION, &resolution) && std::isfinite(resolution) && resolution > 0)
        spacing[1] = 1.0 / resolution;
    return spacing;
}

// A page of the IFD chain: its directory index and layout.
struct Page {
    tdir_t directory = 0;
    PageLayout layout;
};

// Every full-resolution page of a file, in order; reduced-resolution pages (thumbnails,
// NewSubfileType bit 0) are skipped. Leaves the file at its first directory.
std::vector<Page> scan_pages(TiffFile& file, const std::string& name) {
    TIFF* tif = file.get();
    std::vector<Page> pages;
    for (tdir_t directory = 0;; ++directory) {
        std::uint32_t subfile_type = 0;
        TIFFGetFieldDefaulted(tif, TIFFTAG_SUBFILETYPE, &subfile_type);
        if (!(subfile_type & FILETYPE_REDUCEDIMAGE))
            pages.push_back({directory, read_layout(file, name + " page " + std::to_string(directory))});
        if (TIFFLastDirectory(tif)) break;
        if (!TIFFReadDirectory(tif))
            throw FormatError(name + ": cannot read page " + std::to_string(directory + 1) + " (" + file.last_error() + ")");
    }
    if (pages.empty()) throw FormatError(name + ": only reduced-resolution pages, no image");
    if (!TIFFSetDirectory(tif, pages.front().directory))
        throw FormatError(name + ": cannot return to page 0 (" + file.last_error() + ")");
    return pages;
}

// The readers of both kinds share the decoding of one page region from strips or tiles; they
// differ in how slice z is found (a page of one file, or the file of a stack).
class TiffSource : public VolumeSource {
protected:
    TiffSource(VolumeInfo info, std::string name, PageLayout layout)
        : VolumeSource(std::move(info), std::move(name)), layout_(layout) {}

    /// The file holding slice z, positioned at its page, and a name for messages.
    virtual TiffFile& slice_file(std::size_t z) = 0;
    virtual std::string slice_name(std::size_t z) const = 0;

    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        const std::size_t x_dim = info_.dims[0], y_dim = info_.dims[1];
        for (std::size_t k = 0; k < depth; ++k)
            read_region(z0 + k, {0, 0, 0}, {x_dim, y_dim, 1}, out + info_.slice_voxels() * k);
    }

    // Decodes only the strips or tiles that meet the box.
    void do_read_box(const Box& box, float* out) override {
        const Dims3 size = box.size();
        for (std::size_t k = 0; k < size[2]; ++k)
            read_region(box.begin[2] + k, box.begin, box.end, out + std::uint64_t(size[0]) * size[1] * k);
    }

private:
    // Rows [begin[1], end[1]) and columns [begin[0], end[0]) of slice z into out, x fastest.
    void read_region(std::size_t z, const Dims3& begin, const Dims3& end, float* out) {
        TiffFile& file = slice_file(z);
        const std::string where = slice_name(z);
        const std::string difference = layout_difference(read_layout(file, where), layout_);
        if (!difference.empty()) throw FormatError(where + ": " + difference + " (the file changed since it was opened)");
        if (TIFFIsTiled(file.get()))
            read_tiles(file, where, begin, end, out);
        else
            read_strips(file, where, begin, end, out);
    }

    void read_strips(TiffFile& file, const std::string& where, const Dims3& begin, const Dims3& end, float* out) {
        TIFF* tif = file.get();
        const std::size_t sample = dtype_size(info_.dtype);
        const std::size_t width = info_.dims[0], height = info_.dims[1], columns = end[0] - begin[0];
        std::uint32_t rows_per_strip = 0;
        TIFFGetFieldDefaulted(tif, TIFFTAG_ROWSPERSTRIP, &rows_per_strip);
        const std::size_t strip_rows = std::clamp<std::size_t>(rows_per_strip, 1, height);
        buffer_.resize(static_cast<std::size_t>(std::max<tmsize_t>(TIFFStripSize(tif), 0)));
        for (std::size_t first = begin[1] - begin[1] % strip_rows; first < end[1]; first += strip_rows) {
            const std::size_t rows = std::min(strip_rows, height - first);
            const auto strip = static_cast<std::uint32_t>(first / strip_rows);
            const tmsize_t got = TIFFReadEncodedStrip(tif, strip, buffer_.data(), static_cast<tmsize_t>(buffer_.size()));
            if (got < 0 || static_cast<std::uint64_t>(got) < std::uint64_t(rows) * width * sample)
                throw FormatError(where + ": cannot read strip " + std::to_string(strip) + " (" +
                                  (got < 0 ? file.last_error() : "it holds " + std::to_string(got) + " bytes") + ")");
            for (std::size_t y = std::max(first, begin[1]); y < std::min(first + rows, end[1]); ++y)
                decode_samples(buffer_.data() + ((y - first) * width + begin[0]) * sample, columns, info_.dtype, false,
                               out + (y - begin[1]) * columns);
        }
    }

    void read_tiles(TiffFile& file, const std::string& where, const Dims3& begin, const Dims3& end, float* out) {
        TIFF* tif = file.get();
        const std::size_t sample = dtype_size(info_.dtype);
        const std::size_t columns = end[0] - begin[0];
        std::uint32_t tile_width = 0, tile_height = 0;
        TIFFGetField(tif, TIFFTAG_TILEWIDTH, &tile_width);
        TIFFGetField(tif, TIFFTAG_TILELENGTH, &tile_height);
        if (tile_width == 0 || tile_height == 0) throw FormatError(where + ": tiled page without TileWidth or TileLength");
        buffer_.resize(static_cast<std::size_t>(std::max<tmsize_t>(TIFFTileSize(tif), 0)));
        if (buffer_.size() < std::uint64_t(tile_width) * tile_height * sample)
            throw FormatError(where + ": tiles of " + std::to_string(buffer_.size()) + " bytes are too small for " +
                              std::to_string(tile_width) + "x" + std::to_string(tile_height) + " samples");
        for (std::size_t ty = begin[1] - begin[1] % tile_height; ty < end[1]; ty += tile_height)
            for (std::size_t tx = begin[0] - begin[0] % tile_width; tx < end[0]; tx += tile_width) {
                const auto x = static_cast<std::uint32_t>(tx), y = static_cast<std::uint32_t>(ty);
                if (TIFFReadTile(tif, buffer_.data(), x, y, 0, 0) < 0)
                    throw FormatError(where + ": cannot read the tile at (" + std::to_string(tx) + ", " +
                                      std::to_string(ty) + ") (" + file.last_error() + ")");
                const std::size_t x0 = std::max(tx, begin[0]), x1 = std::min(tx + tile_width, end[0]);
                for (std::size_t row = std::max(ty, begin[1]); row < std::min(ty + tile_height, end[1]); ++row)
                    decode_samples(buffer_.data() + ((row - ty) * tile_width + (x0 - tx)) * sample, x1 - x0, info_.dtype,
                                   false, out + (row - begin[1]) * columns + (x0 - begin[0]));
            }
    }

    PageLayout layout_;
    std::vector<unsigned char> buffer_;  // one strip or tile
};

VolumeInfo tiff_info(const PageLayout& layout, std::size_t slices, const TiffFile& first, const std::string& where) {
    VolumeInfo info;
    info.dims = {layout.width, layout.height, slices};
    info.dtype = layout_dtype(layout, where);
    info.spacing = read_spacing(first);
    info.format = "tiff";
    return info;
}

// The pages of one multi-page file; slices in any order go straight to their directory.
class TiffPagesSource final : public TiffSource {
public:
    TiffPagesSource(std::unique_ptr<TiffFile> file, std::vector<Page> pages, const std::string& name)
        : TiffSource(tiff_info(pages.front().layout, pages.size(), *file, name + " page 0"), name,
                     pages.front().layout),
          file_(std::move(file)),
          pages_(std::move(pages)),
          current_(pages_.front().directory) {}

protected:
    TiffFile& slice_file(std::size_t z) override {
        const tdir_t directory = pages_[z].directory;
        if (current_ == directory) return *file_;
        // The next directory is one read; any other is a walk from the first.
        const bool next = current_ && *current_ + 1 == directory;
        current_.reset();
        if (!(next ? TIFFReadDirectory(file_->get()) : TIFFSetDirectory(file_->get(), directory)))
            throw FormatError(slice_name(z) + ": cannot read the page (" + file_->last_error() + ")");
        current_ = directory;
        return *file_;
    }
    std::string slice_name(std::size_t z) const override { return name_ + " page " + std::to_string(pages_[z].directory); }

private:
    std::unique_ptr<TiffFile> file_;
    std::vector<Page> pages_;
    std::optional<tdir_t> current_;  // the directory libtiff is at; empty after a failed move
};

// One single-page file per slice; the file of the last slice read stays open.
class TiffStackSource final : public TiffSource {
public:
    TiffStackSource(std::vector<std::filesystem::path> files, VolumeInfo info, PageLayout layout)
        : TiffSource(std::move(info), stack_name(files), layout), files_(std::move(files)) {}

    static std::string stack_name(const std::vector<std::filesystem::path>& files) {
        return "TIFF stack " + files.front().string() + (files.size() > 1 ? " ... " + files.back().filename().string() : "") +
               " (" + std::to_string(files.size()) + " files)";
    }

protected:
    TiffFile& slice_file(std::size_t z) override {
        if (!open_ || open_index_ != z) {
            open_.reset();
            open_ = std::make_unique<TiffFile>(files_[z], "r");
            open_index_ = z;
        }
        return *open_;
    }
    std::string slice_name(std::size_t z) const override { return files_[z].string(); }

private:
    std::vector<std::filesystem::path> files_;
    std::unique_ptr<TiffFile> open_;
    std::size_t open_index_ = 0;
};

// The multi-page writer: one uncompressed page per slice, strips of about 64 KiB.
class TiffSink final : public VolumeSink {
public:
    TiffSink(const std::filesystem::path& path, const VolumeInfo& info) : VolumeSink(info, path) {
        constexpr std::uint64_t limit = std::numeric_limits<std::uint32_t>::max();
        if (info_.dims[0] > limit || info_.dims[1] > limit)
            throw InvalidArgument(path.string() + ": TIFF pages hold at most " + std::to_string(limit) +
                                  " pixels per row and column, not " + dims_to_string(info_.dims));
        const std::size_t sample = dtype_size(info_.dtype);
        row_bytes_ = info_.dims[0] * sample;
        rows_per_strip_ = std::clamp<std::size_t>((std::size_t{1} << 16) / row_bytes_, 1, info_.dims[1]);
        // Classic TIFF offsets are 32-bit: larger files are BigTIFF. The margin covers the
        // directories and strip tables (a few hundred bytes per page, 8 per strip).
        const std::uint64_t strips = info_.dims[2] * ((info_.dims[1] + rows_per_strip_ - 1) / rows_per_strip_);
        const std::uint64_t estimate = info_.bytes() + 1024 * info_.dims[2] + 16 * strips + (1 << 20);
        const std::filesystem::path temporary = reserve_temporary_file(path);
        file_ = std::make_unique<TiffFile>(temporary, estimate >= limit ? "w8l" : "wl");
        add_output(temporary, path);
    }

protected:
    void do_write_slab(std::size_t, std::size_t depth, std::span<const unsigned char> bytes) override {
        const std::size_t slice_bytes = row_bytes_ * info_.dims[1];
        for (std::size_t k = 0; k < depth; ++k) write_page(bytes.subspan(k * slice_bytes, slice_bytes));
    }

    void do_finish() override {
        TIFF* tif = file_->get();
        if (!TIFFFlush(tif)) throw IoError("cannot write " + temporary_path(0).string() + " (" + file_->last_error() + ")");
        if (::fsync(TIFFFileno(tif)) != 0)
            throw IoError("cannot flush " + temporary_path(0).string() + ": " + std::strerror(errno));
        file_->close();
    }

private:
    void write_page(std::span<const unsigned char> slice) {
        TIFF* tif = file_->get();
        const auto [bits, format] = sample_layout(info_.dtype);
        TIFFSetField(tif, TIFFTAG_SUBFILETYPE, FILETYPE_PAGE);
        TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(info_.dims[0]));
        TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(info_.dims[1]));
        TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, bits);
        TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, format);
        TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, std::uint16_t{1});
        TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
        TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
        TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_NONE);
        TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, static_cast<std::uint32_t>(rows_per_strip_));
        // Resolution is pixels per unit: the reader turns it back into spacing.
        TIFFSetField(tif, TIFFTAG_RESOLUTIONUNIT, RESUNIT_NONE);
        if (std::isfinite(1.0 / info_.spacing[0]) && info_.spacing[0] > 0)
            TIFFSetField(tif, TIFFTAG_XRESOLUTION, 1.0 / info_.spacing[0]);
        if (std::isfinite(1.0 / info_.spacing[1]) && info_.spacing[1] > 0)
            TIFFSetField(tif, TIFFTAG_YRESOLUTION, 1.0 / info_.spacing[1]);
        const std::size_t strip_bytes = rows_per_strip_ * row_bytes_;
        for (std::size_t first = 0, strip = 0; first < slice.size(); first += strip_bytes, ++strip) {
            // libtiff takes a mutable buffer (it may swap bytes in place), so the strip is copied.
            const std::size_t count = std::min(strip_bytes, slice.size() - first);
            strip_.assign(slice.begin() + static_cast<std::ptrdiff_t>(first),
                          slice.begin() + static_cast<std::ptrdiff_t>(first + count));
            if (TIFFWriteEncodedStrip(tif, static_cast<std::uint32_t>(strip), strip_.data(), static_cast<tmsize_t>(count)) !=
                static_cast<tmsize_t>(count))
                throw IoError("cannot write " + temporary_path(0).string() + " (" + file_->last_error() + ")");
        }
        if (!TIFFWriteDirectory(tif))
            throw IoError("cannot write a page directory to " + temporary_path(0).string() + " (" + file_->last_error() + ")");
    }

    static std::pair<std::uint16_t, std::uint16_t> sample_layout(DType type) {
        const auto bits = static_cast<std::uint16_t>(8 * dtype_size(type));
        if (dtype_is_float(type)) return {bits, std::uint16_t{SAMPLEFORMAT_IEEEFP}};
        const bool is_signed = type == DType::i8 || type == DType::i16 || type == DType::i32;
        return {bits, std::uint16_t(is_signed ? SAMPLEFORMAT_INT : SAMPLEFORMAT_UINT)};
    }

    std::unique_ptr<TiffFile> file_;
    std::size_t row_bytes_ = 0;
    std::size_t rows_per_strip_ = 1;
    std::vector<unsigned char> strip_;
};

}  // namespace

std::unique_ptr<VolumeSource> open_tiff(const std::filesystem::path& path, const OpenOptions& options) {
    auto file = std::make_unique<TiffFile>(path, "r");
    std::vector<Page> pages = scan_pages(*file, path.string());
    for (const Page& page : pages) {
        const std::string difference = layout_difference(page.layout, pages.front().layout);
        if (!difference.empty())
            throw FormatError(path.string() + " page " + std::to_string(page.directory) + ": " + difference + " of page " +
                              std::to_string(pages.front().directory) + "; every page of a volume must agree");
    }
    auto source = std::make_unique<TiffPagesSource>(std::move(file), std::move(pages), path.string());
    source->set_nonfinite(options.nonfinite);
    return source;
}

std::unique_ptr<VolumeSource> open_tiff_stack(std::vector<std::filesystem::path> files, const OpenOptions& options) {
    if (files.empty()) throw InvalidArgument("TIFF stack without files");
    // Every file is checked up front, so a stack that does not agree fails before any reading.
    PageLayout first;
    VolumeInfo info;
    for (std::size_t z = 0; z < files.size(); ++z) {
        TiffFile file(files[z], "r");
        const std::vector<Page> pages = scan_pages(file, files[z].string());
        if (pages.size() != 1)
            throw FormatError(files[z].string() + ": " + std::to_string(pages.size()) +
                              " pages; a TIFF stack needs one page per file (open a multi-page file on its own)");
        if (z == 0) {
            first = pages.front().layout;
            info = tiff_info(first, files.size(), file, files[0].string());
            continue;
        }
        const std::string difference = layout_difference(pages.front().layout, first);
        if (!difference.empty())
            throw FormatError(files[z].string() + " (slice " + std::to_string(z) + " of the TIFF stack): " + difference +
                              " of the first file " + files[0].string() + "; every file of a stack must agree");
    }
    auto source = std::make_unique<TiffStackSource>(std::move(files), std::move(info), first);
    source->set_nonfinite(options.nonfinite);
    return source;
}

std::unique_ptr<VolumeSink> create_tiff(const std::filesystem::path& path, const VolumeInfo& info) {
    return std::make_unique<TiffSink>(path, info);
}

}  // namespace tamr::detail
