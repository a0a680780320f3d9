#pragma once
// The GPU brick cache (Sec. 7.4): decoded bricks live in the slots of one 3D texture, the
// atlas, each slot a stored brick with its border (the apron that lets trilinear samples cross
// the brick's inner edge). SlotCache is the bookkeeping, free of GL so it can be tested alone:
// which brick (node and rank) sits in which slot, least-recently-used replacement, and slots
// in use by the current frame never given away. BrickAtlas adds the texture, sized by a GPU
// memory budget.
#include <array>
#include <cstddef>
#include <cstdint>
#include <list>
#include <optional>
#include <unordered_map>
#include <vector>

namespace tamr {

class SlotCache {
public:
    /// Throws InvalidArgument for zero slots.
    explicit SlotCache(std::size_t slots);

    /// A key per decoded brick: the node id and the rank it was decoded at.
    static std::uint64_t key(std::uint64_t node, std::uint32_t rank) { return (node << 16) | rank; }
    static std::uint64_t node_of(std::uint64_t key) { return key >> 16; }

    /// Starts a frame: the slots touched from now on are this frame's.
    void begin_frame() { ++frame_; }
    std::optional<std::uint32_t> find(std::uint64_t key) const;
    /// Any slot holding `node`, the highest rank first (a stand-in while the wanted rank loads).
    std::optional<std::uint32_t> find_node(std::uint64_t node) const;
    /// Marks a slot used by this frame and most recently used.
    void touch(std::uint32_t slot);
    /// A slot for `key` (which must not be resident): a free one, else the least recently used
    /// slot not used by this frame, whose brick is dropped. None when every slot is this
    /// frame's. The slot counts as used by this frame.
    std::optional<std::uint32_t> allocate(std::uint64_t key);
    /// The key in a slot, none when free.
    std::optional<std::uint64_t> key_in(std::uint32_t slot) const;
    /// Forgets every brick.
    void clear();

    std::size_t size() const { return slots_.size(); }
    std::size_t used() const { return map_.size(); }
    /// Slots touched or allocated in the current frame.
    std::size_t used_this_frame() const;

private:
    struct Slot {
        std::optional<std::uint64_t> key;
        std::uint64_t frame = 0;
        std::list<std::uint32_t>::iterator lru;  // position in lru_ (front: least recent)
    };
    std::vector<Slot> slots_;
    std::list<std::uint32_t> lru_;
    std::unordered_map<std::uint64_t, std::uint32_t> map_;
    std::unordered_multimap<std::uint64_t, std::uint32_t> by_node_;
    std::uint64_t frame_ = 1;
};

/// The atlas texture (GL_R16: values normalized to [0, 1] over the volume's range, 2 bytes a
/// voxel) with `slot_size`^3 slots, as many as `budget_bytes` holds within the GL's largest 3D
/// texture. Needs a current GL 4.5 context.
class BrickAtlas {
public:
    /// Throws InvalidArgument when the budget holds fewer than `min_slots` slots, Error when GL
    /// refuses the texture.
    BrickAtlas(std::size_t slot_size, std::size_t budget_bytes, std::size_t min_slots = 1);
    ~BrickAtlas();
    BrickAtlas(const BrickAtlas&) = delete;
    BrickAtlas& operator=(const BrickAtlas&) = delete;

    unsigned texture() const { return texture_; }
    std::size_t slot_size() const { return slot_size_; }
    const std::array<std::size_t, 3>& slots_per_axis() const { return per_axis_; }
    /// The slot's grid coordinates in the atlas (multiply by slot_size for texels).
    std::array<std::uint32_t, 3> slot_position(std::uint32_t slot) const;
    std::size_t bytes() const;
    SlotCache& cache() { return cache_; }
    const SlotCache& cache() const { return cache_; }

    /// Writes a decoded brick (slot_size^3 16-bit values, x fastest) into a slot.
    void write(std::uint32_t slot, const std::uint16_t* voxels);
    /// Fills a slot with one normalized value (a constant brick).
    void fill(std::uint32_t slot, std::uint16_t value);
    /// Copies the box of `extent` texels at `from_offset` in slot `from` to `to_offset` in slot
    /// `to` (offsets within a slot; two different slots). Used to stitch aprons.
    void copy(std::uint32_t from, const std::array<std::size_t, 3>& from_offset, std::uint32_t to,
              const std::array<std::size_t, 3>& to_offset, const std::array<std::size_t, 3>& extent);

private:
    std::size_t slot_size_;
    std::array<std::size_t, 3> per_axis_{0, 0, 0};
    unsigned texture_ = 0;
    SlotCache cache_;
    static std::size_t slots_for(std::size_t slot_size, std::size_t budget_bytes, std::array<std::size_t, 3>& per_axis);
};

}  // namespace tamr
