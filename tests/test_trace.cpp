// Traversal of both BVH layouts (binary and 4-wide; each test runs on each): the CPU reference
// against brute force, the GPU kernel against the CPU reference, watertightness on a closed
// mesh and robust secondary-ray origins; the wide layout's boxes against its triangles.
#include <gtest/gtest.h>

#include "gpu_test_util.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <span>
#include <vector>

#include "accel/bvh.h"
#include "gpu/buffer.h"
#include "gpu/kernel.h"
#include "lib/bvh.glsl"
#include "mesh_util.h"
#include "spv/trace_rays_any.spv.h"
#include "spv/trace_rays_closest.spv.h"
#include "spv/trace_rays_wide_any.spv.h"
#include "spv/trace_rays_wide_closest.spv.h"

using namespace srbf;
using srbf::test::TestMesh;

static_assert(sizeof(Ray) == 32, "Ray must match std430 (2 x vec4)");

namespace {

Hit bruteForce(const TestMesh& m, Ray ray, bool anyHit) {
    Hit hit{ray.tMax, kNoHit, vec2(0.0f), 0u};
    RayShear sh = makeRayShear(ray.dir);
    for (std::uint32_t i = 0; i < m.triangles.size(); ++i) {
        float t;
        vec2 b;
        const uvec3 tri = m.triangles[i];
        if (intersectTriangle(ray, sh, m.positions[tri.x], m.positions[tri.y], m.positions[tri.z], t, b)) {
            hit = Hit{t, i, b, 0u};
            ray.tMax = t;
            if (anyHit) break;
        }
    }
    return hit;
}

std::vector<Ray> randomRays(int count, unsigned seed, float extent) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    std::normal_distribution<float> n;
    std::vector<Ray> rays(count);
    for (auto& r : rays) {
        r.origin = extent * vec3(u(rng), u(rng), u(rng));
        r.dir = normalize(vec3(n(rng), n(rng), n(rng)));
        r.tMin = 0.0f;
        r.tMax = 1e30f;
    }
    return rays;
}

// One layout's BVH over a mesh, traced by its CPU reference.
struct Accel {
    bool wide;
    accel::Bvh binary;
    accel::WideBvh wideBvh;

    Accel(bool wideLayout, std::span<const vec3> positions, std::span<const uvec3> triangles) : wide(wideLayout) {
        if (wide)
            wideBvh = accel::buildWideBvh(positions, triangles);
        else
            binary = accel::buildBvh(positions, triangles);
    }
    const accel::BvhStats& stats() const { return wide ? wideBvh.stats : binary.stats; }
    Hit trace(const Ray& r, bool anyHit) const {
        return wide ? traceWideBvh(wideBvh.view(), r, anyHit) : traceBvh(binary.view(), r, anyHit);
    }
};

// Runs the layout's GPU kernel: returns (t, prim) per ray.
std::vector<Hit> traceGpu(const Accel& a, const std::vector<Ray>& rays, bool anyHit) {
    gpu::Context& ctx = test::gpuContext();
    auto texels = [&](const std::vector<uvec4>& data) {
        gpu::Buffer b(ctx, data.size() * 16, VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, VK_FORMAT_R32G32B32A32_UINT);
        b.upload(std::span<const uvec4>(data));
        return b;
    };
    gpu::Buffer nodes = texels(a.wide ? a.wideBvh.units : a.binary.nodes);
    gpu::Buffer tris = texels(a.wide ? a.wideBvh.units : a.binary.tris);
    gpu::Buffer rayBuf(ctx, rays.size() * sizeof(Ray), 0, VK_FORMAT_R32G32B32A32_UINT);
    rayBuf.upload(std::span<const Ray>(rays));
    gpu::Buffer hitBuf(ctx, rays.size() * 16, 0, VK_FORMAT_R32G32B32A32_UINT);
    static gpu::Kernel kernels[2][2] = {
        {{ctx, "trace_rays_closest", kSpv_trace_rays_closest, 8}, {ctx, "trace_rays_any", kSpv_trace_rays_any, 8}},
        {{ctx, "trace_rays_wide_closest", kSpv_trace_rays_wide_closest, 8},
         {ctx, "trace_rays_wide_any", kSpv_trace_rays_wide_any, 8}}};
    struct {
        std::uint32_t count, anyHit;
    } push{std::uint32_t(rays.size()), anyHit ? 1u : 0u};
    kernels[a.wide][anyHit]
        .run({&nodes, &tris, &rayBuf, &hitBuf}, gpu::groupsFor(rays.size(), 64), 1, 1, &push, sizeof(push));
    std::vector<vec4> raw = hitBuf.download<vec4>(rays.size());
    std::vector<Hit> hits(rays.size());
    for (std::size_t i = 0; i < raw.size(); ++i)
        hits[i] = Hit{raw[i].x, floatBitsToUint(raw[i].y), vec2(raw[i].z, raw[i].w), 0u};
    return hits;
}

