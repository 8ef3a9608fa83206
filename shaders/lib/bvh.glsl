// BVH traversal (closest hit and any hit), shared by the GPU kernels and the CPU reference.
//
// Layout, built by src/accel/bvh.cpp; everything is uvec4 so that float bit patterns pass
// unchanged through R32G32B32A32_UINT texel buffers. They are read as storage texel buffers
// (imageLoad): lavapipe reads a storage buffer one invocation and one component at a time, and
// calls a function for each texelFetch of a format other than RGBA8 (spilling the registers
// around it), but inlines imageLoad.
//   node i = texels 4i .. 4i+3: the boxes of its two children and their references,
//     [4i+0] = (child0.min.xyz as float bits, ref0)
//     [4i+1] = (child0.max.xyz,               ref1)
//     [4i+2] = (child1.min.xyz, 0)
//     [4i+3] = (child1.max.xyz, 0)
//   a reference is an interior node index, or a leaf: bit 31 set, first triangle in bits
//   5..30, triangle count in bits 0..4; kBvhEmpty marks a missing child. Node 0 is the root.
//   triangle j = texels 3j .. 3j+2: (v0.xyz, original primitive index), (v1.xyz, 0), (v2.xyz, 0).
//
// Data access is provided by the includer:
//   GLSL: declare `layout(rgba32ui) uniform readonly uimageBuffer uBvhNodes, uBvhTris;` before including.
//   C++:  functions take a `const BvhView&` first argument (BVH_PARAM / BVH_ARG).
#ifndef SRBF_BVH_GLSL
#define SRBF_BVH_GLSL
#include "common.glsl"
#include "ray.glsl"

SRBF_BEGIN

const uint kBvhLeafBit = 0x80000000u;
const uint kBvhEmpty = 0xffffffffu;
const uint kBvhMaxLeafSize = 31u;
const uint kBvhStackSize = 64u;  // the builder keeps the depth below this
const uint kNoHit = 0xffffffffu;

#ifdef __cplusplus
struct BvhView {
    const uvec4* nodes;
    const uvec4* tris;
};
#define BVH_PARAM const BvhView &bvh,
#define BVH_ARG bvh,
#define BVH_NODE(i) bvh.nodes[i]
#define BVH_TRI(i) bvh.tris[i]
#else
#define BVH_PARAM
#define BVH_ARG
#define BVH_NODE(i) imageLoad(uBvhNodes, int(i))
#define BVH_TRI(i) imageLoad(uBvhTris, int(i))
#endif

struct Hit {
    float t;
    uint prim;  // original primitive index, kNoHit on a miss
    vec2 bary;  // barycentrics of v1 and v2
    uint slot;  // the triangle's place in the BVH's triangle array (its vertices: BVH_TRI(3 slot + k))
};

// No hit yet, up to tMax: where both traversals start.
SRBF_FN Hit missUpTo(float tMax) {
    Hit hit;
    hit.t = tMax;
    hit.prim = kNoHit;
    hit.bary = vec2(0.0f);
    hit.slot = 0u;
    return hit;
}

// Slab test of the box [lo, hi] against the ray for t in [tMin, tMax]; tNear out. The far
// distance is scaled up by 1 + 2 gamma(3) so that rounding never culls a box the ray
// touches (Ize, "Robust BVH Ray Traversal", JCGT 2013).
SRBF_FN bool hitBox(vec3 lo, vec3 hi, vec3 org, vec3 invDir, float tMin, float tMax, OUT(float) tNear) {
    vec3 t0 = (lo - org) * invDir;
    vec3 t1 = (hi - org) * invDir;
    vec3 tn = min(t0, t1);
    vec3 tf = max(t0, t1);
    tNear = max(max(tn.x, tn.y), max(tn.z, tMin));
    float tFar = min(min(tf.x, tf.y), min(tf.z, tMax)) * 1.00000036f;
    return tNear <= tFar;
}

// The largest |coordinate| of a vertex the builders accept (src/accel/bvh.cpp). With it and
// safeInverse's 1e20, slab distances (coordinate differences times 1/dir, times at most 255 grid
// steps in the wide layout) stay below 1e36: finite, never NaN.
const float kBvhMaxCoordinate = 1e15f;

// 1/dir with components below 1e-20 in magnitude (zero included) replaced by +-1e20, so that
// slab distances are finite (see kBvhMaxCoordinate).
SRBF_FN vec3 safeInverse(vec3 d) {
    const float kTiny = 1e-20f;
    return vec3(1.0f / (abs(d.x) > kTiny ? d.x : (d.x < 0.0f ? -kTiny : kTiny)),
                1.0f / (abs(d.y) > kTiny ? d.y : (d.y < 0.0f ? -kTiny : kTiny)),
                1.0f / (abs(d.z) > kTiny ? d.z : (d.z < 0.0f ? -kTiny : kTiny)));
}

