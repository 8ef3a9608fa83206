// Traversal of the 4-wide BVH with 8-bit child boxes (closest hit and any hit), shared by the
// GPU kernels and the CPU reference. A compressed wide BVH after Ylitie, Karras and Laine,
// "Efficient Incoherent Ray Traversal on GPUs Through Compressed Wide BVHs" (HPG 2017), cut
// to 4 children so that a node is 3 texels: lavapipe's cost per texel fetch is what makes the
// binary layout's 2 texels per child expensive.
//
// Layout, built by buildWideBvh (src/accel/bvh.cpp): one array of units of 3 uvec4 texels;
// a unit is a node or a triangle, and unit 0 is the root. A triangle unit is the binary
// layout's triangle (bvh.glsl): (v0.xyz, original primitive index), (v1.xyz, 0), (v2.xyz, 0).
// A node unit:
//   [0] = (origin.xyz as float bits, ex | ey << 8 | ez << 16 | imask << 24)
//   [1] = (base, ends, qlo.x, qlo.y)
//   [2] = (qlo.z, qhi.x, qhi.y, qhi.z)
// - Child boxes live on the node's grid: plane q (0..255) of axis a is origin.a + q * 2^(e_a - 127),
//   e_a being the biased exponent byte; byte i of each q word belongs to child i. The builder
//   rounds the boxes outwards with a slack of at least 1/128 of a grid step, which covers the
//   rounding of the slab distances computed below (a box a ray touches is never culled).
// - The children's units are contiguous: child i owns units base + begin_i .. base + end_i - 1,
//   where end_i is byte i of `ends` and begin_i = end_(i-1) (begin_0 = 0). Interior children
//   (bit i of imask) come first and own one unit, their node; a leaf child owns its triangles.
//   Missing children own no units and have a point box.
//
// GLSL includers enable GL_KHR_shader_subgroup_vote (subgroupAll); on the CPU a subgroup is
// one invocation.
//
// Data access is the binary layout's: BVH_NODE(i) and BVH_TRI(i) must both read the unit
// array (GLSL: bind it to both uBvhNodes and uBvhTris; C++: BvhView{units, units}). A hit's
// `slot` is its triangle's unit.
#ifndef SRBF_WIDE_BVH_GLSL
#define SRBF_WIDE_BVH_GLSL
#include "bvh.glsl"
#ifdef __cplusplus
#include <vector>
#endif

SRBF_BEGIN

#ifdef __cplusplus
inline bool subgroupAll(bool value) { return value; }
// For the lockstep model of `srbf bench rays`: while set, this thread's traversals append one
// (node steps, triangles to test) per pass of their outer loop.
inline thread_local std::vector<uvec2>* wideBvhPassLog = nullptr;
#endif

const uint kWideBvhWidth = 4u;
const uint kWideBvhUnitTexels = 3u;
const uint kWideBvhNoChild = 0xffffffffu;  // sort key of a child that is not an interior node hit
// A stack entry holds the interior children of one node still to visit: base << 8 | count << 6
// | their slots, two bits each from bit 0, nearest first (count 1..3); for any-hit rays, which
// need no order, base << 8 | a mask of them. Hence units below 2^24 (the builder checks), no
// entry is 0, and at most one entry per node on the path from the root.
const uint kWideBvhMaxUnits = 1u << 24u;
// The stack lives in registers (four uvec4), shifted by one entry on each push and pop: lavapipe
// scatters an access to a per-invocation array lane by lane, which cost more than the shifts.
// The builder keeps the entries traversal can need within this.
const uint kWideBvhStackSize = 16u;

// Child i's slab test, its box decoded from the node's bytes with integer operations:
// distance to plane q = q * a + b, where a = 2^e * invDir and b = (origin - ray.origin) * invDir.
// qNear/qFar are the plane words the ray meets first/last on each axis (qlo/qhi swapped where
// the direction is negative), which spares a min and a max per axis and child.
// The min and max are taken on the distances' bits as signed integers (lavapipe's float min and
// max cost three instructions each, for their NaN rule). That is exact here: the distances are
// finite (no NaN), tMin >= 0 makes tNear the largest non-negative one, which orders as an
// integer, and a negative tFar stays negative, so that the hit test fails as it should.
SRBF_FN bool hitQuantizedBox(uvec3 qNear, uvec3 qFar, uint shift, vec3 a, vec3 b, float tMin, float tMax,
                             OUT(float) tNear) {
    ivec3 tn = floatBitsToInt(vec3((qNear >> shift) & 0xffu) * a + b);
    ivec3 tf = floatBitsToInt(vec3((qFar >> shift) & 0xffu) * a + b);
    tNear = intBitsToFloat(max(max(tn.x, tn.y), max(tn.z, floatBitsToInt(tMin))));
    float tFar = intBitsToFloat(min(min(tf.x, tf.y), min(tf.z, floatBitsToInt(tMax)))) * 1.00000036f;
    return tNear <= tFar;
}

