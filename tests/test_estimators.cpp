// The estimators are unbiased: on a scene whose answer is an integral computed here
// independently, the mean of every method matches it within a stated number of standard
// errors; the env-map orientation convention is the documented one; hard maps give no NaN.
#include <gtest/gtest.h>

#include "gpu_test_util.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <functional>
#include <random>
#include <vector>

#include <glm/gtc/packing.hpp>

#include "io/brdf.h"
#include "io/rgl_bsdf.h"
#include "io/image.h"
#include "lib/latlong.glsl"
#include "mesh_util.h"
#include "render/prepared_scene.h"
#include "render/renderer.h"
#include "rgl_util.h"

using namespace srbf;

namespace {

io::Image makeMap(int w, int h, const std::function<vec3(int, int)>& f) {
    io::Image img(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const vec3 v = f(x, y);
            for (int c = 0; c < 3; ++c) img.texel(x, y)[c] = v[c];
        }
    return img;
}

std::filesystem::path save(const std::string& name, const io::Image& img) {
    const auto p = test::tmpDir() / name;
    io::writeExr(p, img);
    return p;
}


// integral over S^2 of L(w) f(w, wo) max(0, n.w), channel c, with the maps piecewise constant
// per texel: every texel is integrated on a 16 x 16 grid in (phi, cos theta) (equal solid
// angles). f takes directions in the local frame of n (makeFrame, as the renderer).
using Brdf = std::function<vec3(vec3 wiLocal, vec3 woLocal)>;
double reference(const std::vector<io::Image>& maps, const std::vector<scene::EnvMap>& refs, vec3 n, vec3 woWorld,
                 const Brdf& f, int c) {
    const vec3 woL = frameToLocal(n, woWorld);
    double sum = 0.0;
    for (std::size_t m = 0; m < maps.size(); ++m) {
        const io::Image& img = maps[m];
        const int k = 16;
        for (int y = 0; y < img.height; ++y) {
            const double th0 = M_PI * y / img.height, th1 = M_PI * (y + 1) / img.height;
            const double z0 = std::cos(th0), z1 = std::cos(th1);
            for (int x = 0; x < img.width; ++x) {
                const double L = img.texel(x, y)[c] * refs[m].scale;
                if (L == 0.0) continue;
                double acc = 0.0;
                for (int j = 0; j < k; ++j)
                    for (int i = 0; i < k; ++i) {
                        const double phi = 2.0 * M_PI * (x + (i + 0.5) / k) / img.width;
                        const double cz = z0 + (z1 - z0) * (j + 0.5) / k;  // cos theta, uniform = equal area
                        const double st = std::sqrt(std::max(0.0, 1.0 - cz * cz));
                        const vec3 d(float(st * std::cos(phi)), float(cz), float(-st * std::sin(phi)));
                        const vec3 wiL = frameToLocal(n, refs[m].rotation * d);
                        if (wiL.z > 0.0f) acc += double(f(wiL, woL)[c]) * wiL.z;
                    }
                const double area = (2.0 * M_PI / img.width) * (z0 - z1);
                sum += L * acc / (k * k) * area;
            }
        }
    }
    return sum;
}

// A square of normal n filling the view of a camera looking from direction `view` (unit) at
// a narrow angle, so that wo is the same at every pixel; Lambert albedo, or `measured`.
scene::Scene planeScene(vec3 n, vec3 albedo, std::vector<scene::EnvMap> maps, int size, vec3 view = vec3(0.0f),
                        const std::filesystem::path& measured = {}) {
    if (view == vec3(0.0f)) view = n;
    scene::Scene s;
    s.file = "test_estimators.cpp";
    s.camera.eye = 100.0f * view;
    s.camera.target = vec3(0.0f);
    s.camera.up = std::abs(view.y) > 0.9f ? vec3(1, 0, 0) : vec3(0, 1, 0);
    s.camera.fovYDegrees = 0.02f;
    s.camera.width = s.camera.height = size;
    s.envmaps = std::move(maps);
    scene::Material m;
    m.name = "m";
    m.albedo = albedo;
    if (!measured.empty()) {
        m.type = scene::Material::Type::Measured;
        m.file = measured;
    }
    s.materials.push_back(m);
    vec3 t, b;
    makeFrame(n, t, b);
    for (vec3 p : {-t - b, t - b, t + b, -t + b}) s.mesh.positions.push_back(2.0f * p);
    s.mesh.triangles = {uvec3(0, 1, 2), uvec3(0, 2, 3)};
    s.mesh.material = {0u, 0u};
    return s;
}

using EstimatorTest = test::GpuTest;

}  // namespace

