#include "render/renderer.h"

#include "render/accumulation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <array>
#include <stdexcept>
#include <thread>

#include <glm/gtc/packing.hpp>

#include "spv/render.spv.h"
#include "spv/render_background.spv.h"
#include "spv/render_brdf.spv.h"
#include "spv/render_brdf_srbf.spv.h"
#include "spv/render_cosine.spv.h"
#include "spv/render_env.spv.h"
#include "spv/render_mis.spv.h"
#include "spv/render_ris.spv.h"
#include "spv/render_srbf_ris.spv.h"
#include "spv/render_srbf.spv.h"
#include "spv/render_norgl.spv.h"
#include "spv/render_brdf_norgl.spv.h"
#include "spv/render_brdf_srbf_norgl.spv.h"
#include "spv/render_cosine_norgl.spv.h"
#include "spv/render_env_norgl.spv.h"
#include "spv/render_mis_norgl.spv.h"
#include "spv/render_ris_norgl.spv.h"
#include "spv/render_srbf_ris_norgl.spv.h"
#include "spv/render_srbf_norgl.spv.h"
#include "spv/render_lambert.spv.h"
#include "spv/render_brdf_lambert.spv.h"
#include "spv/render_brdf_srbf_lambert.spv.h"
#include "spv/render_cosine_lambert.spv.h"
#include "spv/render_env_lambert.spv.h"
#include "spv/render_mis_lambert.spv.h"
#include "spv/render_ris_lambert.spv.h"
#include "spv/render_srbf_ris_lambert.spv.h"
#include "spv/render_srbf_lambert.spv.h"

