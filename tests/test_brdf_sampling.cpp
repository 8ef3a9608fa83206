// BRDF importance sampling of measured tables and of RGL files' own warps (integrator.glsl's
// materialSample/materialPdf, rgl_warp.glsl, run here on the CPU; the GPU runs the same code,
// checked by test_render): the pdf integrates to 1 over the hemisphere and samples follow it
// (chi-square).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <random>
#include <tuple>

#include "file_util.h"
#include "io/brdf.h"
#include "io/rgl_bsdf.h"
#include "lib/integrator.glsl"
#include "mesh_util.h"
#include "render/brdf_sampling.h"
#include "render/distribution.h"
#include "rgl_util.h"
#include "stats_util.h"

using namespace srbf;

namespace {

struct MeasuredMaterial {
    io::BrdfTable table;
    std::vector<float> dist;
    MaterialGpu gpu{};
    SceneView view{};
};

MeasuredMaterial load(const char* name) {
    MeasuredMaterial m;
    m.table = io::loadCornell(std::filesystem::path(SRBF_SCENES) / "brdf" / name);
    const std::uint32_t length = render::appendBrdfSamplingDistributions(m.table, m.dist);
    m.gpu.kind = kMaterialMeasured;
    m.gpu.cosineShare = kBrdfDefensive;
    m.gpu.distLength = length;
    m.gpu.nThetaH = m.table.nThetaH;
    m.gpu.nThetaD = m.table.nThetaD;
    m.gpu.nPhiD = m.table.nPhiD;
    m.view.dist = m.dist.data();
    m.view.brdfTexels = std::span<const float>(m.table.rgb);
    return m;
}

vec3 dirFrom(double cosTheta, double phi) {
    const double s = std::sqrt(std::max(0.0, 1.0 - cosTheta * cosTheta));
    return vec3(float(s * std::cos(phi)), float(s * std::sin(phi)), float(cosTheta));
}

// Chi-square of a sampler of the whole sphere against its pdf, over nz x nphi equal-area bins
// in (cos theta, phi) about +z (or +y with yUp), with expected counts from a sub x sub
// midpoint rule in each bin; also the pdf's integral. `sample` returns false for a failed draw.
struct SphereCheck {
    double integral = 0.0;
    test::Chi2 chi2;
    int failed = 0;
};

template <class Pdf, class Sample>
SphereCheck checkSphereSampler(Pdf pdf, Sample sample, bool yUp, int sub, int samples) {
    const int nz = 40, nphi = 80;
    auto dir = [&](double z, double phi) {
        const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
        const float a = float(r * std::cos(phi)), b = float(r * std::sin(phi));
        return yUp ? vec3(a, float(z), b) : vec3(a, b, float(z));
    };
    SphereCheck c;
    std::vector<double> expected(nz * nphi), observed(nz * nphi, 0.0);
    for (int i = 0; i < nz; ++i)
        for (int j = 0; j < nphi; ++j) {
            double acc = 0.0;
            for (int a = 0; a < sub; ++a)
                for (int b = 0; b < sub; ++b)
                    acc += pdf(dir(-1.0 + 2.0 * (i + (a + 0.5) / sub) / nz, 2.0 * M_PI * (j + (b + 0.5) / sub) / nphi));
            const double p = acc / (sub * sub) * (2.0 / nz) * (2.0 * M_PI / nphi);
            c.integral += p;
            expected[i * nphi + j] = p * samples;
        }
    for (int k = 0; k < samples; ++k) {
        vec3 w;
        if (!sample(w)) {
            ++c.failed;
            continue;
        }
        const float z = yUp ? w.y : w.z;
        double phi = std::atan2(yUp ? w.z : w.y, w.x);
        if (phi < 0.0) phi += 2.0 * M_PI;
        const int i = std::clamp(int((z + 1.0f) * 0.5f * nz), 0, nz - 1);
        const int j = std::min(nphi - 1, int(phi / (2.0 * M_PI) * nphi));
        observed[i * nphi + j] += 1.0;
    }
    c.chi2 = test::chi2Test(observed, expected);
    return c;
}

}  // namespace

