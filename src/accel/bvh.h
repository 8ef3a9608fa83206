#pragma once
// Binned-SAH BVH over triangles, built on the CPU and flattened into one of two GPU layouts,
// each documented and traversed (on the GPU and on the CPU alike) by a shared header: the binary
// layout of shaders/lib/bvh.glsl and the 4-wide quantized one of shaders/lib/wide_bvh.glsl.
#include <glm/glm.hpp>

#include <cstdint>
#include <span>
#include <vector>

#include "lib/bvh.glsl"
#include "lib/wide_bvh.glsl"

namespace srbf::accel {

struct BvhStats {
    double buildMs = 0.0;
    std::uint32_t nodes = 0;
    std::uint32_t leaves = 0;
    std::uint32_t maxDepth = 0;
    double sahCost = 0.0;  // expected cost relative to one triangle test, traversal step = 1
    std::uint32_t stackDepth = 0;  // wide layout: the most stack entries traversal can need (<= kWideBvhStackSize)
    std::uint32_t medianDepth = 0;  // splits from this depth on are at the median (wide: as rebuilt to fit the stack)
};

struct Bvh {
    std::vector<glm::uvec4> nodes;  // 4 texels per node
    std::vector<glm::uvec4> tris;   // 3 texels per triangle, reordered
    BvhStats stats;

    BvhView view() const { return BvhView{nodes.data(), tris.data()}; }
};

// The 4-wide layout: nodes and triangles in one array of 3-texel units (wide_bvh.glsl).
struct WideBvh {
    std::vector<glm::uvec4> units;
    BvhStats stats;

    BvhView view() const { return BvhView{units.data(), units.data()}; }
};

// The SAH's knobs. Costs are relative to one triangle test; the defaults are what
// `srbf bench rays` measured fastest on lavapipe (see its --bvh-* options).
struct BvhBuildOptions {
    float traversalCost = 1.0f;   // one traversal step (a node: two child boxes)
    std::uint32_t minLeaf = 2;    // ranges of at most this many triangles always become a leaf
};

// Triangles index into positions; the primitive index reported by traversal is the index into
// `triangles`. Triangles with non-finite vertices are rejected (std::invalid_argument): the
// scene loader drops degenerates before this.
Bvh buildBvh(std::span<const glm::vec3> positions, std::span<const glm::uvec3> triangles,
             const BvhBuildOptions& options = {});

// The same tree collapsed into the 4-wide layout; where its traversal would need more than
// kWideBvhStackSize stack entries, the tree is rebuilt with median splits from shallower depths
// (std::runtime_error if even that needs more).
WideBvh buildWideBvh(std::span<const glm::vec3> positions, std::span<const glm::uvec3> triangles,
                     const BvhBuildOptions& options = {});

}  // namespace srbf::accel
