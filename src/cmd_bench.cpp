// `srbf bench ...`: benchmarks that print figures (no pass/fail). `bench rays` traces the same
// primary and shadow rays with the GPU kernels of both BVH layouts (shaders/trace_rays.comp,
// binary; trace_rays_wide.comp, 4-wide; each built once per kind of ray) and with Embree on all
// cores, in one run, and prints Mrays/s of each and their ratio.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "accel/bvh.h"
#include "bench/embree_trace.h"
#include "bench/machine.h"
#include "commands.h"
#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/kernel.h"
#include "lib/wide_bvh.glsl"
#include "scene/geometry.h"
#include "scene/mesh_file.h"
#include "spv/trace_rays_any.spv.h"
#include "spv/trace_rays_closest.spv.h"
#include "spv/trace_rays_wide_any.spv.h"
#include "spv/trace_rays_wide_closest.spv.h"

#ifndef SRBF_SOURCE_DIR
#define SRBF_SOURCE_DIR "."
#endif

namespace srbf::cli {

namespace {

// The kernel's local_size_x, read from its SPIR-V (OpExecutionMode LocalSize), so that
// variants with other workgroup sizes are dispatched right.
std::uint32_t localSizeX(const std::vector<std::uint32_t>& spirv) {
    for (std::size_t i = 5; i < spirv.size();) {
        const std::uint32_t words = spirv[i] >> 16, op = spirv[i] & 0xffffu;
        if (words == 0) break;
        if (op == 16 && words >= 6 && spirv[i + 2] == 17) return spirv[i + 3];  // OpExecutionMode LocalSize
        i += words;
    }
    throw std::runtime_error("SPIR-V without a literal LocalSize execution mode");
}

// A default mesh: relative to the working directory, else to the source tree.
std::string defaultMesh(const std::string& rel) {
    if (std::filesystem::exists(rel)) return rel;
    return std::string(SRBF_SOURCE_DIR) + "/" + rel;
}

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const std::size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// A pinhole camera outside the mesh's bounding sphere, looking at its centre, the sphere
// filling the smaller image dimension; one ray through each pixel centre.
std::vector<Ray> primaryRays(const scene::Mesh& mesh, int width, int height) {
    vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
    for (const vec3& p : mesh.positions) {
        lo = min(lo, p);
        hi = max(hi, p);
    }
    const vec3 center = 0.5f * (lo + hi);
    const float radius = 0.5f * length(hi - lo);
    const float fov = 40.0f * kPi / 180.0f;  // along the smaller dimension
    const vec3 forward = normalize(vec3(-0.3f, -0.25f, -1.0f));
    const vec3 eye = center - forward * (radius / std::sin(0.5f * fov));
    const vec3 right = normalize(cross(forward, vec3(0.0f, 1.0f, 0.0f)));
    const vec3 up = cross(right, forward);
    const float half = std::tan(0.5f * fov);
    const float minDim = float(std::min(width, height));
    std::vector<Ray> rays;
    rays.reserve(std::size_t(width) * height);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            const float sx = (2.0f * (float(x) + 0.5f) - float(width)) / minDim * half;
            const float sy = (float(height) - 2.0f * (float(y) + 0.5f)) / minDim * half;
            rays.push_back(Ray{eye, 0.0f, normalize(forward + sx * right + sy * up),
                               std::numeric_limits<float>::infinity()});
        }
    return rays;
}

// From the primary hits (in pixel order, cycling), towards uniform random directions in the
// hemisphere of the geometric normal turned to the side the primary ray came from.
std::vector<Ray> shadowRays(const scene::Mesh& mesh, const std::vector<Ray>& primary,
                            const std::vector<Hit>& hits, std::size_t count, unsigned seed) {
    std::vector<std::size_t> hitRays;
    for (std::size_t i = 0; i < hits.size(); ++i)
        if (hits[i].prim != kNoHit) hitRays.push_back(i);
    if (hitRays.empty()) throw std::runtime_error("no primary ray hits the mesh: no shadow rays to trace");
    std::mt19937 rng(seed);
    std::normal_distribution<float> normal;
    std::vector<Ray> rays;
    rays.reserve(count);
    for (std::size_t k = 0; k < count; ++k) {
        const std::size_t i = hitRays[k % hitRays.size()];
        const Hit& h = hits[i];
        const uvec3 tri = mesh.triangles[h.prim];
        const vec3 a = mesh.positions[tri.x], b = mesh.positions[tri.y], c = mesh.positions[tri.z];
        const vec3 p = a + h.bary.x * (b - a) + h.bary.y * (c - a);
        vec3 n = normalize(cross(b - a, c - a));
        if (dot(n, primary[i].dir) > 0.0f) n = -n;
        vec3 d;
        do d = vec3(normal(rng), normal(rng), normal(rng));
        while (dot(d, d) < 1e-12f);
        d = normalize(d);
        if (dot(d, n) < 0.0f) d = -d;
        rays.push_back(Ray{offsetRayOrigin(p, n), 0.0f, d, std::numeric_limits<float>::infinity()});
    }
    return rays;
}

// The lockstep model of the wide kernel on lavapipe, which runs a subgroup's invocations as one
// SIMD program and skips no code: each pass of traceWideBvh's outer loop lasts, in node steps and
// in triangle tests, as long as its slowest lane's, and at least one of each (a loop's body runs
// at least once). From the CPU reference's pass log (wideBvhPassLog) for subgroups of
// consecutive rays, the kernels' invocation order. Any-hit rays are modelled without the
// speculation vote (the reference's subgroup is one lane).
struct Lockstep {
    double laneSteps = 0, groupSteps = 0;  // node steps per ray: its own, and its subgroup's
    double laneTris = 0, groupTris = 0;    // triangle tests per ray, likewise
    double missGroups = 0;                 // share of subgroups in which no ray hits
};

Lockstep lockstepModel(const accel::WideBvh& wide, const std::vector<Ray>& rays, bool anyHit, std::size_t subgroupSize) {
    const BvhView view = wide.view();
    std::vector<std::vector<uvec2>> passes(subgroupSize);
    double laneSteps = 0, laneTris = 0, groupSteps = 0, groupTris = 0;
    std::size_t groups = 0, missGroups = 0;
    for (std::size_t first = 0; first < rays.size(); first += subgroupSize, ++groups) {
        const std::size_t lanes = std::min(subgroupSize, rays.size() - first);
        bool hit = false;
        std::size_t outer = 0;
        for (std::size_t l = 0; l < lanes; ++l) {
            passes[l].clear();
            wideBvhPassLog = &passes[l];
            hit |= traceWideBvh(view, rays[first + l], anyHit).prim != kNoHit;
            outer = std::max(outer, passes[l].size());
        }
        for (std::size_t j = 0; j < outer; ++j) {
            std::uint32_t steps = 1, tris = 1;
            for (std::size_t l = 0; l < lanes; ++l) {
                if (j >= passes[l].size()) continue;
                steps = std::max(steps, passes[l][j].x);
                tris = std::max(tris, passes[l][j].y);
                laneSteps += passes[l][j].x;
                laneTris += passes[l][j].y;
            }
            groupSteps += steps;
            groupTris += tris;
        }
        missGroups += !hit;
    }
    wideBvhPassLog = nullptr;
    const double n = double(rays.size());
    return Lockstep{laneSteps / n, groupSteps * double(subgroupSize) / n, laneTris / n,
                    groupTris * double(subgroupSize) / n, double(missGroups) / double(groups)};
}

struct GpuVariant {
    std::string name;
    std::vector<std::uint32_t> spirv;  // traces primary rays, and shadow rays unless spirvAny is set
    std::vector<std::uint32_t> spirvAny;
    bool wide = false;  // traverses the 4-wide layout (else the binary one)
};

// `copies` x `copies` copies of the mesh side by side on a grid in the xz plane, a tenth of
// its extent apart: a large mesh made cheaply from a small one.
scene::Mesh gridOfCopies(const scene::Mesh& mesh, int copies) {
    vec3 lo(std::numeric_limits<float>::infinity()), hi(-std::numeric_limits<float>::infinity());
    for (const vec3& p : mesh.positions) {
        lo = min(lo, p);
        hi = max(hi, p);
    }
    const vec3 pitch = 1.1f * (hi - lo);
    scene::Mesh out;
    for (int i = 0; i < copies; ++i)
        for (int k = 0; k < copies; ++k) {
            const std::uint32_t base = std::uint32_t(out.positions.size());
            const vec3 shift(float(i) * pitch.x, 0.0f, float(k) * pitch.z);
            for (const vec3& p : mesh.positions) out.positions.push_back(p + shift);
            for (const uvec3& t : mesh.triangles) out.triangles.push_back(t + uvec3(base));
        }
    return out;
}

std::vector<std::uint32_t> readSpirv(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error(path + ": cannot open the SPIR-V file");
    std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (bytes.size() < 20 || bytes.size() % 4) throw std::runtime_error(path + ": not a SPIR-V binary");
    std::vector<std::uint32_t> words(bytes.size() / 4);
    std::memcpy(words.data(), bytes.data(), bytes.size());
    if (words[0] != 0x07230203u) throw std::runtime_error(path + ": not a SPIR-V binary (bad magic)");
    return words;
}

struct Args {
    std::vector<std::string> meshes;
    int width = 512, height = 512;
    std::size_t shadowRays = 0;  // 0: as many as primary rays
    int repeat = 5;
    unsigned threads = 0;
    unsigned seed = 1;
    std::string embreeApi = "1M";  // the fastest of the three for Embree here, for both ray kinds
    std::string device;
    std::vector<std::string> spirv;
    std::string statistic = "median";
    accel::BvhBuildOptions bvh;
    int grid = 4;  // also a grid of grid x grid copies of the first mesh (0: none)
    std::vector<std::string> spirvWide;
};

void runBenchRays(const Args& args) {
    std::vector<std::string> meshes = args.meshes;
    if (meshes.empty())
        meshes = {defaultMesh("scenes/meshes/bunny.glb"), defaultMesh("scenes/meshes/dragon_res4.glb")};
    const unsigned threads = args.threads ? args.threads : std::max(1u, std::thread::hardware_concurrency());
    const bench::EmbreeApi api = bench::embreeApiFromName(args.embreeApi);
    std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress lines appear as they come

    gpu::Context ctx(gpu::ContextOptions{.validation = false, .device = args.device});
    std::vector<GpuVariant> variants;
    auto words = [](std::span<const std::uint32_t> spv) { return std::vector<std::uint32_t>(spv.begin(), spv.end()); };
    variants.push_back({"binary", words(kSpv_trace_rays_closest), words(kSpv_trace_rays_any)});
    variants.push_back({"wide", words(kSpv_trace_rays_wide_closest), words(kSpv_trace_rays_wide_any), true});
    for (const std::string& f : args.spirv) variants.push_back({std::filesystem::path(f).filename().string(), readSpirv(f)});
    for (const std::string& f : args.spirvWide)
        variants.push_back({std::filesystem::path(f).filename().string(), readSpirv(f), {}, true});
    // Per variant, the kernels of primary and of shadow rays.
    std::vector<std::array<std::unique_ptr<gpu::Kernel>, 2>> kernels;
    for (const GpuVariant& v : variants)
        kernels.push_back({std::make_unique<gpu::Kernel>(ctx, v.name, v.spirv, 8),
                           std::make_unique<gpu::Kernel>(ctx, v.name, v.spirvAny.empty() ? v.spirv : v.spirvAny, 8)});

    std::printf("machine: %s, %u cores (Embree on %u threads); Vulkan device %s, driver %s\n", bench::cpuModel().c_str(),
                std::thread::hardware_concurrency(), threads, ctx.info().name.c_str(), ctx.info().driver.c_str());
    std::printf("Embree %s via %s; GPU: %s, %s of %d repetitions (after a warm-up) interleaved with Embree's\n",
                bench::EmbreeTracer::version().c_str(), bench::embreeApiName(api),
                "binary (trace_rays.comp), wide (trace_rays_wide.comp) and --spirv variants",
                args.statistic.c_str(), args.repeat);
    std::printf("BVH builder: traversal cost %g, min leaf %u\n", args.bvh.traversalCost, args.bvh.minLeaf);
    std::printf("load average at start: %s\n\n", bench::loadAverage().c_str());

    struct Row {
        std::string mesh, kind, variant;
        std::size_t tris = 0, rays = 0;
        double embree = 0, gpuTime = 0, gpuWall = 0, embreeCpu = 0, gpuCpu = 0;
        std::size_t hitsEmbree = 0, hitsGpu = 0, disagree = 0, otherPrim = 0, otherPrimFarther = 0;
    };
    std::vector<Row> rows;
    struct ModelRow {
        std::string mesh, kind;
        Lockstep model;
    };
    std::vector<ModelRow> modelRows;
    const std::size_t subgroupSize = std::max<std::uint32_t>(ctx.info().subgroupSize, 1u);
    auto stat = [&](const std::vector<double>& v) {
        return args.statistic == "min" ? *std::min_element(v.begin(), v.end()) : median(v);
    };

    struct NamedMesh {
        std::string name;
        scene::Mesh mesh;
    };
    std::vector<NamedMesh> loaded;
    for (const std::string& meshPath : meshes) {
        scene::ObjectGeometry geo;
        scene::MeshStats gstats;
        try {
            scene::loadMesh(meshPath, glm::dmat4(1.0), geo, gstats);
        } catch (const scene::MeshError& e) {
            throw std::runtime_error(meshPath + ": " + e.what());
        }
        scene::Mesh mesh;
        const scene::FinishStats fs = scene::finishObject(mesh, geo, 0);
        if (mesh.triangles.empty()) throw std::runtime_error(meshPath + ": no triangles");
        const std::string name = std::filesystem::path(meshPath).filename().string();
        std::printf("%s: %zu triangles (%zu degenerate dropped)\n", name.c_str(), mesh.triangles.size(), fs.degenerate);
        loaded.push_back({name, std::move(mesh)});
    }
    if (args.grid > 0)
        loaded.push_back({loaded.front().name + "x" + std::to_string(args.grid * args.grid),
                          gridOfCopies(loaded.front().mesh, args.grid)});

    for (const NamedMesh& named : loaded) {
        const std::string& name = named.name;
        const scene::Mesh& mesh = named.mesh;
        const accel::Bvh bvh = accel::buildBvh(mesh.positions, mesh.triangles, args.bvh);
        const accel::WideBvh wide = accel::buildWideBvh(mesh.positions, mesh.triangles, args.bvh);
        const bench::EmbreeTracer embree(mesh.positions, mesh.triangles);
        std::printf("%s: %zu triangles; binary BVH %u nodes, %u leaves, depth %u, SAH cost %.1f, built in %.0f ms; "
                    "wide BVH %u nodes, stack %u, SAH cost %.1f, built in %.0f ms; Embree built in %.0f ms\n",
                    name.c_str(), mesh.triangles.size(), bvh.stats.nodes, bvh.stats.leaves, bvh.stats.maxDepth,
                    bvh.stats.sahCost, bvh.stats.buildMs, wide.stats.nodes, wide.stats.stackDepth, wide.stats.sahCost,
                    wide.stats.buildMs, embree.buildMs());

        auto texels = [&](const std::vector<uvec4>& data) {
            gpu::Buffer b(ctx, data.size() * 16, VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, VK_FORMAT_R32G32B32A32_UINT);
            b.upload(std::span<const uvec4>(data));
            return b;
        };
        gpu::Buffer nodes = texels(bvh.nodes);
        gpu::Buffer tris = texels(bvh.tris);
        gpu::Buffer units = texels(wide.units);

        const std::vector<Ray> primary = primaryRays(mesh, args.width, args.height);
        std::vector<Hit> primaryHits;  // from the first GPU kernel: the shadow rays start there
        for (bool anyHit : {false, true}) {
            const std::vector<Ray> rays =
                anyHit ? shadowRays(mesh, primary, primaryHits, args.shadowRays ? args.shadowRays : primary.size(),
                                    args.seed)
                       : primary;
            // Rays and hits bind as storage buffers (--spirv variants built before) or texel buffers.
            gpu::Buffer rayBuf(ctx, rays.size() * sizeof(Ray), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT,
                               VK_FORMAT_R32G32B32A32_UINT);
            rayBuf.upload(std::span<const Ray>(rays));
            gpu::Buffer hitBuf(ctx, rays.size() * 16, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, VK_FORMAT_R32G32B32A32_UINT);
            const struct {
                std::uint32_t count, anyHit;
            } push{std::uint32_t(rays.size()), anyHit ? 1u : 0u};

            std::vector<std::uint32_t> ePrim;
            std::vector<float> eT;
            std::vector<double> eMs, eCpu;
            std::vector<std::vector<double>> gMs(kernels.size()), wMs(kernels.size()), cMs(kernels.size());
            std::vector<std::uint32_t> groups;
            for (const GpuVariant& v : variants) groups.push_back(gpu::groupsFor(rays.size(), localSizeX(v.spirv)));
            auto runKernel = [&](std::size_t k) {
                const bool w = variants[k].wide;
                return kernels[k][anyHit]->run({w ? &units : &nodes, w ? &units : &tris, &rayBuf, &hitBuf}, groups[k], 1, 1,
                                       &push, sizeof(push));
            };
            for (std::size_t k = 0; k < kernels.size(); ++k) runKernel(k);  // warm-up: lavapipe compiles at the first dispatch
            embree.trace(rays, anyHit, api, threads, ePrim, eT);  // warm-up (page faults, caches)
            for (int r = 0; r < args.repeat; ++r) {
                double cpu = 0.0;
                eMs.push_back(embree.trace(rays, anyHit, api, threads, ePrim, eT, &cpu));
                eCpu.push_back(cpu);
                for (std::size_t k = 0; k < kernels.size(); ++k) {
                    const auto t0 = std::chrono::steady_clock::now();
                    const double c0 = bench::processCpuMs();
                    gMs[k].push_back(runKernel(k));
                    wMs[k].push_back(
                        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
                    cMs[k].push_back(bench::processCpuMs() - c0);
                }
            }
            modelRows.push_back({name, anyHit ? "shadow" : "primary", lockstepModel(wide, rays, anyHit, subgroupSize)});
            const double eMed = stat(eMs);
            std::size_t hitsEmbree = 0;
            for (std::uint32_t p : ePrim) hitsEmbree += p != kNoHit;
            for (std::size_t k = 0; k < kernels.size(); ++k) {
                // Each variant's own hits (its last repetition).
                runKernel(k);
                const std::vector<vec4> raw = hitBuf.download<vec4>(rays.size());
                Row row{name, anyHit ? "shadow" : "primary", variants[k].name, mesh.triangles.size(), rays.size()};
                row.embree = double(rays.size()) / (eMed * 1e3);
                row.gpuTime = double(rays.size()) / (stat(gMs[k]) * 1e3);
                row.gpuWall = double(rays.size()) / (stat(wMs[k]) * 1e3);
                row.embreeCpu = double(rays.size()) / (stat(eCpu) * 1e3);
                row.gpuCpu = double(rays.size()) / (stat(cMs[k]) * 1e3);
                row.hitsEmbree = hitsEmbree;
                for (std::size_t i = 0; i < rays.size(); ++i) {
                    const std::uint32_t g = floatBitsToUint(raw[i].y);
                    row.hitsGpu += g != kNoHit;
                    row.disagree += (g != kNoHit) != (ePrim[i] != kNoHit);
                    if (!anyHit && g != kNoHit && ePrim[i] != kNoHit && g != ePrim[i]) {
                        ++row.otherPrim;  // a tie (shared edge, coincident triangles) unless t differs
                        row.otherPrimFarther += std::abs(raw[i].x - eT[i]) > 1e-4f * eT[i];
                    }
                }
                if (!anyHit && k == 0) {
                    primaryHits.resize(rays.size());
                    for (std::size_t i = 0; i < rays.size(); ++i)
                        primaryHits[i] = Hit{raw[i].x, floatBitsToUint(raw[i].y), vec2(raw[i].z, raw[i].w), 0u};
                }
                rows.push_back(row);
            }
        }
    }

    std::printf("\n%-16s %-7s %-14s %9s %7s | %-29s | %-29s | %-34s\n", "", "", "", "", "",
                "Mrays/s (wall clock)", "Mrays per CPU-second", "hits");
    std::printf("%-16s %-7s %-14s %9s %7s | %7s %7s %7s %5s | %7s %7s %5s %7s | %7s %7s %8s %9s\n", "mesh", "rays",
                "GPU kernel", "triangles", "count", "Embree", "GPU ts", "GPU", "ratio", "Embree", "GPU", "ratio",
                "/binary", "Embree", "GPU", "hit/miss", "other");
    for (const Row& r : rows) {
        double binary = 0.0;  // the binary kernel's rate on the same rays
        for (const Row& b : rows)
            if (b.mesh == r.mesh && b.kind == r.kind && b.variant == "binary") binary = b.gpuCpu;
        std::printf("%-16s %-7s %-14s %9zu %7zu | %7.2f %7.2f %7.2f %5.3f | %7.2f %7.2f %5.3f %7.3f | %7zu %7zu %8zu %9s\n",
                    r.mesh.c_str(), r.kind.c_str(), r.variant.c_str(), r.tris, r.rays, r.embree, r.gpuTime, r.gpuWall,
                    r.gpuTime / r.embree, r.embreeCpu, r.gpuCpu, r.gpuCpu / r.embreeCpu, r.gpuCpu / binary,
                    r.hitsEmbree, r.hitsGpu, r.disagree,
                    r.kind == "shadow" ? "-"
                                       : (std::to_string(r.otherPrim) + "/" + std::to_string(r.otherPrimFarther)).c_str());
    }
    std::printf("\nMrays/s: Embree's from wall time on %u threads; the GPU's from timestamps (GPU ts) and from wall "
                "time around each dispatch (submit + wait); ratio = GPU ts / Embree. Mrays per CPU-second: rays over the "
                "process's CPU time (all threads) while tracing, which load from other processes inflates less than "
                "wall time; /binary: the kernel's Mrays per CPU-second over the binary layout's.\nhit/miss: rays one side hits and the other misses; other triangle: both hit, "
                "different triangles (ties at shared edges or coincident triangles) / of which at distances more than 1e-4 apart.\nload average at end: %s\n",
                threads, bench::loadAverage().c_str());

    std::printf("\nLockstep model of the wide kernel, subgroups of %zu consecutive rays: per ray, the node steps and "
                "triangle tests it needs (lane) and those its subgroup runs (subgroup: each pass of the inner loops as "
                "long as its slowest lane's, at least one); busy = lane / subgroup. Any-hit without the speculation "
                "vote.\n%-16s %-7s | %7s %8s %5s | %7s %8s %5s | %s\n",
                subgroupSize, "mesh", "rays", "nodes", "subgroup", "busy", "tris", "subgroup", "busy",
                "subgroups with no hit");
    for (const ModelRow& r : modelRows) {
        const Lockstep& m = r.model;
        std::printf("%-16s %-7s | %7.2f %8.2f %5.2f | %7.2f %8.2f %5.2f | %.2f\n", r.mesh.c_str(), r.kind.c_str(),
                    m.laneSteps, m.groupSteps, m.laneSteps / m.groupSteps, m.laneTris, m.groupTris,
                    m.laneTris / m.groupTris, m.missGroups);
    }
}

}  // namespace

CLI::App& benchGroup(CLI::App& app) {
    for (CLI::App* sub : app.get_subcommands([](CLI::App* s) { return s->get_name() == "bench"; })) return *sub;
    CLI::App* bench = app.add_subcommand("bench", "Benchmarks: print figures (no pass/fail)");
    bench->require_subcommand(1);
    return *bench;
}

void addBench(CLI::App& app) {
    CLI::App& bench = benchGroup(app);
    auto args = std::make_shared<Args>();
    CLI::App* cmd = bench.add_subcommand(
        "rays", "Trace the same primary and random shadow rays with the GPU kernel and with Embree; print Mrays/s");
    cmd->add_option("--mesh", args->meshes, "Meshes: glTF, PLY or OBJ (default: scenes/meshes/bunny.glb and dragon_res4.glb)");
    cmd->add_option("--width", args->width, "Primary rays: image width")->capture_default_str()->check(CLI::Range(1, 8192));
    cmd->add_option("--height", args->height, "Primary rays: image height")->capture_default_str()->check(CLI::Range(1, 8192));
    cmd->add_option("--shadow-rays", args->shadowRays, "Number of shadow rays (default: as many as primary rays)")
        ->check(CLI::Range(std::size_t(1), std::size_t(1) << 22));
    cmd->add_option("--repeat", args->repeat, "Timed repetitions (after one warm-up)")
        ->capture_default_str()
        ->check(CLI::Range(1, 1000));
    cmd->add_option("--threads", args->threads, "Embree threads (default: all cores)");
    cmd->add_option("--seed", args->seed, "Seed of the shadow-ray directions")->capture_default_str();
    cmd->add_option("--embree-api", args->embreeApi, "Embree API: 1 (rtcIntersect1), 1M (stream: rtcIntersect1M), 8 (packets: rtcIntersect8)")
        ->capture_default_str();
    cmd->add_option("--stat", args->statistic, "Time of a kind of rays: median or min over the repetitions")
        ->capture_default_str()
        ->check(CLI::IsMember({"median", "min"}));
    cmd->add_option("--device", args->device, "Vulkan device: index or name substring (see `srbf info`)");
    cmd->add_option("--spirv", args->spirv,
                    "Also time these trace_rays SPIR-V builds (same bindings and push constants; each traces "
                    "both kinds of rays, told by the push constant anyHit)");
    cmd->add_option("--spirv-wide", args->spirvWide, "Also time these trace_rays_wide SPIR-V builds (likewise)");
    cmd->add_option("--grid", args->grid,
                    "Also trace a grid of N x N copies of the first mesh (a large mesh; 0: none)")
        ->capture_default_str()
        ->check(CLI::Range(0, 16));
    cmd->add_option("--bvh-traversal-cost", args->bvh.traversalCost, "BVH builder: SAH cost of a traversal step")
        ->capture_default_str();
    cmd->add_option("--bvh-min-leaf", args->bvh.minLeaf, "BVH builder: triangle ranges up to this size become leaves")
        ->capture_default_str();
    cmd->callback([args] { runBenchRays(*args); });
}

}  // namespace srbf::cli
