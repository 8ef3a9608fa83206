// Traversal: the CPU reference against brute force, the GPU kernel against the CPU reference,
// watertightness on a closed mesh and robust secondary-ray origins.
#include <gtest/gtest.h>

#include "gpu_test_util.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "accel/bvh.h"
#include "gpu/buffer.h"
#include "gpu/kernel.h"
#include "lib/bvh.glsl"
#include "mesh_util.h"
#include "spv/trace_rays.spv.h"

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

// Runs the GPU kernel: returns (t, prim) per ray.
std::vector<Hit> traceGpu(const accel::Bvh& bvh, const std::vector<Ray>& rays, bool anyHit) {
    gpu::Context& ctx = test::gpuContext();
    gpu::Buffer nodes(ctx, bvh.nodes.size() * 16, VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, VK_FORMAT_R32G32B32A32_UINT);
    nodes.upload(std::span<const uvec4>(bvh.nodes));
    gpu::Buffer tris(ctx, bvh.tris.size() * 16, VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, VK_FORMAT_R32G32B32A32_UINT);
    tris.upload(std::span<const uvec4>(bvh.tris));
    gpu::Buffer rayBuf = gpu::Buffer::storage(ctx, std::span<const Ray>(rays));
    gpu::Buffer hitBuf(ctx, rays.size() * 16, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    static gpu::Kernel kernel(ctx, "trace_rays", {kSpv_trace_rays, sizeof(kSpv_trace_rays) / 4}, 8);
    struct {
        std::uint32_t count, anyHit;
    } push{std::uint32_t(rays.size()), anyHit ? 1u : 0u};
    kernel.run({&nodes, &tris, &rayBuf, &hitBuf}, gpu::groupsFor(rays.size(), 64), 1, 1, &push, sizeof(push));
    std::vector<vec4> raw = hitBuf.download<vec4>(rays.size());
    std::vector<Hit> hits(rays.size());
    for (std::size_t i = 0; i < raw.size(); ++i)
        hits[i] = Hit{raw[i].x, floatBitsToUint(raw[i].y), vec2(raw[i].z, raw[i].w), 0u};
    return hits;
}

using TraceTest = test::GpuTest;

}  // namespace

TEST_F(TraceTest, CpuTraversalMatchesBruteForce) {
    const TestMesh m = test::triangleSoup(3000, 7);
    const accel::Bvh bvh = accel::buildBvh(m.positions, m.triangles);
    std::printf("soup: %zu triangles, %u nodes, %u leaves, depth %u, SAH cost %.1f, built in %.1f ms\n",
                m.triangles.size(), bvh.stats.nodes, bvh.stats.leaves, bvh.stats.maxDepth, bvh.stats.sahCost,
                bvh.stats.buildMs);
    const std::vector<Ray> rays = randomRays(4000, 11, 1.5f);
    int hits = 0;
    for (const Ray& r : rays) {
        const Hit a = traceBvh(bvh.view(), r, false);
        const Hit b = bruteForce(m, r, false);
        ASSERT_EQ(a.prim, b.prim);
        if (b.prim != kNoHit) {
            ++hits;
            EXPECT_EQ(a.t, b.t);  // the same triangle test on the same floats
        }
        // Any-hit: occluded exactly when the closest hit exists.
        EXPECT_EQ(traceBvh(bvh.view(), r, true).prim != kNoHit, b.prim != kNoHit);
    }
    EXPECT_GT(hits, 1000);  // the test exercises hits, not only misses
}

TEST_F(TraceTest, GpuTraversalMatchesCpu) {
    const TestMesh m = test::icosphere(5, 1.0f);  // 20480 triangles
    TestMesh all = test::triangleSoup(5000, 3);
    const std::uint32_t base = std::uint32_t(all.positions.size());
    all.positions.insert(all.positions.end(), m.positions.begin(), m.positions.end());
    for (auto t : m.triangles) all.triangles.push_back(t + uvec3(base));
    const accel::Bvh bvh = accel::buildBvh(all.positions, all.triangles);
    const std::vector<Ray> rays = randomRays(20000, 5, 2.0f);
    for (bool anyHit : {false, true}) {
        const std::vector<Hit> gpuHits = traceGpu(bvh, rays, anyHit);
        int mismatched = 0;
        double worst = 0.0;
        for (std::size_t i = 0; i < rays.size(); ++i) {
            const Hit c = traceBvh(bvh.view(), rays[i], anyHit);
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

TEST_F(TraceTest, ClosedMeshIsWatertightAtEdgesAndVertices) {
    // Rays from points inside a closed mesh aimed exactly at its vertices and edge midpoints,
    // where a non-watertight test lets rays slip between triangles.
    const TestMesh m = test::icosphere(3, 1.0f, vec3(0.3f, -0.2f, 0.1f));
    const accel::Bvh bvh = accel::buildBvh(m.positions, m.triangles);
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
    for (const Ray& r : rays) leaksCpu += traceBvh(bvh.view(), r, false).prim == kNoHit;
    const std::vector<Hit> gpuHits = traceGpu(bvh, rays, false);
    int leaksGpu = 0;
    for (const Hit& h : gpuHits) leaksGpu += h.prim == kNoHit;
    std::printf("%zu rays through vertices and edges: %d leaks on the CPU, %d on the GPU\n", rays.size(), leaksCpu,
                leaksGpu);
    EXPECT_EQ(leaksCpu, 0);
    EXPECT_EQ(leaksGpu, 0);
}

TEST_F(TraceTest, OffsetOriginsNeverSelfIntersect) {
    // From hit points on a sphere far from the world origin (large ulps), rays leave towards
    // the outside (nothing else to hit) and towards the inside (must hit another triangle far away).
    for (vec3 center : {vec3(0.0f), vec3(1000.0f, -500.0f, 250.0f)}) {
        const TestMesh m = test::icosphere(3, 1.0f, center);
        const accel::Bvh bvh = accel::buildBvh(m.positions, m.triangles);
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
                const Hit h = traceBvh(bvh.view(), out, false);
                selfHits += h.prim != kNoHit;
                Ray in{offsetRayOrigin(p, -n), 0.0f, normalize(-lift * n + tangent), 1e30f};
                const Hit hi = traceBvh(bvh.view(), in, false);
                selfHits += hi.prim == i || hi.prim == kNoHit;
                tests += 2;
            }
        }
        std::printf("center (%g, %g, %g): %d self-intersections in %d rays\n", center.x, center.y, center.z, selfHits,
                    tests);
        EXPECT_EQ(selfHits, 0);
    }
}

TEST_F(TraceTest, EmptyAndSingleTriangleScenes) {
    const accel::Bvh empty = accel::buildBvh({}, {});
    Ray r{vec3(0.0f), 0.0f, vec3(0.0f, 0.0f, 1.0f), 1e30f};
    EXPECT_EQ(traceBvh(empty.view(), r, false).prim, kNoHit);
    const std::vector<vec3> p = {vec3(-1, -1, 2), vec3(1, -1, 2), vec3(0, 1, 2)};
    const std::vector<uvec3> t = {uvec3(0, 1, 2)};
    const accel::Bvh one = accel::buildBvh(p, t);
    const Hit h = traceBvh(one.view(), r, false);
    EXPECT_EQ(h.prim, 0u);
    EXPECT_FLOAT_EQ(h.t, 2.0f);
    EXPECT_EQ(traceGpu(one, {r}, false)[0].prim, 0u);
    EXPECT_EQ(traceGpu(empty, {r}, false)[0].prim, kNoHit);
}
