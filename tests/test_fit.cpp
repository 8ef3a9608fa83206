// Environment-map SRBF fitting (fit/env_fit.h), the lobe file (fit/lobe_file.h) and the
// lat-long convention (shaders/lib/latlong.glsl). Synthetic maps, kept small, and the bundled
// 256x128 scenes/envmaps/grace.hdr.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include "fit/env_fit.h"
#include "fit/lobe_file.h"
#include "io/image.h"
#include "lib/latlong.glsl"
#include "lib/sg.glsl"

namespace fs = std::filesystem;
using srbf::fit::EnvFitOptions;
using srbf::fit::EnvFitResult;
using srbf::fit::SrbfLobe;
using srbf::io::Image;

namespace {

std::vector<SrbfLobe> randomLobes(int count, unsigned seed, float lambdaLo = 4.0f, float lambdaHi = 150.0f) {
    std::mt19937 rng(seed);
    std::normal_distribution<float> n;
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    std::vector<SrbfLobe> lobes(static_cast<std::size_t>(count));
    for (auto& l : lobes) {
        l.axis = glm::normalize(glm::vec3(n(rng), n(rng), n(rng)));
        l.sharpness = lambdaLo * std::pow(lambdaHi / lambdaLo, u(rng));
        l.rgb = glm::vec3(0.3f + 3.0f * u(rng), 0.3f + 3.0f * u(rng), 0.3f + 3.0f * u(rng));
    }
    return lobes;
}

EnvFitOptions quiet(int lobes) {
    EnvFitOptions o;
    o.lobes = lobes;
    return o;
}

void expectSane(const EnvFitResult& r, const EnvFitOptions& o) {
    EXPECT_TRUE(std::isfinite(r.relativeError));
    EXPECT_TRUE(std::isfinite(r.fitRelativeError));
    for (const auto& l : r.lobes) {
        EXPECT_GE(l.rgb.x, 0.0f);
        EXPECT_GE(l.rgb.y, 0.0f);
        EXPECT_GE(l.rgb.z, 0.0f);
        EXPECT_TRUE(std::isfinite(l.rgb.x + l.rgb.y + l.rgb.z));
        EXPECT_GE(l.sharpness, o.lambdaMin);
        EXPECT_LE(l.sharpness, o.lambdaMax);
        EXPECT_NEAR(glm::length(l.axis), 1.0f, 1e-5f);
    }
}

std::string messageOf(const std::function<void()>& f) {
    try {
        f();
    } catch (const std::runtime_error& e) {
        return e.what();
    }
    return "(no exception)";
}

fs::path scratch(const std::string& name) {
    fs::create_directories(SRBF_TMP);
    return fs::path(SRBF_TMP) / name;
}

}  // namespace

// ---- lat-long convention -------------------------------------------------------------

TEST(LatLong, ConventionIsYUpRightHanded) {
    using namespace srbf;
    const glm::vec3 u0 = latlongToDirection(glm::vec2(0.0f, 0.5f));
    const glm::vec3 u25 = latlongToDirection(glm::vec2(0.25f, 0.5f));
    EXPECT_NEAR(glm::distance(u0, glm::vec3(1, 0, 0)), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::distance(u25, glm::vec3(0, 0, -1)), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::distance(latlongToDirection(glm::vec2(0.3f, 0.0f)), glm::vec3(0, 1, 0)), 0.0f, 1e-6f);
    EXPECT_NEAR(glm::distance(latlongToDirection(glm::vec2(0.3f, 1.0f)), glm::vec3(0, -1, 0)), 0.0f, 1e-6f);
    // Increasing u turns right-handedly about +y.
    EXPECT_NEAR(glm::distance(glm::cross(u0, u25), glm::vec3(0, 1, 0)), 0.0f, 1e-6f);
}

