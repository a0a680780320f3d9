#include "tamr/hierarchy/bricked_builder.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <mutex>

#include "row_ordered_sink.hpp"
#include "tamr/core/communicator.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/hierarchy/octree.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/hosvd.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/volume/block_average.hpp"

namespace tamr {

namespace {

// The slices of one level that are still needed, z in [first, first + count).
struct SliceWindow {
    Dims3 dims;
    std::size_t first = 0;
    std::vector<float> data;  // (count) slices of dims[0] * dims[1]

    std::size_t slice() const { return dims[0] * dims[1]; }
    std::size_t count() const { return data.size() / std::max<std::size_t>(1, slice()); }
    std::size_t end() const { return first + count(); }
    void append(const float* slices, std::size_t n) {
        if (n) data.insert(data.end(), slices, slices + n * slice());
    }
    void drop_below(std::size_t z) {
        if (z <= first) return;
        const std::size_t n = std::min(z - first, count());
        data.erase(data.begin(), data.begin() + static_cast<std::ptrdiff_t>(n * slice()));
        first += n;
    }
    // The size^3 block at `origin` (may leave the level: clamp to edge, a sample outside
    // repeats the nearest one), x fastest, row by row.
    void gather(const std::array<std::int64_t, 3>& origin, std::size_t size, float* out) const {
        const auto clamp = [](std::int64_t v, std::size_t n) {
            return static_cast<std::size_t>(std::clamp<std::int64_t>(v, 0, std::int64_t(n) - 1));
        };
        // The x range inside the level, and how many samples repeat on each side.
        const std::int64_t x_begin = std::max<std::int64_t>(origin[0], 0);
        const std::int64_t x_end = std::min<std::int64_t>(origin[0] + std::int64_t(size), std::int64_t(dims[0]));
        const auto before = static_cast<std::size_t>(x_begin - origin[0]);
        const auto inside = static_cast<std::size_t>(std::max<std::int64_t>(0, x_end - x_begin));
        for (std::size_t z = 0; z < size; ++z)
            for (std::size_t y = 0; y < size; ++y) {
                const std::size_t cy = clamp(origin[1] + std::int64_t(y), dims[1]);
                const std::size_t cz = clamp(origin[2] + std::int64_t(z), dims[2]);
                const float* row = data.data() + dims[0] * (cy + dims[1] * (cz - first));
                float* o = out + size * (y + size * z);
                std::fill(o, o + before, row[0]);
                std::copy_n(row + x_begin, inside, o + before);
                std::fill(o + before + inside, o + size, row[dims[0] - 1]);
            }
    }
};

class Builder {
public:
    Builder(VolumeSource& source, BrickSink& sink, const BrickedBuildOptions& o)
        : source_(source), options_(o), octree_(source.dims(), o.inner, o.border), writer_(&sink) {
        if (std::isnan(o.step.step) || o.step.step < 0)
            throw InvalidArgument("quantization step " + std::to_string(o.step.step) + " is neither 0 (fixed ranks) nor positive");
        if (coded() && (!std::isfinite(o.step.step) || !(o.level_step_growth >= 1 && o.level_step_growth <= 16) || !(o.step.factor_scale > 0) || !(o.step.deadzone >= 0 && o.step.deadzone < 0.5)))
            throw InvalidArgument("quantization step " + std::to_string(o.step.step) + " is not finite");
        if (!coded() && (o.rank < 1 || o.rank > octree_.brick_size()))
            throw InvalidArgument("rank " + std::to_string(o.rank) + " outside [1, " + std::to_string(octree_.brick_size()) + "] (the brick size)");
        // A parent slice averages two slices of one row: an odd row would pair slices across rows.
        if (octree_.level_count() > 1 && o.inner % 2)
            throw InvalidArgument("brick inner edge " + std::to_string(o.inner) + " is odd: model 1 averages slices in pairs, give an even edge");
        for (std::size_t l = 0; l < octree_.level_count(); ++l) {
            SliceWindow w;
            w.dims = octree_.level_dims(l);
            windows_.push_back(std::move(w));
            next_row_.push_back(0);
            report_.bricks_per_level.push_back(octree_.brick_count(l));
            report_.constant_per_level.push_back(0);
        }
        constants_ = std::vector<std::atomic<std::uint64_t>>(octree_.level_count());
        row_errors_.assign(octree_.grid(0)[2], 0.0);
        progress_total_ = octree_.total_bricks();
    }