TEST(BrdfSampling, PdfIntegratesToOneAndSamplesFollowIt) {
    const MeasuredMaterial m = load("garnet_red.brdf");
    const int nCos = 32, nPhi = 64, sub = 8;
    const int samples = 400000;
    // theta_o, phi_o, and the cosine share (--brdf-cosine-share; the last case another than the default).
    const std::vector<std::array<float, 3>> views = {
        {0.0f, 0.0f, kBrdfDefensive}, {0.5f, 1.0f, kBrdfDefensive}, {1.05f, 2.5f, kBrdfDefensive},
        {1.4f, -0.7f, kBrdfDefensive}, {0.7f, 0.3f, 0.5f}};
    const double alpha = test::sidak(0.01, int(views.size()));
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (auto [thetaO, phiO, share] : views) {
        const vec3 wo = dirFrom(std::cos(thetaO), phiO);
        MaterialGpu g = m.gpu;
        g.cosineShare = share;
        // Expected counts per (cos theta_i, phi_i) cell from the pdf (sub x sub midpoint rule),
        // and the pdf's integral over the hemisphere.
        std::vector<double> expected(nCos * nPhi, 0.0), observed(nCos * nPhi, 0.0);
        double integral = 0.0;
        for (int i = 0; i < nCos; ++i)
            for (int j = 0; j < nPhi; ++j) {
                double acc = 0.0;
                for (int a = 0; a < sub; ++a)
                    for (int b = 0; b < sub; ++b) {
                        const double c = (i + (a + 0.5) / sub) / nCos;
                        const double phi = 2.0 * M_PI * (j + (b + 0.5) / sub) / nPhi;
                        acc += materialPdf(m.view, g, dirFrom(c, phi), wo);
                    }
                const double cellArea = (1.0 / nCos) * (2.0 * M_PI / nPhi);
                const double p = acc / (sub * sub) * cellArea;
                integral += p;
                expected[i * nPhi + j] = p * samples;
            }
        int bad = 0;
        for (int k = 0; k < samples; ++k) {
            const vec3 wi = materialSample(m.view, g, wo, vec3(u(rng), u(rng), u(rng)));
            if (!(wi.z > 0.0f) || !(materialPdf(m.view, g, wi, wo) > 0.0f)) {
                ++bad;
                continue;
            }
            double phi = std::atan2(wi.y, wi.x);
            if (phi < 0.0) phi += 2.0 * M_PI;
            const int i = std::min(nCos - 1, int(wi.z * nCos));
            const int j = std::min(nPhi - 1, int(phi / (2.0 * M_PI) * nPhi));
            observed[i * nPhi + j] += 1.0;
        }
        const test::Chi2 r = test::chi2Test(observed, expected);
        std::printf("theta_o %.2f phi_o %.2f cosine share %.2f: pdf integral %.5f, chi2 %.1f (dof %d), p = %.3g, %d samples "
                    "with no pdf\n",
                    thetaO, phiO, share, integral, r.stat, r.dof, r.p, bad);
        // The midpoint rule over cells much smaller than the pdf's features: 0.5%.
        EXPECT_NEAR(integral, 1.0, 5e-3);
        EXPECT_EQ(bad, 0);
        EXPECT_GT(r.p, alpha);
    }
}

TEST(BrdfSampling, ChiSquareRejectsAWrongPdf) {
    // Power check: the same test against the pdf of a different material must fail.
    const MeasuredMaterial garnet = load("garnet_red.brdf");
    const MeasuredMaterial cayman = load("cayman.brdf");
    const int nCos = 32, nPhi = 64, samples = 400000;
    const vec3 wo = dirFrom(std::cos(0.5), 1.0);
    std::vector<double> expected(nCos * nPhi, 0.0), observed(nCos * nPhi, 0.0);
    for (int i = 0; i < nCos; ++i)
        for (int j = 0; j < nPhi; ++j) {
            const double c = (i + 0.5) / nCos, phi = 2.0 * M_PI * (j + 0.5) / nPhi;
            expected[i * nPhi + j] = materialPdf(cayman.view, cayman.gpu, dirFrom(c, phi), wo) * (1.0 / nCos) *
                                     (2.0 * M_PI / nPhi) * samples;
        }
    std::mt19937 rng(6);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int k = 0; k < samples; ++k) {
        const vec3 wi = materialSample(garnet.view, garnet.gpu, wo, vec3(u(rng), u(rng), u(rng)));
        double phi = std::atan2(wi.y, wi.x);
        if (phi < 0.0) phi += 2.0 * M_PI;
        observed[std::min(nCos - 1, int(wi.z * nCos)) * nPhi + std::min(nPhi - 1, int(phi / (2.0 * M_PI) * nPhi))] += 1.0;
    }
    const test::Chi2 r = test::chi2Test(observed, expected);
    std::printf("garnet samples against cayman's pdf: p = %.3g\n", r.p);
    EXPECT_LT(r.p, 1e-6);
}