TEST(LatLong, RoundTripAndSolidAngles) {
    using namespace srbf;
    for (int W : {4, 64, 1024}) {
        const int H = W / 2;
        double total = 0;
        for (int y = 0; y < H; ++y) total += double(latlongTexelSolidAngle(y, W, H)) * W;
        EXPECT_NEAR(total, 4.0 * M_PI, 4.0 * M_PI * 1e-6) << W;
        // Against the difference of cosines, evaluated in double.
        for (int y : {0, H / 3, H - 1}) {
            const double ref = (2 * M_PI / W) * (std::cos(M_PI * y / H) - std::cos(M_PI * (y + 1) / H));
            EXPECT_NEAR(latlongTexelSolidAngle(y, W, H), ref, ref * 1e-5);
        }
    }
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (int i = 0; i < 1000; ++i) {
        const glm::vec2 uv(u(rng), 0.001f + 0.998f * u(rng));
        const glm::vec3 w = latlongToDirection(uv);
        EXPECT_NEAR(glm::length(w), 1.0f, 1e-6f);
        const glm::vec2 back = directionToLatlong(w);
        const float du = std::min(std::abs(back.x - uv.x), 1.0f - std::abs(back.x - uv.x));
        EXPECT_LT(du, 2e-5f);
        EXPECT_NEAR(back.y, uv.y, 2e-5f);
    }
    EXPECT_NEAR(latlongTexelDirection(0, 0, 4, 2).y, std::cos(kPi / 4.0f), 1e-6f);
}

// ---- the objective's analytic derivatives against central differences ---------------

TEST(EnvFit, AnalyticGradientMatchesFiniteDifferences) {
    // A map that the lobes below do not match, so that every derivative is far from 0.
    const Image map = srbf::fit::renderEnvLobes(randomLobes(5, 11), 96, 48);
    auto lobes = randomLobes(3, 12, 5.0f, 60.0f);
    std::vector<glm::dvec3> ga;
    std::vector<double> gl;
    srbf::fit::detail::envSquaredError(map, lobes, &ga, &gl);
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        // Sharpness.
        const float lam = lobes[j].sharpness, h = 1e-3f * lam;
        auto at = [&](float v) {
            auto t = lobes;
            t[j].sharpness = v;
            return srbf::fit::detail::envSquaredError(map, t, nullptr, nullptr);
        };
        const double fdL = (at(lam + h) - at(lam - h)) / (double(lam + h) - double(lam - h));
        EXPECT_NEAR(gl[j], fdL, 2e-3 * std::abs(fdL) + 1e-9) << "lobe " << j;
        // The axis, along two tangent directions (the radial part has no meaning).
        glm::vec3 t1, t2;
        srbf::makeFrame(lobes[j].axis, t1, t2);
        for (glm::vec3 t : {t1, t2}) {
            const float e = 1e-3f;
            auto atAxis = [&](float s) {
                auto tl = lobes;
                tl[j].axis = glm::normalize(lobes[j].axis + s * t);
                return srbf::fit::detail::envSquaredError(map, tl, nullptr, nullptr);
            };
            const double fdA = (atAxis(e) - atAxis(-e)) / (2.0 * e);
            const double an = glm::dot(ga[j], glm::dvec3(t));
            EXPECT_NEAR(an, fdA, 3e-3 * (std::abs(fdA) + glm::length(ga[j]) * 0.1)) << "lobe " << j;
        }
    }
}

// ---- recovery and monotonicity -------------------------------------------------------

TEST(EnvFit, RecoversKnownLobes) {
    const auto truth = randomLobes(4, 7);
    const Image map = srbf::fit::renderEnvLobes(truth, 64, 32);
    auto o = quiet(4);
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    expectSane(r, o);
    EXPECT_LT(r.relativeError, 1e-3);
    EXPECT_EQ(r.fitWidth, 64);
    // The error reported is the one of the lobes returned.
    EXPECT_NEAR(r.relativeError, srbf::fit::envRelativeError(map, r.lobes), 1e-9 + 1e-6 * r.relativeError);
    // Every true lobe has a fitted lobe near its axis.
    for (const auto& t : truth) {
        float best = -1;
        for (const auto& l : r.lobes) best = std::max(best, glm::dot(l.axis, t.axis));
        EXPECT_GT(best, 0.999f);
    }
}

TEST(EnvFit, ErrorDoesNotGrowWithLobeCount) {
    // Not representable exactly: many lobes plus a hard-edged bright band.
    Image map = srbf::fit::renderEnvLobes(randomLobes(24, 5, 2.0f, 400.0f), 64, 32);
    for (int y = 10; y < 13; ++y)
        for (int x = 0; x < 64; ++x) map.texel(x, y)[0] += 4.0f;
    double previous = 1.0 + 1e-12;  // zero lobes: relative error 1
    for (int m : {1, 2, 4, 8, 16, 32}) {
        auto o = quiet(m);
        const EnvFitResult r = srbf::fit::fitEnv(map, o);
        expectSane(r, o);
        EXPECT_LE(int(r.lobes.size()), m);
        EXPECT_LE(r.relativeError, previous) << m << " lobes";
        previous = r.relativeError;
    }
    EXPECT_LT(previous, 0.2);
}