// The parameter: the wide layout (else the binary one).
class TraceTest : public test::GpuTest, public ::testing::WithParamInterface<bool> {};
class WideBvhDeepStack : public test::GpuTest {};

}  // namespace

TEST_P(TraceTest, CpuTraversalMatchesBruteForce) {
    const TestMesh m = test::triangleSoup(3000, 7);
    const Accel bvh(GetParam(), m.positions, m.triangles);
    std::printf("soup: %zu triangles, %u nodes, %u leaves, depth %u, SAH cost %.1f, built in %.1f ms\n",
                m.triangles.size(), bvh.stats().nodes, bvh.stats().leaves, bvh.stats().maxDepth, bvh.stats().sahCost,
                bvh.stats().buildMs);
    const std::vector<Ray> rays = randomRays(4000, 11, 1.5f);
    int hits = 0;
    for (const Ray& r : rays) {
        const Hit a = bvh.trace(r, false);
        const Hit b = bruteForce(m, r, false);
        ASSERT_EQ(a.prim, b.prim);
        if (b.prim != kNoHit) {
            ++hits;
            EXPECT_EQ(a.t, b.t);  // the same triangle test on the same floats
        }
        // Any-hit: occluded exactly when the closest hit exists.
        EXPECT_EQ(bvh.trace(r, true).prim != kNoHit, b.prim != kNoHit);
    }
    EXPECT_GT(hits, 1000);  // the test exercises hits, not only misses
}

TEST_P(TraceTest, GpuTraversalMatchesCpu) {
    const TestMesh m = test::icosphere(5, 1.0f);  // 20480 triangles
    TestMesh all = test::triangleSoup(5000, 3);
    const std::uint32_t base = std::uint32_t(all.positions.size());
    all.positions.insert(all.positions.end(), m.positions.begin(), m.positions.end());
    for (auto t : m.triangles) all.triangles.push_back(t + uvec3(base));
    const Accel bvh(GetParam(), all.positions, all.triangles);
    const std::vector<Ray> rays = randomRays(20000, 5, 2.0f);
    for (bool anyHit : {false, true}) {
        const std::vector<Hit> gpuHits = traceGpu(bvh, rays, anyHit);
        int mismatched = 0;
        double worst = 0.0;
        for (std::size_t i = 0; i < rays.size(); ++i) {
            const Hit c = bvh.trace(rays[i], anyHit);
            if (anyHit) {
                mismatched += (c.prim != kNoHit) != (gpuHits[i].prim != kNoHit);
                continue;
            }
            mismatched += c.prim != gpuHits[i].prim;
            if (c.prim != kNoHit) worst = std::max(worst, double(std::abs(c.t - gpuHits[i].t) / c.t));
        }
        std::printf("%s: %d of %zu rays disagree, max relative t difference %.3g\n", anyHit ? "any hit" : "closest hit",
                    mismatched, rays.size(), worst);
        EXPECT_EQ(mismatched, 0);
        EXPECT_LE(worst, 1e-6);
    }
}

TEST_P(TraceTest, ClosedMeshIsWatertightAtEdgesAndVertices) {
    // Rays from points inside a closed mesh aimed exactly at its vertices and edge midpoints,
    // where a non-watertight test lets rays slip between triangles.
    const TestMesh m = test::icosphere(3, 1.0f, vec3(0.3f, -0.2f, 0.1f));
    const Accel bvh(GetParam(), m.positions, m.triangles);
    std::vector<Ray> rays;
    const vec3 origins[] = {vec3(0.3f, -0.2f, 0.1f), vec3(0.5f, 0.1f, -0.2f), vec3(0.0f, -0.5f, 0.4f)};
    for (vec3 o : origins) {
        for (const vec3& p : m.positions) rays.push_back(Ray{o, 0.0f, p - o, 1e30f});
        for (auto t : m.triangles)
            for (int k = 0; k < 3; ++k) {
                vec3 e = 0.5f * (m.positions[t[k]] + m.positions[t[(k + 1) % 3]]);
                rays.push_back(Ray{o, 0.0f, e - o, 1e30f});
            }
    }
    int leaksCpu = 0;
    for (const Ray& r : rays) leaksCpu += bvh.trace(r, false).prim == kNoHit;
    const std::vector<Hit> gpuHits = traceGpu(bvh, rays, false);
    int leaksGpu = 0;
    for (const Hit& h : gpuHits) leaksGpu += h.prim == kNoHit;
    std::printf("%zu rays through vertices and edges: %d leaks on the CPU, %d on the GPU\n", rays.size(), leaksCpu,
                leaksGpu);
    EXPECT_EQ(leaksCpu, 0);
    EXPECT_EQ(leaksGpu, 0);
}

