// The renderer: the GPU kernel against the CPU reference running the same integrator code,
// and images with known answers.
#include <gtest/gtest.h>

#include "gpu_test_util.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <set>

#include "gpu/buffer.h"
#include "gpu/kernel.h"
#include "io/brdf.h"
#include "io/rgl_bsdf.h"
#include "io/image.h"
#include "lib/latlong.glsl"
#include "mesh_util.h"
#include "render/brdf_sampling.h"
#include "render/prepared_scene.h"
#include "render/renderer.h"
#include "rgl_util.h"
#include "scene/scene.h"
#include "spv/test_rgl.spv.h"

using namespace srbf;

namespace {

// An env map file with radiance f(direction) per texel.
template <class F>
std::filesystem::path writeEnv(const std::string& name, int w, int h, F f) {
    io::Image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const vec3 rgb = f(latlongTexelDirection(x, y, w, h), x, y);
            for (int c = 0; c < 3; ++c) img.texel(x, y)[c] = rgb[c];
        }
    const auto path = test::tmpDir() / name;
    io::writeExr(path, img);
    return path;
}

// A Lambert sphere of radius 1 at the origin seen from +z.
// Cornell's Garnet Red, as a scene material named "garnet".
scene::Material garnetMaterial() {
    scene::Material m;
    m.name = "garnet";
    m.type = scene::Material::Type::Measured;
    m.file = std::filesystem::path(SRBF_SCENES) / "brdf" / "garnet_red.brdf";
    return m;
}

scene::Scene sphereScene(const std::filesystem::path& env, vec3 albedo, int size) {
    scene::Scene s;
    s.file = "test_render.cpp";
    s.camera.eye = vec3(0.0f, 0.0f, 4.0f);
    s.camera.target = vec3(0.0f);
    s.camera.fovYDegrees = 40.0f;
    s.camera.width = s.camera.height = size;
    s.envmaps.push_back(scene::EnvMap{env, glm::mat3(1.0f), 1.0f});
    scene::Material m;
    m.name = "white";
    m.albedo = albedo;
    s.materials.push_back(m);
    const test::TestMesh sphere = test::icosphere(4, 1.0f);
    s.mesh.positions = sphere.positions;
    for (const vec3& p : sphere.positions) s.mesh.normals.push_back(normalize(p));
    s.mesh.triangles = sphere.triangles;
    s.mesh.material.assign(sphere.triangles.size(), 0u);
    return s;
}

using RenderTest = test::GpuTest;

}  // namespace

TEST_F(RenderTest, WhiteFurnaceIsExact) {
    // Constant radiance L around a convex Lambert sphere: every cosine sample returns albedo * L,
    // so every pixel on the sphere is exactly albedo * L and the background is L.
    const vec3 L(0.5f, 1.0f, 2.0f), albedo(0.25f, 0.5f, 0.75f);
    const auto env = writeEnv("furnace.exr", 32, 16, [&](vec3, int, int) { return L; });
    // Flat shading (no vertex normals): with smooth normals a few cosine samples around the
    // shading normal fall below the facet and are rightly rejected, which breaks exactness.
    scene::Scene s = sphereScene(env, albedo, 48);
    s.mesh.normals.clear();
    const render::PreparedScene prepared = render::prepareScene(s);
    render::Renderer renderer(test::gpuContext(), prepared);
    render::RenderStats stats;
    const io::Image img = renderer.render({.method = kMethodCosine, .aov = kAovNone, .spp = 8, .sppPerPass = 4}, &stats);
    const io::Image prim = renderer.render({.method = kMethodCosine, .aov = kAovPrimitive, .spp = 1});
    int onSphere = 0;
    double worst = 0.0;
    auto hitAt = [&](int x, int y) { return prim.texel(std::clamp(x, 0, prim.width - 1), std::clamp(y, 0, prim.height - 1))[0] >= 0.0f; };
    for (int i = 0; i < img.width * img.height; ++i) {
        const int x = i % img.width, y = i / img.width;
        const bool hit = hitAt(x, y);
        // Samples are jittered over the pixel: skip silhouette pixels, which mix sphere and sky.
        bool silhouette = false;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) silhouette |= hitAt(x + dx, y + dy) != hit;
        if (silhouette) continue;
        onSphere += hit;
        for (int c = 0; c < 3; ++c) {
            const double expected = hit ? albedo[c] * L[c] : L[c];
            worst = std::max(worst, std::abs(img.rgb[3 * i + c] - expected) / expected);
        }
    }
    std::printf("furnace: %d sphere pixels of %d, max relative error %.3g, GPU %.1f ms\n", onSphere,
                img.width * img.height, worst, stats.gpuMs);
    EXPECT_GT(onSphere, 200);
    EXPECT_LE(worst, 1e-5);
    EXPECT_EQ(stats.droppedSamples, 0u);
}