TEST(EnvFit, WarmStartNeverIncreasesError) {
    const Image map = srbf::fit::renderEnvLobes(randomLobes(12, 9, 3.0f, 300.0f), 64, 32);
    const EnvFitResult four = srbf::fit::fitEnv(map, quiet(4));
    const EnvFitResult eight = srbf::fit::fitEnvFrom(map, quiet(8), four.lobes);
    EXPECT_LE(eight.fitRelativeError, four.fitRelativeError);
    EXPECT_LE(eight.initRelativeError, four.fitRelativeError * (1 + 1e-9));
}

TEST(EnvFit, GreedyInitialGuessBeatsNaiveStart) {
    const Image map = srbf::fit::renderEnvLobes(randomLobes(8, 21, 10.0f, 500.0f), 64, 32);
    auto g = quiet(8);
    auto n = quiet(8);
    n.init = srbf::fit::EnvInit::Naive;
    const EnvFitResult rg = srbf::fit::fitEnv(map, g), rn = srbf::fit::fitEnv(map, n);
    expectSane(rn, n);
    EXPECT_LT(rg.initRelativeError, rn.initRelativeError);
    EXPECT_LT(rg.relativeError, rn.relativeError);
}

TEST(EnvFit, ProgressReportsEveryRoundWithoutGrowingError) {
    const Image map = srbf::fit::renderEnvLobes(randomLobes(6, 2), 64, 32);
    auto o = quiet(6);
    std::vector<srbf::fit::EnvFitProgress> seen;
    o.progress = [&](const srbf::fit::EnvFitProgress& p) { seen.push_back(p); };
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    ASSERT_EQ(int(seen.size()), r.rounds + 1);
    EXPECT_EQ(seen.front().round, 0);
    for (std::size_t i = 1; i < seen.size(); ++i) EXPECT_LE(seen[i].relativeError, seen[i - 1].relativeError);
    EXPECT_NEAR(seen.back().relativeError, r.fitRelativeError, 1e-6 + 1e-6 * r.fitRelativeError);
}

TEST(EnvFit, FitsDownsampledReportsFullMapError) {
    const Image map = srbf::fit::renderEnvLobes(randomLobes(5, 4, 3.0f, 200.0f), 128, 64);
    auto o = quiet(5);
    o.fitWidth = 32;
    o.refineRounds = 0;  // the coarse grid only
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    EXPECT_EQ(r.coarseWidth, 32);
    EXPECT_EQ(r.fitWidth, 32);
    EXPECT_EQ(r.fitHeight, 16);
    EXPECT_NEAR(r.relativeError, srbf::fit::envRelativeError(map, r.lobes), 1e-9);
    EXPECT_LT(r.relativeError, 0.05);
    // Coarse to fine, up to the full map: the error is then the one fitted.
    o.refineRounds = 2;
    const EnvFitResult f = srbf::fit::fitEnv(map, o);
    EXPECT_EQ(f.coarseWidth, 32);
    EXPECT_EQ(f.fitWidth, 128);
    EXPECT_EQ(f.relativeError, f.fitRelativeError);
    EXPECT_NEAR(f.relativeError, srbf::fit::envRelativeError(map, f.lobes), 1e-9);
    EXPECT_LT(f.relativeError, 0.05);
}

// ---- choosing the count ---------------------------------------------------------------