#ifndef SRBF_SPP
#define SRBF_SPP 64
#endif

namespace {

struct Case {
    const char* name;
    std::uint32_t method, heuristic, spp;
    std::uint32_t srbfTechnique = kSrbfRis;
    bool misCompensation = false;
    std::uint32_t target = kRisTargetTrue;  // of ris and srbf's ris technique
    std::uint32_t proposal = kRisProposalSrbf;  // srbf's
    std::uint32_t picks = 0;                    // of ris and srbf; 0: their defaults
};

// Renders every case, with each sampler, on a tilted Lambert plane under `maps` and compares
// the image mean of each channel with the reference integral: |z| <= 4, and the standard error
// must be below 0.5% of the value (so that a 2% bias would show as at least 4 standard errors:
// the test's power).
// Hand-made SRBF lobes for kMethodSrbf (the estimator must be unbiased whatever the lobes):
// a broad sky lobe and a sharp one towards `sun` (world), and per theta_o bin a lobe around
// the mirror direction plus a broad one around the normal.
void setTestLobes(render::PreparedScene& p, vec3 sun) {
    std::vector<render::SrbfLobe> env = {{vec3(0, 1, 0), 1.0f, vec3(0.4f)}, {sun, 500.0f, vec3(2000.0f)}};
    std::vector<std::vector<render::SrbfLobe>> bins;
    for (int b = 0; b < 8; ++b) {
        const float thetaO = (b + 0.5f) / 8.0f * 0.5f * float(M_PI);
        const vec3 mirror(-std::sin(thetaO), 0.0f, std::cos(thetaO));
        bins.push_back({{mirror, 30.0f, vec3(0.05f)}, {vec3(0, 0, 1), 2.0f, vec3(0.1f)}});
    }
    render::setSrbfLobes(p, env, std::vector<std::vector<std::vector<render::SrbfLobe>>>(p.materials.size(), bins));
}

void checkUnbiased(const std::vector<io::Image>& images, const std::vector<scene::EnvMap>& refs,
                   std::initializer_list<Case> cases, const std::filesystem::path& measured = {},
                   vec3 sun = vec3(0, 1, 0), const render::PrepareOptions& prepare = {}) {
    const vec3 n = normalize(vec3(0.3f, 0.8f, 0.5f));
    const vec3 albedo(0.5f, 0.6f, 0.7f);
    // Measured: seen at 40 degrees from the normal, where the BRDF is far from constant.
    const vec3 view = measured.empty() ? n : normalize(std::cos(0.7f) * n + std::sin(0.7f) * normalize(cross(n, vec3(0, 0, 1))));
    render::PreparedScene prepared = render::prepareScene(planeScene(n, albedo, refs, 32, view, measured), nullptr, prepare);
    setTestLobes(prepared, sun);
    render::Renderer renderer(test::gpuContext(), prepared);
    Brdf f = [&](vec3, vec3) { return albedo / float(M_PI); };
    // The BRDF the kernels evaluate: the table, or an RGL file's own parameterisation.
    io::BrdfTable table;
    std::optional<io::RglBsdf> rgl;
    if (!measured.empty() && io::measuredExtension(measured) == ".bsdf") {
        rgl.emplace(measured);
        f = [&](vec3 wi, vec3 wo) { return vec3(rgl->eval(glm::dvec3(wi), glm::dvec3(wo))); };
    } else if (!measured.empty()) {
        table = io::loadMeasured(measured);
        f = [&](vec3 wi, vec3 wo) { return table.eval(wi, wo); };
    }
    double ref[3];
    for (int c = 0; c < 3; ++c) ref[c] = reference(images, refs, n, view, f, c);
    std::printf("reference radiance (%.5f, %.5f, %.5f)\n", ref[0], ref[1], ref[2]);
    for (const std::uint32_t sampler : {kSamplerIndependent, kSamplerSobol, kSamplerSobolJoint})
    for (const Case& k : cases) {
        render::RenderOptions options{.method = k.method, .spp = k.spp, .sppPerPass = 16, .seed = 7, .sampler = sampler,
                                      .heuristic = k.heuristic, .misCompensation = k.misCompensation,
                                      .srbfTechnique = k.srbfTechnique, .risTarget = k.target,
                                      .srbfTarget = k.target, .srbfProposal = k.proposal, .oracleCandidates = 32};
        if (k.picks > 0) options.risPicks = options.srbfPicks = k.picks;
        const io::Image img = renderer.render(options);
        const int pixels = img.width * img.height;
        for (int c = 0; c < 3; ++c) {
            double mean = 0.0, sq = 0.0;
            for (int i = 0; i < pixels; ++i) {
                const double v = img.rgb[3 * i + c];
                ASSERT_TRUE(std::isfinite(v));
                mean += v;
                sq += v * v;
            }
            mean /= pixels;
            const double var = std::max(0.0, sq / pixels - mean * mean) * pixels / (pixels - 1);
            const double se = std::sqrt(var / pixels);
            // Slack for fp32 accumulation and the reference's quadrature (both ~1e-6 relative).
            const double slack = 1e-5 * ref[c];
            const double z = std::max(0.0, std::abs(mean - ref[c]) - slack) / std::max(se, 1e-300);
            const char* samplerName = sampler == kSamplerSobolJoint ? "sobol-joint"
                                      : sampler == kSamplerSobol    ? "sobol"
                                                                    : "independent";
            std::printf("  %-16s %-11s channel %d: mean %.5f, standard error %.2e (%.3f%% of the value), |z| = %.2f\n",
                        k.name, samplerName, c, mean, se, 100.0 * se / ref[c], z);
            EXPECT_LE(std::abs(z), 4.0) << k.name << " (" << samplerName << ") channel " << c;
            EXPECT_LE(se, 0.005 * ref[c]) << k.name << " (" << samplerName << "): too few samples for the test to have power";
        }
    }
}

// The sky of EveryMethodConvergesUnderASmoothSky with a broad bright patch (texels x 20..25,
// y 8..11), for the measured materials.
io::Image skyWithPatch() {
    return makeMap(64, 32, [](int x, int y) {
        const bool patch = y >= 8 && y < 12 && x >= 20 && x < 26;
        return vec3(0.3f + 0.01f * y, 0.4f, 0.5f + 0.005f * x) + (patch ? vec3(30.0f, 25.0f, 20.0f) : vec3(0.0f));
    });
}

}  // namespace