namespace {

// `count` lobes of random axes, sharpness 10^(lo .. lo + span) and amplitudes 0.1 .. 10.1.
std::vector<SgLobeGpu> randomLobes(std::mt19937& rng, std::uint32_t count, float lo, float span) {
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::normal_distribution<float> g;
    std::vector<SgLobeGpu> lobes;
    for (std::uint32_t i = 0; i < count; ++i) {
        const vec3 axis = normalize(vec3(g(rng), g(rng), g(rng)));
        const float sharpness = std::pow(10.0f, lo + span * u(rng));
        lobes.push_back(SgLobeGpu{vec4(axis, sharpness), vec4(vec3(1.0f), std::log(0.1f + 10.0f * u(rng)))});
    }
    return lobes;
}

}  // namespace

TEST(ProductSampling, MixtureOfKeptProductsFollowsItsPdf) {
    // The kept products of random env and BRDF lobes at a shading point: sampleProducts against
    // pdfProducts (chi-square over the whole sphere), and the pdf integrates to 1.
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const std::uint32_t envLobes = 12, bins = 4, perBin = 3;
    const std::vector<SgLobeGpu> lobes = randomLobes(rng, envLobes + bins * perBin, -1.0f, 3.0f);
    SceneView view{};
    view.lobes = lobes.data();
    MaterialGpu m{};
    m.lobeBins = bins;
    m.lobesPerBin = perBin;
    const vec3 ns = normalize(vec3(0.2f, 0.9f, 0.1f));
    const vec3 wo = normalize(vec3(0.3f, -0.2f, 0.9f));
    const ProductSet ps = buildProducts(view, m, ns, wo, envLobes, 8u);
    ASSERT_EQ(ps.count, 8u);
    float wsum = 0.0f;
    for (std::uint32_t i = 0; i < ps.count; ++i) wsum += ps.weight[i];
    EXPECT_NEAR(wsum, 1.0f, 1e-5f);
    {
        // The kept set is the top 8 of all M x N products by integral, in order (brute force in
        // double, with the BRDF lobes of wo's theta_o bin rotated by phi_o into the frame).
        const double thetaO = std::atan2(std::hypot(wo.x, wo.y), wo.z);
        const std::uint32_t bin = std::min(bins - 1, std::uint32_t(thetaO / (M_PI / 2) * bins));
        std::vector<std::pair<double, vec4>> all;
        for (std::uint32_t k = 0; k < perBin; ++k) {
            const SgLobeGpu b = lobes[envLobes + bin * perBin + k];
            const vec3 axisB = normalize(frameToWorld(ns, rotateZ(vec3(b.axisSharpness), std::atan2(wo.y, wo.x))));
            for (std::uint32_t j = 0; j < envLobes; ++j) {
                const SgLobeGpu e = lobes[j];
                const glm::dvec3 v = double(e.axisSharpness.w) * glm::dvec3(vec3(e.axisSharpness)) +
                                     double(b.axisSharpness.w) * glm::dvec3(axisB);
                const double lp = glm::length(v);
                const double lnA = double(e.rgbLogLum.w) + double(b.rgbLogLum.w) + lp - e.axisSharpness.w - b.axisSharpness.w;
                const double lnI = lnA + std::log(2.0 * M_PI * (1.0 - std::exp(-2.0 * lp)) / lp);
                all.push_back({lnI, vec4(vec3(v / lp), float(lp))});
            }
        }
        std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
        for (std::uint32_t i = 0; i < ps.count; ++i) {
            EXPECT_NEAR(ps.lobe[i].w, all[i].second.w, 1e-3f * all[i].second.w) << "rank " << i;
            EXPECT_GT(dot(vec3(ps.lobe[i]), vec3(all[i].second)), 0.99999f) << "rank " << i;
            EXPECT_NEAR(ps.weight[i] / ps.weight[0], std::exp(all[i].first - all[0].first), 1e-4) << "rank " << i;
        }
    }
    const SphereCheck c = checkSphereSampler([&](vec3 w) { return double(pdfProducts(ps, w)); },
                                             [&](vec3& w) {
                                                 w = sampleProducts(ps, vec2(u(rng), u(rng)));
                                                 return true;
                                             },
                                             false, 6, 500000);
    const test::Chi2& r = c.chi2;
    const double integral = c.integral;
    std::printf("product mixture (%u lobes kept of %u): pdf integral %.5f, chi2 %.1f (dof %d), p = %.3g\n", ps.count,
                envLobes * perBin, integral, r.stat, r.dof, r.p);
    EXPECT_NEAR(integral, 1.0, 2e-3);
    EXPECT_GT(r.p, 0.01);
}