TEST(EnvFit, MaxErrorChoosesFewLobes) {
    const Image map = srbf::fit::renderEnvLobes(randomLobes(6, 13, 5.0f, 200.0f), 64, 32);
    auto loose = quiet(64), tight = quiet(64);
    loose.maxError = 0.1;
    tight.maxError = 0.005;
    const EnvFitResult rl = srbf::fit::fitEnv(map, loose), rt = srbf::fit::fitEnv(map, tight);
    EXPECT_TRUE(rl.reachedMaxError);
    EXPECT_TRUE(rt.reachedMaxError);
    EXPECT_LE(rl.relativeError, 0.1);
    EXPECT_LE(rt.relativeError, 0.005);
    EXPECT_LE(rl.lobes.size(), rt.lobes.size());
    EXPECT_GE(rl.lobes.size(), 1u);
    EXPECT_LE(rt.lobes.size(), 16u);  // six true lobes: "model only what the scene needs"
    // One lobe fewer than chosen misses the target (the count is the smallest).
    if (rl.lobes.size() > 1) {
        auto fewer = quiet(int(rl.lobes.size()) - 1);
        EXPECT_GT(srbf::fit::fitEnv(map, fewer).relativeError, 0.1 * 0.9);
    }
}

TEST(EnvFit, MaxErrorUnreachableSaysSo) {
    Image map(32, 16);
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (float& v : map.rgb) v = u(rng);  // white noise: no few lobes model it
    auto o = quiet(4);
    o.maxError = 0.01;
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    EXPECT_FALSE(r.reachedMaxError);
    EXPECT_LE(r.lobes.size(), 4u);
    EXPECT_GT(r.relativeError, 0.01);
}

TEST(EnvFit, MaxErrorIsJudgedOnTheFullMap) {
    // Fitted on a 32-wide coarse grid and refined: the count must reach the target on the map.
    const Image map = srbf::fit::renderEnvLobes(randomLobes(6, 17, 20.0f, 400.0f), 128, 64);
    auto o = quiet(64);
    o.fitWidth = 32;
    o.maxError = 0.02;
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    EXPECT_TRUE(r.reachedMaxError);
    EXPECT_EQ(r.coarseWidth, 32);
    EXPECT_LE(r.relativeError, 0.02);
    EXPECT_NEAR(r.relativeError, srbf::fit::envRelativeError(map, r.lobes), 1e-9);
}

// ---- hard cases ----------------------------------------------------------------------

namespace {

// Sum of the integrals over the sphere of the lobes whose axis is within `radius` of `dir`.
double lobeEnergyNear(const std::vector<SrbfLobe>& lobes, glm::vec3 dir, float radius, int channel,
                      std::vector<SrbfLobe>* others = nullptr) {
    double e = 0;
    for (const auto& l : lobes) {
        if (glm::dot(l.axis, dir) >= std::cos(radius)) e += double(l.rgb[channel]) * srbf::sgIntegral(l.sharpness);
        else if (others) others->push_back(l);
    }
    return e;
}

}  // namespace

// A sun narrower than a texel: the lobes cannot be sharper than the grid resolves
// (gridLambdaCap), so the point is that its direction and its energy are kept.
TEST(EnvFit, SingleSunTexel) {
    Image map(64, 32);
    const int sx = 40, sy = 13;
    for (int c = 0; c < 3; ++c) map.texel(sx, sy)[c] = 1e5f;
    auto o = quiet(4);
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    expectSane(r, o);
    ASSERT_GE(r.lobes.size(), 1u);
    const glm::vec3 sun = srbf::latlongTexelDirection(sx, sy, 64, 32);
    float best = -1;
    for (const auto& l : r.lobes) best = std::max(best, glm::dot(l.axis, sun));
    EXPECT_GT(best, std::cos(0.25f * float(M_PI) / 32));  // within a quarter texel
    const double texelEnergy = 1e5 * srbf::latlongTexelSolidAngle(sy, 64, 32);
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(lobeEnergyNear(r.lobes, sun, float(M_PI) / 32, c), texelEnergy, 0.3 * texelEnergy);
    EXPECT_LT(r.relativeError, 0.2);
}

TEST(EnvFit, SunOverSky) {
    Image map(64, 32);
    for (int y = 0; y < 32; ++y)
        for (int x = 0; x < 64; ++x)
            for (int c = 0; c < 3; ++c) map.texel(x, y)[c] = y < 16 ? 1.0f + 0.5f * c : 0.2f;
    const int sx = 20, sy = 10;
    for (int c = 0; c < 3; ++c) map.texel(sx, sy)[c] = 1e5f;
    auto o = quiet(12);
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    expectSane(r, o);
    // The sun is 1e7 times the sky's squared error: eq. 7 spends the lobes on it (all of them,
    // here: the sky is left to the renderer's defensive technique). Its energy is kept.
    const glm::vec3 sun = srbf::latlongTexelDirection(sx, sy, 64, 32);
    const double texelEnergy = 1e5 * srbf::latlongTexelSolidAngle(sy, 64, 32);
    for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(lobeEnergyNear(r.lobes, sun, 2 * float(M_PI) / 32, c), texelEnergy, 0.3 * texelEnergy);
    EXPECT_LT(r.relativeError, 0.5);
}

