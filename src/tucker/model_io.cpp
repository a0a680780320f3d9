#include "tamr/tucker/model_io.hpp"

#include <bit>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"

namespace tamr {

static_assert(std::endian::native == std::endian::little, "tamr model files assume a little-endian host");

namespace {

constexpr char kMagic[8] = {'T', 'A', 'M', 'R', 'M', 'D', 'L', '\n'};
constexpr std::uint32_t kVersion = 1;
constexpr std::uint64_t kMaxElements = std::uint64_t{1} << 40;

// FNV-1a, 64 bit, over the bytes before the checksum field.
std::uint64_t fnv1a(const unsigned char* data, std::size_t size) {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (std::size_t i = 0; i < size; ++i) {
        h ^= data[i];
        h *= 0x100000001b3ull;
    }
    return h;
}

class Writer {
public:
    template <class V>
    void put(V value) {
        const auto* p = reinterpret_cast<const unsigned char*>(&value);
        bytes_.insert(bytes_.end(), p, p + sizeof(V));
    }
    void put_floats(const float* data, std::size_t count) {
        const auto* p = reinterpret_cast<const unsigned char*>(data);
        bytes_.insert(bytes_.end(), p, p + count * sizeof(float));
    }
    std::vector<unsigned char>& bytes() { return bytes_; }

private:
    std::vector<unsigned char> bytes_;
};

class Reader {
public:
    Reader(const std::vector<unsigned char>& bytes, std::string file) : bytes_(bytes), file_(std::move(file)) {}
    template <class V>
    V get(const char* field) {
        need(sizeof(V), field);
        V value;
        std::memcpy(&value, bytes_.data() + offset_, sizeof(V));
        offset_ += sizeof(V);
        return value;
    }
    void get_floats(float* out, std::size_t count, const char* field) {
        need(count * sizeof(float), field);
        std::memcpy(out, bytes_.data() + offset_, count * sizeof(float));
        offset_ += count * sizeof(float);
    }
    std::size_t offset() const { return offset_; }
    [[noreturn]] void fail(const std::string& what) const {
        throw FormatError(file_ + ": " + what + " (at byte " + std::to_string(offset_) + ")");
    }

private:
    void need(std::size_t size, const char* field) const {
        if (bytes_.size() - offset_ < size)
            fail(std::string("file ends inside ") + field + ", " + std::to_string(bytes_.size()) +
                 " bytes in all");
    }
    const std::vector<unsigned char>& bytes_;
    std::string file_;
    std::size_t offset_ = 0;
};

std::vector<std::size_t> model_dims(const ModelFile& m) {
    const Shape s = m.kind == ModelKind::tucker ? m.tucker.dims() : m.cp.dims();
    return {s.dims().begin(), s.dims().end()};
}

}  // namespace

void write_model(const std::filesystem::path& path, const ModelFile& model) {
    if (model.kind == ModelKind::tucker)
        model.tucker.validate();
    else
        model.cp.validate();
    Writer w;
    for (char c : kMagic) w.put(c);
    w.put(kVersion);
    w.put(static_cast<std::uint8_t>(model.kind));
    w.put(std::uint8_t{4});  // bytes per coefficient: float32
    w.put(static_cast<std::uint8_t>(model.source_type));
    w.put(std::uint8_t{0});
    const auto dims = model_dims(model);
    w.put(static_cast<std::uint32_t>(dims.size()));
    w.put(model.value_min);
    w.put(model.value_max);
    for (auto d : dims) w.put(static_cast<std::uint64_t>(d));
    if (model.kind == ModelKind::tucker) {
        for (std::size_t n = 0; n < dims.size(); ++n)
            w.put(static_cast<std::uint64_t>(model.tucker.core.dim(n)));
        for (const auto& u : model.tucker.factors) w.put_floats(u.data(), u.numel());
        w.put_floats(model.tucker.core.data(), model.tucker.core.numel());
    } else {
        w.put(static_cast<std::uint64_t>(model.cp.rank()));
        w.put_floats(model.cp.lambda.data(), model.cp.lambda.size());
        for (const auto& u : model.cp.factors) w.put_floats(u.data(), u.numel());
    }
    w.put(fnv1a(w.bytes().data(), w.bytes().size()));

    const std::filesystem::path temporary = reserve_temporary_file(path);
    {
        std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
        if (!out) throw IoError("cannot create " + temporary.string());
        out.write(reinterpret_cast<const char*>(w.bytes().data()),
                  static_cast<std::streamsize>(w.bytes().size()));
        out.flush();
        if (!out) {
            std::error_code ignored;
            std::filesystem::remove(temporary, ignored);
            throw IoError("cannot write " + temporary.string() + " (disk full?)");
        }
    }
    std::error_code ec;
    std::filesystem::rename(temporary, path, ec);
    if (ec) throw IoError("cannot rename " + temporary.string() + " to " + path.string() + ": " + ec.message());
}

ModelFile read_model(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError("cannot open model file " + path.string());
    std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    Reader r(bytes, path.string());
    for (char c : kMagic)
        if (r.get<char>("magic") != c) r.fail("not a tamr model file (bad magic)");
    const auto version = r.get<std::uint32_t>("version");
    if (version != kVersion)
        r.fail("model format version " + std::to_string(version) + ", this tamr reads version " +
               std::to_string(kVersion));
    ModelFile m;
    const auto kind = r.get<std::uint8_t>("kind");
    if (kind != 1 && kind != 2) r.fail("unknown model kind " + std::to_string(kind));
    m.kind = static_cast<ModelKind>(kind);
    const auto coefficient_bytes = r.get<std::uint8_t>("coefficient size");
    if (coefficient_bytes != 4) r.fail("coefficient size " + std::to_string(coefficient_bytes) + ", expected 4");
    const auto source = r.get<std::uint8_t>("source type");
    if (source > static_cast<std::uint8_t>(DType::f64)) r.fail("unknown source type " + std::to_string(source));
    m.source_type = static_cast<DType>(source);
    r.get<std::uint8_t>("reserved");
    const auto order = r.get<std::uint32_t>("order");
    if (order < 1 || order > kMaxOrder) r.fail("order " + std::to_string(order) + " outside [1, 8]");
    m.value_min = r.get<double>("value_min");
    m.value_max = r.get<double>("value_max");
    std::vector<std::size_t> dims(order);
    std::uint64_t elements = 1;
    for (auto& d : dims) {
        const auto v = r.get<std::uint64_t>("dims");
        if (v == 0 || v > kMaxElements) r.fail("dim " + std::to_string(v) + " is zero or too large");
        d = v;
        elements *= v;
        if (elements > kMaxElements) r.fail("dims describe more than 2^40 elements");
    }
    std::uint64_t coefficients = 0;
    std::vector<std::size_t> ranks(order);
    if (m.kind == ModelKind::tucker) {
        std::uint64_t core = 1;
        for (std::size_t n = 0; n < order; ++n) {
            const auto v = r.get<std::uint64_t>("ranks");
            if (v == 0 || v > dims[n])
                r.fail("rank " + std::to_string(v) + " of mode " + std::to_string(n + 1) +
                       " outside [1, " + std::to_string(dims[n]) + "]");
            if (4.0 * static_cast<double>(dims[n]) * static_cast<double>(v) > static_cast<double>(bytes.size()))
                r.fail("file of " + std::to_string(bytes.size()) + " bytes is too small for its dims and ranks");
            ranks[n] = v;
            core *= v;
            coefficients += dims[n] * v;
        }
        coefficients += core;
    } else {
        const auto v = r.get<std::uint64_t>("rank");
        if (v == 0 || v > kMaxElements) r.fail("CP rank " + std::to_string(v) + " is zero or too large");
        for (auto d : dims)
            if (4.0 * static_cast<double>(d) * static_cast<double>(v) > static_cast<double>(bytes.size()))
                r.fail("file of " + std::to_string(bytes.size()) + " bytes is too small for its dims and rank");
        std::fill(ranks.begin(), ranks.end(), v);
        coefficients = v;
        for (auto d : dims) coefficients += d * v;
    }
    const std::uint64_t expected = r.offset() + coefficients * 4 + 8;
    if (bytes.size() != expected)
        r.fail("file has " + std::to_string(bytes.size()) + " bytes, dims and ranks need " +
               std::to_string(expected));
    if (m.kind == ModelKind::tucker) {
        for (std::size_t n = 0; n < order; ++n) {
            Tensor<float> u(Shape{dims[n], ranks[n]});
            r.get_floats(u.data(), u.numel(), "factor matrices");
            m.tucker.factors.push_back(std::move(u));
        }
        m.tucker.core = Tensor<float>(Shape(ranks));
        r.get_floats(m.tucker.core.data(), m.tucker.core.numel(), "core");
    } else {
        m.cp.lambda.resize(ranks[0]);
        r.get_floats(m.cp.lambda.data(), ranks[0], "lambda");
        for (std::size_t n = 0; n < order; ++n) {
            Tensor<float> u(Shape{dims[n], ranks[n]});
            r.get_floats(u.data(), u.numel(), "factor matrices");
            m.cp.factors.push_back(std::move(u));
        }
    }
    const std::size_t covered = r.offset();
    const auto checksum = r.get<std::uint64_t>("checksum");
    if (checksum != fnv1a(bytes.data(), covered)) r.fail("checksum mismatch: the file is corrupt");
    return m;
}

}  // namespace tamr