namespace {

// Every pixel of the GPU image against the CPU running the same integrator with the same
// random numbers, in the same passes (2 samples each: the SRBF product set is shared within a
// pass). The first map of the scene has structure (a bright patch and a gradient).
void expectGpuMatchesCpu(render::PreparedScene& prepared, render::Renderer& renderer, const render::RenderOptions& options,
                         const char* what) {
    const io::Image gpuImg = renderer.render(options);
    const SceneView view = prepared.view();
    const scene::Camera& cam = prepared.camera;
    int differing = 0;
    double worst = 0.0, meanGpu = 0.0, meanCpu = 0.0;
    // srbf's pixel split: the pixels it gives mis's kernel run mis with srbf's push constants.
    const RenderPush first = render::makeRenderPush(prepared, options, 0, 2);
    const std::vector<std::uint8_t> broad =
        render::srbfSplits(options, first) ? render::srbfBroadPixels(prepared, first, uvec4(0, 0, cam.width, cam.height))
                                           : std::vector<std::uint8_t>();
    for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x) {
            vec4 sum(0.0f);
            for (std::uint32_t k = 0; k < options.spp; k += 2) {
                std::uint32_t done = 0;
                RenderPush pc = render::makeRenderPush(prepared, options, k, 2);
                if (!broad.empty() && broad[std::size_t(y) * cam.width + x]) pc.method = kMethodMis;
                sum += renderPixelPass(view, pc, uvec2(x, y), 0u, done);
            }
            const float* g = gpuImg.texel(x, y);
            double e = 0.0;
            for (int c = 0; c < 3; ++c) {
                const double ref = sum[c] / float(options.spp);
                e = std::max(e, std::abs(g[c] - ref) / std::max(ref, 1e-3));
                meanGpu += g[c];
                meanCpu += ref;
            }
            differing += e > 1e-4;
            worst = std::max(worst, e);
        }
    const int pixels = cam.width * cam.height;
    std::printf("%s: method %u (srbf technique %u), GPU vs CPU: %d of %d pixels differ by more than 1e-4 relative (max %.3g); means %.6f vs %.6f\n",
                what, options.method, options.srbfTechnique, differing, pixels, worst, meanGpu / pixels, meanCpu / pixels);
    // Discrete decisions can flip on a few-ulp difference between lavapipe (its exp/log/atan,
    // fused multiply-adds) and the CPU: resampling keeps a candidate where
    // u * weightSum < weight; a compensated env pdf is 0 in cells beside positive ones, so a
    // direction on a cell edge can see either; a ray grazing a silhouette hits on one side
    // and misses on the other (seen: 1 pixel of 1024 each with the oracle, compensated mis,
    // and mis with the independent sampler, whose camera ray at pixel (5, 29), sample 2, hit
    // the sphere's edge on the GPU only). Such a flip changes a pixel by far more than 1e-4,
    // so it cannot hide a formula error that moves many pixels; the means must still agree.
    EXPECT_LE(differing, pixels / 256) << what << ", method " << options.method;
    EXPECT_NEAR(meanGpu, meanCpu, 1e-4 * meanCpu) << what << ", method " << options.method;
}

}  // namespace

TEST_F(RenderTest, GpuMatchesCpuReference) {
    // A sphere over a second occluder, so that shadow rays matter; the occluder measured, or
    // (the kernels for scenes of Lambert materials alone, SRBF_LAMBERT_ONLY) Lambert too.
    const auto env = writeEnv("patch.exr", 64, 32, [](vec3 d, int, int) {
        vec3 base = vec3(0.2f + 0.1f * d.y);
        if (dot(d, normalize(vec3(1.0f, 1.0f, 0.5f))) > 0.9f) base += vec3(20.0f, 15.0f, 10.0f);
        return base;
    });
    scene::Scene s = sphereScene(env, vec3(0.7f), 32);
    s.materials.push_back(garnetMaterial());
    const test::TestMesh blocker = test::icosphere(2, 0.6f, vec3(1.2f, 1.2f, 0.4f));
    const std::uint32_t base = std::uint32_t(s.mesh.positions.size());
    for (const vec3& p : blocker.positions) {
        s.mesh.positions.push_back(p);
        s.mesh.normals.push_back(normalize(p - vec3(1.2f, 1.2f, 0.4f)));
    }
    for (auto t : blocker.triangles) {
        s.mesh.triangles.push_back(t + uvec3(base));
        s.mesh.material.push_back(1u);  // the measured material
    }
    // SRBF lobes: the sky and the patch; two lobes per theta_o bin for both materials, the sharper
    // one of sharpness 10 to 80: with the default --srbf-min-sharpness (20) the first bin is
    // broad, and srbf runs in render_ris.comp; at 5 none is, and it runs in render_srbf_ris.comp.
    std::vector<std::vector<render::SrbfLobe>> bins;
    for (int b = 0; b < 4; ++b) {
        const float t = (b + 0.5f) / 4.0f * 1.5707963f;
        bins.push_back({{vec3(-std::sin(t), 0.0f, std::cos(t)), 10.0f * float(1 << b), vec3(0.2f)}, {vec3(0, 0, 1), 2.0f, vec3(0.1f)}});
    }
    const std::vector<render::SrbfLobe> envLobes = {{vec3(0, 1, 0), 0.5f, vec3(0.2f)},
                                                    {normalize(vec3(1.0f, 1.0f, 0.5f)), 60.0f, vec3(18.0f)}};
    render::PreparedScene prepared = render::prepareScene(s);
    render::setSrbfLobes(prepared, envLobes, {bins, bins});
    render::Renderer renderer(test::gpuContext(), prepared);
    struct Case {
        std::uint32_t method, srbfTechnique = kSrbfRis, target = kRisTargetTrue, proposal = kRisProposalSrbf;
        bool compensation = false;
        std::uint32_t picks = 0;  // 0: the methods' defaults
        std::uint32_t sampler = kSamplerSobolJoint;
        float minSharpness = 20.0f;
        bool split = true;
    };
    auto optionsOf = [](const Case& tc) {
        render::RenderOptions options{.method = tc.method, .aov = kAovNone, .spp = 4, .sppPerPass = 2, .sampler = tc.sampler,
                                      .misCompensation = tc.compensation, .srbfTechnique = tc.srbfTechnique,
                                      .risTarget = tc.target, .srbfTarget = tc.target, .srbfProposal = tc.proposal,
                                      .oracleCandidates = 16};
        options.srbfMinBrdfSharpness = tc.minSharpness;
        options.srbfSplit = tc.split;
        if (tc.picks > 0) options.risPicks = options.srbfPicks = tc.picks;
        return options;
    };
    for (const Case tc : {Case{kMethodCosine}, Case{kMethodEnv}, Case{kMethodBrdf}, Case{kMethodMis},
                          Case{kMethodMis, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, true}, Case{kMethodRis},
                          Case{kMethodRis, kSrbfRis, kRisTargetTable}, Case{kMethodOracle}, Case{kMethodSrbf},
                          Case{kMethodSrbf, kSrbfRis, kRisTargetSrbf, kRisProposalTable},
                          Case{kMethodRis, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, false, 2},
                          Case{kMethodSrbf, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, false, 1}, Case{kMethodSrbf, kSrbfProducts},
                          Case{kMethodBrdfSrbf},
                          Case{kMethodMis, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, false, 0, kSamplerIndependent},
                          Case{kMethodMis, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, false, 0, kSamplerSobol},
                          Case{kMethodSrbf, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, false, 0, kSamplerSobol},
                          Case{kMethodSrbf, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, false, 0, kSamplerSobolJoint, 5.0f},
                          Case{kMethodSrbf, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, false, 0, kSamplerSobolJoint, 20.0f, false}})
        expectGpuMatchesCpu(prepared, renderer, optionsOf(tc), "measured occluder");

    std::fill(s.mesh.material.begin(), s.mesh.material.end(), 0u);
    s.materials.pop_back();
    render::PreparedScene lambert = render::prepareScene(s);
    render::setSrbfLobes(lambert, envLobes, {bins});
    render::Renderer lambertRenderer(test::gpuContext(), lambert);
    for (const Case tc : {Case{kMethodCosine}, Case{kMethodEnv}, Case{kMethodBrdf}, Case{kMethodMis},
                          Case{kMethodMis, kSrbfRis, kRisTargetTrue, kRisProposalSrbf, true}, Case{kMethodRis},
                          Case{kMethodSrbf, kSrbfProducts}, Case{kMethodBrdfSrbf}})
        expectGpuMatchesCpu(lambert, lambertRenderer, optionsOf(tc), "Lambert only");
}