TEST(BrdfTechnique, FittedLobesFollowTheirPdf) {
    // The BRDF technique's fitted lobes (sampleBrdfLobes) against their pdf (pdfBrdfLobes of brdfLobes)
    // over the whole sphere: random lobes of one theta_o bin from broad to very sharp, one
    // black, rotated by phi_o; the pdf integrates to 1 and the lobe sums are the lobes.
    std::mt19937 rng(11);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::normal_distribution<float> g;
    std::vector<SgLobeGpu> lobes;
    for (float sharpness : {1.5f, 12.0f, 90.0f, 700.0f}) {
        const vec3 axis = normalize(vec3(g(rng), g(rng), std::abs(g(rng)) + 0.3f));
        lobes.push_back(SgLobeGpu{vec4(axis, sharpness), vec4(vec3(1.0f), std::log(0.05f + 2.0f * u(rng)))});
    }
    lobes.push_back(SgLobeGpu{vec4(0, 0, 1, 50.0f), vec4(vec3(0.0f), -1.0e30f)});  // black: never chosen
    SceneView view{};
    view.lobes = lobes.data();
    MaterialGpu m{};
    m.kind = kMaterialMeasured;
    m.cosineShare = kBrdfDefensive;
    m.lobeBins = 1u;
    m.lobesPerBin = std::uint32_t(lobes.size());
    const vec3 wo = normalize(vec3(0.5f, 0.6f, 0.6f));
    const BrdfShading r = brdfShading(view, m, wo, kRisProposalSrbf, false, 0u);
    ASSERT_EQ(r.proposal, kRisProposalSrbf);
    double albedo = 0.0;
    for (std::size_t k = 0; k + 1 < lobes.size(); ++k)
        albedo += std::exp(double(lobes[k].rgbLogLum.w)) * 2.0 * M_PI * (1.0 - std::exp(-2.0 * lobes[k].axisSharpness.w)) /
                  lobes[k].axisSharpness.w;
    EXPECT_NEAR(r.lobeAlbedo, albedo, 1e-5 * albedo);
    const float phiO = std::atan2(wo.y, wo.x);
    const vec3 probe = normalize(vec3(0.2f, -0.3f, 0.9f));
    double direct = 0.0;
    for (std::size_t k = 0; k + 1 < lobes.size(); ++k)
        direct += std::exp(double(lobes[k].rgbLogLum.w)) *
                  std::exp(-double(lobes[k].axisSharpness.w) *
                           (1.0 - double(dot(rotateZ(vec3(lobes[k].axisSharpness), phiO), probe))));
    EXPECT_NEAR(brdfLobes(view, r, probe), direct, 1e-4 * direct);
    const SphereCheck c = checkSphereSampler(
        [&](vec3 w) { return double(pdfBrdfLobes(r, brdfLobes(view, r, w), pdfCosineHemisphere(w.z))); },
        [&](vec3& w) {
            w = sampleBrdfLobes(view, r, vec3(u(rng), u(rng), u(rng)));
            return true;
        },
        false, 8, 500000);
    std::printf("fitted BRDF lobes: pdf integral %.5f, chi2 %.1f (dof %d), p = %.3g\n", c.integral, c.chi2.stat,
                c.chi2.dof, c.chi2.p);
    EXPECT_NEAR(c.integral, 1.0, 3e-3);
    EXPECT_GT(c.chi2.p, 0.01);
}