namespace srbf::render {

namespace {

template <class T>
gpu::Buffer texels(gpu::Context& ctx, const std::vector<T>& items, VkFormat format) {
    gpu::Buffer b(ctx, items.size() * sizeof(T), VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, format);
    b.upload(std::span<const T>(items));
    return b;
}

// The measured BRDF tables as RGBA32F texels, one per cell (the prepared scene keeps them RGB):
// a texel buffer's reach is counted in elements (lavapipe: 2^27, so 2 GiB of RGBA32F, against a
// storage buffer's 128 MiB), and lavapipe reads texel buffers faster.
std::vector<glm::vec4> rgbaTexels(const std::vector<float>& rgb) {
    std::vector<glm::vec4> out(rgb.size() / 3);
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = glm::vec4(rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2], 0.0f);
    return out;
}

// Texels as RGBA16F (PreparedScene::envTexelsHalf: their values are already half floats).
std::vector<glm::u16vec4> halfTexels(const std::vector<glm::vec4>& texels) {
    std::vector<glm::u16vec4> out(texels.size());
    for (std::size_t i = 0; i < out.size(); ++i)
        out[i] = glm::u16vec4(glm::packHalf1x16(texels[i].x), glm::packHalf1x16(texels[i].y),
                              glm::packHalf1x16(texels[i].z), glm::packHalf1x16(texels[i].w));
    return out;
}

// A uniform buffer holding the kernels' fixed array of `capacity` items (render_layout.glsl).
template <class T>
gpu::Buffer uniforms(gpu::Context& ctx, const std::vector<T>& items, std::uint32_t capacity, const char* what) {
    if (items.size() > capacity)
        throw std::runtime_error("the scene has " + std::to_string(items.size()) + " " + what +
                                 "; the renderer takes at most " + std::to_string(capacity));
    gpu::Buffer b(ctx, std::size_t(capacity) * sizeof(T), VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT);
    b.upload(std::span<const T>(items));
    return b;
}


// The render kernels (Renderer::kernel): render.comp takes any method and the AOVs; each
// method's own kernel (render_<method>.comp) cannot take the others' branches, and is faster
// for it (lavapipe runs both sides of every branch); render_srbf.comp holds srbf's products
// technique, render_srbf_ris.comp its ris technique where kernelFor allows (else render_ris.comp
// runs it). The method is a #define in each file rather than a specialization constant of one:
// lavapipe ran the specialized pipelines slower (README, Layout).
// A kernel, its variant without the RGL materials' code (for scenes that have none), and its
// variant for scenes of Lambert materials alone.
struct KernelSource {
    const char* name;
    std::span<const std::uint32_t> spirv;
    std::span<const std::uint32_t> spirvNoRgl;
    std::span<const std::uint32_t> spirvLambert;
};
#define SRBF_SPIRV(name) std::span<const std::uint32_t>(name, sizeof(name) / sizeof(std::uint32_t))
#define SRBF_KERNEL(name) \
    KernelSource{#name, SRBF_SPIRV(kSpv_##name), SRBF_SPIRV(kSpv_##name##_norgl), SRBF_SPIRV(kSpv_##name##_lambert)}
#define SRBF_NO_KERNEL KernelSource{nullptr, {}, {}, {}}

// Every method, in one place: its command-line name, its kMethod id, the kernel that runs it
// alone (none for those makeRenderPush runs as another method: the oracle and srbf's ris
// technique as ris, srbf at broad points as mis), whether it needs the fitted SRBF lobes, and
// what it is. A method is its techniques' header(s) under shaders/lib, its branch in
// renderSample, its kernel file and a row here.
struct MethodInfo {
    const char* name;
    std::uint32_t id;
    KernelSource kernel;
    bool lobes;
    const char* help;
};
const MethodInfo kMethods[] = {
    {"cosine", kMethodCosine, SRBF_KERNEL(render_cosine), false, "hemisphere"},
    {"env", kMethodEnv, SRBF_KERNEL(render_env), false, "env-map importance sampling"},
    {"brdf", kMethodBrdf, SRBF_KERNEL(render_brdf), false, "BRDF sampling"},
    {"mis", kMethodMis, SRBF_KERNEL(render_mis), false, "env + brdf with multiple importance sampling"},
    {"ris", kMethodRis, SRBF_KERNEL(render_ris), false,
     "env + brdf candidates resampled by radiance x BRDF density, one shadow ray"},
    {"srbf", kMethodSrbf, SRBF_NO_KERNEL, true,
     "SRBF product sampling, see --srbf-technique; fits the lobes or reuses cached fits"},
    {"brdf-srbf", kMethodBrdfSrbf, SRBF_KERNEL(render_brdf_srbf), true,
     "env + sampling of the fitted BRDF lobes, MIS: the paper's baseline"},
    {"oracle", kMethodOracle, SRBF_NO_KERNEL, false, "benchmark: resampling by the true unshadowed integrand"},
};
const KernelSource kAnyKernel = SRBF_KERNEL(render);
const KernelSource kProductsKernel = SRBF_KERNEL(render_srbf);
const KernelSource kSrbfRisKernel = SRBF_KERNEL(render_srbf_ris);
// The background pass has no material code, so one build serves every scene.
const KernelSource kBackgroundKernel{"render_background", SRBF_SPIRV(kSpv_render_background),
                                     SRBF_SPIRV(kSpv_render_background), SRBF_SPIRV(kSpv_render_background)};
#undef SRBF_KERNEL
#undef SRBF_NO_KERNEL
#undef SRBF_SPIRV
// Renderer::kernels_ slots: the any kernel, the products kernel, srbf's ris kernel, the background
// pass, then each method's.
constexpr std::size_t kBackgroundSlot = 3;
constexpr std::size_t kMethodSlots = 4;
constexpr std::size_t kKernelSlots = kMethodSlots + std::size(kMethods);

// The kernel slot of a pass with these options and push constants (makeRenderPush's) on this scene.
std::size_t kernelFor(const RenderOptions& options, const RenderPush& pc, const PreparedScene& scene) {
    if (options.aov != kAovNone) return 0;
    if (options.method == kMethodSrbf && options.srbfTechnique == kSrbfProducts) return 1;
    // render_ris.comp is compiled for the true target alone (SRBF_RIS_TARGET).
    if (pc.method == kMethodRis && (pc.risSettings & 0xffu) != kRisTargetTrue) return 0;
    // render_srbf_ris.comp also for the lobe proposal alone, which is the table's sampler only at
    // Lambert points: where no measured material's bin is broad (with its lobes all broader than
    // the minimum sharpness, the point would sample the table in risSample's mis mode).
    if (options.method == kMethodSrbf && pc.method == kMethodRis && ((pc.risSettings >> 8u) & 0xffu) == kRisProposalSrbf &&
        scene.brdfBinMinSharpness >= pc.minBrdfSharpness)
        return 2;
    for (std::size_t i = 0; i < std::size(kMethods); ++i)
        if (kMethods[i].id == pc.method && kMethods[i].kernel.name) return kMethodSlots + i;
    return 0;
}

const KernelSource& kernelSource(std::size_t slot) {
    return slot == 0                 ? kAnyKernel
           : slot == 1               ? kProductsKernel
           : slot == 2               ? kSrbfRisKernel
           : slot == kBackgroundSlot ? kBackgroundKernel
                                     : kMethods[slot - kMethodSlots].kernel;
}

// The head of render_body.glsl's Progress buffer (a done count per pixel follows).
struct ProgressHead {
    std::uint32_t incomplete, stuck, pad0, pad1;
};

}  // namespace

std::uint32_t methodFromName(const std::string& name) {
    std::string known;
    for (const MethodInfo& m : kMethods) {
        if (name == m.name) return m.id;
        known += std::string(known.empty() ? "" : ", ") + m.name;
    }
    throw std::invalid_argument("--method " + name + ": unknown method (known: " + known + ")");
}

std::string methodHelp() {
    std::string help;
    for (const MethodInfo& m : kMethods) help += std::string(help.empty() ? "" : ", ") + m.name + " (" + m.help + ")";
    return help;
}

bool needsSrbfLobes(const RenderOptions& options) {
    if (options.aov != kAovNone) return false;
    for (const MethodInfo& m : kMethods)
        if (m.id == options.method) return m.lobes;
    return false;
}

std::uint32_t samplerFromName(const std::string& name) {
    if (name == "independent") return kSamplerIndependent;
    if (name == "sobol") return kSamplerSobol;
    if (name == "sobol-joint") return kSamplerSobolJoint;
    throw std::invalid_argument("--sampler " + name + ": unknown sampler (known: independent, sobol, sobol-joint)");
}

std::uint32_t heuristicFromName(const std::string& name) {
    if (name == "balance") return kHeuristicBalance;
    if (name == "power") return kHeuristicPower;
    throw std::invalid_argument("--heuristic " + name + ": unknown MIS heuristic (known: balance, power)");
}

std::uint32_t aovFromName(const std::string& name) {
    if (name == "none") return kAovNone;
    if (name == "normal") return kAovNormal;
    if (name == "depth") return kAovDepth;
    if (name == "primitive") return kAovPrimitive;
    throw std::invalid_argument("--aov " + name + ": unknown AOV (known: normal, depth, primitive)");
}

io::Image aovPreview(const io::Image& aov, std::uint32_t kind) {
    io::Image out(aov.width, aov.height);
    float maxDepth = 0.0f;
    for (float v : aov.rgb)
        if (std::isfinite(v)) maxDepth = std::max(maxDepth, v);
    for (std::size_t i = 0; i < aov.rgb.size(); i += 3) {
        const float v = aov.rgb[i];
        for (int c = 0; c < 3; ++c) {
            float& o = out.rgb[i + c];
            if (kind == kAovNormal) {
                o = 0.5f * aov.rgb[i + c] + 0.5f;
            } else if (kind == kAovDepth) {
                o = maxDepth > 0.0f && v > 0.0f ? 1.0f - 0.9f * v / maxDepth : 0.0f;
            } else {
                const std::uint32_t h = v < 0.0f ? 0u : (std::uint32_t(v) + 1u) * 2654435761u;
                o = v < 0.0f ? 0.0f : 0.2f + 0.8f * float((h >> (8 * c + 8)) & 255u) / 255.0f;
            }
        }
    }
    return out;
}

Renderer::Renderer(gpu::Context& context, const PreparedScene& scene)
    : context_(context),
      scene_(scene),
      bvh_(texels(context, scene.bvh.units, VK_FORMAT_R32G32B32A32_UINT)),
      attrs_(texels(context, scene.attrs, VK_FORMAT_R32G32B32A32_UINT)),  // 3 texels per triangle
      materials_(uniforms(context, scene.materials, kMaxMaterials, "materials")),
      envTexels_(scene.envTexelsHalf ? texels(context, halfTexels(scene.envTexels), VK_FORMAT_R16G16B16A16_SFLOAT)
                                     : texels(context, scene.envTexels, VK_FORMAT_R32G32B32A32_SFLOAT)),
      envmaps_(uniforms(context, scene.envmaps, kMaxEnvMaps, "env maps")),
      dist_(texels(context, scene.dist, VK_FORMAT_R32_SFLOAT)),
      brdfTexels_(texels(context, rgbaTexels(scene.brdfTexels), VK_FORMAT_R32G32B32A32_SFLOAT)),
      lobes_(texels(context, scene.lobes, VK_FORMAT_R32G32B32A32_SFLOAT)),  // 2 texels per lobe
      rgl_(texels(context, scene.rgl, VK_FORMAT_R32_SFLOAT)),
      noPixels_(texels(context, std::vector<std::uint32_t>{0u}, VK_FORMAT_R32_UINT)),
      kernels_(kKernelSlots) {
    const std::uint64_t limit = context.info().maxTexelBufferElements;
    if (scene.dist.size() > limit)
        throw std::runtime_error("the scene's sampling distributions (" + std::to_string(scene.dist.size()) +
                                 " floats) exceed this device's texel buffers (" + std::to_string(limit) + " elements)");
    if (scene.brdfTexels.size() / 3 > limit)
        throw std::runtime_error("the scene's measured BRDF tables (" + std::to_string(scene.brdfTexels.size() / 3) +
                                 " cells, 1,458,000 per measured file) exceed this device's texel buffers (" +
                                 std::to_string(limit) + " elements)");
    if (scene.rgl.size() > limit)
        throw std::runtime_error("the scene's RGL warps and tables (" + std::to_string(scene.rgl.size()) +
                                 " floats) exceed this device's texel buffers (" + std::to_string(limit) + " elements)");
    if (scene.bvh.units.size() > limit || scene.envTexels.size() > limit ||
        2 * scene.lobes.size() > limit)
        throw std::runtime_error("scene too large for this device's texel buffers (" + std::to_string(limit) +
                                 " elements)");
}

gpu::Buffer Renderer::createAccumulation() const {
    const std::uint64_t storageLimit = context_.info().maxStorageBufferRange;
    const std::uint64_t pixels = std::uint64_t(scene_.camera.width) * std::uint64_t(scene_.camera.height);
    if (pixels * sizeof(glm::vec4) > storageLimit) {
        const auto side = std::uint64_t(std::sqrt(double(storageLimit / sizeof(glm::vec4))));
        throw std::runtime_error("the preview of image " + std::to_string(scene_.camera.width) + "x" +
                                 std::to_string(scene_.camera.height) + " needs " +
                                 std::to_string(pixels * sizeof(glm::vec4) >> 20) +
                                 " MiB of accumulation (16 bytes per pixel), beyond this device's storage buffer range (" +
                                 std::to_string(storageLimit >> 20) + " MiB): at most " +
                                 std::to_string(storageLimit / sizeof(glm::vec4)) + " pixels, e.g. " +
                                 std::to_string(side) + "x" + std::to_string(side));
    }
    gpu::Buffer accum(context_, pixels * sizeof(glm::vec4), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    std::vector<glm::vec4> zeros(pixels, glm::vec4(0.0f));
    accum.upload(std::span<const glm::vec4>(zeros));
    return accum;
}

gpu::Kernel& Renderer::kernel(std::size_t slot) {
    if (!kernels_[slot]) {
        const KernelSource& k = kernelSource(slot);
        auto any = [&](std::uint32_t kind) {
            return std::any_of(scene_.materials.begin(), scene_.materials.end(),
                               [&](const MaterialGpu& m) { return m.kind == kind; });
        };
        const std::span<const std::uint32_t> spirv = any(kMaterialRgl)        ? k.spirv
                                                     : any(kMaterialMeasured) ? k.spirvNoRgl
                                                                              : k.spirvLambert;
        kernels_[slot] = std::make_unique<gpu::Kernel>(context_, k.name, spirv, std::uint32_t(sizeof(RenderPush)));
    }
    return *kernels_[slot];
}

namespace {

// 1 where `centre` holds at the pixel's centre and at its neighbours', per pixel of the region
// (x, y, width, height in the image; row-major), evaluated on the CPU's threads at the region's
// pixels and the image's pixels around it.
template <class Centre>
std::vector<std::uint8_t> neighbourhoodsWhere(const RenderPush& pc, glm::uvec4 region, const Centre& centre) {
    const std::uint32_t x0 = region.x > 0 ? region.x - 1 : 0, y0 = region.y > 0 ? region.y - 1 : 0;
    const std::uint32_t x1 = std::min(region.x + region.z + 1, pc.width), y1 = std::min(region.y + region.w + 1, pc.height);
    const std::uint32_t w = x1 - x0;
    std::vector<std::uint8_t> centres(std::size_t(w) * (y1 - y0), 0);
    const unsigned threads = std::max(1u, std::min(8u, std::thread::hardware_concurrency()));
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t)
        pool.emplace_back([&, t] {
            for (std::uint32_t y = y0 + t; y < y1; y += threads)
                for (std::uint32_t x = x0; x < x1; ++x)
                    centres[std::size_t(y - y0) * w + (x - x0)] = centre(glm::uvec2(x, y)) ? 1 : 0;
        });
    for (std::thread& th : pool) th.join();
    std::vector<std::uint8_t> out(std::size_t(region.z) * region.w, 1);
    for (std::uint32_t y = region.y; y < region.y + region.w; ++y)
        for (std::uint32_t x = region.x; x < region.x + region.z; ++x)
            for (std::uint32_t v = y > y0 ? y - 1 : y; v <= std::min(y + 1, y1 - 1); ++v)
                for (std::uint32_t u = x > x0 ? x - 1 : x; u <= std::min(x + 1, x1 - 1); ++u)
                    if (!centres[std::size_t(v - y0) * w + (u - x0)])
                        out[std::size_t(y - region.y) * region.z + (x - region.x)] = 0;
    return out;
}

}  // namespace

// A pixel beside a sharp centre is sharp too: its samples, jittered over the pixel, may reach
// the sharp surface (silhouettes, material edges), where mis is the worse technique (grazing
// highlights of the sun on the Cayman sphere's rim).
std::vector<std::uint8_t> srbfBroadPixels(const PreparedScene& scene, const RenderPush& pc, glm::uvec4 region) {
    const SceneView view = scene.view();
    return neighbourhoodsWhere(pc, region, [&](glm::uvec2 pixel) { return srbfPixelIsBroad(view, pc, pixel); });
}

// Beside a centre that hits, a pixel's jittered samples may hit too, which the background pass
// hands on to the method's kernel: the margin keeps those few.
std::vector<std::uint8_t> skyPixels(const PreparedScene& scene, const RenderPush& pc, glm::uvec4 region) {
    const SceneView view = scene.view();
    return neighbourhoodsWhere(pc, region, [&](glm::uvec2 pixel) {
        return traceWideBvh(view.bvh, cameraRay(pc, glm::vec2(pixel) + glm::vec2(0.5f)), false).prim == kNoHit;
    });
}

bool srbfSplits(const RenderOptions& options, const RenderPush& pc) {
    return options.srbfSplit && options.method == kMethodSrbf && options.aov == kAovNone && pc.method == kMethodRis &&
           (pc.flags & kFlagBroadToMis) != 0u;
}

double Renderer::renderPass(gpu::Buffer& accum, const RenderOptions& options, std::uint32_t firstSample,
                            std::uint32_t samples) {
    const scene::Camera& cam = scene_.camera;
    if (samples == 0) throw std::invalid_argument("a render pass needs at least 1 sample");
    if (needsSrbfLobes(options) && !scene_.srbfLobesSet)
        throw std::invalid_argument("--method srbf and brdf-srbf need fitted SRBF lobes (setSrbfLobes)");
    for (std::uint32_t k : {options.risCandidates, options.oracleCandidates})
        if (k < 2 || k % 2 != 0 || k > kMaxRisCandidates)
            throw std::invalid_argument("RIS candidates must be even, 2 to " + std::to_string(kMaxRisCandidates) + " (got " +
                                        std::to_string(k) + ")");
    for (std::uint32_t picks : {options.risPicks, options.srbfPicks})
        if (picks < 1 || picks > 2) throw std::invalid_argument("RIS picks must be 1 or 2 (got " + std::to_string(picks) + ")");
    const glm::uvec4 region = renderRegion(cam, options);
    const std::size_t pixels = std::size_t(region.z) * std::size_t(region.w);
    if (accum.size() < pixels * sizeof(glm::vec4))
        throw std::invalid_argument("renderPass: the accumulation buffer is smaller than the region rendered");
    const VkDeviceSize progressBytes = sizeof(ProgressHead) + pixels * sizeof(std::uint32_t);
    if (progress_.size() != progressBytes) progress_ = gpu::Buffer(context_, progressBytes, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    RenderPush pc = makeRenderPush(scene_, options, firstSample, samples);
    std::array<const gpu::Buffer*, kRenderBindings> buffers{};
    buffers[kBindBvhNodes] = &bvh_;  // the wide layout's one unit array serves both (lib/wide_bvh.glsl)
    buffers[kBindBvhTris] = &bvh_;
    buffers[kBindAttrs] = &attrs_;
    buffers[kBindMaterials] = &materials_;
    buffers[kBindEnvTexels] = &envTexels_;
    buffers[kBindEnvMaps] = &envmaps_;
    buffers[kBindAccum] = &accum;
    buffers[kBindDist] = &dist_;
    buffers[kBindBrdfTexels] = &brdfTexels_;
    buffers[kBindLobes] = &lobes_;
    buffers[kBindProgress] = &progress_;
    buffers[kBindRgl] = &rgl_;  // kBindPixels: each dispatch's own (below)
    // The pass's dispatches: the region's grid, or lists of its pixels (render_body.glsl):
    // - with srbf's split, the pixels whose centres are sharp in srbf's kernel and the others in
    //   mis's. At a broad point srbf's ris technique is compensated mis (risSample's mis mode),
    //   so the split changes which estimator a sample uses only where its point and its pixel's
    //   centre differ; both are unbiased.
    // - with the background pass, the sky's pixels first in render_background.comp, up to each
    //   one's first sample that hits the scene; those that have one resume there in the kernel
    //   their class has (mis's with the split: the sky is broad), the others never run it.
    struct Dispatch {
        gpu::Kernel* kernel;
        RenderPush pc;
        const gpu::Buffer* pixels;
        std::uint32_t groupsX, groupsY;
    };
    std::vector<Dispatch> dispatches;
    const bool split = srbfSplits(options, pc), sky = options.backgroundPass && options.aov == kAovNone;
    RenderPush mis = pc;
    mis.method = kMethodMis;  // with srbf's compensation and heuristic, as makeRenderPush's all-broad case
    double ms = 0.0;
    if (split || sky) {
        const PixelLists& lists = pixelLists(pc, region, split, sky);
        auto listDispatch = [&](std::size_t slot, const RenderPush& p, const gpu::Buffer& list, std::uint32_t count) {
            RenderPush lp = p;
            lp.flags |= kFlagPixelList;
            const std::uint32_t groups = gpu::groupsFor(count, kRenderGroupSize * kRenderGroupSize);
            const std::uint32_t x = std::min(groups, 65535u);
            return Dispatch{&kernel(slot), lp, &list, x, gpu::groupsFor(groups, x)};
        };
        if (lists.mainCount) dispatches.push_back(listDispatch(kernelFor(options, pc, scene_), pc, lists.main, lists.mainCount));
        if (lists.misCount) dispatches.push_back(listDispatch(kernelFor(options, mis, scene_), mis, lists.mis, lists.misCount));
        if (lists.skyCount) {
            Dispatch d = listDispatch(kBackgroundSlot, pc, lists.sky, lists.skyCount);
            const ProgressHead zero{};
            progress_.upload(&zero, sizeof(zero));
            buffers[kBindPixels] = d.pixels;
            ms += d.kernel->run(buffers, d.groupsX, d.groupsY, 1, &d.pc, sizeof(d.pc));
            ProgressHead head;
            progress_.download(&head, sizeof(head));
            if (head.incomplete > 0) {
                const RenderPush& p = split ? mis : pc;
                dispatches.push_back(listDispatch(kernelFor(options, p, scene_), p, lists.sky, lists.skyCount));
                dispatches.back().pc.flags |= kFlagResumePass;
            }
        }
    } else {
        dispatches.push_back({&kernel(kernelFor(options, pc, scene_)), pc, &noPixels_,
                              gpu::groupsFor(std::uint64_t(region.z), kRenderGroupSize),
                              gpu::groupsFor(std::uint64_t(region.w), kRenderGroupSize)});
    }
    // lavapipe ends a shader invocation's loops after 65,535 iterations in all; the pixels that
    // ran out keep the samples they finished, and dispatching again resumes them (render_body.glsl).
    for (;;) {
        const ProgressHead zero{};
        progress_.upload(&zero, sizeof(zero));
        for (Dispatch& d : dispatches) {
            buffers[kBindPixels] = d.pixels;
            ms += d.kernel->run(buffers, d.groupsX, d.groupsY, 1, &d.pc, sizeof(d.pc));
        }
        ProgressHead head;
        progress_.download(&head, sizeof(head));
        if (head.incomplete == 0) return ms;
        if (head.stuck > 0)
            throw std::runtime_error("one sample needs more loop iterations than this Vulkan driver runs per shader "
                                     "invocation (lavapipe: 65,535) at " + std::to_string(head.stuck) +
                                     " pixels; the scene or the method's settings are too heavy for it");
        for (Dispatch& d : dispatches) d.pc.flags |= kFlagResumePass;
        ++resumedDispatches_;
    }
}

const Renderer::PixelLists& Renderer::pixelLists(const RenderPush& pc, glm::uvec4 region, bool split, bool sky) {
    // What srbfPixelIsBroad and skyPixels read of the push constants: the camera, the image and
    // the settings.
    const std::vector<float> key = {pc.eye.x,     pc.eye.y,     pc.eye.z,         pc.right.x,  pc.right.y,
                                    pc.right.z,   pc.up.x,      pc.up.y,          pc.up.z,     pc.forward.x,
                                    pc.forward.y, pc.forward.z, pc.tanHalfFovY,   pc.aspect,   float(pc.width),
                                    float(pc.height), float(pc.envLobes), pc.minBrdfSharpness, float(split), float(sky)};
    if (key != listKey_) {
        listKey_ = key;
        pixelLists_.clear();
    }
    for (const PixelLists& l : pixelLists_)
        if (l.region == region) return l;
    const std::vector<std::uint8_t> broadPixels = split ? srbfBroadPixels(scene_, pc, region) : std::vector<std::uint8_t>();
    const std::vector<std::uint8_t> skyPixels = sky ? render::skyPixels(scene_, pc, region) : std::vector<std::uint8_t>();
    std::vector<std::uint32_t> main{0u}, mis{0u}, skyList{0u};  // the length first
    for (std::uint32_t y = 0; y < region.w; ++y)
        for (std::uint32_t x = 0; x < region.z; ++x) {
            const std::size_t i = std::size_t(y) * region.z + x;
            (sky && skyPixels[i] ? skyList : split && broadPixels[i] ? mis : main).push_back(x | y << 16);
        }
    PixelLists l;
    l.region = region;
    l.mainCount = main[0] = std::uint32_t(main.size() - 1);
    l.misCount = mis[0] = std::uint32_t(mis.size() - 1);
    l.skyCount = skyList[0] = std::uint32_t(skyList.size() - 1);
    l.main = texels(context_, main, VK_FORMAT_R32_UINT);
    l.mis = texels(context_, mis, VK_FORMAT_R32_UINT);
    l.sky = texels(context_, skyList, VK_FORMAT_R32_UINT);
    pixelLists_.push_back(std::move(l));
    return pixelLists_.back();
}

io::Image Renderer::render(const RenderOptions& options, RenderStats* stats, const PassCallback& afterPass,
                           const io::Image* resume, std::uint32_t firstSample, std::uint32_t resumeSamples) {
    const scene::Camera& cam = scene_.camera;
    if (options.spp == 0) throw std::invalid_argument("--spp must be at least 1");

    const glm::uvec4 region = renderRegion(cam, options);
    const std::size_t pixels = std::size_t(region.z) * std::size_t(region.w);
    // Bands of whole rows whose pass buffer fits one storage buffer (maxStorageBufferRange):
    // any image size renders, each pixel with its own samples whatever the banding.
    const std::uint64_t bandPixels = std::min<std::uint64_t>(context_.info().maxStorageBufferRange / sizeof(glm::vec4),
                                                             options.maxBandPixels ? options.maxBandPixels : UINT64_MAX);
    const std::uint32_t bandRows = std::uint32_t(std::clamp<std::uint64_t>(bandPixels / region.z, 1, region.w));
    if (std::uint64_t(bandRows) * region.z * sizeof(glm::vec4) > context_.info().maxStorageBufferRange)
        throw std::runtime_error("one row of " + std::to_string(region.z) + " pixels exceeds this device's storage buffer range");
    const std::size_t bandSize = std::size_t(bandRows) * region.z;
    gpu::Buffer accum(context_, bandSize * sizeof(glm::vec4), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    const std::vector<glm::vec4> zeros(bandSize, glm::vec4(0.0f));

    const auto start = std::chrono::steady_clock::now();
    RenderStats s;
    const std::uint32_t resumedBefore = resumedDispatches_;
    const bool aov = options.aov != kAovNone;
    const bool budget = options.gpuBudgetMs > 0.0 && !aov;
    const std::uint32_t target = aov ? 1u : options.spp;
    const std::uint32_t perPass = budget ? std::max(1u, options.sppPerPass) : std::max(1u, std::min(options.sppPerPass, target));
    if (!aov && firstSample >= target) throw std::invalid_argument("the first sample must come before --spp");
    Accumulation sum(pixels);
    if (resume) {
        if (aov || budget) throw std::invalid_argument("an AOV or a GPU budget cannot be resumed");
        if (resume->sums.size() != pixels * kSumWords || resumeSamples == 0)
            throw std::invalid_argument("the image to resume holds no accumulation of this size, or no samples");
        sum = Accumulation(resume->sums, pixels);
    }
    std::uint32_t next = aov ? 0u : firstSample;
    // Passes on the grid of multiples of the pass size (a start off it gets a short first pass),
    // each band into a zeroed buffer, then added exactly (render/accumulation.h); an AOV pass
    // writes its values, which are kept as they are.
    std::vector<glm::vec4> aovValues(aov ? pixels : 0);
    while (budget ? s.gpuMs < options.gpuBudgetMs : next < target) {
        const std::uint32_t toGrid = perPass - next % perPass;
        const std::uint32_t n = budget ? toGrid : std::min(toGrid, target - next);
        s.lastPassGpuMs = 0.0;
        for (std::uint32_t y = 0; y < region.w; y += bandRows) {
            const std::uint32_t rows = std::min(bandRows, region.w - y);
            RenderOptions band = options;
            band.crop = glm::uvec4(region.x, region.y + y, region.x + region.z, region.y + y + rows);
            const std::size_t count = std::size_t(rows) * region.z;
            accum.upload(zeros.data(), count * sizeof(glm::vec4));
            const double ms = renderPass(accum, band, next, n);
            s.gpuMs += ms;
            s.lastPassGpuMs += ms;
            const std::vector<glm::vec4> pass = accum.download<glm::vec4>(count);
            const std::size_t at = std::size_t(y) * region.z;
            if (aov) std::copy(pass.begin(), pass.end(), aovValues.begin() + std::ptrdiff_t(at));
            else sum.addPass(pass, at);
        }
        next += n;
        if (afterPass &&
            !afterPass(next, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count()))
            break;
    }
    s.lastSample = next;
    s.spp = aov ? 1u : resumeSamples * (resume ? 1u : 0u) + (next - firstSample);
    s.resumedDispatches = resumedDispatches_ - resumedBefore;
    s.wallMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();

    io::Image image(int(region.z), int(region.w));
    image.originX = int(region.x);
    image.originY = int(region.y);
    image.fullWidth = cam.width;
    image.fullHeight = cam.height;
    if (aov) {
        for (std::size_t i = 0; i < pixels; ++i)
            for (int c = 0; c < 3; ++c) image.rgb[3 * i + c] = aovValues[i][c];
    } else {
        s.droppedSamples = sum.writeImage(image, s.spp);
    }
    if (stats) *stats = s;
    return image;
}

}  // namespace srbf::render