TEST_F(RenderTest, ImageDoesNotDependOnThePassSize) {
    // lavapipe stops a shader invocation's loops after 65,535 iterations in all: one pass of
    // thousands of samples runs past it, and the renderer must resume the pixels it cut short
    // (it once darkened such images silently, to 0.47x at 2048 samples per pass). The same
    // samples in passes of 4 and in one pass: equal up to float summation order (a sum of n
    // floats in another order moves by at most about n x 2^-24 relative: 2.4e-4 at 4096).
    const auto env = writeEnv("pass.exr", 32, 16, [](vec3 d, int, int) {
        return dot(d, normalize(vec3(1.0f, 1.0f, 0.5f))) > 0.9f ? vec3(20.0f) : vec3(0.3f);
    });
    const render::PreparedScene prepared = render::prepareScene(sphereScene(env, vec3(0.7f), 12));
    render::Renderer renderer(test::gpuContext(), prepared);
    const bool lavapipe = test::gpuContext().info().name.find("llvmpipe") != std::string::npos;
    for (const std::uint32_t method : {kMethodMis, kMethodOracle}) {
        const std::uint32_t spp = method == kMethodMis ? 4096 : 512;
        render::RenderOptions options{.method = method, .spp = spp, .sppPerPass = 4, .oracleCandidates = 16};
        const io::Image small = renderer.render(options);
        options.sppPerPass = spp;
        render::RenderStats stats;
        const io::Image one = renderer.render(options, &stats);
        if (lavapipe) {
            EXPECT_GT(stats.resumedDispatches, 0u) << "method " << method << ": the pass was not cut short";
        }
        double worst = 0.0;
        for (std::size_t i = 0; i < small.rgb.size(); ++i)
            worst = std::max(worst, std::abs(double(one.rgb[i]) - small.rgb[i]) / std::max(double(small.rgb[i]), 1e-3));
        std::printf("method %u: %u resumed dispatches; worst relative difference %.3g\n", method,
                    stats.resumedDispatches, worst);
        EXPECT_LT(worst, 1e-4) << "method " << method;
    }
}

TEST_F(RenderTest, ImagesLargerThanOneDispatchRenderInBandsWithTheSamePixels) {
    // An image whose pass buffer exceeds a storage buffer (maxStorageBufferRange: 2896 x 2896 on
    // lavapipe) renders in bands of rows; here bands of 3 rows (and one of 1) stand in for it.
    const auto env = writeEnv("bands.exr", 32, 16, [](vec3 d, int, int) { return vec3(0.2f) + 0.5f * max(d, vec3(0.0f)); });
    const render::PreparedScene prepared = render::prepareScene(sphereScene(env, vec3(0.6f), 13));  // 13 x 13
    render::Renderer renderer(test::gpuContext(), prepared);
    render::RenderOptions options{.method = kMethodMis, .spp = 8};
    const io::Image whole = renderer.render(options);
    options.maxBandPixels = 3 * 13 + 5;
    const io::Image banded = renderer.render(options);
    EXPECT_EQ(banded.rgb, whole.rgb);
    EXPECT_EQ(banded.sums, whole.sums);
    options.crop = glm::uvec4(2, 3, 11, 12);  // and a crop in bands
    options.maxBandPixels = 20;
    const io::Image crop = renderer.render(options);
    for (int y = 0; y < crop.height; ++y)
        for (int x = 0; x < crop.width; ++x)
            for (int c = 0; c < 3; ++c) ASSERT_EQ(crop.texel(x, y)[c], whole.texel(x + 2, y + 3)[c]) << x << ", " << y;
    options = {.aov = kAovNormal, .maxBandPixels = 30};
    const io::Image aovBanded = renderer.render(options);
    options.maxBandPixels = 0;
    EXPECT_EQ(aovBanded.rgb, renderer.render(options).rgb);
}