    BuildReport run() {
        Stopwatch total;
        const Dims3 d = source_.dims();
        const std::size_t chunk = std::max<std::size_t>(1, options_.inner);
        const std::size_t slice = d[0] * d[1];
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        SliceWindow& w = windows_[0];
        for (std::size_t z = 0; z < d[2]; z += chunk) {
            const std::size_t n = std::min(chunk, d[2] - z);
            {
                // Straight into the level-0 window: no staging copy of the slab.
                ScopedPhase p(&report_.times, "read");
                const std::size_t at = w.data.size();
                w.data.resize(at + slice * n);
                source_.read_slab(z, n, std::span(w.data).subspan(at));
                const auto [mn, mx] = std::minmax_element(w.data.begin() + static_cast<std::ptrdiff_t>(at), w.data.end());
                lo = std::min(lo, double(*mn));
                hi = std::max(hi, double(*mx));
            }
            bytes_read_ += slice * n * dtype_size(source_.info().dtype);
            feed(0, nullptr, 0);
        }
        for (std::size_t l = 0; l < octree_.level_count(); ++l)
            if (next_row_[l] != octree_.grid(l)[2]) throw Error("bricked build: level " + std::to_string(l) + " was not completed");
        report_.range = {lo, hi};
        writer_->set_range(report_.range);
        for (std::size_t l = 0; l < octree_.level_count(); ++l) report_.constant_per_level[l] = constants_[l].load();
        finish_report(total);
        return report_;
    }

    // Distributed (issue 18, docs/cluster.md): level by level, this rank builds the rows
    // [a, b) of each level that partition() gives it. Level 0 reads its z-slab of the source
    // (with the borders' overlap); each row's averaged reconstruction goes to a spool of the
    // next level; before a level starts the ranks exchange the slices their neighbours' rows
    // need, so every brick sees exactly the samples of the single-process build.
    BuildReport run_distributed(Communicator& comm) {
        Stopwatch total;
        const std::size_t levels = octree_.level_count();
        const int ranks = comm.size(), me = comm.rank();
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        spools_.resize(levels);
        progress_total_ = 0;
        for (std::size_t l = 0; l < levels; ++l) {
            const auto [a, b] = partition(octree_.grid(l)[2], ranks, me);
            progress_total_ += std::uint64_t(b - a) * octree_.grid(l)[0] * octree_.grid(l)[1];
        }
        for (std::size_t l = 0; l < levels; ++l) {
            const std::size_t rows = octree_.grid(l)[2];
            const auto [a, b] = partition(rows, ranks, me);
            next_row_[l] = a;
            SliceWindow& w = windows_[l];
            const auto [need_begin, need_end] = needed_slices(l, a, b);
            w.first = need_begin;
            if (l == 0) {
                const std::size_t slice = w.slice(), chunk = std::max<std::size_t>(1, options_.inner);
                for (std::size_t z = need_begin; z < need_end; z += chunk) {
                    const std::size_t n = std::min(chunk, need_end - z);
                    {
                        ScopedPhase p(&report_.times, "read");
                        const std::size_t at = w.data.size();
                        w.data.resize(at + slice * n);
                        source_.read_slab(z, n, std::span(w.data).subspan(at));
                        const auto [mn, mx] = std::minmax_element(w.data.begin() + static_cast<std::ptrdiff_t>(at), w.data.end());
                        lo = std::min(lo, double(*mn));
                        hi = std::max(hi, double(*mx));
                    }
                    bytes_read_ += slice * n * dtype_size(source_.info().dtype);
                    feed_rows(0, b);
                }
            } else {
                stream_exchanged(comm, l, a, b);
            }
            if (next_row_[l] != b) throw Error("distributed bricked build: level " + std::to_string(l) + " rows were not completed");
            w.data.clear();
            w.data.shrink_to_fit();
        }
        double range[2] = {lo, -hi};
        comm.min(range);
        report_.range = {range[0], -range[1]};
        writer_->set_range(report_.range);
        std::vector<std::uint64_t> counts(levels + 2);
        for (std::size_t l = 0; l < levels; ++l) counts[l] = constants_[l].load();
        counts[levels] = payload_bytes_.load();
        counts[levels + 1] = rank_sum_.load();
        comm.sum(counts);
        for (std::size_t l = 0; l < levels; ++l) constants_[l] = counts[l];
        payload_bytes_ = counts[levels];
        rank_sum_ = counts[levels + 1];
        // Each row's error has one owner: the sum is exact, then added in row order as one process does.
        comm.sum(row_errors_);
        finish_report(total);
        return report_;
    }

private:
    void finish_report(const Stopwatch& total) {
        for (std::size_t l = 0; l < octree_.level_count(); ++l) report_.constant_per_level[l] = constants_[l].load();
        report_.payload_bytes = payload_bytes_.load();
        report_.level0_squared_error = 0;
        for (double e : row_errors_) report_.level0_squared_error += e;
        report_.rank_sum = rank_sum_.load();
        report_.source_voxels = source_.info().voxels();
        report_.times.add("decompose", thread_seconds_[0]);
        report_.times.add("encode", thread_seconds_[1]);
        report_.times.add("reconstruct", thread_seconds_[2]);
        report_.times.add("total", total.seconds());
    }