// Two rotated env maps of different sizes, one with a bright small patch, with their full and
// MIS-compensated distributions (here built as luminance minus the map's mean, clamped at 0,
// times the solid angle, which prepareScene also does; the estimator tests check that
// prepareScene's give unbiased MIS), for the env techniques' chi-square tests. `coarse`: the
// second map's distributions on a 16 x 8 grid (EnvMapGpu.distWidth/distHeight, as prepareScene
// builds them for maps beyond --env-sampling-cells), each cell covering 4 x 4 texels.
struct TwoMaps {
    std::vector<vec4> texels;
    std::vector<float> dist;
    std::vector<EnvMapGpu> maps;
    float q0 = 0.0f;  // the first map's share of the power

    explicit TwoMaps(bool coarse = false) {
        auto makeMap = [](int w, int h, auto f) {
            std::vector<vec4> texels;
            std::vector<double> weights;
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x) {
                    const vec3 v = f(x, y);
                    texels.emplace_back(v, 0.0f);
                    weights.push_back(double(luminance(v)) * latlongTexelSolidAngle(y, w, h));
                }
            return std::make_pair(texels, weights);
        };
        const auto [t0, w0] = makeMap(32, 16, [](int x, int y) { return vec3(0.2f + 0.05f * y, 0.3f, 0.1f + 0.02f * x); });
        const auto [t1, w1] =
            makeMap(64, 32, [](int x, int y) { return (y == 9 && x >= 10 && x < 13) ? vec3(300.0f) : vec3(0.0f); });
        texels = t0;
        texels.insert(texels.end(), t1.begin(), t1.end());
        auto compensate = [](std::vector<double> w, int width, int height) {
            double power = 0.0;
            for (double v : w) power += v;
            for (int y = 0; y < height; ++y) {
                const double solidAngle = latlongTexelSolidAngle(y, width, height);
                for (int x = 0; x < width; ++x) {
                    double& v = w[std::size_t(y * width + x)];
                    v = std::max(0.0, v / solidAngle - power / (4.0 * M_PI)) * solidAngle;
                }
            }
            return w;
        };
        const std::uint32_t w1Dist = coarse ? 16u : 64u, h1Dist = coarse ? 8u : 32u;
        auto grid1 = [&](const std::vector<double>& w) { return render::resampleGrid(w, 64, 32, w1Dist, h1Dist); };
        const double p0 = render::appendDistribution2D(w0, 32, 16, dist);
        const std::uint32_t offset1 = std::uint32_t(dist.size());
        const double p1 = render::appendDistribution2D(grid1(w1), w1Dist, h1Dist, dist);
        const std::uint32_t compensated0 = std::uint32_t(dist.size());
        render::appendDistribution2D(compensate(w0, 32, 16), 32, 16, dist);
        const std::uint32_t compensated1 = std::uint32_t(dist.size());
        render::appendDistribution2D(grid1(compensate(w1, 64, 32)), w1Dist, h1Dist, dist);
        maps.resize(2);
        for (int m = 0; m < 2; ++m) {
            const glm::mat3 toMap = glm::transpose(test::rotationY(m == 0 ? 40.0f : -110.0f));
            maps[m].toMap0 = vec4(toMap[0][0], toMap[1][0], toMap[2][0], 0);
            maps[m].toMap1 = vec4(toMap[0][1], toMap[1][1], toMap[2][1], 0);
            maps[m].toMap2 = vec4(toMap[0][2], toMap[1][2], toMap[2][2], 0);
        }
        maps[0].width = 32u;
        maps[0].height = 16u;
        maps[1].firstTexel = 32u * 16u;
        maps[1].width = 64u;
        maps[1].height = 32u;
        maps[0].distWidth = 32u;
        maps[0].distHeight = 16u;
        maps[1].distWidth = w1Dist;
        maps[1].distHeight = h1Dist;
        maps[1].distOffset = offset1;
        maps[0].compensatedDistOffset = compensated0;
        maps[1].compensatedDistOffset = compensated1;
        q0 = float(p0 / (p0 + p1));
        maps[0].radianceScale = maps[1].radianceScale = 1.0f;
        maps[0].choiceProbability = q0;
        maps[0].choiceLo = 0.0f;
        maps[0].choiceHi = q0;
        maps[1].choiceProbability = 1.0f - q0;
        maps[1].choiceLo = q0;
        maps[1].choiceHi = 1.0f;
    }
    void into(SceneView& view) const {
        view.envTexels = texels.data();
        view.envmaps = maps.data();
        view.dist = dist.data();
    }
};