TEST_F(RenderTest, BackgroundPassGivesTheSameImage) {
    // The background pass renders the sky's pixels (skyPixels) up to each one's first sample that
    // hits and hands those on to the method's kernel. A sphere of a fifth of a pixel at a corner
    // of four sky pixels: their centres miss it, some of their jittered samples hit it. With and
    // without the pass, the same samples, summed in two parts or one: equal to float rounding.
    const auto env = writeEnv("bg.exr", 32, 16, [](vec3 d, int, int) {
        return dot(d, normalize(vec3(1.0f, 1.0f, 0.5f))) > 0.9f ? vec3(20.0f) : vec3(0.3f + 0.2f * d.y);
    });
    scene::Scene s = sphereScene(env, vec3(0.7f), 24);
    render::RenderOptions options{.method = kMethodMis, .spp = 64, .sppPerPass = 16};
    const RenderPush pc = render::makeRenderPush(render::prepareScene(s), options, 0, 16);
    const uvec2 corner(4, 4);  // between pixels (3..4, 3..4), far from the unit sphere's disc
    const Ray toCorner = cameraRay(pc, vec2(corner));
    const vec3 at = toCorner.origin + 3.0f * normalize(toCorner.dir);
    const float pixelWidth = 2.0f * 3.0f * pc.tanHalfFovY / float(pc.height);
    const test::TestMesh speck = test::icosphere(2, 0.2f * pixelWidth, at);
    const std::uint32_t base = std::uint32_t(s.mesh.positions.size());
    for (const vec3& p : speck.positions) {
        s.mesh.positions.push_back(p);
        s.mesh.normals.push_back(normalize(p - at));
    }
    for (auto t : speck.triangles) {
        s.mesh.triangles.push_back(t + uvec3(base));
        s.mesh.material.push_back(0u);
    }
    render::PreparedScene prepared = render::prepareScene(s);
    const std::vector<std::uint8_t> sky = render::skyPixels(prepared, pc, uvec4(0, 0, 24, 24));
    for (uvec2 p : {uvec2(3, 3), uvec2(4, 3), uvec2(3, 4), uvec2(4, 4)}) EXPECT_EQ(sky[p.y * 24 + p.x], 1) << p.x << ", " << p.y;
    EXPECT_EQ(sky[12 * 24 + 12], 0);
    // A region's classes are the whole image's there: its border pixels look at their neighbours
    // outside it. Regions cut at every column and row, so that some border crosses the sphere's edge.
    std::vector<uvec4> regions{uvec4(3, 3, 2, 2), uvec4(0, 0, 24, 24)};
    for (std::uint32_t k = 1; k < 24; ++k)
        for (const uvec4 r : {uvec4(k, 0, 24 - k, 24), uvec4(0, k, 24, 24 - k), uvec4(0, 0, k, 24), uvec4(0, 0, 24, k)})
            regions.push_back(r);
    for (const uvec4 r : regions) {
        const std::vector<std::uint8_t> part = render::skyPixels(prepared, pc, r);
        ASSERT_EQ(part.size(), std::size_t(r.z) * r.w);
        for (std::uint32_t y = 0; y < r.w; ++y)
            for (std::uint32_t x = 0; x < r.z; ++x)
                ASSERT_EQ(part[y * r.z + x], sky[(r.y + y) * 24 + r.x + x]) << r.x << ", " << r.y << ": " << x << ", " << y;
    }
    // srbf too, whose pixel split puts the sky's pixels that hit into mis's kernel.
    render::setSrbfLobes(prepared, {{vec3(0, 1, 0), 0.5f, vec3(0.3f)}}, {{{{vec3(0, 0, 1), 2.0f, vec3(0.2f)}}}});
    render::Renderer renderer(test::gpuContext(), prepared);
    const render::PreparedScene bare = render::prepareScene(sphereScene(env, vec3(0.7f), 24));
    const io::Image skyAlone = render::Renderer(test::gpuContext(), bare).render(options);
    for (const std::uint32_t method : {kMethodMis, kMethodSrbf}) {
        options.method = method;
        options.backgroundPass = true;
        const io::Image with = renderer.render(options);
        options.backgroundPass = false;
        const io::Image without = renderer.render(options);
        double worst = 0.0;
        for (std::size_t i = 0; i < with.rgb.size(); ++i)
            worst = std::max(worst, std::abs(double(with.rgb[i]) - without.rgb[i]) / std::max(double(without.rgb[i]), 1e-3));
        EXPECT_LT(worst, 1e-5) << "method " << method;
        // The speck is seen: the corner's pixels differ from the sky alone.
        double seen = 0.0;
        for (int y = 3; y <= 4; ++y)
            for (int x = 3; x <= 4; ++x) seen = std::max(seen, std::abs(double(with.texel(x, y)[0]) - skyAlone.texel(x, y)[0]));
        EXPECT_GT(seen, 1e-3) << "method " << method << ": no sample hit the speck";
    }
}