TEST(EnvFit, ConstantMap) {
    Image map(64, 32);
    for (float& v : map.rgb) v = 2.5f;
    auto o = quiet(4);
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    expectSane(r, o);
    EXPECT_LT(r.relativeError, 0.02);
    // Its integral is kept: sum of lobe integrals against 4 pi * 2.5.
    double integral = 0;
    for (const auto& l : r.lobes) integral += double(l.rgb.x) * srbf::sgIntegral(l.sharpness);
    EXPECT_NEAR(integral, 4 * M_PI * 2.5, 4 * M_PI * 2.5 * 0.02);
}

TEST(EnvFit, BlackMapGivesNoLobes) {
    const Image map(64, 32);
    auto o = quiet(10);
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    EXPECT_TRUE(r.lobes.empty());
    EXPECT_EQ(r.relativeError, 0.0);
    EXPECT_EQ(r.fitRelativeError, 0.0);
    o.maxError = 0.01;
    const EnvFitResult ra = srbf::fit::fitEnv(map, o);
    EXPECT_TRUE(ra.lobes.empty());
    EXPECT_TRUE(ra.reachedMaxError);
}

TEST(EnvFit, TinyMap4x2) {
    Image map(4, 2);
    for (int x = 0; x < 4; ++x)
        for (int y = 0; y < 2; ++y)
            for (int c = 0; c < 3; ++c) map.texel(x, y)[c] = float(1 + x + 4 * y + c);
    auto o = quiet(3);
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    expectSane(r, o);
    EXPECT_EQ(r.fitWidth, 4);
    EXPECT_LT(r.relativeError, 0.5);  // well below what no lobes give (1)
    auto many = quiet(50);  // more lobes than texels
    const EnvFitResult rm = srbf::fit::fitEnv(map, many);
    expectSane(rm, many);
    EXPECT_LE(rm.relativeError, r.relativeError);
}

TEST(EnvFit, SharpnessBoundsAreReachedNotExceeded) {
    // A sharp lobe with a low upper bound: the fit sits on lambda_max.
    const std::vector<SrbfLobe> sharp{{glm::normalize(glm::vec3(0.3f, 0.5f, -0.8f)), 3000.0f, glm::vec3(50.0f)}};
    const Image map = srbf::fit::renderEnvLobes(sharp, 128, 64);
    auto o = quiet(1);
    o.lambdaMax = 100.0f;
    const EnvFitResult r = srbf::fit::fitEnv(map, o);
    expectSane(r, o);
    ASSERT_EQ(r.lobes.size(), 1u);
    EXPECT_EQ(r.lobes[0].sharpness, 100.0f);
    // A constant map with a high lower bound: the fit sits on lambda_min.
    Image flat(64, 32);
    for (float& v : flat.rgb) v = 1.0f;
    auto of = quiet(2);
    of.lambdaMin = 3.0f;
    const EnvFitResult rf = srbf::fit::fitEnv(flat, of);
    expectSane(rf, of);
    ASSERT_GE(rf.lobes.size(), 1u);
    float lo = 1e30f;
    for (const auto& l : rf.lobes) lo = std::min(lo, l.sharpness);
    EXPECT_EQ(lo, 3.0f);
}