class EnvSampling : public ::testing::TestWithParam<std::tuple<bool, bool>> {};

TEST_P(EnvSampling, SamplesFollowThePdfWhichIntegratesToOne) {
    // sampleEnv / pdfEnv (env.glsl) on the CPU over TwoMaps: chi-square over the sphere, and the
    // pdf's integral; with the full distributions and with the compensated ones, on the texels'
    // grid and on a coarser one.
    const auto [compensated, coarse] = GetParam();
    const TwoMaps env(coarse);
    SceneView view{};
    env.into(view);
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const SphereCheck c = checkSphereSampler([&](vec3 w) { return double(pdfEnv(view, 2u, compensated, w)); },
                                             [&](vec3& w) {
                                                 float pdf;
                                                 return sampleEnv(view, 2u, compensated, vec3(u(rng), u(rng), u(rng)), w, pdf) &&
                                                        pdf > 0.0f;
                                             },
                                             true, 96, 500000);
    ASSERT_EQ(c.failed, 0);
    const test::Chi2& r = c.chi2;
    const double integral = c.integral;
    std::printf("env sampling (2 maps, %.3f / %.3f of the power%s%s): pdf integral %.5f, chi2 %.1f (dof %d), p = %.3g\n",
                env.q0, 1.0f - env.q0, compensated ? ", compensated" : "", coarse ? ", coarse grid" : "", integral, r.stat,
                r.dof, r.p);
    // The midpoint rule (96 x 96 points per bin) over bins that cut through texels, where the
    // pdf jumps: it converges slowly (8: 1.9%, 32: 0.6%, 96: 0.2% off), hence 3e-3.
    EXPECT_NEAR(integral, 1.0, 3e-3);
    EXPECT_GT(r.p, 0.01);
}

INSTANTIATE_TEST_SUITE_P(FullAndCompensated, EnvSampling, ::testing::Combine(::testing::Bool(), ::testing::Bool()));

TEST(ProductSampling, TechniqueWithItsEnvShareFollowsItsPdf) {
    // The products technique (sampleSrbfProducts / pdfSrbfProducts): the kept products of random
    // env and BRDF lobes mixed with env sampling of TwoMaps at share 0.4, and with no product
    // kept (then env sampling alone, whatever the share): chi-square over the sphere, the pdf's
    // integral, and the pdf sampleSrbfProducts returns is pdfSrbfProducts's.
    std::mt19937 rng(13);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const std::uint32_t envLobes = 10, bins = 2, perBin = 3;
    const std::vector<SgLobeGpu> lobes = randomLobes(rng, envLobes + bins * perBin, -0.5f, 2.5f);
    const TwoMaps env;
    SceneView view{};
    env.into(view);
    view.lobes = lobes.data();
    MaterialGpu m{};
    m.lobeBins = bins;
    m.lobesPerBin = perBin;
    const ProductSet kept = buildProducts(view, m, normalize(vec3(0.1f, 0.3f, 0.9f)), normalize(vec3(0.4f, 0.1f, 0.8f)),
                                          envLobes, 6u);
    ASSERT_EQ(kept.count, 6u);
    for (const bool empty : {false, true}) {
        ProductSet ps = kept;
        if (empty) ps.count = 0u;
        const float share = 0.4f;
        double worstPdf = 0.0;
        const SphereCheck c = checkSphereSampler(
            [&](vec3 w) { return double(pdfSrbfProducts(view, ps, share, 2u, w)); },
            [&](vec3& w) {
                float pdf;
                if (!sampleSrbfProducts(view, ps, share, 2u, vec2(u(rng), u(rng)), w, pdf))
                    return false;
                const double expect = pdfSrbfProducts(view, ps, share, 2u, w);
                worstPdf = std::max(worstPdf, std::abs(pdf - expect) / expect);
                return pdf > 0.0f;
            },
            true, 96, 500000);
        ASSERT_EQ(c.failed, 0);
        std::printf("products technique (%u lobes kept, env share %.1f): pdf integral %.5f, chi2 %.1f (dof %d), p = %.3g\n",
                    ps.count, empty ? 1.0 : share, c.integral, c.chi2.stat, c.chi2.dof, c.chi2.p);
        EXPECT_NEAR(c.integral, 1.0, 3e-3);  // as EnvSampling's: the env part's jumps inside bins
        EXPECT_GT(c.chi2.p, 0.01);
        EXPECT_LT(worstPdf, 1e-6);
    }
}