TEST_F(RenderTest, SrbfWhereEveryPointIsBroadIsCompensatedMis) {
    // srbf's ris technique uses compensated mis at broad points (Lambert, or lobes all broader
    // than --srbf-min-sharpness); where every point of the scene is broad the host runs it as
    // such: the same image as mis --mis-compensation. With a sharp BRDF lobe in the scene it
    // resamples, and the image differs.
    const auto env = writeEnv("broad.exr", 32, 16, [](vec3 d, int, int) {
        return dot(d, normalize(vec3(1.0f, 1.0f, 0.5f))) > 0.9f ? vec3(20.0f) : vec3(0.3f);
    });
    scene::Scene s = sphereScene(env, vec3(0.7f), 16);
    s.materials.push_back(garnetMaterial());
    for (std::size_t t = 0; t < s.mesh.material.size(); t += 2) s.mesh.material[t] = 1u;  // half the sphere garnet
    render::PreparedScene prepared = render::prepareScene(s);
    // A sharp lobe on the Lambert does not count: the kernel never resamples there.
    const std::vector<std::vector<render::SrbfLobe>> broad(4, {{vec3(0, 0, 1), 2.0f, vec3(0.2f)}}),
        sharp(4, {{vec3(0, 0, 1), 500.0f, vec3(0.2f)}});
    render::setSrbfLobes(prepared, {{vec3(0, 1, 0), 1.0f, vec3(0.3f)}}, {sharp, broad});
    render::Renderer renderer(test::gpuContext(), prepared);
    const io::Image mis = renderer.render({.method = kMethodMis, .spp = 8, .misCompensation = true});
    const io::Image srbf = renderer.render({.method = kMethodSrbf, .spp = 8});
    EXPECT_EQ(srbf.rgb, mis.rgb);
    const io::Image resampled = renderer.render({.method = kMethodSrbf, .spp = 8, .srbfMinBrdfSharpness = 1.0f});
    EXPECT_NE(resampled.rgb, mis.rgb);
}

TEST_F(RenderTest, SrbfAtBroadPointsOfAMixedSceneIsCompensatedMis) {
    // The left half of the sphere Lambert, the right half garnet with a sharp lobe: the kernel
    // resamples on the right and runs compensated mis on the left (risSample's mis mode), which
    // must give mis --mis-compensation's pixels there, to float rounding.
    const auto env = writeEnv("mixed.exr", 32, 16, [](vec3 d, int, int) {
        return dot(d, normalize(vec3(-1.0f, 1.0f, 0.5f))) > 0.9f ? vec3(20.0f) : vec3(0.3f);
    });
    const int size = 24;
    scene::Scene s = sphereScene(env, vec3(0.7f), size);
    s.materials.push_back(garnetMaterial());
    for (std::size_t t = 0; t < s.mesh.material.size(); ++t) {
        const glm::uvec3 tri = s.mesh.triangles[t];
        const float x = s.mesh.positions[tri.x].x + s.mesh.positions[tri.y].x + s.mesh.positions[tri.z].x;
        s.mesh.material[t] = x > 0.0f ? 1u : 0u;
    }
    render::PreparedScene prepared = render::prepareScene(s);
    const std::vector<std::vector<render::SrbfLobe>> lambert(4, {{vec3(0, 0, 1), 2.0f, vec3(0.2f)}}),
        sharp(4, {{vec3(0, 0, 1), 500.0f, vec3(0.2f)}});
    render::setSrbfLobes(prepared, {{vec3(-1, 1, 0), 1.0f, vec3(0.3f)}}, {lambert, sharp});
    render::Renderer renderer(test::gpuContext(), prepared);
    const io::Image mis = renderer.render({.method = kMethodMis, .spp = 8, .misCompensation = true});
    const io::Image srbf = renderer.render({.method = kMethodSrbf, .spp = 8, .srbfSplit = false});
    const io::Image prim = renderer.render({.method = kMethodMis, .aov = kAovPrimitive, .spp = 1});
    // Pixels two or more columns left of the middle see only the Lambert half (or the map).
    double worstLeft = 0.0, rightDiff = 0.0;
    int left = 0;
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x)
            for (int c = 0; c < 3; ++c) {
                const float a = srbf.texel(x, y)[c], b = mis.texel(x, y)[c];
                if (x < size / 2 - 2) {
                    worstLeft = std::max(worstLeft, double(std::abs(a - b)) / std::max(1e-6f, b));
                    left += prim.texel(x, y)[0] >= 0.0f && c == 0;
                } else if (x >= size / 2 + 2) {
                    rightDiff += std::abs(a - b);
                }
            }
    std::printf("  %d Lambert pixels: srbf against compensated mis, largest relative difference %.2g\n", left, worstLeft);
    EXPECT_GT(left, size * size / 8);
    EXPECT_LT(worstLeft, 1e-5);
    EXPECT_GT(rightDiff, 0.0);  // the garnet half is resampled

    // The split (--srbf-split, the default) renders the pixels whose centre and neighbours'
    // centres are broad or see the map in mis's kernel, the others in srbf's, with the same
    // samples: where a pixel's neighbourhood is all Lambert it is mis's pixel, where all garnet
    // srbf's unsplit one. Bands and crops (their own pixel lists) give the same pixels.
    const io::Image split = renderer.render({.method = kMethodSrbf, .spp = 8});
    auto allOn = [&](int x, int y, bool garnet) {
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                const int u = std::clamp(x + dx, 0, size - 1), v = std::clamp(y + dy, 0, size - 1);
                const float p = prim.texel(u, v)[0];
                if (p < 0.0f || (s.mesh.material[std::size_t(p)] == 1u) != garnet) return false;
            }
        return true;
    };
    int lambertPixels = 0, garnetPixels = 0;
    for (int y = 0; y < size; ++y)
        for (int x = 0; x < size; ++x) {
            const bool onLambert = allOn(x, y, false), onGarnet = allOn(x, y, true);
            lambertPixels += onLambert;
            garnetPixels += onGarnet;
            for (int c = 0; c < 3; ++c) {
                if (onLambert) {
                    EXPECT_EQ(split.texel(x, y)[c], mis.texel(x, y)[c]) << x << ", " << y;
                }
                if (onGarnet) {
                    EXPECT_EQ(split.texel(x, y)[c], srbf.texel(x, y)[c]) << x << ", " << y;
                }
            }
        }
    EXPECT_GT(lambertPixels, size * size / 10);
    EXPECT_GT(garnetPixels, size * size / 10);
    render::RenderOptions banded{.method = kMethodSrbf, .spp = 8, .maxBandPixels = 5 * size + 3};
    EXPECT_EQ(renderer.render(banded).rgb, split.rgb);
    banded.crop = glm::uvec4(3, 2, 20, 21);
    const io::Image crop = renderer.render(banded);
    for (int y = 0; y < crop.height; ++y)
        for (int x = 0; x < crop.width; ++x)
            for (int c = 0; c < 3; ++c) ASSERT_EQ(crop.texel(x, y)[c], split.texel(x + 3, y + 2)[c]) << x << ", " << y;
    // The classes follow the camera (the preview moves it between passes): after a move the
    // renderer's image is a new renderer's.
    const scene::Camera before = prepared.camera;
    prepared.camera.eye += vec3(0.6f, 0.0f, 0.0f);
    const io::Image moved = renderer.render({.method = kMethodSrbf, .spp = 8});
    render::Renderer fresh(test::gpuContext(), prepared);
    EXPECT_EQ(moved.rgb, fresh.render({.method = kMethodSrbf, .spp = 8}).rgb);
    EXPECT_NE(moved.rgb, split.rgb);
    prepared.camera = before;
}