// Every pixel is an independent estimate of the same integral (the Sobol' sampler scrambles
// each pixel independently), so the image mean has a known standard error. |z| <= 4 over the
// 270 (case, sampler, channel) triples of these five tests fails a correct estimator with
// probability < 1.8e-2.
TEST_F(EstimatorTest, EveryMethodConvergesUnderASmoothSky) {
    const io::Image sky = makeMap(64, 32, [](int x, int y) { return vec3(0.3f + 0.01f * y, 0.4f, 0.5f + 0.005f * x); });
    checkUnbiased({sky}, {{save("sky.exr", sky), test::rotationY(30.0f), 1.0f}},
                  {{"cosine", kMethodCosine, kHeuristicPower, 16},
                   {"brdf", kMethodBrdf, kHeuristicPower, 16},
                   {"env", kMethodEnv, kHeuristicPower, 128},
                   {"mis balance", kMethodMis, kHeuristicBalance, 16},
                   {"ris", kMethodRis, kHeuristicPower, 16},
                   {"oracle", kMethodOracle, kHeuristicPower, 16},
                   {"srbf", kMethodSrbf, kHeuristicPower, 16},
                   {"srbf products", kMethodSrbf, kHeuristicPower, 16, kSrbfProducts}});
}

TEST_F(EstimatorTest, EnvAndMisConvergeUnderASunAndASky) {
    // Two maps that add up, each rotated: the sky and a small bright "sun" (3 texels, scaled by
    // 0.5). Cosine sampling would need ~1e5 spp for the same power here; env and MIS do not.
    const io::Image sky = makeMap(64, 32, [](int x, int y) { return vec3(0.3f + 0.01f * y, 0.4f, 0.5f + 0.005f * x); });
    const io::Image sun = makeMap(128, 64, [](int x, int y) {
        return (y == 20 && x >= 40 && x < 43) ? vec3(4000.0f, 3000.0f, 2000.0f) : vec3(0.0f);
    });
    checkUnbiased({sky, sun},
                  {{save("sky.exr", sky), test::rotationY(30.0f), 1.0f}, {save("sun.exr", sun), test::rotationY(-75.0f), 0.5f}},
                  {{"env", kMethodEnv, kHeuristicPower, SRBF_SPP},
                   {"mis balance", kMethodMis, kHeuristicBalance, SRBF_SPP},
                   {"mis power", kMethodMis, kHeuristicPower, SRBF_SPP},
                   {"mis compensated", kMethodMis, kHeuristicPower, SRBF_SPP, kSrbfRis, true},
                   {"ris", kMethodRis, kHeuristicPower, SRBF_SPP},
                   {"ris compensated", kMethodRis, kHeuristicPower, SRBF_SPP, kSrbfRis, true},
                   {"ris 2 picks", kMethodRis, kHeuristicPower, SRBF_SPP, kSrbfRis, false, kRisTargetTrue, kRisProposalSrbf, 2},
                   {"brdf-srbf", kMethodBrdfSrbf, kHeuristicPower, SRBF_SPP},
                   {"oracle", kMethodOracle, kHeuristicPower, SRBF_SPP},
                   {"srbf", kMethodSrbf, kHeuristicPower, SRBF_SPP},
                   {"srbf products", kMethodSrbf, kHeuristicPower, SRBF_SPP, kSrbfProducts}},
                  {}, test::rotationY(-75.0f) * latlongTexelDirection(41, 20, 128, 64));
}