namespace {

// The GGX test model with a shaped luminance warp (rgl_util.h) as the renderer holds it: its
// warps' block in a float array, after a few other floats so that offsets from the block's
// start are exercised.
struct RglMaterial {
    io::RglBsdf bsdf;
    std::vector<float> data;
    std::uint32_t base;
    RglMaterial(const std::filesystem::path& file) : bsdf(file), data(5, 0.0f), base(render::appendRglWarps(bsdf, file, data)) {}
};

const RglMaterial& rglMaterial() {
    static const RglMaterial m([] {
        const std::filesystem::path file = test::tmpDir() / "ggx_shaped_rgb.bsdf";
        test::writeText(file, test::tensorFile(test::ggxShapedLuminanceFields()));
        return file;
    }());
    return m;
}

// rglSample of m at wo against rglPdf of `pdfOf` at pdfWo, over the sphere (checkSphereSampler).
SphereCheck checkRglSampler(const RglMaterial& m, vec3 wo, const RglMaterial& pdfOf, vec3 pdfWo, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    return checkSphereSampler([&](vec3 w) { return double(rglPdf(pdfOf.data.data(), pdfOf.base, pdfWo, w)); },
                              [&](vec3& w) {
                                  float pdf;
                                  w = rglSample(m.data.data(), m.base, wo, vec2(u(rng), u(rng)), pdf);
                                  return pdf > 0.0f;
                              },
                              false, 8, 400000);
}

}  // namespace

TEST(RglWarp, SharedCodeMatchesTheCpuRglBsdf) {
    // The shared header in float against io::RglBsdf in double, for the same uniforms: the
    // same directions and pdfs, and the same pdf and f at random directions.
    const RglMaterial& m = rglMaterial();
    std::mt19937 rng(21);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    const int n = 20000;
    int mismatched = 0, sampled = 0;
    double worstDir = 0.0, worstPdf = 0.0, worstPdfAt = 0.0, worstEval = 0.0;
    for (int k = 0; k < n; ++k) {
        const glm::dvec3 wo(dirFrom(U(rng), 2.0 * M_PI * U(rng)));
        const glm::dvec2 u(U(rng), U(rng));
        const io::RglBsdf::Sample ref = m.bsdf.sample(wo, u);
        float pdf;
        const vec3 wi = rglSample(m.data.data(), m.base, vec3(wo), vec2(u), pdf);
        if ((ref.pdf > 0.0) != (pdf > 0.0f)) {
            ++mismatched;  // a half vector that reflects wo onto the horizon, within float rounding
            continue;
        }
        if (ref.pdf > 0.0) {
            ++sampled;
            worstDir = std::max(worstDir, glm::length(glm::dvec3(wi) - ref.wi));
            worstPdf = std::max(worstPdf, std::abs(pdf - ref.pdf) / ref.pdf);
        }
        const glm::dvec3 probe(dirFrom(U(rng), 2.0 * M_PI * U(rng)));
        const double p = m.bsdf.pdf(probe, wo);
        if (p > 1e-3) worstPdfAt = std::max(worstPdfAt, std::abs(rglPdf(m.data.data(), m.base, vec3(wo), vec3(probe)) - p) / p);
        const glm::dvec3 f = m.bsdf.eval(probe, wo);
        const vec3 g = rglEval(m.data.data(), m.base, vec3(wo), vec3(probe));
        for (int c = 0; c < 3; ++c)
            if (f[c] > 1e-3) worstEval = std::max(worstEval, std::abs(g[c] - f[c]) / f[c]);
    }
    std::printf("float header vs double RglBsdf, %d draws (%d sampled): direction %.3g, sample pdf %.3g, pdf and f at "
                "random directions %.3g, %.3g (relative), %d disagree on below-horizon\n",
                n, sampled, worstDir, worstPdf, worstPdfAt, worstEval, mismatched);
    EXPECT_GT(sampled, n * 3 / 4);
    EXPECT_LE(mismatched, n / 2000);
    EXPECT_LT(worstDir, 1e-4);
    EXPECT_LT(worstPdf, 1e-3);
    EXPECT_LT(worstPdfAt, 1e-3);
    EXPECT_LT(worstEval, 1e-3);
}