TEST_F(RenderTest, MoreMaterialsThanTheKernelsHoldAreRefused) {
    // Materials live in a uniform buffer's fixed array (kMaxMaterials): one more is refused,
    // naming the count, before any kernel runs.
    const auto env = writeEnv("many.exr", 16, 8, [](vec3, int, int) { return vec3(0.5f); });
    scene::Scene s = sphereScene(env, vec3(0.5f), 8);
    for (std::uint32_t i = 1; i <= kMaxMaterials; ++i) {
        scene::Material m = s.materials[0];
        m.name = "m" + std::to_string(i);
        s.materials.push_back(m);
    }
    const render::PreparedScene prepared = render::prepareScene(s);
    try {
        render::Renderer renderer(test::gpuContext(), prepared);
        ADD_FAILURE() << "a renderer for " << prepared.materials.size() << " materials";
    } catch (const std::runtime_error& e) {
        EXPECT_NE(std::string(e.what()).find("the scene has 257 materials; the renderer takes at most 256"),
                  std::string::npos)
            << e.what();
    }
}

TEST(PreparedScene, MaterialsNamingOneFileShareItsTable) {
    // Twelve uses of one measured file (once beyond the storage buffer range at 8) and a
    // Lambert: one table, one set of sampling distributions.
    const auto env = writeEnv("share.exr", 8, 4, [](vec3, int, int) { return vec3(1.0f); });
    scene::Scene s = sphereScene(env, vec3(0.5f), 8);
    const std::filesystem::path garnet = std::filesystem::path(SRBF_SCENES) / "brdf" / "garnet_red.brdf";
    for (int i = 0; i < 12; ++i) {
        scene::Material m;
        m.name = "garnet" + std::to_string(i);
        m.type = scene::Material::Type::Measured;
        m.file = garnet;
        s.materials.push_back(m);
    }
    scene::Scene single = sphereScene(env, vec3(0.5f), 8);
    single.materials.push_back(s.materials[1]);
    const render::PreparedScene one = render::prepareScene(single);
    const render::PreparedScene p = render::prepareScene(s);
    const io::BrdfTable table = io::loadCornell(garnet);
    EXPECT_EQ(p.brdfTexels.size(), table.rgb.size());
    for (int i = 2; i <= 12; ++i) {
        EXPECT_EQ(p.materials[i].kind, p.materials[1].kind);
        EXPECT_EQ(p.materials[i].firstTexel, p.materials[1].firstTexel);
        EXPECT_EQ(p.materials[i].distOffset, p.materials[1].distOffset);
        EXPECT_EQ(p.materials[i].distLength, p.materials[1].distLength);
    }
    EXPECT_EQ(p.materials[0].kind, kMaterialLambert);
    EXPECT_EQ(p.dist.size(), one.dist.size());  // one set of distributions, not twelve

    // The same file converted from its spectra as pbrt-v2 does is another table, whose
    // texels are the spectra's other linear image (pbrt-v2's red weighs more: 1.2 for white).
    s.materials[5].spectrumToRgb = io::SpectrumToRgb::PbrtV2;
    const render::PreparedScene two = render::prepareScene(s);
    EXPECT_EQ(two.brdfTexels.size(), 2 * table.rgb.size());
    EXPECT_NE(two.materials[5].firstTexel, two.materials[1].firstTexel);
    EXPECT_EQ(two.materials[6].firstTexel, two.materials[1].firstTexel);
    const io::BrdfTable pbrt = io::loadCornell(garnet, nullptr, io::kMerlThetaH, io::kMerlThetaD, io::kMerlPhiD,
                                               io::SpectrumToRgb::PbrtV2);
    const glm::dvec3 a = io::directionalAlbedo(table, 0.5), b = io::directionalAlbedo(pbrt, 0.5);
    std::printf("  garnet_red albedo at 0.5 rad: balanced %.4f %.4f %.4f, pbrt-v2 %.4f %.4f %.4f\n", a.x, a.y, a.z, b.x,
                b.y, b.z);
    EXPECT_GT(b.x / a.x, 1.05);
}