TEST_P(TraceTest, OffsetOriginsNeverSelfIntersect) {
    // From hit points on a sphere far from the world origin (large ulps), rays leave towards
    // the outside (nothing else to hit) and towards the inside (must hit another triangle far away).
    for (vec3 center : {vec3(0.0f), vec3(1000.0f, -500.0f, 250.0f)}) {
        const TestMesh m = test::icosphere(3, 1.0f, center);
        const Accel bvh(GetParam(), m.positions, m.triangles);
        std::mt19937 rng(1);
        std::uniform_real_distribution<float> u(0.0f, 1.0f);
        int selfHits = 0, tests = 0;
        for (std::uint32_t i = 0; i < m.triangles.size(); ++i) {
            const uvec3 t = m.triangles[i];
            const vec3 a = m.positions[t.x], b = m.positions[t.y], c = m.positions[t.z];
            vec3 n = normalize(cross(b - a, c - a));
            if (dot(n, a - center) < 0.0f) n = -n;  // outward
            float r1 = u(rng), r2 = u(rng);
            if (r1 + r2 > 1.0f) { r1 = 1.0f - r1; r2 = 1.0f - r2; }
            const vec3 p = a + r1 * (b - a) + r2 * (c - a);
            // Outward: tangent-ish grazing directions too.
            for (float lift : {1.0f, 0.1f, 0.01f}) {
                vec3 tangent = normalize(b - a);
                vec3 d = normalize(lift * n + tangent);
                Ray out{offsetRayOrigin(p, n), 0.0f, d, 1e30f};
                const Hit h = bvh.trace(out, false);
                selfHits += h.prim != kNoHit;
                Ray in{offsetRayOrigin(p, -n), 0.0f, normalize(-lift * n + tangent), 1e30f};
                const Hit hi = bvh.trace(in, false);
                selfHits += hi.prim == i || hi.prim == kNoHit;
                tests += 2;
            }
        }
        std::printf("center (%g, %g, %g): %d self-intersections in %d rays\n", center.x, center.y, center.z, selfHits,
                    tests);
        EXPECT_EQ(selfHits, 0);
    }
}

TEST_P(TraceTest, EmptyAndSingleTriangleScenes) {
    const Accel empty(GetParam(), {}, {});
    Ray r{vec3(0.0f), 0.0f, vec3(0.0f, 0.0f, 1.0f), 1e30f};
    EXPECT_EQ(empty.trace(r, false).prim, kNoHit);
    const std::vector<vec3> p = {vec3(-1, -1, 2), vec3(1, -1, 2), vec3(0, 1, 2)};
    const std::vector<uvec3> t = {uvec3(0, 1, 2)};
    const Accel one(GetParam(), p, t);
    const Hit h = one.trace(r, false);
    EXPECT_EQ(h.prim, 0u);
    EXPECT_FLOAT_EQ(h.t, 2.0f);
    EXPECT_EQ(traceGpu(one, {r}, false)[0].prim, 0u);
    EXPECT_EQ(traceGpu(empty, {r}, false)[0].prim, kNoHit);
}

