#include "accel/bvh.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace srbf::accel {

namespace {

using glm::uvec3;
using glm::uvec4;
using glm::vec3;

struct Box {
    vec3 lo{std::numeric_limits<float>::infinity()};
    vec3 hi{-std::numeric_limits<float>::infinity()};
    void grow(const vec3& p) {
        lo = glm::min(lo, p);
        hi = glm::max(hi, p);
    }
    void grow(const Box& b) {
        lo = glm::min(lo, b.lo);
        hi = glm::max(hi, b.hi);
    }
    bool empty() const { return lo.x > hi.x; }
    float area() const {
        if (empty()) return 0.0f;
        vec3 d = hi - lo;
        return 2.0f * (d.x * d.y + d.y * d.z + d.z * d.x);
    }
};

struct Prim {
    Box box;
    vec3 centroid;
    std::uint32_t index;
};

// The tree as built, before flattening: leaves hold a range of `prims`.
struct BuildNode {
    Box box;
    std::int32_t child[2] = {-1, -1};
    std::uint32_t first = 0;
    std::uint32_t count = 0;
    bool leaf() const { return child[0] < 0; }
};

constexpr int kBins = 16;
constexpr std::uint32_t kMaxDepth = kBvhStackSize - 2;
constexpr std::uint32_t kDefaultMedianDepth = kMaxDepth - 8;
constexpr std::uint32_t kMaxFirst = (1u << 26) - 1;

class Builder {
public:
    // Splits from medianDepth down are at the median, which bounds the tree's depth below there.
    Builder(std::vector<Prim>& prims, const BvhBuildOptions& options, std::uint32_t medianDepth)
        : prims_(prims), options_(options), medianDepth_(medianDepth) {}

    std::vector<BuildNode> nodes;
    std::uint32_t maxDepth = 0;

    std::int32_t build(std::uint32_t first, std::uint32_t count, std::uint32_t depth) {
        maxDepth = std::max(maxDepth, depth);
        const std::int32_t id = std::int32_t(nodes.size());
        nodes.emplace_back();
        Box box, centroids;
        for (std::uint32_t i = first; i < first + count; ++i) {
            box.grow(prims_[i].box);
            centroids.grow(prims_[i].centroid);
        }
        nodes[id].box = box;
        nodes[id].first = first;
        nodes[id].count = count;
        if (count <= options_.minLeaf) return id;

        std::uint32_t mid = 0;
        if (!splitSah(first, count, box, centroids, depth, mid)) return id;
        const std::int32_t left = build(first, mid - first, depth + 1);
        const std::int32_t right = build(mid, first + count - mid, depth + 1);
        nodes[id].child[0] = left;
        nodes[id].child[1] = right;
        return id;
    }

private:
    // Chooses the binned-SAH split over all three axes. Returns false to make a leaf (when that
    // is cheaper and allowed); otherwise partitions prims and writes the split position. From
    // medianDepth on it splits at the median instead, which bounds the depth.
    bool splitSah(std::uint32_t first, std::uint32_t count, const Box& box, const Box& centroids, std::uint32_t depth,
                  std::uint32_t& mid) {
        const vec3 extent = centroids.hi - centroids.lo;
        int bestAxis = -1;
        int bestBin = 0;
        float bestCost = std::numeric_limits<float>::infinity();
        for (int axis = 0; axis < 3; ++axis) {
            if (!(extent[axis] > 0.0f)) continue;
            std::array<Box, kBins> bins;
            std::array<std::uint32_t, kBins> counts{};
            const float scale = float(kBins) / extent[axis];
            for (std::uint32_t i = first; i < first + count; ++i) {
                int b = std::min(kBins - 1, int((prims_[i].centroid[axis] - centroids.lo[axis]) * scale));
                bins[b].grow(prims_[i].box);
                ++counts[b];
            }
            std::array<float, kBins> rightArea{};
            std::array<std::uint32_t, kBins> rightCount{};
            Box acc;
            std::uint32_t n = 0;
            for (int b = kBins - 1; b > 0; --b) {
                acc.grow(bins[b]);
                n += counts[b];
                rightArea[b] = acc.area();
                rightCount[b] = n;
            }
            acc = Box();
            n = 0;
            for (int b = 0; b < kBins - 1; ++b) {
                acc.grow(bins[b]);
                n += counts[b];
                if (n == 0 || rightCount[b + 1] == 0) continue;
                const float cost = acc.area() * float(n) + rightArea[b + 1] * float(rightCount[b + 1]);
                if (cost < bestCost) {
                    bestCost = cost;
                    bestAxis = axis;
                    bestBin = b;
                }
            }
        }
        const float leafCost = box.area() * float(count);
        const float splitCost = box.area() * options_.traversalCost + bestCost;
        const bool mustSplit = count > kBvhMaxLeafSize;
        if (depth + 1 >= kMaxDepth) {
            if (mustSplit) throw std::runtime_error("BVH: depth limit reached with too many triangles in a leaf");
            return false;
        }
        if (!mustSplit && (bestAxis < 0 || leafCost <= splitCost)) return false;

        auto begin = prims_.begin() + first;
        auto end = begin + count;
        const bool median = bestAxis < 0 || depth + 1 >= medianDepth_;
        if (!median) {
            const float scale = float(kBins) / extent[bestAxis];
            const float lo = centroids.lo[bestAxis];
            auto it = std::partition(begin, end, [&](const Prim& p) {
                return std::min(kBins - 1, int((p.centroid[bestAxis] - lo) * scale)) <= bestBin;
            });
            mid = std::uint32_t(it - prims_.begin());
            if (mid != first && mid != first + count) return true;
        }
        // Median split on the longest centroid axis (all centroids equal: split by order).
        const int axis = extent.x >= extent.y && extent.x >= extent.z ? 0 : (extent.y >= extent.z ? 1 : 2);
        mid = first + count / 2;
        std::nth_element(begin, prims_.begin() + mid, end,
                         [&](const Prim& a, const Prim& b) { return a.centroid[axis] < b.centroid[axis]; });
        return true;
    }