TEST_F(EstimatorTest, EnvAndMisConvergeOnACoarseSamplingGridWithHalfTexels) {
    // The sun and sky maps with their sampling distributions on 32 x 16 grids (--env-sampling-cells
    // 512: each cell spans 2 x 2 and 4 x 4 texels) and their texels as half floats (--env-texels
    // half), against the reference of the half-rounded maps. The sun's coarse cells spread its
    // samples over 16 texels, hence 4x the spp of the test above for the same power.
    const io::Image sky = makeMap(64, 32, [](int x, int y) { return vec3(0.3f + 0.01f * y, 0.4f, 0.5f + 0.005f * x); });
    const io::Image sun = makeMap(128, 64, [](int x, int y) {
        return (y == 20 && x >= 40 && x < 43) ? vec3(4000.0f, 3000.0f, 2000.0f) : vec3(0.0f);
    });
    // Half rounding of each map over the power of two that brings its largest value to
    // [2^14, 2^15) (PrepareOptions::envTexels).
    auto halfRounded = [](io::Image img) {
        const float scale = std::ldexp(1.0f, std::ilogb(*std::max_element(img.rgb.begin(), img.rgb.end())) - 14);
        for (float& v : img.rgb) v = glm::unpackHalf1x16(glm::packHalf1x16(v / scale)) * scale;
        return img;
    };
    render::PrepareOptions prepare;
    prepare.envTexels = render::EnvTexels::Half;
    prepare.maxEnvSamplingCells = 512;
    checkUnbiased({halfRounded(sky), halfRounded(sun)},
                  {{save("sky.exr", sky), test::rotationY(30.0f), 1.0f}, {save("sun.exr", sun), test::rotationY(-75.0f), 0.5f}},
                  {{"env", kMethodEnv, kHeuristicPower, 4 * SRBF_SPP},
                   {"mis power", kMethodMis, kHeuristicPower, 4 * SRBF_SPP},
                   {"mis compensated", kMethodMis, kHeuristicPower, 4 * SRBF_SPP, kSrbfRis, true},
                   {"ris", kMethodRis, kHeuristicPower, 4 * SRBF_SPP},
                   {"srbf", kMethodSrbf, kHeuristicPower, 4 * SRBF_SPP}},
                  {}, test::rotationY(-75.0f) * latlongTexelDirection(41, 20, 128, 64), prepare);
}