    // Rows [a, b) of `rows` for rank `me` of `ranks`: contiguous, in rank order, balanced.
    static std::pair<std::size_t, std::size_t> partition(std::size_t rows, int ranks, int me) {
        return {rows * std::size_t(me) / std::size_t(ranks), rows * std::size_t(me + 1) / std::size_t(ranks)};
    }
    // The slices of level l that rows [a, b) read, borders included.
    std::pair<std::size_t, std::size_t> needed_slices(std::size_t l, std::size_t a, std::size_t b) const {
        if (a >= b) return {0, 0};
        const std::size_t inner = options_.inner, border = options_.border, depth = octree_.level_dims(l)[2];
        return {a * inner > border ? a * inner - border : 0, std::min(depth, b * inner + border)};
    }
    // The slices of level l (>= 1) that rows [a, b) of level l - 1 produce.
    std::pair<std::size_t, std::size_t> produced_slices(std::size_t l, std::size_t a, std::size_t b) const {
        const std::size_t half = options_.inner / 2, depth = octree_.level_dims(l)[2];
        return {std::min(depth, a * half), std::min(depth, b * half)};
    }

    // Level l >= 1: the exchange of spooled slices, then its rows [a, b) as they fill.
    void stream_exchanged(Communicator& comm, std::size_t l, std::size_t a, std::size_t b) {
        const int ranks = comm.size(), me = comm.rank();
        SliceWindow& w = windows_[l];
        const std::size_t slice = w.slice(), bytes = slice * sizeof(float);
        const std::size_t parent_rows = octree_.grid(l - 1)[2];
        const auto mine = produced_slices(l, partition(parent_rows, ranks, me).first, partition(parent_rows, ranks, me).second);
        const auto overlap = [](std::pair<std::size_t, std::size_t> x, std::pair<std::size_t, std::size_t> y) {
            const std::size_t begin = std::max(x.first, y.first), end = std::min(x.second, y.second);
            return std::pair{begin, std::max(begin, end)};
        };
        const auto group = static_cast<std::size_t>(ranks);
        std::vector<std::vector<float>> outgoing(group), incoming(group);
        std::vector<std::span<const unsigned char>> send(group);
        std::vector<std::span<unsigned char>> receive(group);
        std::vector<std::pair<std::size_t, std::size_t>> from(group);
        Spool& spool = spools_[l];
        for (int q = 0; q < ranks; ++q) {
            const auto [qa, qb] = partition(octree_.grid(l)[2], ranks, q);
            const auto piece = overlap(mine, needed_slices(l, qa, qb));
            if (q != me && piece.second > piece.first) {
                outgoing[std::size_t(q)].resize((piece.second - piece.first) * slice);
                spool.read(piece.first - mine.first, piece.second - piece.first, slice, outgoing[std::size_t(q)].data());
            }
            send[std::size_t(q)] = {reinterpret_cast<const unsigned char*>(outgoing[std::size_t(q)].data()),
                                    outgoing[std::size_t(q)].size() * sizeof(float)};
            const auto [pa, pb] = partition(parent_rows, ranks, q);
            from[std::size_t(q)] = overlap(produced_slices(l, pa, pb), needed_slices(l, a, b));
            if (q != me) {
                incoming[std::size_t(q)].resize((from[std::size_t(q)].second - from[std::size_t(q)].first) * slice);
                receive[std::size_t(q)] = std::span(reinterpret_cast<unsigned char*>(incoming[std::size_t(q)].data()),
                                                    incoming[std::size_t(q)].size() * sizeof(float));
            }
        }
        comm.exchange(send, receive);
        // The needed slices, lowest first: each rank's produced range follows the previous one's.
        for (int q = 0; q < ranks; ++q) {
            const auto [begin, end] = from[std::size_t(q)];
            for (std::size_t z = begin; z < end;) {
                const std::size_t n = std::min<std::size_t>(end - z, std::max<std::size_t>(1, options_.inner));
                const std::size_t at = w.data.size();
                w.data.resize(at + n * slice);
                if (q == me)
                    spool.read(z - mine.first, n, slice, w.data.data() + at);
                else
                    std::memcpy(w.data.data() + at, incoming[std::size_t(q)].data() + (z - begin) * slice, n * bytes);
                z += n;
                feed_rows(l, b);
            }
        }
        spool.close();
    }