    std::vector<Prim>& prims_;
    BvhBuildOptions options_;
    std::uint32_t medianDepth_;
};

std::uint32_t floatBits(float f) { return glm::floatBitsToUint(f); }

// The binned-SAH tree over the triangles, as built: both layouts flatten it.
struct Tree {
    std::vector<Prim> prims;  // in leaf order
    std::vector<BuildNode> nodes;
    std::uint32_t maxDepth = 0;
};

Tree buildTree(std::span<const vec3> positions, std::span<const uvec3> triangles, const BvhBuildOptions& options,
               std::uint32_t medianDepth = kDefaultMedianDepth) {
    if (!(options.traversalCost >= 0.0f) || options.minLeaf > kBvhMaxLeafSize)
        throw std::invalid_argument("BVH: traversal cost must be >= 0 and the minimum leaf size at most " +
                                    std::to_string(kBvhMaxLeafSize));
    if (triangles.size() > kMaxFirst) throw std::invalid_argument("BVH: too many triangles (" + std::to_string(triangles.size()) + ")");
    Tree tree;
    std::vector<Prim>& prims = tree.prims;
    prims.resize(triangles.size());
    for (std::size_t i = 0; i < triangles.size(); ++i) {
        const uvec3 t = triangles[i];
        if (t.x >= positions.size() || t.y >= positions.size() || t.z >= positions.size())
            throw std::invalid_argument("BVH: triangle " + std::to_string(i) + " indexes past the vertex list");
        Box b;
        for (int k = 0; k < 3; ++k) {
            const vec3 p = positions[t[k]];
            if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
                throw std::invalid_argument("BVH: triangle " + std::to_string(i) + " has a non-finite vertex");
            if (std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)}) > kBvhMaxCoordinate)
                throw std::invalid_argument("BVH: triangle " + std::to_string(i) +
                                            " has a vertex beyond the coordinates the renderer takes (|x| <= 1e15)");
            b.grow(p);
        }
        prims[i] = Prim{b, 0.5f * (b.lo + b.hi), std::uint32_t(i)};
    }
    Builder builder(prims, options, medianDepth);
    if (!prims.empty()) builder.build(0, std::uint32_t(prims.size()), 0);
    tree.nodes = std::move(builder.nodes);
    tree.maxDepth = builder.maxDepth;
    return tree;
}

// A triangle's texels (bvh.glsl): vertices in float bits, the original index in v0's w.
void appendTriangle(std::vector<uvec4>& out, std::span<const vec3> positions, std::span<const uvec3> triangles,
                    std::uint32_t index) {
    const uvec3 t = triangles[index];
    for (int k = 0; k < 3; ++k) {
        const vec3 v = positions[t[k]];
        out.emplace_back(floatBits(v.x), floatBits(v.y), floatBits(v.z), k == 0 ? index : 0u);
    }
}

}  // namespace