TEST(RglWarp, SamplesFollowThePdfWhichIntegratesToOne) {
    const RglMaterial& m = rglMaterial();
    const std::vector<std::array<float, 2>> views = {{0.0f, 0.0f}, {0.6f, 1.0f}, {1.1f, -2.0f}, {1.45f, 0.4f}};
    const double alpha = test::sidak(0.01, int(views.size()) + 1);
    std::uint32_t seed = 31;
    for (auto [thetaO, phiO] : views) {
        const vec3 wo = dirFrom(std::cos(thetaO), phiO);
        const SphereCheck c = checkRglSampler(m, wo, m, wo, seed++);
        const double failed = double(c.failed) / 400000;
        std::printf("RGL warp, theta_o %.2f: pdf integral %.5f + below the horizon %.5f, chi2 %.1f (dof %d) p = %.3g\n",
                    thetaO, c.integral, failed, c.chi2.stat, c.chi2.dof, c.chi2.p);
        // Samples reflected below the horizon have no pdf: with them the total is 1 (the
        // failures' share has a standard error below 8e-4 at these counts).
        EXPECT_NEAR(c.integral + failed, 1.0, 5e-3);
        EXPECT_GT(c.chi2.p, alpha);
    }
    // The BRDF technique of an RGL material: its warps mixed with the cosine share.
    MaterialGpu g{};
    g.kind = kMaterialRgl;
    g.cosineShare = kBrdfDefensive;
    g.rglOffset = m.base;
    SceneView view{};
    view.rgl = m.data.data();
    const vec3 wo = dirFrom(std::cos(0.8), 2.5);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const SphereCheck c = checkSphereSampler([&](vec3 w) { return double(materialPdf(view, g, w, wo)); },
                                             [&](vec3& w) {
                                                 w = materialSample(view, g, wo, vec3(u(rng), u(rng), u(rng)));
                                                 return w.z > 0.0f;
                                             },
                                             false, 8, 400000);
    const double failed = double(c.failed) / 400000;
    std::printf("RGL material (cosine share %.2f), theta_o 0.80: pdf integral %.5f + below the horizon %.5f, chi2 %.1f "
                "(dof %d) p = %.3g\n",
                g.cosineShare, c.integral, failed, c.chi2.stat, c.chi2.dof, c.chi2.p);
    EXPECT_NEAR(c.integral + failed, 1.0, 5e-3);
    EXPECT_GT(c.chi2.p, alpha);
}

TEST(RglWarp, ChiSquareSeesASmallError) {
    // Power: the same test, with the pdf of a view tilted by 0.03 rad in theta_o (the lobe
    // moves by about twice that) or of the model's uniform luminance, must reject (p < 1e-6).
    const RglMaterial& m = rglMaterial();
    const vec3 wo = dirFrom(std::cos(0.6), 1.0), tilted = dirFrom(std::cos(0.63), 1.0);
    const SphereCheck c = checkRglSampler(m, wo, m, tilted, 41);
    std::printf("RGL warp, samples at theta_o 0.60 against the pdf at 0.63: p = %.3g\n", c.chi2.p);
    EXPECT_LT(c.chi2.p, 1e-6);
    const std::filesystem::path uniform = test::tmpDir() / "ggx_uniform_rgb.bsdf";
    test::writeText(uniform, test::tensorFile(test::ggxModelFields()));
    const SphereCheck d = checkRglSampler(m, wo, RglMaterial(uniform), wo, 42);
    std::printf("RGL warp, shaped luminance samples against the uniform luminance pdf: p = %.3g\n", d.chi2.p);
    EXPECT_LT(d.chi2.p, 1e-6);
}