TEST_F(EstimatorTest, MeasuredGarnetRedConvergesWithEveryMethod) {
    // The paper's material (Cornell Garnet Red, tabulated) on the tilted plane seen at 40
    // degrees, under the sky and a broad bright patch: the BRDF-sampling table, the defensive
    // cosine share and MIS must all be unbiased.
    const io::Image sky = skyWithPatch();
    checkUnbiased({sky}, {{save("sky_patch.exr", sky), test::rotationY(30.0f), 1.0f}},
                  {{"cosine", kMethodCosine, kHeuristicPower, 2048},
                   {"brdf", kMethodBrdf, kHeuristicPower, 1024},
                   {"env", kMethodEnv, kHeuristicPower, 512},
                   {"mis balance", kMethodMis, kHeuristicBalance, 64},
                   {"mis power", kMethodMis, kHeuristicPower, 64},
                   {"mis compensated", kMethodMis, kHeuristicPower, 64, kSrbfRis, true},
                   {"ris", kMethodRis, kHeuristicPower, 64},
                   {"oracle", kMethodOracle, kHeuristicPower, 64},
                   {"srbf", kMethodSrbf, kHeuristicPower, 64},
                   {"ris table", kMethodRis, kHeuristicPower, 64, kSrbfRis, false, kRisTargetTable},
                   {"srbf lobes", kMethodSrbf, kHeuristicPower, 128, kSrbfRis, false, kRisTargetSrbf, kRisProposalTable},
                   {"srbf 1 pick", kMethodSrbf, kHeuristicPower, 64, kSrbfRis, false, kRisTargetTrue, kRisProposalSrbf, 1},
                   {"brdf-srbf", kMethodBrdfSrbf, kHeuristicPower, 128},
                   {"srbf products", kMethodSrbf, kHeuristicPower, 128, kSrbfProducts}},
                  std::filesystem::path(SRBF_SCENES) / "brdf" / "garnet_red.brdf",
                  test::rotationY(30.0f) * latlongTexelDirection(23, 10, 64, 32));
}

TEST_F(EstimatorTest, MeasuredRglConvergesWithEveryMethod) {
    // An RGL .bsdf (the analytic GGX model of rgl_util.h, with a shaped luminance warp)
    // through the scene's measured path: evaluated and sampled through its own warps
    // (kMaterialRgl) by every technique that samples the material (brdf, mis, mis compensated,
    // ris and ris's table target, rglPdf; srbf with the table proposal), against the
    // reference of io::RglBsdf::eval.
    const std::filesystem::path file = test::tmpDir() / "ggx_rgb.bsdf";
    {
        std::ofstream out(file, std::ios::binary);
        out << test::tensorFile(test::ggxShapedLuminanceFields());
        ASSERT_TRUE(out.good());
    }
    const io::Image sky = skyWithPatch();
    checkUnbiased({sky}, {{save("sky_patch.exr", sky), test::rotationY(30.0f), 1.0f}},
                  {{"brdf", kMethodBrdf, kHeuristicPower, 2048},
                   {"mis power", kMethodMis, kHeuristicPower, 128},
                   {"mis compensated", kMethodMis, kHeuristicPower, 128, kSrbfRis, true},
                   {"ris", kMethodRis, kHeuristicPower, 64},
                   {"ris table", kMethodRis, kHeuristicPower, 64, kSrbfRis, false, kRisTargetTable},
                   {"srbf", kMethodSrbf, kHeuristicPower, 64},
                   {"srbf table proposal", kMethodSrbf, kHeuristicPower, 128, kSrbfRis, false, kRisTargetSrbf, kRisProposalTable}},
                  file, test::rotationY(30.0f) * latlongTexelDirection(23, 10, 64, 32));
}