TEST_F(RenderTest, AovsDescribeTheGeometry) {
    const auto env = writeEnv("grey.exr", 8, 4, [](vec3, int, int) { return vec3(1.0f); });
    const render::PreparedScene prepared = render::prepareScene(sphereScene(env, vec3(0.5f), 33));
    render::Renderer renderer(test::gpuContext(), prepared);
    const io::Image normal = renderer.render({.aov = kAovNormal});
    const io::Image depth = renderer.render({.aov = kAovDepth});
    // The centre pixel looks straight at the sphere's pole facing the camera: n = +z, depth 3.
    const float* n = normal.texel(16, 16);
    EXPECT_NEAR(n[2], 1.0f, 1e-3f);
    EXPECT_NEAR(depth.texel(16, 16)[0], 3.0f, 2e-3f);  // the tessellated sphere is within 1e-3 of the true one
    // The corner misses.
    EXPECT_EQ(depth.texel(0, 0)[0], 0.0f);
    // Their previews (once all white, negatives clipped): every value in [0, 1], misses black,
    // the nearest point brightest, a normal's sign visible, primitives told apart.
    const io::Image prim = renderer.render({.aov = kAovPrimitive});
    const io::Image pn = render::aovPreview(normal, kAovNormal), pd = render::aovPreview(depth, kAovDepth),
                    pp = render::aovPreview(prim, kAovPrimitive);
    for (const io::Image* p : {&pn, &pd, &pp})
        for (float v : p->rgb) ASSERT_TRUE(v >= 0.0f && v <= 1.0f) << v;
    EXPECT_NEAR(pn.texel(16, 16)[2], 1.0f, 1e-3f);
    EXPECT_LT(pn.texel(8, 16)[0], 0.4f);  // left of centre the normal points to -x
    EXPECT_EQ(pd.texel(0, 0)[0], 0.0f);
    EXPECT_EQ(pp.texel(0, 0)[0], 0.0f);
    EXPECT_GT(pd.texel(16, 16)[0], pd.texel(16, 8)[0]);  // nearer is brighter
    std::set<std::vector<float>> colours;
    for (int x = 8; x < 25; ++x) colours.insert(std::vector<float>(pp.texel(x, 16), pp.texel(x, 16) + 3));
    EXPECT_GT(colours.size(), 3u);
}

TEST_F(RenderTest, BundledSceneNormalsMatchTheCommittedReference) {
    // Image regression of the whole chain (scene file, glTF, normals, BVH, traversal, camera):
    // the bundled scene's normal AOV at 64 x 64 against scenes/reference/. Regenerate with
    // SRBF_UPDATE_REFERENCES=1 after an intended change, and say why in the commit.
    scene::Scene s = scene::loadScene(std::filesystem::path(SRBF_SCENES) / "bunny_grace.json");
    s.camera.width = s.camera.height = 64;
    const render::PreparedScene prepared = render::prepareScene(s);
    render::Renderer renderer(test::gpuContext(), prepared);
    const io::Image img = renderer.render({.aov = kAovNormal});
    const auto refPath = std::filesystem::path(SRBF_SCENES) / "reference" / "bunny_grace_normal_64.exr";
    if (std::getenv("SRBF_UPDATE_REFERENCES")) {
        std::filesystem::create_directories(refPath.parent_path());
        io::writeExr(refPath, img);
        GTEST_SKIP() << "wrote " << refPath;
    }
    const io::Image ref = io::readImage(refPath, io::TexelPolicy::Raw);
    ASSERT_EQ(ref.width, img.width);
    ASSERT_EQ(ref.height, img.height);
    int differing = 0;
    double sumAbs = 0.0;
    for (std::size_t i = 0; i < img.rgb.size(); i += 3) {
        double d = 0.0;
        for (int c = 0; c < 3; ++c) d = std::max(d, double(std::abs(img.rgb[i + c] - ref.rgb[i + c])));
        differing += d > 1e-3;
        sumAbs += d;
    }
    const int pixels = img.width * img.height;
    std::printf("normal AOV vs reference: %d of %d pixels differ by > 1e-3, mean max-channel difference %.3g\n",
                differing, pixels, sumAbs / pixels);
    // Another GPU may round a silhouette pixel the other way: at most 0.2% of the pixels.
    EXPECT_LE(differing, pixels / 500);
    EXPECT_LE(sumAbs / pixels, 1e-3);
}