// scenes/envmaps/grace.hdr (256x128): 68 % of the energy in lamps of one or two texels on
// rows 7-8, near the top pole, where a texel is only sin(theta) ~ 0.2 of the row spacing
// delta wide. With lobes capped at 8 / delta^2 whatever the row, no sum of lobes could model
// them: relative error 0.5575 with 7 lobes kept at M = 100, ~0.54 whatever M. On the full map
// a lobe may now be as sharp as keeps its integral ~0.785 of its texel's solid angle (and,
// with narrowTexelLobes, as sharp as the texel is narrow), and the lobes the NNLS left
// negligible are traded for pursuit lobes instead of being dropped, and a pursuit puts at most
// one lobe on a texel.
TEST(EnvFit, GraceLampsErrorFallsWithLobeCount) {
    const Image map = srbf::io::readImage(fs::path(SRBF_SCENES) / "envmaps" / "grace.hdr");
    ASSERT_EQ(map.width, 256);
    double mapEnergy = 0;
    for (int y = 0; y < map.height; ++y)
        for (int x = 0; x < map.width; ++x)
            mapEnergy += srbf::latlongTexelSolidAngle(y, map.width, map.height) * double(map.texel(x, y)[0]);
    double previous = 1.0;
    for (int m : {10, 50, 100}) {
        auto o = quiet(m);
        SCOPED_TRACE("M = " + std::to_string(m));
        const EnvFitResult r = srbf::fit::fitEnv(map, o);
        expectSane(r, o);
        EXPECT_GE(r.lobes.size(), std::size_t(0.9 * m));  // was 7 of 100
        EXPECT_LT(r.relativeError, m == 10 ? 0.2 : 0.15);   // was 0.5575 at M = 100 (0.12, 0.095, 0.091)
        EXPECT_LT(r.relativeError, previous * (m == 50 ? 0.9 : 1.0));
        previous = r.relativeError;
        // The energy the sampler sees (the lobes' integrals) stays close to the map's.
        double lobeEnergy = 0;
        for (const auto& l : r.lobes) lobeEnergy += double(l.rgb.x) * srbf::sgIntegral(l.sharpness);
        EXPECT_NEAR(lobeEnergy, mapEnergy, 0.35 * mapEnergy);
    }
    // Lobes as sharp as the texels are narrow: one lobe per lamp texel, the error keeps falling.
    previous = 1.0;
    for (int m : {10, 50, 100}) {
        auto o = quiet(m);
        o.narrowTexelLobes = true;
        SCOPED_TRACE("narrow, M = " + std::to_string(m));
        const EnvFitResult r = srbf::fit::fitEnv(map, o);
        expectSane(r, o);
        EXPECT_GE(r.lobes.size(), std::size_t(0.9 * m));
        EXPECT_LT(r.relativeError, previous * 0.8);
        previous = r.relativeError;
    }
    EXPECT_LT(previous, 0.03);  // 100 lobes; one on each of the 100 brightest texels gives 0.012
}

// scenes/envmaps/pedestrian_overpass_1k.hdr box-filtered (solid-angle weighted 2x2 halvings, as
// the fit's pyramid) to 256x128: 99.99 % of the squared norm is a sun of a few texels, fitted
// on the last level (256x128, after the 128x64 coarse fit). Before the joint stage of the last
// grid, the alternation of centres and bandwidths crawled there and the rounds ended wherever
// the round cap cut them: 0.02090, 0.02103, 0.01972, 0.02019 for M = 3, 4, 5, 6 (M = 4 and 6
// worse than 3 and 5; on the full map M = 20 was worse than M = 10). Now 0.0199, 0.0190,
// 0.0184, 0.0172, 0.0168 for M = 2 ... 6 (not a guarantee: see fit/README.md).
TEST(EnvFit, SunMapErrorDoesNotGrowWithLobeCount) {
    Image map = srbf::io::readImage(fs::path(SRBF_SCENES) / "envmaps" / "pedestrian_overpass_1k.hdr");
    ASSERT_EQ(map.width, 1024);
    map = srbf::fit::downsampleEnvMap(map, 256);
    double previous = 1.0;
    for (int m : {2, 3, 4, 5, 6}) {
        auto o = quiet(m);
        SCOPED_TRACE("M = " + std::to_string(m));
        const EnvFitResult r = srbf::fit::fitEnv(map, o);
        expectSane(r, o);
        EXPECT_EQ(r.fitWidth, 256);
        EXPECT_LE(r.relativeError, previous);
        previous = r.relativeError;
    }
    EXPECT_LT(previous, 0.018);  // was 0.0202 at M = 6
}

// ---- bad input -----------------------------------------------------------------------