TEST_F(EstimatorTest, MapOrientationFollowsTheConvention) {
    // One bright texel row segment at u = 0.25 (phi = pi/2), v = 0.5: direction -z in map
    // space by latlong.glsl's convention; the scene rotates the map by +90 degrees about y,
    // which takes -z to -x. A plane facing -x must then be lit, one facing +x must not.
    const io::Image map = makeMap(32, 16, [](int x, int y) {
        return (x == 8 && (y == 7 || y == 8)) ? vec3(100.0f) : vec3(0.0f);
    });
    // (The narrow test camera sees the plane head-on.)
    const auto file = save("spot.exr", map);
    EXPECT_NEAR(latlongTexelDirection(8, 7, 32, 16).z, -0.98f, 0.02f);
    for (float sign : {-1.0f, 1.0f}) {
        const vec3 n(sign, 0.0f, 0.0f);
        const render::PreparedScene prepared =
            render::prepareScene(planeScene(n, vec3(1.0f), {{file, test::rotationY(90.0f), 1.0f}}, 8));
        render::Renderer renderer(test::gpuContext(), prepared);
        const io::Image img = renderer.render({.method = kMethodEnv, .spp = 16});
        const float v = img.texel(4, 4)[0];
        std::printf("plane facing %s: radiance %.4f\n", sign < 0 ? "-x" : "+x", v);
        if (sign < 0) EXPECT_GT(v, 1.0f);
        else EXPECT_EQ(v, 0.0f);
    }
}

TEST_F(EstimatorTest, HardMapsGiveFinitePixels) {
    // A black map, a single lit texel of 1e5 (a sun) at the pole, and grazing views.
    const std::vector<std::pair<std::string, io::Image>> maps = {
        {"black.exr", makeMap(16, 8, [](int, int) { return vec3(0.0f); })},
        {"pole_sun.exr", makeMap(64, 32, [](int x, int y) { return (x == 0 && y == 0) ? vec3(1e5f) : vec3(0.0f); })},
        {"one_texel.exr", makeMap(4, 2, [](int x, int y) { return (x == 3 && y == 1) ? vec3(1e5f) : vec3(0.0f); })}};
    for (const auto& [name, img] : maps) {
        const auto file = save(name, img);
        for (vec3 n : {vec3(0, 1, 0), normalize(vec3(0.0f, 0.02f, 1.0f))}) {
            const render::PreparedScene prepared = render::prepareScene(planeScene(n, vec3(0.8f), {{file, glm::mat3(1.0f), 1.0f}}, 8));
            render::Renderer renderer(test::gpuContext(), prepared);
            for (std::uint32_t method : {kMethodCosine, kMethodEnv, kMethodMis, kMethodRis, kMethodOracle}) {
                render::RenderStats stats;
                const io::Image out = renderer.render({.method = method, .spp = 8}, &stats);
                for (float v : out.rgb) ASSERT_TRUE(std::isfinite(v) && v >= 0.0f) << name << " method " << method;
                EXPECT_EQ(stats.droppedSamples, 0u) << name << " method " << method;
            }
        }
    }
}

TEST_F(EstimatorTest, RealHardMapsGiveFinitePixels) {
    // The real sun of pedestrian_overpass (1.18e5) and the DWAB map with texels down to -1876
    // (clamped at load), on Garnet Red and Lambert, head-on and at grazing views.
    const std::filesystem::path scenes(SRBF_SCENES);
    for (const char* map : {"pedestrian_overpass_1k.hdr", "park_512_dwab_negatives.exr"}) {
        for (vec3 view : {vec3(0, 1, 0), normalize(vec3(0.0f, 0.01f, 1.0f))}) {
            for (bool measured : {false, true}) {
                const render::PreparedScene prepared = render::prepareScene(
                    planeScene(vec3(0, 1, 0), vec3(0.8f), {{scenes / "envmaps" / map, test::rotationY(20.0f), 1.0f}}, 8, view,
                               measured ? scenes / "brdf" / "garnet_red.brdf" : std::filesystem::path()));
                render::Renderer renderer(test::gpuContext(), prepared);
                for (std::uint32_t method : {kMethodCosine, kMethodEnv, kMethodBrdf, kMethodMis, kMethodRis, kMethodOracle}) {
                    render::RenderStats stats;
                    const io::Image out = renderer.render({.method = method, .spp = 16}, &stats);
                    for (float v : out.rgb) ASSERT_TRUE(std::isfinite(v) && v >= 0.0f) << map << " method " << method;
                    EXPECT_EQ(stats.droppedSamples, 0u) << map << " method " << method;
                }
            }
        }
    }
}