    // Processes the rows of level l up to `end` whose slices the window holds.
    void feed_rows(std::size_t level, std::size_t end) {
        SliceWindow& w = windows_[level];
        const std::size_t inner = options_.inner, border = options_.border;
        while (next_row_[level] < end) {
            const std::size_t row = next_row_[level];
            const std::size_t need = std::min(w.dims[2], (row + 1) * inner + border);
            if (w.end() < need) break;
            process_row(level, row);
            ++next_row_[level];
            const std::size_t keep = (row + 1) * inner >= border ? (row + 1) * inner - border : 0;
            w.drop_below(keep);
        }
    }

    // The slices one rank produces for a level it builds later (distributed builds): a
    // temporary file of its own, gone when closed (or when the process dies).
    struct Spool {
        std::FILE* file = nullptr;
        ~Spool() { close(); }
        void close() {
            if (file) std::fclose(file);
            file = nullptr;
        }
        void append(const float* data, std::size_t count) {
            if (!file && !(file = std::tmpfile())) throw IoError(std::string("cannot create a temporary file: ") + std::strerror(errno));
            if (std::fseek(file, 0, SEEK_END) != 0 || std::fwrite(data, sizeof(float), count, file) != count)
                throw IoError(std::string("cannot write a temporary file: ") + std::strerror(errno));
        }
        void read(std::size_t first, std::size_t n, std::size_t slice, float* out) {
            const auto offset = static_cast<long>(first * slice * sizeof(float));
            if (!file || std::fseek(file, offset, SEEK_SET) != 0 || std::fread(out, sizeof(float), n * slice, file) != n * slice)
                throw IoError("cannot read back a temporary file of the distributed build");
        }
    };

    // Where a row's averaged reconstruction goes: the next level's window (one process) or spool.
    void emit(std::size_t level, const float* slices, std::size_t n) {
        if (spools_.empty())
            feed(level, slices, n);
        else
            spools_[level].append(slices, n * windows_[level].slice());
    }

    bool coded() const { return options_.step.step > 0; }

    // A coded brick (rate–distortion mode): full-rank HOSVD, one core step, entropy coded.
    // Returns false when the brick is constant to within the step (its mean is then `mean`).
    bool encode_coded_brick(const BrickId& id, const Tensor<float>& brick, Tensor<float>* back, double& seconds_decompose,
                            double& seconds_encode, double& seconds_reconstruct, float& mean) {
        double sum = 0, squares = 0;
        for (float v : brick.values()) sum += v;
        const double n = double(brick.numel());
        mean = float(sum / n);
        for (float v : brick.values()) squares += (double(v) - mean) * (double(v) - mean);
        StepQuantization quantization = options_.step;
        quantization.step *= std::pow(options_.level_step_growth, double(id.level));
        const double step = quantization.step;
        if (squares / n <= step * step / 12) return false;
        Stopwatch watch;
        // HOEIGS at full rank: the factors only rotate the brick, the step decides what is kept.
        const std::size_t size = octree_.brick_size();
        const std::vector<std::size_t> full(3, size);
        const TuckerModel<float> model = hosvd<float>(brick.view(), full, ModeSolver::eig);
        seconds_decompose += watch.seconds();
        watch.restart();
        const QuantizedTucker q = quantize_with_step(model, quantization);
        if (q.ranks[0] == 0) return false;
        const auto edge = static_cast<std::uint32_t>(size);
        const auto payload = encode_coded(q, float(step), {edge, edge, edge});
        const std::uint32_t rank = *std::max_element(q.ranks.begin(), q.ranks.end());
        ordered_.add_brick(id, payload, rank);
        payload_bytes_ += payload.size();
        rank_sum_ += rank;
        seconds_encode += watch.seconds();
        watch.restart();
        *back = reconstruct(BrickPayload::parse(payload).model());
        seconds_reconstruct += watch.seconds();
        return true;
    }