// Sort key of child i: interior children hit order by distance (tNear >= 0, so its float bits
// order as integers), the low two bits say which child; everything else sorts last.
SRBF_FN uint wideChildKey(bool hitBox, uint imask, uint i, float tNear) {
    return hitBox && ((imask >> i) & 1u) != 0u ? ((floatBitsToUint(tNear) & ~3u) | i) : kWideBvhNoChild;
}

SRBF_FN void sortPair(INOUT(uint) a, INOUT(uint) b) {
    uint lo = min(a, b);
    b = max(a, b);
    a = lo;
}

// Closest hit (anyHit = false) or first hit found (anyHit = true) in (ray.tMin, ray.tMax).
//
// Shaped for lavapipe as traceBvh is (8 invocations per SIMD program, both sides of every `if`
// executed under a mask): the four child boxes are tested unconditionally, in straight-line
// code; the interior children hit are ordered by a sorting network on packed keys (any hit: not
// ordered, a mask), the nearest visited next and the others pushed as one entry (one push per
// node, on a stack in registers); the leaves hit are gathered into one unit range (from the
// first hit leaf's first triangle to the last hit leaf's last: a leaf in between that was not
// hit only costs its tests), and the inner loop runs until the lanes have such ranges (see the
// break below), then one loop tests all lanes' triangles together.
SRBF_FN Hit traceWideBvh(BVH_PARAM Ray ray, bool anyHit) {
    Hit hit = missUpTo(ray.tMax);
    RayShear sh = makeRayShear(ray.dir);
    vec3 invDir = safeInverse(ray.dir);
    bvec3 negDir = lessThan(invDir, vec3(0.0f));
    // The stack, top first (stack0.x), entries as kWideBvhMaxUnits says, 0 below the last.
    uvec4 stack0 = uvec4(0u);
    uvec4 stack1 = uvec4(0u);
    uvec4 stack2 = uvec4(0u);
    uvec4 stack3 = uvec4(0u);
    uint node = 0u;  // kBvhEmpty: traversal finished
    while (true) {
        // Up to two leaf ranges wait for the triangle loop: this lane's first, and the next.
        uint begin0 = 0u;
        uint end0 = 0u;
        uint begin1 = 0u;
        uint end1 = 0u;
        uint steps = 0u;
        while (node != kBvhEmpty) {
            ++steps;
            uvec4 n0 = BVH_NODE(3u * node);
            uvec4 n1 = BVH_NODE(3u * node + 1u);
            uvec4 n2 = BVH_NODE(3u * node + 2u);
            vec3 scale = uintBitsToFloat(uvec3(n0.w << 23u, n0.w << 15u, n0.w << 7u) & uvec3(0x7f800000u));
            vec3 a = scale * invDir;
            vec3 b = (uintBitsToFloat(uvec3(n0)) - ray.origin) * invDir;
            uint imask = n0.w >> 24u;
            uint base = n1.x;
            uint ends = n1.y;
            uvec3 qlo = uvec3(n1.z, n1.w, n2.x);
            uvec3 qhi = uvec3(n2.y, n2.z, n2.w);
            uvec3 qNear = mix(qlo, qhi, negDir);
            uvec3 qFar = mix(qhi, qlo, negDir);
            float t0;
            float t1;
            float t2;
            float t3;
            bool h0 = hitQuantizedBox(qNear, qFar, 0u, a, b, ray.tMin, ray.tMax, t0);
            bool h1 = hitQuantizedBox(qNear, qFar, 8u, a, b, ray.tMin, ray.tMax, t1);
            bool h2 = hitQuantizedBox(qNear, qFar, 16u, a, b, ray.tMin, ray.tMax, t2);
            bool h3 = hitQuantizedBox(qNear, qFar, 24u, a, b, ray.tMin, ray.tMax, t3);
            // Leaves hit: the smallest begin and the largest end among them (begin_i = end_(i-1)).
            uint hits = (h0 ? 1u : 0u) | (h1 ? 2u : 0u) | (h2 ? 4u : 0u) | (h3 ? 8u : 0u);
            uint leaves = hits & ~imask;
            uint e0 = ends & 0xffu;
            uint e1 = (ends >> 8u) & 0xffu;
            uint e2 = (ends >> 16u) & 0xffu;
            uint e3 = ends >> 24u;
            uint lo = (leaves & 1u) != 0u ? 0u : (leaves & 2u) != 0u ? e0 : (leaves & 4u) != 0u ? e1 : e2;
            uint hi = (leaves & 8u) != 0u ? e3 : (leaves & 4u) != 0u ? e2 : (leaves & 2u) != 0u ? e1 : e0;
            uint leafBegin = base + lo;
            uint leafEnd = leaves != 0u ? base + hi : leafBegin;
            if (begin0 < end0) {
                begin1 = leafBegin;
                end1 = leafEnd;
            } else {
                begin0 = leafBegin;
                end0 = leafEnd;
            }
            // The child to visit next (kBvhEmpty: none) and the entry to push (0: none).
            uint child = kBvhEmpty;
            uint entry = 0u;
            if (anyHit) {
                // Any hit needs no order: the interior children hit as a mask, the lowest next,
                // the others pushed as one entry (base << 8 | mask).
                uint inner = hits & imask;
                uint rest = inner & (inner - 1u);
                entry = rest != 0u ? (base << 8u) | rest : 0u;
                child = inner != 0u ? base + uint(findLSB(inner)) : kBvhEmpty;
            } else {
                // Interior children hit, nearest first.
                uint k0 = wideChildKey(h0, imask, 0u, t0);
                uint k1 = wideChildKey(h1, imask, 1u, t1);
                uint k2 = wideChildKey(h2, imask, 2u, t2);
                uint k3 = wideChildKey(h3, imask, 3u, t3);
                sortPair(k0, k1);
                sortPair(k2, k3);
                sortPair(k0, k2);
                sortPair(k1, k3);
                sortPair(k1, k2);
                // The nearest is next; the others go on the stack as one entry.
                uint rest = (k1 & 3u) | ((k2 & 3u) << 2u) | ((k3 & 3u) << 4u);
                uint pushed = (k1 != kWideBvhNoChild ? 1u : 0u) + (k2 != kWideBvhNoChild ? 1u : 0u) +
                              (k3 != kWideBvhNoChild ? 1u : 0u);
                entry = pushed != 0u ? (base << 8u) | (pushed << 6u) | rest : 0u;
                child = k0 != kWideBvhNoChild ? base + (k0 & 3u) : kBvhEmpty;
            }
            if (entry != 0u) {
                stack3 = uvec4(stack2.w, stack3.x, stack3.y, stack3.z);
                stack2 = uvec4(stack1.w, stack2.x, stack2.y, stack2.z);
                stack1 = uvec4(stack0.w, stack1.x, stack1.y, stack1.z);
                stack0 = uvec4(entry, stack0.x, stack0.y, stack0.z);
            }
            if (child != kBvhEmpty) {
                node = child;
            } else if (stack0.x != 0u) {
                // The top entry's next child; the entry is popped after its last.
                uint e = stack0.x;
                uint left = 0u;
                if (anyHit) {
                    node = (e >> 8u) + uint(findLSB(e & 0xfu));
                    stack0.x = e & (e - 1u);
                    left = stack0.x & 0xfu;
                } else {
                    node = (e >> 8u) + (e & 3u);
                    left = ((e >> 6u) & 3u) - 1u;
                    stack0.x = (e & 0xffffff00u) | (left << 6u) | ((e & 0x3fu) >> 2u);
                }
                if (left == 0u) {
                    stack0 = uvec4(stack0.y, stack0.z, stack0.w, stack1.x);
                    stack1 = uvec4(stack1.y, stack1.z, stack1.w, stack2.x);
                    stack2 = uvec4(stack2.y, stack2.z, stack2.w, stack3.x);
                    stack3 = uvec4(stack3.y, stack3.z, stack3.w, 0u);
                }
            } else {
                node = kBvhEmpty;
            }
            // Any hit: speculative traversal (Aila and Laine 2009), a lane holding a leaf range
            // goes on down the tree until every lane in the subgroup holds one, or it holds two.
            // Closest hit: a lane stops at its first range, whose hits shorten the ray before it
            // goes on (measured 2-3% faster: lavapipe loops over the lanes for the vote).
            if (anyHit ? begin1 < end1 || subgroupAll(begin0 < end0) : begin0 < end0) break;
        }
        // The triangles of both ranges, all lanes together.
        uint count0 = end0 - begin0;
        uint count = count0 + (end1 - begin1);
#ifdef __cplusplus
        if (wideBvhPassLog) wideBvhPassLog->push_back(uvec2(steps, count));
#endif
        for (uint k = 0u; k < count; ++k) {
            if (intersectSlot(BVH_ARG (k < count0 ? begin0 + k : begin1 + k - count0), ray, sh, hit) && anyHit) return hit;
        }
        if (node == kBvhEmpty) break;
    }
    return hit;
}

SRBF_END

#endif