TEST(EnvFit, RejectsNonFiniteAndNegativeTexels) {
    Image map(16, 8);
    for (float& v : map.rgb) v = 1.0f;
    Image nan = map;
    nan.texel(3, 2)[1] = std::numeric_limits<float>::quiet_NaN();
    const std::string m = messageOf([&] { srbf::fit::fitEnv(nan, quiet(2)); });
    EXPECT_NE(m.find("NaN"), std::string::npos) << m;
    EXPECT_NE(m.find("x=3, y=2"), std::string::npos) << m;
    Image inf = map;
    inf.texel(0, 0)[0] = std::numeric_limits<float>::infinity();
    EXPECT_NE(messageOf([&] { srbf::fit::fitEnv(inf, quiet(2)); }).find("infinite"), std::string::npos);
    Image neg = map;
    neg.texel(5, 5)[2] = -1.0f;
    EXPECT_NE(messageOf([&] { srbf::fit::fitEnv(neg, quiet(2)); }).find("negative"), std::string::npos);
    EXPECT_NE(messageOf([&] { srbf::fit::fitEnv(Image(), quiet(2)); }).find("empty"), std::string::npos);
}

TEST(EnvFit, RejectsAbsurdOptions) {
    Image map(16, 8);
    for (float& v : map.rgb) v = 1.0f;
    auto expectError = [&](EnvFitOptions o, const std::string& name) {
        const std::string m = messageOf([&] { srbf::fit::fitEnv(map, o); });
        EXPECT_NE(m.find(name), std::string::npos) << m;
    };
    EnvFitOptions o;
    o.lobes = 0;
    expectError(o, "--lobes");
    o.lobes = 1000000000;
    expectError(o, "--lobes");
    o = EnvFitOptions{};
    o.lambdaMin = 100.0f;
    o.lambdaMax = 10.0f;
    expectError(o, "lower sharpness bound must be below");
    o = EnvFitOptions{};
    o.lambdaMin = std::numeric_limits<float>::quiet_NaN();
    expectError(o, "--lambda-min");
    o = EnvFitOptions{};
    o.maxError = 2.0;
    expectError(o, "--max-error");
    o = EnvFitOptions{};
    o.maxRounds = 0;
    expectError(o, "--max-rounds");
    o = EnvFitOptions{};
    o.threads = 0;
    expectError(o, "--threads");
}

// ---- the lobe file -------------------------------------------------------------------

namespace {

srbf::fit::EnvLobeFile sampleFile() {
    const Image map = srbf::fit::renderEnvLobes(randomLobes(3, 30), 32, 16);
    auto o = quiet(3);
    return srbf::fit::makeEnvLobeFile(map, o, srbf::fit::fitEnv(map, o));
}

std::string text(const srbf::fit::EnvLobeFile& f) {
    std::ostringstream s;
    srbf::fit::writeEnvLobes(s, f);
    return s.str();
}

std::string parseError(const std::string& contents) {
    std::istringstream in(contents);
    try {
        srbf::fit::readEnvLobes(in, "x.lobes");
    } catch (const srbf::fit::LobeFileError& e) {
        return e.what();
    }
    return "(no exception)";
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
    const auto at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
}

}  // namespace

TEST(LobeFile, RoundTripIsExact) {
    const auto f = sampleFile();
    ASSERT_EQ(f.lobes.size(), 3u);
    const fs::path p = scratch("round_trip.lobes");
    srbf::fit::writeEnvLobeFile(p, f);
    const auto g = srbf::fit::readEnvLobeFile(p);
    EXPECT_EQ(g.inputHash, f.inputHash);
    EXPECT_EQ(g.inputWidth, 32);
    EXPECT_EQ(g.inputHeight, 16);
    EXPECT_EQ(g.fitWidth, f.fitWidth);
    EXPECT_EQ(g.requestedLobes, 3);
    EXPECT_EQ(g.lambdaMin, f.lambdaMin);
    EXPECT_EQ(g.lambdaMax, f.lambdaMax);
    EXPECT_EQ(g.threshold, f.threshold);
    EXPECT_EQ(g.init, "greedy");
    EXPECT_EQ(g.rounds, f.rounds);
    EXPECT_EQ(g.relativeError, f.relativeError);
    EXPECT_EQ(g.fitRelativeError, f.fitRelativeError);
    ASSERT_EQ(g.lobes.size(), f.lobes.size());
    for (std::size_t j = 0; j < f.lobes.size(); ++j) {
        EXPECT_EQ(g.lobes[j].axis, f.lobes[j].axis);
        EXPECT_EQ(g.lobes[j].sharpness, f.lobes[j].sharpness);
        EXPECT_EQ(g.lobes[j].rgb, f.lobes[j].rgb);
    }
    // Small: a few lines per lobe.
    EXPECT_LT(fs::file_size(p), 600u + 120u * f.lobes.size());
    // No temporary left beside it.
    int files = 0;
    for (const auto& e : fs::directory_iterator(p.parent_path()))
        if (e.path().filename().string().find("round_trip.lobes") != std::string::npos) ++files;
    EXPECT_EQ(files, 1);
}