// The wide layout's contract (wide_bvh.glsl): every child's decoded box contains its subtree's
// triangles with a slack of at least 1/128 grid step, its units hold exactly those triangles,
// and each unit is reached once.
TEST(WideBvh, QuantizedBoxesContainTheirTriangles) {
    TestMesh m = test::triangleSoup(4000, 9);
    const TestMesh far = test::icosphere(3, 0.01f, vec3(1000.0f, -500.0f, 250.0f));  // large ulps, tiny nodes
    const std::uint32_t base0 = std::uint32_t(m.positions.size());
    m.positions.insert(m.positions.end(), far.positions.begin(), far.positions.end());
    for (auto t : far.triangles) m.triangles.push_back(t + uvec3(base0));
    const accel::WideBvh bvh = accel::buildWideBvh(m.positions, m.triangles);
    const std::size_t units = bvh.units.size() / kWideBvhUnitTexels;
    std::vector<int> reached(units, 0);
    std::vector<std::uint32_t> seen;  // original triangle indices found in leaves
    // Walk: (node unit, the box its parent gave it); the root's box is everything.
    struct Item {
        std::uint32_t unit;
        dvec3 lo, hi;
    };
    std::vector<Item> todo{{0u, dvec3(-1e30), dvec3(1e30)}};
    reached[0] = 1;
    while (!todo.empty()) {
        const Item it = todo.back();
        todo.pop_back();
        const uvec4* n = &bvh.units[std::size_t(it.unit) * kWideBvhUnitTexels];
        const uint imask = n[0].w >> 24u, nodeBase = n[1].x, ends = n[1].y;
        const uvec3 qlo(n[1].z, n[1].w, n[2].x), qhi(n[2].y, n[2].z, n[2].w);
        for (uint i = 0; i < kWideBvhWidth; ++i) {
            const uint begin = i == 0 ? 0u : (ends >> (8 * (i - 1))) & 0xffu, end = (ends >> (8 * i)) & 0xffu;
            dvec3 lo, hi, step;
            for (int a = 0; a < 3; ++a) {
                step[a] = std::ldexp(1.0, int((n[0].w >> (8 * a)) & 0xffu) - 127);
                const double origin = double(uintBitsToFloat(n[0][a]));
                lo[a] = origin + double((qlo[a] >> (8 * i)) & 0xffu) * step[a];
                hi[a] = origin + double((qhi[a] >> (8 * i)) & 0xffu) * step[a];
            }
            if ((imask >> i) & 1u) {
                ASSERT_EQ(end, begin + 1);
                ++reached[nodeBase + begin];
                todo.push_back({nodeBase + begin, max(it.lo, lo), min(it.hi, hi)});  // inside all ancestors
                continue;
            }
            for (uint u = nodeBase + begin; u < nodeBase + end; ++u) {
                ++reached[u];
                seen.push_back(bvh.units[std::size_t(u) * kWideBvhUnitTexels].w);
                for (int k = 0; k < 3; ++k) {
                    const vec3 v = uintBitsToFloat(uvec3(bvh.units[std::size_t(u) * kWideBvhUnitTexels + k]));
                    for (int a = 0; a < 3; ++a) {
                        EXPECT_LE(lo[a] + step[a] / 128.0, double(v[a]));
                        EXPECT_GE(hi[a] - step[a] / 128.0, double(v[a]));
                        EXPECT_LE(it.lo[a], double(v[a]));
                        EXPECT_GE(it.hi[a], double(v[a]));
                    }
                }
            }
        }
    }
    for (std::size_t u = 0; u < units; ++u) EXPECT_EQ(reached[u], 1) << "unit " << u;
    std::sort(seen.begin(), seen.end());
    ASSERT_EQ(seen.size(), m.triangles.size());
    for (std::size_t i = 0; i < seen.size(); ++i) EXPECT_EQ(seen[i], i);
    EXPECT_LE(bvh.stats.stackDepth, kWideBvhStackSize);
}

// Nested square tubes around the x axis, tube k at x in [2^-k, 1.5 * 2^-k] with half-width
// 2^-k, and a target across the axis inside the largest: the SAH splits off a few tubes per
// level, so the wide tree is a chain with interior siblings at every node, and its traversal
// needs a deep stack.
TestMesh nestedTubes(int tubes) {
    TestMesh m;
    m.positions = {vec3(1.25f, -0.25f, -0.25f), vec3(1.25f, 0.5f, -0.25f), vec3(1.25f, -0.25f, 0.5f)};
    m.triangles = {uvec3(0, 1, 2)};
    for (int k = 0; k < tubes; ++k) {
        const float x0 = std::ldexp(1.0f, -k), x1 = 1.5f * x0, r = x0;
        for (int side = 0; side < 4; ++side) {
            // The wall at y = +-r (sides 0, 1) or z = +-r (2, 3), two triangles.
            auto at = [&](float x, float u) {
                const float w = side % 2 == 0 ? r : -r;
                return side < 2 ? vec3(x, w, u) : vec3(x, u, w);
            };
            const std::uint32_t b = std::uint32_t(m.positions.size());
            for (vec3 p : {at(x0, -r), at(x1, -r), at(x1, r), at(x0, r)}) m.positions.push_back(p);
            m.triangles.push_back(uvec3(b, b + 1, b + 2));
            m.triangles.push_back(uvec3(b, b + 2, b + 3));
        }
    }
    return m;
}