Bvh buildBvh(std::span<const vec3> positions, std::span<const uvec3> triangles, const BvhBuildOptions& options) {
    const auto start = std::chrono::steady_clock::now();
    const Tree tree = buildTree(positions, triangles, options);
    const std::vector<Prim>& prims = tree.prims;
    const std::vector<BuildNode>& nodes = tree.nodes;
    Bvh bvh;

    // Triangles in leaf order.
    bvh.tris.reserve(prims.size() * 3);
    for (const Prim& p : prims) appendTriangle(bvh.tris, positions, triangles, p.index);

    // Flatten: one GPU node per interior build node, holding its children's boxes; a root that
    // is a leaf (tiny meshes) or an empty mesh gets a node of its own.
    auto leafRef = [](const BuildNode& n) { return kBvhLeafBit | (n.first << 5) | n.count; };
    std::vector<std::uint32_t> gpuIndex(nodes.size(), kBvhEmpty);
    std::uint32_t interior = 0;
    for (std::size_t i = 0; i < nodes.size(); ++i)
        if (!nodes[i].leaf()) gpuIndex[i] = interior++;
    const std::uint32_t gpuNodes = std::max<std::uint32_t>(interior, 1);
    bvh.nodes.assign(std::size_t(gpuNodes) * 4, uvec4(0u));
    auto writeChild = [&](std::uint32_t gpu, int slot, const BuildNode* child) {
        uvec4& lo = bvh.nodes[4 * gpu + 2 * slot];
        uvec4& hi = bvh.nodes[4 * gpu + 2 * slot + 1];
        std::uint32_t ref = kBvhEmpty;
        if (child) {
            lo = uvec4(floatBits(child->box.lo.x), floatBits(child->box.lo.y), floatBits(child->box.lo.z), 0u);
            hi = uvec4(floatBits(child->box.hi.x), floatBits(child->box.hi.y), floatBits(child->box.hi.z), 0u);
            ref = child->leaf() ? leafRef(*child) : gpuIndex[std::size_t(child - nodes.data())];
        }
        // ref0 lives in texel 0's w, ref1 in texel 1's w (see bvh.glsl): slot 0 must be
        // written before slot 1, whose ref goes into the texel slot 0's max just filled.
        bvh.nodes[4 * gpu + slot].w = ref;
    };
    if (nodes.empty() || nodes[0].leaf()) {
        writeChild(0, 0, nodes.empty() ? nullptr : &nodes[0]);
        writeChild(0, 1, nullptr);
    } else {
        for (std::size_t i = 0; i < nodes.size(); ++i) {
            if (nodes[i].leaf()) continue;
            writeChild(gpuIndex[i], 0, &nodes[std::size_t(nodes[i].child[0])]);
            writeChild(gpuIndex[i], 1, &nodes[std::size_t(nodes[i].child[1])]);
        }
    }

    // Statistics and the SAH cost of the result.
    BvhStats& s = bvh.stats;
    s.nodes = gpuNodes;
    s.maxDepth = tree.maxDepth;
    s.medianDepth = kDefaultMedianDepth;
    if (!nodes.empty() && nodes[0].box.area() > 0.0f) {
        const float rootArea = nodes[0].box.area();
        for (const BuildNode& n : nodes) {
            if (n.leaf()) {
                ++s.leaves;
                s.sahCost += double(n.box.area() / rootArea) * n.count;
            } else {
                s.sahCost += double(n.box.area() / rootArea) * options.traversalCost;
            }
        }
    }
    s.buildMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return bvh;
}


namespace {

// One axis of a wide node's grid (wide_bvh.glsl): planes origin + q * 2^exponent, q = 0..255,
// covering [lo, hi] with room for the slack below on either side.
struct GridAxis {
    float origin = 0.0f;
    int exponent = 0;

