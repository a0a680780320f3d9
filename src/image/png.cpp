#include <filesystem>
#include <unistd.h>

#include "tamr/config.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"
#include "tamr/image/image.hpp"

#if TAMR_WITH_PNG
#include <png.h>
#endif

namespace tamr {

double Image::coverage() const {
    std::size_t lit = 0;
    for (std::size_t i = 0; i < width * height; ++i)
        if (rgba[4 * i] || rgba[4 * i + 1] || rgba[4 * i + 2]) ++lit;
    return width != 0 && height != 0 ? double(lit) / double(width * height) : 0.0;
}

#if TAMR_WITH_PNG

bool png_supported() { return true; }

void write_png(const std::string& path, const Image& image) {
    if (image.rgba.size() != 4 * image.width * image.height) throw InvalidArgument("write_png: pixels do not match the size");
    std::filesystem::path temporary;
    const int fd = create_temporary_file(path, temporary);
    FILE* f = fdopen(fd, "wb");
    if (!f) {
        ::close(fd);
        std::filesystem::remove(temporary);
        throw IoError("cannot write " + temporary.string());
    }
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        std::fclose(f);
        std::filesystem::remove(temporary);
        throw IoError("libpng failed writing " + path);
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8, PNG_COLOR_TYPE_RGBA,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    for (std::size_t y = 0; y < image.height; ++y) png_write_row(png, image.rgba.data() + 4 * image.width * y);
    png_write_end(png, nullptr);
    png_destroy_write_struct(&png, &info);
    if (std::fclose(f) != 0) {
        std::filesystem::remove(temporary);
        throw IoError("cannot write " + temporary.string());
    }
    std::filesystem::rename(temporary, path);
}

Image read_png(const std::string& path) {
    if (!std::filesystem::exists(path)) throw NotFound("cannot read " + path + ": no such file");
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&png, path.c_str())) throw FormatError(path + " is not a PNG: " + png.message);
    png.format = PNG_FORMAT_RGBA;
    Image image{png.width, png.height, std::vector<std::uint8_t>(PNG_IMAGE_SIZE(png))};
    if (!png_image_finish_read(&png, nullptr, image.rgba.data(), 0, nullptr)) {
        const std::string message = png.message;
        png_image_free(&png);
        throw FormatError(path + ": " + message);
    }
    return image;
}

#else

bool png_supported() { return false; }

void write_png(const std::string& path, const Image&) {
    throw Unsupported("cannot write " + path + ": this tamr was built without PNG support (configure with -DTAMR_WITH_PNG=ON, libpng-dev)");
}

Image read_png(const std::string& path) {
    throw Unsupported("cannot read " + path + ": this tamr was built without PNG support (configure with -DTAMR_WITH_PNG=ON, libpng-dev)");
}

#endif

}  // namespace tamr