// Tests triangle j (its three texels); on a closer hit updates hit and ray.tMax.
SRBF_FN bool intersectSlot(BVH_PARAM uint j, INOUT(Ray) ray, RayShear sh, INOUT(Hit) hit) {
    uvec4 a = BVH_TRI(3u * j);
    uvec4 b = BVH_TRI(3u * j + 1u);
    uvec4 c = BVH_TRI(3u * j + 2u);
    float t;
    vec2 bary;
    if (!intersectTriangle(ray, sh, uintBitsToFloat(uvec3(a)), uintBitsToFloat(uvec3(b)), uintBitsToFloat(uvec3(c)),
                           t, bary))
        return false;
    hit.t = t;
    hit.prim = a.w;
    hit.bary = bary;
    hit.slot = j;
    ray.tMax = t;
    return true;
}

// Closest hit (anyHit = false) or first hit found (anyHit = true) in (ray.tMin, ray.tMax).
//
// Shaped for lavapipe (Mesa 22), which runs 8 invocations as one SIMD program: both sides of
// every `if` are executed under a mask (no branch skips them), and only loops branch, each
// body running at least once. Hence (Aila and Laine 2009, "while-while"): an inner loop walks
// interior nodes until this lane meets leaves, then one loop tests the triangles of all lanes'
// leaves together, instead of a triangle pass after every node; and the node step picks the
// next node with selects rather than branches.
SRBF_FN Hit traceBvh(BVH_PARAM Ray ray, bool anyHit) {
    Hit hit = missUpTo(ray.tMax);
    RayShear sh = makeRayShear(ray.dir);
    vec3 invDir = safeInverse(ray.dir);
    uint stack[kBvhStackSize];
    uint sp = 0u;
    uint node = 0u;  // kBvhEmpty: traversal finished
    while (true) {
        uint leaf0 = kBvhEmpty;
        uint leaf1 = kBvhEmpty;
        while (node != kBvhEmpty) {
            uvec4 n0 = BVH_NODE(4u * node);
            uvec4 n1 = BVH_NODE(4u * node + 1u);
            uvec4 n2 = BVH_NODE(4u * node + 2u);
            uvec4 n3 = BVH_NODE(4u * node + 3u);
            uint ref0 = n0.w;
            uint ref1 = n1.w;
            float t0;
            float t1;
            bool hit0 = hitBox(uintBitsToFloat(uvec3(n0)), uintBitsToFloat(uvec3(n1)), ray.origin, invDir, ray.tMin,
                               ray.tMax, t0) && ref0 != kBvhEmpty;
            bool hit1 = hitBox(uintBitsToFloat(uvec3(n2)), uintBitsToFloat(uvec3(n3)), ray.origin, invDir, ray.tMin,
                               ray.tMax, t1) && ref1 != kBvhEmpty;
            bool isLeaf0 = (ref0 & kBvhLeafBit) != 0u;
            bool isLeaf1 = (ref1 & kBvhLeafBit) != 0u;
            leaf0 = hit0 && isLeaf0 ? ref0 : kBvhEmpty;
            leaf1 = hit1 && isLeaf1 ? ref1 : kBvhEmpty;
            bool inner0 = hit0 && !isLeaf0;
            bool inner1 = hit1 && !isLeaf1;
            // Next: the nearer interior child (the farther one pushed), else the top of the stack.
            bool near0 = inner0 && (!inner1 || t0 <= t1);
            stack[sp] = near0 ? ref1 : ref0;  // a push when both are interior, else a harmless write above the top
            uint top = stack[max(sp, 1u) - 1u];
            bool descend = inner0 || inner1;
            node = descend ? (near0 ? ref0 : ref1) : (sp > 0u ? top : kBvhEmpty);
            sp = descend ? sp + (inner0 && inner1 ? 1u : 0u) : (sp > 0u ? sp - 1u : 0u);
            if ((leaf0 & leaf1) != kBvhEmpty) break;  // at least one leaf to test
        }
        // The triangles of both leaves in one loop, all lanes together.
        uint count0 = leaf0 != kBvhEmpty ? (leaf0 & 31u) : 0u;
        uint count = count0 + (leaf1 != kBvhEmpty ? (leaf1 & 31u) : 0u);
        uint first0 = (leaf0 & 0x7fffffffu) >> 5u;
        uint first1 = ((leaf1 & 0x7fffffffu) >> 5u) - count0;
        for (uint k = 0u; k < count; ++k) {
            if (intersectSlot(BVH_ARG (k < count0 ? first0 : first1) + k, ray, sh, hit) && anyHit) return hit;
        }
        if (node == kBvhEmpty) break;
    }
    return hit;
}

SRBF_END

#endif