// Rays from points on the axis (at any scale) towards random points on the mesh, and rays along
// the axis from inside the smallest tubes: those descend the whole chain first (its nodes are
// nearer than their siblings), pushing an entry per level, and hit the target, which only the
// deepest entry of the stack leads to.
std::vector<Ray> tubeRays(const TestMesh& m, int count, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<Ray> rays(count);
    for (int i = 0; i < count / 4; ++i) {
        const vec3 origin(std::ldexp(u(rng), -40), std::ldexp(u(rng) - 0.5f, -42), std::ldexp(u(rng) - 0.5f, -42));
        rays[i] = Ray{origin, 0.0f, normalize(vec3(1.0f, std::ldexp(u(rng) - 0.5f, -44), 0.0f)), 1e30f};
    }
    for (Ray& r : std::span(rays).subspan(count / 4)) {
        const uvec3 t = m.triangles[std::size_t(u(rng) * float(m.triangles.size())) % m.triangles.size()];
        float a = u(rng), b = u(rng);
        if (a + b > 1.0f) { a = 1.0f - a; b = 1.0f - b; }
        const vec3 p0 = m.positions[t.x], p1 = m.positions[t.y], p2 = m.positions[t.z];
        const vec3 target = p0 + a * (p1 - p0) + b * (p2 - p0);
        const vec3 origin(std::ldexp(u(rng), -int(u(rng) * 24.0f)), 0.0f, 0.0f);  // on the axis, at any scale
        r = Ray{origin, 0.0f, normalize(target - origin), 1e30f};
    }
    return rays;
}

// The wide traversal's stack lives in registers (wide_bvh.glsl): deep stacks traverse right on
// the CPU and the GPU, and a tree that would need more entries than the registers hold is
// rebuilt with median splits until it fits.
TEST_F(WideBvhDeepStack, TraversalMatchesBruteForce) {
    // 30 tubes: the SAH tree needs 16 entries, all the registers; 40: it would need 19, and the
    // tree is rebuilt.
    for (int tubes : {30, 40}) {
        const TestMesh m = nestedTubes(tubes);
        const Accel bvh(true, m.positions, m.triangles);
        std::printf("%d tubes: stack %u, median splits from depth %u, binary depth %u\n", tubes, bvh.stats().stackDepth,
                    bvh.stats().medianDepth, bvh.stats().maxDepth);
        EXPECT_LE(bvh.stats().stackDepth, kWideBvhStackSize);
        if (tubes == 30) {
            EXPECT_GT(bvh.stats().stackDepth, 12u);
        } else {
            EXPECT_LT(bvh.stats().medianDepth, accel::buildBvh(m.positions, m.triangles).stats.medianDepth);
        }
        const std::vector<Ray> rays = tubeRays(m, 4000, 3);
        for (bool anyHit : {false, true}) {
            const std::vector<Hit> gpuHits = traceGpu(bvh, rays, anyHit);
            int wrongCpu = 0, wrongGpu = 0, hits = 0;
            for (std::size_t i = 0; i < rays.size(); ++i) {
                const Hit b = bruteForce(m, rays[i], anyHit);
                const Hit c = bvh.trace(rays[i], anyHit);
                hits += b.prim != kNoHit;
                if (anyHit) {
                    wrongCpu += (c.prim != kNoHit) != (b.prim != kNoHit);
                    wrongGpu += (gpuHits[i].prim != kNoHit) != (b.prim != kNoHit);
                } else {
                    wrongCpu += c.prim != b.prim;
                    wrongGpu += gpuHits[i].prim != b.prim;
                }
            }
            std::printf("  %s: %d hits, %d wrong on the CPU, %d on the GPU\n", anyHit ? "any hit" : "closest hit", hits,
                        wrongCpu, wrongGpu);
            EXPECT_GT(hits, 3500);
            EXPECT_EQ(wrongCpu, 0);
            EXPECT_EQ(wrongGpu, 0);
        }
    }
}

INSTANTIATE_TEST_SUITE_P(Layouts, TraceTest, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& info) { return info.param ? "Wide" : "Binary"; });