    GridAxis(float lo, float hi) {
        // A step of at least 64 ulps of the coordinates, so that rounding the origin down to a
        // float moves it by at most 1/64 step; at least (hi - lo) / 250, so that 255 steps cover
        // the range plus the slack.
        const double ulp = std::max(double(std::nextafter(std::max(std::abs(lo), std::abs(hi)),
                                                          std::numeric_limits<float>::infinity())) -
                                        double(std::max(std::abs(lo), std::abs(hi))),
                                    std::ldexp(1.0, -149));
        const double need = std::max((double(hi) - double(lo)) / 250.0, 64.0 * ulp);
        exponent = std::clamp(int(std::ceil(std::log2(need))), -100, 120);
        while (std::ldexp(1.0, exponent) < need) ++exponent;
        const double wanted = double(lo) - step() / 32.0;
        origin = float(wanted);
        if (double(origin) > wanted) origin = std::nextafter(origin, -std::numeric_limits<float>::infinity());
    }
    double step() const { return std::ldexp(1.0, exponent); }
    // Outward rounding with a slack of at least 1/64 step, which dominates the rounding error
    // of the traversal's plane distances (wide_bvh.glsl).
    std::uint32_t below(float x) const {
        return std::uint32_t(std::clamp(std::floor((double(x) - origin) / step() - 1.0 / 64.0), 0.0, 255.0));
    }
    std::uint32_t above(float x) const {
        return std::uint32_t(std::clamp(std::ceil((double(x) - origin) / step() + 1.0 / 64.0), 0.0, 255.0));
    }
};

// The tree collapsed into the wide layout, with its stats but the build time.
WideBvh collapseTree(const Tree& tree, std::span<const vec3> positions, std::span<const uvec3> triangles,
                     const BvhBuildOptions& options) {
    const std::vector<BuildNode>& nodes = tree.nodes;
    WideBvh bvh;

    // Collapse: a wide node takes a binary interior node's two children and opens the interior
    // child of largest surface area until it has four children or only leaves; interior
    // children first (the layout requires it). A root that is a leaf (tiny meshes) becomes the
    // only child of the root; an empty mesh gets a root without children.
    using Children = std::array<std::int32_t, kWideBvhWidth>;  // build node ids, -1: none
    auto collapse = [&](std::int32_t id) {
        Children c{-1, -1, -1, -1};
        if (nodes[std::size_t(id)].leaf()) {
            c[0] = id;
            return c;
        }
        c[0] = nodes[std::size_t(id)].child[0];
        c[1] = nodes[std::size_t(id)].child[1];
        for (std::uint32_t n = 2; n < kWideBvhWidth; ++n) {
            int open = -1;
            for (std::uint32_t i = 0; i < n; ++i) {
                const BuildNode& child = nodes[std::size_t(c[i])];
                if (!child.leaf() && (open < 0 || child.box.area() > nodes[std::size_t(c[open])].box.area())) open = int(i);
            }
            if (open < 0) break;
            const BuildNode& opened = nodes[std::size_t(c[open])];
            c[open] = opened.child[0];
            c[n] = opened.child[1];
        }
        std::stable_partition(c.begin(), c.end(), [&](std::int32_t k) { return k >= 0 && !nodes[std::size_t(k)].leaf(); });
        std::stable_partition(c.begin(), c.end(), [](std::int32_t k) { return k >= 0; });
        return c;
    };

    // Units in breadth-first order: a node's children get a block of units when the node is
    // laid out, its interior children's nodes first, then its leaves' triangles.
    struct Pending {
        std::int32_t build;  // the build node this wide node collapses
        std::uint32_t unit;
    };
    std::vector<Pending> order;
    std::vector<Children> children;  // per wide node, in `order`
    std::vector<std::size_t> firstChild;  // per wide node: where in `order` its interior children start
    bvh.units.assign(kWideBvhUnitTexels, uvec4(0u));  // the root
    order.push_back({nodes.empty() ? -1 : 0, 0u});
    for (std::size_t k = 0; k < order.size(); ++k) {
        const Children c = order[k].build >= 0 ? collapse(order[k].build) : Children{-1, -1, -1, -1};
        children.push_back(c);
        firstChild.push_back(order.size());
        const std::uint32_t base = std::uint32_t(bvh.units.size() / kWideBvhUnitTexels);
        Box box;
        std::uint32_t imask = 0, ends = 0, end = 0;
        for (std::uint32_t i = 0; i < kWideBvhWidth; ++i) {
            if (c[i] < 0) {
                ends |= end << (8 * i);
                continue;
            }
            const BuildNode& n = nodes[std::size_t(c[i])];
            box.grow(n.box);
            if (!n.leaf()) {
                imask |= 1u << i;
                order.push_back({c[i], base + end});
                bvh.units.resize(bvh.units.size() + kWideBvhUnitTexels, uvec4(0u));
                end += 1;
            } else {
                for (std::uint32_t p = n.first; p < n.first + n.count; ++p)
                    appendTriangle(bvh.units, positions, triangles, tree.prims[p].index);
                end += n.count;
            }
            ends |= end << (8 * i);
        }
        if (box.empty()) box.grow(vec3(0.0f));
        const GridAxis grid[3] = {{box.lo.x, box.hi.x}, {box.lo.y, box.hi.y}, {box.lo.z, box.hi.z}};
        uvec4* texel = &bvh.units[std::size_t(order[k].unit) * kWideBvhUnitTexels];
        std::uint32_t exps = imask << 24;
        for (int axis = 0; axis < 3; ++axis) {
            texel[0][axis] = floatBits(grid[axis].origin);
            exps |= std::uint32_t(grid[axis].exponent + 127) << (8 * axis);
        }
        texel[0].w = exps;
        texel[1].x = base;
        texel[1].y = ends;
        std::uint32_t qlo[3] = {0, 0, 0}, qhi[3] = {0, 0, 0};  // missing children: a point box
        for (std::uint32_t i = 0; i < kWideBvhWidth; ++i) {
            if (c[i] < 0) continue;
            const Box& b = nodes[std::size_t(c[i])].box;
            for (int axis = 0; axis < 3; ++axis) {
                qlo[axis] |= grid[axis].below(b.lo[axis]) << (8 * i);
                qhi[axis] |= grid[axis].above(b.hi[axis]) << (8 * i);
            }
        }
        texel[1].z = qlo[0];
        texel[1].w = qlo[1];
        texel[2] = uvec4(qlo[2], qhi[0], qhi[1], qhi[2]);
    }
    if (bvh.units.size() / kWideBvhUnitTexels > kWideBvhMaxUnits)
        throw std::invalid_argument("BVH: too many units (" + std::to_string(bvh.units.size() / kWideBvhUnitTexels) + ")");

    // The deepest stack traversal can need: a node with two or more interior children pushes
    // one entry above the stack it was entered with. Children come after their parent.
    std::vector<std::uint32_t> need(order.size(), 0);
    for (std::size_t k = order.size(); k-- > 0;) {
        std::uint32_t inner = 0, deepest = 0;
        for (std::int32_t id : children[k])
            if (id >= 0 && !nodes[std::size_t(id)].leaf()) deepest = std::max(deepest, need[firstChild[k] + inner++]);
        need[k] = (inner > 1 ? 1 : 0) + deepest;
    }

    BvhStats& s = bvh.stats;
    s.nodes = std::uint32_t(order.size());
    s.maxDepth = tree.maxDepth;
    s.stackDepth = need[0];
    if (!nodes.empty() && nodes[0].box.area() > 0.0f) {
        const float rootArea = nodes[0].box.area();
        s.sahCost = options.traversalCost;
        for (const Children& c : children)
            for (std::int32_t id : c) {
                if (id < 0) continue;
                const BuildNode& n = nodes[std::size_t(id)];
                const double area = double(n.box.area() / rootArea);
                if (n.leaf()) {
                    ++s.leaves;
                    s.sahCost += area * n.count;
                } else {
                    s.sahCost += area * options.traversalCost;
                }
            }
    }
    return bvh;
}

}  // namespace

WideBvh buildWideBvh(std::span<const vec3> positions, std::span<const uvec3> triangles,
                     const BvhBuildOptions& options) {
    const auto start = std::chrono::steady_clock::now();
    // The SAH tree, rebuilt with median splits from ever shallower depths while its traversal
    // would need more stack than the registers hold (meshes of millions of triangles need 10).
    WideBvh bvh;
    for (std::uint32_t medianDepth : {kDefaultMedianDepth, 24u, 16u, 8u, 0u}) {
        bvh = collapseTree(buildTree(positions, triangles, options, medianDepth), positions, triangles, options);
        bvh.stats.medianDepth = medianDepth;
        if (bvh.stats.stackDepth <= kWideBvhStackSize) break;
    }
    if (bvh.stats.stackDepth > kWideBvhStackSize)
        throw std::runtime_error("BVH: wide traversal would need " + std::to_string(bvh.stats.stackDepth) +
                                 " stack entries even with median splits (at most " + std::to_string(kWideBvhStackSize) +
                                 ")");
    bvh.stats.buildMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return bvh;
}

}  // namespace srbf::accel