TEST(ProductCulling, KeepsWhatFormingEveryProductKeeps) {
    // buildProductsCulled skips products by bounds (and, on env lobes sorted by setSrbfLobes,
    // stops early): the kept lobes and weights must be bit-identical to forming all M x N
    // products and keeping the top n (ranked as the kernel ranks them, in float).
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::normal_distribution<float> g;
    auto randomDir = [&] { return normalize(vec3(g(rng), g(rng), g(rng))); };
    int compared = 0;
    for (int trial = 0; trial < 300; ++trial) {
        const std::uint32_t envCount = 1 + rng() % 120, bins = 3, perBin = 5;
        std::vector<render::SrbfLobe> env;
        for (std::uint32_t i = 0; i < envCount; ++i) {
            const float l = u(rng) < 0.05f ? 0.0f : std::pow(10.0f, -2.0f + 6.0f * u(rng));
            env.push_back({randomDir(), l, vec3(u(rng) < 0.05f ? 0.0f : std::exp(-15.0f + 30.0f * u(rng)))});
        }
        std::vector<std::vector<render::SrbfLobe>> brdf(bins);
        for (auto& bin : brdf)
            for (std::uint32_t k = 0; k < perBin; ++k)
                bin.push_back({randomDir(), std::pow(10.0f, -1.0f + 4.5f * u(rng)),
                               vec3(u(rng) < 0.1f ? 0.0f : std::exp(-8.0f + 12.0f * u(rng)))});
        render::PreparedScene p;
        p.materials.resize(1);
        render::setSrbfLobes(p, env, {brdf});
        ASSERT_TRUE(p.envLobesSorted);
        const SceneView view = p.view();
        for (int q = 0; q < 10; ++q) {
            const vec3 ns = randomDir();
            vec3 wo = randomDir();
            wo.z = std::abs(wo.z);
            const std::uint32_t keep = 1 + rng() % kMaxKeptProducts;
            const ProductSet culled = buildProductsCulled(view, p.materials[0], ns, wo, envCount, keep, true);
            // Every product, in the kernel's float arithmetic; ranked by log-integral, ties in
            // the order formed.
            const MaterialGpu& m = p.materials[0];
            const std::uint32_t bin = brdfLobeBin(m.lobeBins, wo);
            std::vector<std::pair<float, vec4>> all;
            for (std::uint32_t k = 0; k < m.lobesPerBin; ++k) {
                const SgLobeGpu b = p.lobes[envCount + m.firstLobe + bin * m.lobesPerBin + k];
                if (b.rgbLogLum.w < -1.0e29f) continue;
                const SgLog gb{normalize(frameToWorld(ns, rotateZ(vec3(b.axisSharpness), atan(wo.y, wo.x)))),
                               b.axisSharpness.w, b.rgbLogLum.w};
                for (std::uint32_t j = 0; j < envCount; ++j) {
                    const SgLobeGpu e = p.lobes[j];
                    if (e.rgbLogLum.w < -1.0e29f) continue;
                    const SgLog pr = sgProduct(SgLog{vec3(e.axisSharpness), e.axisSharpness.w, e.rgbLogLum.w}, gb);
                    all.push_back({sgLogIntegral(pr), vec4(pr.axis, pr.sharpness)});
                }
            }
            std::stable_sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
            const std::uint32_t n = std::min<std::uint32_t>(keep, std::uint32_t(all.size()));
            ASSERT_EQ(culled.count, n);
            float w[kMaxKeptProducts], sum = 0.0f;
            for (std::uint32_t i = 0; i < n; ++i) sum += w[i] = std::exp(all[i].first - all[0].first);
            for (std::uint32_t i = 0; i < n; ++i) {
                EXPECT_EQ(culled.lobe[i], all[i].second) << "trial " << trial << " rank " << i;
                EXPECT_EQ(culled.weight[i], w[i] / sum) << "trial " << trial << " rank " << i;
            }
            ++compared;
        }
    }
    std::printf("[measured] culled product sets equal to forming every product: %d sets\n", compared);
}