TEST(LobeFile, EmptyLobeListRoundTrips) {
    srbf::fit::EnvLobeFile f;
    f.inputWidth = f.inputHeight = f.fitWidth = f.fitHeight = 4;
    f.lambdaMin = 0.05f;
    f.lambdaMax = 100.0f;
    std::istringstream in(text(f));
    EXPECT_TRUE(srbf::fit::readEnvLobes(in, "empty").lobes.empty());
}

TEST(LobeFile, HashFollowsTheInput) {
    Image a(8, 4);
    Image b = a;
    b.texel(7, 3)[2] = 1e-30f;
    EXPECT_NE(srbf::fit::hashImage(a), srbf::fit::hashImage(b));
    EXPECT_NE(srbf::fit::hashImage(Image(8, 4)), srbf::fit::hashImage(Image(4, 8)));
    EXPECT_EQ(srbf::fit::hashImage(a), srbf::fit::hashImage(Image(8, 4)));
}

TEST(LobeFile, CorruptFilesAreClearErrors) {
    const std::string good = text(sampleFile());
    EXPECT_EQ(parseError(good), "(no exception)");
    EXPECT_NE(parseError("").find("empty"), std::string::npos);
    EXPECT_NE(parseError("P6\n1 1\n").find("not an SRBF"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, "srbf-env-lobes 1", "srbf-env-lobes 2")).find("unsupported SRBF environment lobe file version 2"),
              std::string::npos);
    EXPECT_NE(parseError(replaced(good, "lobe_count 3", "lobe_count 4")).find("only 3 lobes"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, "lobe_count 3", "lobe_count 2")).find("expected 'end'"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, "lobe_count 3", "lobe_count 99999999")).find("out of range"), std::string::npos);
    EXPECT_NE(parseError(good.substr(0, good.size() / 2)).find("x.lobes:"), std::string::npos);
    EXPECT_NE(parseError(good.substr(0, good.size() - 4)).find("expected 'end'"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, "input_hash", "input_hush")).find("missing field 'input_hash'"), std::string::npos);
    // A lobe line: the last number of the first lobe is its blue coefficient.
    const auto first = good.find('\n', good.find("# axis_x")) + 1;
    const auto eol = good.find('\n', first);
    const std::string line = good.substr(first, eol - first);
    const std::string blueless = line.substr(0, line.rfind(' ') + 1);
    EXPECT_NE(parseError(replaced(good, line, blueless + "-1")).find("lobe 0: negative coefficient"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, line, blueless + "nan")).find("lobe 0"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, line, blueless + "inf")).find("must be finite"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, line, "2 0 0 1 1 1 1")).find("not unit length"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, line, "1 0 0 1 1 1")).find("expected 7 numbers"), std::string::npos);
    EXPECT_NE(parseError(replaced(good, line, "1 0 0 -5 1 1 1")).find("sharpness"), std::string::npos);
    EXPECT_NE(parseError(good + "junk\n").find("after 'end'"), std::string::npos);
    // Missing file.
    const std::string m = messageOf([] { srbf::fit::readEnvLobeFile(scratch("does_not_exist.lobes")); });
    EXPECT_NE(m.find("does_not_exist.lobes"), std::string::npos) << m;
}

TEST(LobeFile, CorruptFileOnDiskIsAnErrorNamingIt) {
    const fs::path p = scratch("corrupt.lobes");
    const std::string good = text(sampleFile());
    {
        std::ofstream out(p, std::ios::binary);
        out << good.substr(0, good.size() * 2 / 3);
    }
    const std::string m = messageOf([&] { srbf::fit::readEnvLobeFile(p); });
    EXPECT_NE(m.find(p.string()), std::string::npos) << m;
}