    // Level 0: the squared error of the brick's inner voxels as extraction writes them.
    double inner_squared_error(const BrickId& id, const Tensor<float>& original, const Tensor<float>& back) const {
        const Box box = octree_.inner_box(id);
        const std::size_t border = options_.border;
        const DType type = source_.info().dtype;
        double sum = 0;
        for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
            for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) {
                    const std::size_t i = x - box.begin[0] + border, j = y - box.begin[1] + border, k = z - box.begin[2] + border;
                    const double e = as_sample(back(i, j, k), type) - double(original(i, j, k));
                    sum += e * e;
                }
        return sum;
    }

    void feed(std::size_t level, const float* slices, std::size_t n) {
        SliceWindow& w = windows_[level];
        w.append(slices, n);
        const std::size_t inner = options_.inner, border = options_.border;
        while (next_row_[level] < octree_.grid(level)[2]) {
            const std::size_t row = next_row_[level];
            const std::size_t need = std::min(w.dims[2], (row + 1) * inner + border);
            if (w.end() < need) break;
            process_row(level, row);
            ++next_row_[level];
            const std::size_t keep = (row + 1) * inner >= border ? (row + 1) * inner - border : 0;
            w.drop_below(keep);
        }
    }

    void process_row(std::size_t level, std::size_t row) {
        const SliceWindow& w = windows_[level];
        const auto& grid = octree_.grid(level);
        const std::size_t inner = options_.inner, size = octree_.brick_size();
        const std::size_t z0 = row * inner, depth = std::min(inner, w.dims[2] - z0);
        const bool root = level + 1 == octree_.level_count();
        // The reconstructed inner slices of this row, for the parent level.
        std::vector<float> reconstructed(root ? 0 : w.dims[0] * w.dims[1] * depth);
        const std::size_t count = std::size_t(grid[0]) * grid[1];
        // Level 0's squared errors by brick, summed in position order: the same total whatever
        // the threads or ranks.
        std::vector<double> brick_errors(level == 0 ? count : 0);
        {
            ScopedBlasThreads single(1);
            default_thread_pool().parallel_for(count, [&](std::size_t b) {
                BrickId id;
                id.level = static_cast<std::uint32_t>(level);
                id.position = {static_cast<std::uint32_t>(b % grid[0]), static_cast<std::uint32_t>(b / grid[0]),
                               static_cast<std::uint32_t>(row)};
                const auto origin = octree_.stored_origin(id);
                Tensor<float> brick(Shape{size, size, size}, uninitialized);
                w.gather(origin, size, brick.data());
                const auto [lo, hi] = std::minmax_element(brick.data(), brick.data() + brick.numel());
                const float mn = *lo, mx = *hi;
                Tensor<float> back;
                float mean = mn;
                double seconds[3] = {0, 0, 0};
                const bool needs_back = !root || level == 0;
                if (coded() && (mn == mx || !encode_coded_brick(id, brick, &back, seconds[0], seconds[1], seconds[2], mean))) {
                    ordered_.add_constant_brick(id, mean);
                    constants_[level]++;
                    if (needs_back) back = Tensor<float>(Shape{size, size, size}), back.fill(mean);
                } else if (coded()) {
                    std::lock_guard lock(progress_mutex_);
                    for (int t = 0; t < 3; ++t) thread_seconds_[t] += seconds[t];
                } else if (mn == mx) {
                    // An empty (constant) brick: the value, no coefficients.
                    ordered_.add_constant_brick(id, mn);
                    constants_[level]++;
                    if (needs_back) back = Tensor<float>(Shape{size, size, size}), back.fill(mn);
                } else {
                    HooiOptions h;
                    h.max_iterations = options_.hooi_iterations;
                    h.init = Init::hosvd;
                    Stopwatch watch;
                    const TuckerModel<float> model =
                        hooi<float>(brick.view(), std::vector<std::size_t>(3, options_.rank), h).model;
                    const double decompose = watch.seconds();
                    watch.restart();
                    const auto payload = encode_brick(model, options_.quantization, options_.payload);
                    ordered_.add_brick(id, payload, static_cast<std::uint32_t>(options_.rank));
                    payload_bytes_ += payload.size();
                    rank_sum_ += options_.rank;
                    const double encode = watch.seconds();
                    watch.restart();
                    if (needs_back) back = reconstruct(BrickPayload::parse(payload).model());
                    std::lock_guard lock(progress_mutex_);
                    thread_seconds_[0] += decompose;
                    thread_seconds_[1] += encode;
                    thread_seconds_[2] += watch.seconds();
                }
                if (level == 0) brick_errors[b] = inner_squared_error(id, brick, back);
                if (!root) {
                    // The inner part goes to this row's slab of reconstructed slices.
                    const Box box = octree_.inner_box(id);
                    const std::size_t border = options_.border;
                    for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
                        for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                            for (std::size_t x = box.begin[0]; x < box.end[0]; ++x)
                                reconstructed[x + w.dims[0] * (y + w.dims[1] * (z - z0))] =
                                    back(x - box.begin[0] + border, y - box.begin[1] + border, z - box.begin[2] + border);
                }
                // Counted under the lock that reports: the counts a callback sees only grow.
                std::lock_guard lock(progress_mutex_);
                const std::uint64_t done = ++bricks_done_;
                if (options_.progress) options_.progress(done, progress_total_, bytes_read_);
            });
        }
        ordered_.flush();
        for (double e : brick_errors) row_errors_[row] += e;
        if (root) return;
        // Level + 1 from 2x2x2 averages of the reconstruction (Sec. 4.2), odd edges averaged alone.
        const Dims3& pd = octree_.level_dims(level + 1);
        const std::size_t parent_depth = (depth + 1) / 2;
        std::vector<float> parent(pd[0] * pd[1] * parent_depth);
        std::vector<const float*> slices(depth);
        for (std::size_t z = 0; z < depth; ++z) slices[z] = reconstructed.data() + w.dims[0] * w.dims[1] * z;
        block_average(slices, w.dims[0], w.dims[1], 2, parent);
        emit(level + 1, parent.data(), parent_depth);
    }