TEST_F(RenderTest, RglWarpsOnTheGpuMatchTheCpu) {
    // rgl_warp.glsl in a kernel of its own (shaders/test_rgl.comp) against the same code on the
    // CPU, for the same wo and uniforms: sampled direction, its pdf, rglPdf at it and at a
    // random direction, rglEval there. The test model with a shaped luminance warp (rgl_util.h).
    const std::filesystem::path file = test::tmpDir() / "ggx_shaped_rgb.bsdf";
    test::writeText(file, test::tensorFile(test::ggxShapedLuminanceFields()));
    const io::RglBsdf bsdf(file);
    std::vector<float> data(3, 0.0f);  // the block after other data, as in a scene
    const std::uint32_t base = render::appendRglWarps(bsdf, file, data);
    const std::uint32_t n = 8192;
    std::mt19937 rng(17);
    std::uniform_real_distribution<float> U(0.0f, 1.0f);
    auto hemisphere = [&] {
        const float z = U(rng), phi = 6.2831853f * U(rng), r = std::sqrt(std::max(0.0f, 1.0f - z * z));
        return vec3(r * std::cos(phi), r * std::sin(phi), z);
    };
    std::vector<vec4> in;
    for (std::uint32_t i = 0; i < n; ++i) {
        in.emplace_back(hemisphere(), U(rng));
        in.emplace_back(hemisphere(), U(rng));
    }
    gpu::Context& ctx = test::gpuContext();
    gpu::Buffer rglBuf(ctx, data.size() * sizeof(float), VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT, VK_FORMAT_R32_SFLOAT);
    rglBuf.upload(std::span<const float>(data));
    const gpu::Buffer inBuf = gpu::Buffer::storage(ctx, std::span<const vec4>(in));
    const gpu::Buffer outBuf(ctx, 3 * n * sizeof(vec4), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    gpu::Kernel kernel(ctx, "test_rgl", std::span<const std::uint32_t>(kSpv_test_rgl, sizeof(kSpv_test_rgl) / 4), 8);
    const std::uint32_t push[2] = {base, n};
    kernel.run({&rglBuf, &inBuf, &outBuf}, gpu::groupsFor(n, 64), 1, 1, push, 8);
    const std::vector<vec4> out = outBuf.download<vec4>(3 * n);
    int flips = 0, sampled = 0;
    double worstDir = 0.0, worstPdf = 0.0, worstEval = 0.0;
    auto rel = [](float a, float b) { return b > 0.0f ? std::abs(double(a) - b) / b : std::abs(double(a)); };
    for (std::uint32_t i = 0; i < n; ++i) {
        const vec3 wo(in[2 * i]), probe(in[2 * i + 1]);
        float pdf;
        const vec3 wi = rglSample(data.data(), base, wo, vec2(in[2 * i].w, in[2 * i + 1].w), pdf);
        const vec3 f = rglEval(data.data(), base, wo, probe);
        for (int k = 0; k < 3; ++k)
            for (int c = 0; c < 4; ++c) ASSERT_TRUE(std::isfinite(out[3 * i + k][c])) << i;
        for (int c = 0; c < 3; ++c) worstEval = std::max(worstEval, rel(out[3 * i + 2][c], f[c]));
        worstPdf = std::max(worstPdf, rel(out[3 * i + 1].y, rglPdf(data.data(), base, wo, probe)));
        if ((out[3 * i].w > 0.0f) != (pdf > 0.0f)) {
            ++flips;
            continue;
        }
        sampled += pdf > 0.0f;
        worstDir = std::max(worstDir, double(length(vec3(out[3 * i]) - wi)));
        worstPdf = std::max({worstPdf, rel(out[3 * i].w, pdf), rel(out[3 * i + 1].x, rglPdf(data.data(), base, wo, wi))});
    }
    std::printf("RGL warps, GPU vs CPU on %u draws (%d sampled): direction %.3g, pdfs %.3g, eval %.3g relative, %d "
                "disagree on below-horizon\n",
                n, sampled, worstDir, worstPdf, worstEval, flips);
    EXPECT_GT(sampled, int(n) * 3 / 4);
    // A half vector that reflects wo within rounding of the horizon can land on either side.
    // The pdfs go through the cdf differences of the inversions (target - cdf, a few ulp of 1
    // against a cell's share), which lavapipe's arithmetic rounds differently: 5e-4.
    EXPECT_LE(flips, int(n) / 1000);
    EXPECT_LT(worstDir, 1e-4);
    EXPECT_LT(worstPdf, 5e-4);
    EXPECT_LT(worstEval, 1e-4);
}

TEST_F(RenderTest, RglMaterialsRenderTheSameOnTheGpuAndTheCpu) {
    // Two materials naming one RGL file share one block of warps; the render kernels read it
    // through kBindRgl: mis (rglEval, rglSample, rglPdf) against the CPU reference. (The
    // estimator tests run every method on an RGL material.)
    const auto env = writeEnv("rgl_patch.exr", 64, 32, [](vec3 d, int, int) {
        return vec3(0.2f + 0.1f * d.y) + (dot(d, normalize(vec3(1.0f, 1.0f, 0.5f))) > 0.9f ? vec3(20.0f) : vec3(0.0f));
    });
    const std::filesystem::path file = test::tmpDir() / "ggx_shaped_rgb.bsdf";
    test::writeText(file, test::tensorFile(test::ggxShapedLuminanceFields()));
    scene::Scene s = sphereScene(env, vec3(0.5f), 24);
    scene::Material m;
    m.name = "felt";
    m.type = scene::Material::Type::Measured;
    m.file = file;
    s.materials = {m, m};
    for (std::size_t t = 0; t < s.mesh.material.size(); ++t) s.mesh.material[t] = std::uint32_t(t % 2);
    const render::PreparedScene prepared = render::prepareScene(s);
    std::vector<float> one;
    render::appendRglWarps(io::RglBsdf(file), file, one);
    ASSERT_EQ(prepared.materials.size(), 2u);
    EXPECT_EQ(prepared.materials[0].kind, kMaterialRgl);
    EXPECT_EQ(prepared.materials[1].rglOffset, prepared.materials[0].rglOffset);
    EXPECT_EQ(prepared.rgl.size(), one.size());
    EXPECT_EQ(prepared.materials[0].distLength, 0u);  // no table distributions
    render::Renderer renderer(test::gpuContext(), prepared);
    {
        const std::uint32_t method = kMethodMis;
        const render::RenderOptions options{.method = method, .spp = 4, .sppPerPass = 4};
        const io::Image img = renderer.render(options);
        const SceneView view = prepared.view();
        double meanGpu = 0.0, meanCpu = 0.0;
        int differing = 0;
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                std::uint32_t done = 0;
                const vec4 sum = renderPixelPass(view, render::makeRenderPush(prepared, options, 0, 4), uvec2(x, y), 0u, done);
                double e = 0.0;
                for (int c = 0; c < 3; ++c) {
                    const double ref = sum[c] / 4.0f;
                    e = std::max(e, std::abs(img.texel(x, y)[c] - ref) / std::max(ref, 1e-3));
                    meanGpu += img.texel(x, y)[c];
                    meanCpu += ref;
                }
                differing += e > 1e-4;
            }
        std::printf("RGL sphere, method %u: %d of %d pixels differ by more than 1e-4, means %.6f vs %.6f\n", method,
                    differing, img.width * img.height, meanGpu, meanCpu);
        EXPECT_GT(meanCpu, 0.0);
        // As GpuMatchesCpuReference: discrete decisions may flip on a few pixels.
        EXPECT_LE(differing, img.width * img.height / 256) << method;
        EXPECT_NEAR(meanGpu, meanCpu, 1e-4 * meanCpu) << method;
    }
}