    VolumeSource& source_;
    BrickedBuildOptions options_;
    Octree octree_;
    BrickSink* writer_;
    detail::RowOrderedSink ordered_{*writer_};
    std::atomic<std::uint64_t> payload_bytes_{0};
    std::atomic<std::uint64_t> rank_sum_{0};
    std::uint64_t progress_total_ = 0;  // the bricks this process builds
    std::vector<double> row_errors_;  // level 0's squared error by row
    std::vector<Spool> spools_;       // distributed builds: the next levels' slices
    double thread_seconds_[3] = {0, 0, 0};
    std::vector<SliceWindow> windows_;
    std::vector<std::size_t> next_row_;
    std::vector<std::atomic<std::uint64_t>> constants_;
    std::atomic<std::uint64_t> bricks_done_{0};
    std::uint64_t bytes_read_ = 0;
    std::mutex progress_mutex_;
    BuildReport report_;
};

}  // namespace

BuildReport build_bricked(VolumeSource& source, BrickSink& sink, const BrickedBuildOptions& options) {
    Builder builder(source, sink, options);
    return options.communicator ? builder.run_distributed(*options.communicator) : builder.run();
}

std::vector<RowId> bricked_row_order(const Octree& octree) {
    // The single-process builder's order (Builder::feed): level 0 in slabs of `inner` slices,
    // a row as soon as its slices (borders included) are in, its parent slices passed up at once.
    const std::size_t levels = octree.level_count(), inner = octree.inner(), border = octree.border();
    std::vector<std::size_t> end(levels, 0), next(levels, 0);
    std::vector<RowId> order;
    std::function<void(std::size_t, std::size_t)> feed = [&](std::size_t l, std::size_t n) {
        end[l] += n;
        const std::size_t depth = octree.level_dims(l)[2];
        while (next[l] < octree.grid(l)[2]) {
            const std::size_t row = next[l];
            if (end[l] < std::min(depth, (row + 1) * inner + border)) break;
            order.push_back({static_cast<std::uint32_t>(l), static_cast<std::uint32_t>(row)});
            if (l + 1 < levels) feed(l + 1, (std::min(inner, depth - row * inner) + 1) / 2);
            ++next[l];
        }
    };
    const std::size_t depth = octree.dims()[2];
    for (std::size_t z = 0; z < depth; z += inner) feed(0, std::min(inner, depth - z));
    return order;
}

}  // namespace tamr
