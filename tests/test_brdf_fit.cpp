// Measured-BRDF SRBF fitting (fit/brdf_fit.h), the Lafortune yardstick (fit/lafortune.h) and
// the BRDF lobe file (fit/brdf_lobe_file.h). Synthetic targets, plus small fits of a bundled
// Cornell file (scenes/brdf).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <string>

#include "fit/brdf_fit.h"
#include "fit/brdf_lobe_file.h"
#include "fit/lafortune.h"
#include "lib/sg.glsl"

namespace fs = std::filesystem;
using namespace srbf::fit;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string messageOf(const std::function<void()>& f) {
    try {
        f();
    } catch (const std::exception& e) {
        return e.what();
    }
    return "";
}

glm::vec3 inPlaneAxis(double theta) { return glm::vec3(float(std::sin(theta)), 0.0f, float(std::cos(theta))); }

std::vector<glm::vec3> lobeTarget(const HemisphereGrid& g, const std::vector<SrbfLobe>& lobes) {
    std::vector<glm::vec3> t(g.size());
    for (std::size_t i = 0; i < g.size(); ++i) t[i] = evalLobes(lobes, g.dir[i]);
    return t;
}

double relErr(const HemisphereGrid& g, const std::vector<glm::vec3>& target, const std::vector<SrbfLobe>& lobes) {
    double e = 0, n = 0;
    for (std::size_t i = 0; i < g.size(); ++i) {
        const glm::dvec3 d(target[i]), m(evalLobes(lobes, g.dir[i]));
        e += g.weight[i] * glm::dot(m - d, m - d);
        n += g.weight[i] * glm::dot(d, d);
    }
    return std::sqrt(e / n);
}

void expectSane(const std::vector<SrbfLobe>& lobes, const BrdfFitOptions& o, float lambdaMax) {
    for (const auto& l : lobes) {
        EXPECT_GE(l.rgb.x, 0.0f);
        EXPECT_GE(l.rgb.y, 0.0f);
        EXPECT_GE(l.rgb.z, 0.0f);
        EXPECT_TRUE(std::isfinite(l.rgb.x + l.rgb.y + l.rgb.z));
        EXPECT_GE(l.sharpness, o.lambdaMin);
        EXPECT_LE(l.sharpness, lambdaMax);
        EXPECT_NEAR(glm::length(l.axis), 1.0f, 1e-5f);
        EXPECT_EQ(l.axis.y, 0.0f);  // in the plane of incidence
    }
}

const std::string kGarnet = std::string(SRBF_SCENES) + "/brdf/garnet_red.brdf";

const srbf::io::BrdfTable& garnet() {
    static const srbf::io::BrdfTable t = loadBrdfInput(kGarnet);
    return t;
}

}  // namespace

// ---- grid and metric -------------------------------------------------------------------

TEST(BrdfGrid, FoldedWeightsCoverTheHemisphere) {
    const HemisphereGrid g = makeHemisphereGrid(40, 80);
    double sum = 0, cosSum = 0;
    for (std::size_t i = 0; i < g.size(); ++i) {
        sum += g.weight[i];
        cosSum += g.weight[i] * g.dir[i].z;
        EXPECT_GE(g.dir[i].y, 0.0f);
        EXPECT_GT(g.dir[i].z, 0.0f);
    }
    EXPECT_NEAR(sum, 2 * kPi, 1e-9);      // exact cell solid angles
    EXPECT_NEAR(cosSum, kPi, 2e-3 * kPi); // midpoint rule for the cosine
}

TEST(BrdfGrid, BinsAreUniformInThetaO) {
    EXPECT_NEAR(brdfBinThetaO(0, 32), 0.5 / 32 * kPi / 2, 1e-12);
    for (int b = 0; b < 32; ++b) EXPECT_EQ(brdfBinIndex(brdfBinThetaO(b, 32), 32), b);
    EXPECT_EQ(brdfBinIndex(-0.1, 32), 0);
    EXPECT_EQ(brdfBinIndex(kPi / 2, 32), 31);
}

TEST(BrdfMetric, ZeroForTheDataAndOneForNothing) {
    const auto lambert = srbf::io::makeLambert(glm::vec3(0.5f, 0.4f, 0.3f));
    const BrdfFitData d = makeBrdfFitData(lambert, BrdfBinLayout{4, 16, 32});
    EXPECT_EQ(brdfRelativeError(d, [&](int b, std::size_t i) { return glm::dvec3(d.binTarget(b)[i]); }), 0.0);
    EXPECT_NEAR(brdfRelativeError(d, [](int, std::size_t) { return glm::dvec3(0.0); }), 1.0, 1e-12);
    // Half the data everywhere: error 1/2.
    EXPECT_NEAR(brdfRelativeError(d, [&](int b, std::size_t i) { return 0.5 * glm::dvec3(d.binTarget(b)[i]); }), 0.5,
                1e-6);
}

TEST(BrdfMetric, DomainLimitExcludesRowsAndBinsBeyondIt) {
    BrdfBinLayout layout{6, 16, 32};
    layout.maxThetaDeg = 60;
    const BrdfFitData d = makeBrdfFitData(srbf::io::makeLambert(glm::vec3(0.5f)), layout);
    for (std::size_t i = 0; i < d.grid.size(); ++i)
        EXPECT_EQ(d.grid.weight[i] > 0, d.grid.dir[i].z >= std::cos(60 * kPi / 180));
    for (int b = 0; b < 6; ++b) EXPECT_EQ(d.binWeight[std::size_t(b)] > 0, d.thetaO[std::size_t(b)] <= 60 * kPi / 180);
    // A model that is wrong only outside the domain has no error; wrong inside, it has.
    auto model = [&](double inside, double outside) {
        return [&d, inside, outside](int b, std::size_t i) {
            const bool in = d.grid.dir[i].z >= std::cos(60 * kPi / 180) && d.thetaO[std::size_t(b)] <= 60 * kPi / 180;
            return glm::dvec3(d.binTarget(b)[i]) * (in ? inside : outside);
        };
    };
    EXPECT_EQ(brdfRelativeError(d, model(1.0, 3.0)), 0.0);
    EXPECT_NEAR(brdfRelativeError(d, model(0.0, 1.0)), 1.0, 1e-12);
    layout.maxThetaDeg = 5;
    EXPECT_NE(messageOf([&] { makeBrdfFitData(srbf::io::makeLambert(glm::vec3(0.5f)), layout); }).find("--max-theta"),
              std::string::npos);
}

// ---- the lobe objective -----------------------------------------------------------------

TEST(BrdfFit, AnalyticGradientsMatchFiniteDifferences) {
    const HemisphereGrid g = makeHemisphereGrid(24, 48);
    const std::vector<SrbfLobe> truth{{inPlaneAxis(-0.4), 30.0f, {0.8f, 0.5f, 0.3f}},
                                      {inPlaneAxis(0.1), 3.0f, {0.1f, 0.2f, 0.3f}}};
    const auto target = lobeTarget(g, truth);
    std::vector<SrbfLobe> lobes{{glm::normalize(glm::vec3(-0.35f, 0.05f, 0.9f)), 25.0f, {0.7f, 0.6f, 0.2f}},
                                {inPlaneAxis(0.2), 4.0f, {0.15f, 0.1f, 0.35f}}};
    std::vector<glm::dvec3> ga, gc;
    std::vector<double> gs;
    detail::hemisphereSquaredError(g, target, lobes, &ga, &gs, &gc, 2);
    auto E = [&](const std::vector<SrbfLobe>& l) { return detail::hemisphereSquaredError(g, target, l, nullptr, nullptr, nullptr, 1); };
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        // sharpness
        const float hs = 1e-2f * lobes[j].sharpness;
        auto lp = lobes, lm = lobes;
        lp[j].sharpness += hs;
        lm[j].sharpness -= hs;
        const double fdS = (E(lp) - E(lm)) / (double(lp[j].sharpness) - double(lm[j].sharpness));
        EXPECT_NEAR(gs[j], fdS, 2e-3 * std::abs(fdS) + 1e-7) << "lobe " << j;
        // rgb
        for (int c = 0; c < 3; ++c) {
            lp = lobes;
            lm = lobes;
            lp[j].rgb[c] += 1e-3f;
            lm[j].rgb[c] -= 1e-3f;
            const double fd = (E(lp) - E(lm)) / (double(lp[j].rgb[c]) - double(lm[j].rgb[c]));
            EXPECT_NEAR(gc[j][c], fd, 2e-3 * std::abs(fd) + 1e-7) << "lobe " << j << " channel " << c;
        }
        // axis (the axis is used unnormalised by the kernel: the derivative in R^3)
        for (int c = 0; c < 3; ++c) {
            lp = lobes;
            lm = lobes;
            lp[j].axis[c] += 1e-3f;
            lm[j].axis[c] -= 1e-3f;
            const double fd = (E(lp) - E(lm)) / (double(lp[j].axis[c]) - double(lm[j].axis[c]));
            EXPECT_NEAR(ga[j][c], fd, 5e-3 * std::abs(fd) + 1e-6) << "lobe " << j << " axis " << c;
        }
    }
}

TEST(BrdfFit, RecoversASumOfTwoLobes) {
    const HemisphereGrid g = makeHemisphereGrid(40, 80);
    const std::vector<SrbfLobe> truth{{inPlaneAxis(-0.5), 60.0f, {0.9f, 0.7f, 0.5f}},
                                      {inPlaneAxis(0.15), 4.0f, {0.12f, 0.05f, 0.03f}}};
    const auto target = lobeTarget(g, truth);
    BrdfFitOptions o;
    o.lobes = 2;
    o.threshold = 1e-6;
    o.maxRounds = 100;
    const LobeFitResult r = fitHemisphereLobes(g, target, o, nullptr, inPlaneAxis(-0.5));
    std::printf("two-lobe recovery: relative error %.3g (initial guess %.3g), %d rounds\n", r.relativeError,
                r.initRelativeError, r.rounds);
    EXPECT_LT(r.relativeError, 1e-3);
    EXPECT_NEAR(r.relativeError, relErr(g, target, r.lobes), 1e-6);
    expectSane(r.lobes, o, hemisphereLambdaCap(g));
    // The lobes themselves: the sharp one and the broad one.
    const SrbfLobe& sharp = r.lobes[0].sharpness > r.lobes[1].sharpness ? r.lobes[0] : r.lobes[1];
    const SrbfLobe& broad = r.lobes[0].sharpness > r.lobes[1].sharpness ? r.lobes[1] : r.lobes[0];
    EXPECT_GT(glm::dot(sharp.axis, truth[0].axis), std::cos(0.01f));
    EXPECT_NEAR(sharp.sharpness, 60.0f, 1.0f);
    EXPECT_NEAR(broad.sharpness, 4.0f, 0.2f);
    EXPECT_NEAR(sharp.rgb.x, 0.9f, 0.02f);
}

TEST(BrdfFit, LambertHasItsKnownAchievableError) {
    // rho cos = albedo / pi * cos(theta_i) for every bin. The best single lobe is on the
    // normal (by symmetry); scan its sharpness with the optimal coefficient for each.
    const glm::vec3 albedo(0.8f, 0.5f, 0.2f);
    const BrdfFitData d = makeBrdfFitData(srbf::io::makeLambert(albedo), BrdfBinLayout{4, 40, 80});
    const HemisphereGrid& g = d.grid;
    double best1 = 1;
    for (double lam = 0.05; lam < 20; lam *= 1.002) {
        double kk = 0, kc = 0, cc = 0;
        for (std::size_t i = 0; i < g.size(); ++i) {
            const double k = srbf::sgKernel(glm::vec3(0, 0, 1), float(lam), g.dir[i]);
            kk += g.weight[i] * k * k;
            kc += g.weight[i] * k * g.dir[i].z;
            cc += g.weight[i] * double(g.dir[i].z) * g.dir[i].z;
        }
        best1 = std::min(best1, std::sqrt(std::max(0.0, 1.0 - kc * kc / (kk * cc))));
    }
    double prev = 1;
    for (int n = 1; n <= 3; ++n) {
        BrdfFitOptions o;
        o.lobes = n;
        o.threshold = 1e-6;
        o.maxRounds = 60;
        const BrdfFitResult r = fitBrdf(d, o);
        std::printf("Lambert N=%d: relative error %.5f (best single lobe by scan %.5f)\n", n, r.relativeError, best1);
        for (const auto& b : r.bins) expectSane(b.lobes, o, r.lambdaMax);
        if (n == 1) {
            EXPECT_LT(r.relativeError, best1 + 2e-4);
            EXPECT_GT(r.relativeError, best1 - 2e-4);  // the scan is the optimum
        }
        EXPECT_LE(r.relativeError, prev + 1e-6);
        prev = r.relativeError;
    }
}

TEST(BrdfFit, CornellErrorDoesNotGrowWithNAndCoefficientsStayNonNegative) {
    const BrdfFitData d = makeBrdfFitData(garnet(), BrdfBinLayout{4, 24, 48});
    double prev = 1;
    for (int n : {1, 2, 3, 5}) {
        BrdfFitOptions o;
        o.lobes = n;
        const BrdfFitResult r = fitBrdf(d, o);
        std::printf("garnet_red, 4 bins, N=%d: relative error %.4f, %d rounds, %.2f s\n", n, r.relativeError, r.rounds,
                    r.seconds);
        ASSERT_EQ(r.bins.size(), 4u);
        for (const auto& b : r.bins) {
            ASSERT_EQ(b.lobes.size(), std::size_t(n));
            expectSane(b.lobes, o, r.lambdaMax);
        }
        EXPECT_NEAR(r.relativeError, brdfLobesRelativeError(d, r.bins), 1e-9);
        EXPECT_LE(r.relativeError, prev * 1.01);
        prev = r.relativeError;
    }
    EXPECT_LT(prev, 0.5);
}

TEST(BrdfFit, WarmStartKeepsNeighbouringBinsClose) {
    // The dominant lobe of bin b+1 starts from bin b's: its axis moves by about the change
    // of the mirror direction (one bin, 90/8 degrees here), not arbitrarily.
    const BrdfFitData d = makeBrdfFitData(garnet(), BrdfBinLayout{8, 24, 48});
    BrdfFitOptions o;
    o.lobes = 3;
    const BrdfFitResult r = fitBrdf(d, o);
    auto strongest = [](const std::vector<SrbfLobe>& l) {
        std::size_t k = 0;
        double best = -1;
        for (std::size_t j = 0; j < l.size(); ++j) {
            const double e = double(l[j].rgb.x + l[j].rgb.y + l[j].rgb.z) * srbf::sgIntegral(l[j].sharpness);
            if (e > best) {
                best = e;
                k = j;
            }
        }
        return k;
    };
    for (std::size_t b = 1; b < r.bins.size() / 2; ++b) {
        const auto& a = r.bins[b - 1].lobes[strongest(r.bins[b - 1].lobes)];
        const auto& c = r.bins[b].lobes[strongest(r.bins[b].lobes)];
        EXPECT_LT(std::acos(std::min(1.0f, glm::dot(a.axis, c.axis))), 0.6) << "bins " << b - 1 << ", " << b;
    }
}

TEST(BrdfFit, BadOptionsNameTheParameter) {
    const BrdfFitData d = makeBrdfFitData(srbf::io::makeLambert(glm::vec3(0.5f)), BrdfBinLayout{2, 8, 16});
    BrdfFitOptions o;
    o.lobes = 0;
    EXPECT_NE(messageOf([&] { fitBrdf(d, o); }).find("--lobes 0"), std::string::npos);
    o.lobes = 1000;
    EXPECT_NE(messageOf([&] { fitBrdf(d, o); }).find("--lobes 1000"), std::string::npos);
    o.lobes = 2;
    o.lambdaMin = -1;
    EXPECT_NE(messageOf([&] { fitBrdf(d, o); }).find("--lambda-min"), std::string::npos);
    EXPECT_NE(messageOf([&] { makeBrdfFitData(srbf::io::makeLambert(glm::vec3(0.5f)), BrdfBinLayout{0, 8, 16}); })
                  .find("--bins 0"),
              std::string::npos);
}

// ---- inputs ---------------------------------------------------------------------------

TEST(BrdfInput, LambertSpecAndBadInputs) {
    const auto t = loadBrdfInput("lambert:0.5,0.25,1");
    EXPECT_NEAR(t.eval(glm::vec3(0, 0, 1), glm::vec3(0.6f, 0, 0.8f)).y, 0.25f / kPi, 1e-6);
    EXPECT_NEAR(loadBrdfInput("lambert:0.3").eval(glm::vec3(0, 0, 1), glm::vec3(0, 0, 1)).z, 0.3f / kPi, 1e-6);
    EXPECT_NE(messageOf([] { loadBrdfInput("lambert:0.5,x,1"); }).find("lambert:0.5,x,1"), std::string::npos);
    EXPECT_NE(messageOf([] { loadBrdfInput("lambert:0.5,0.5"); }).find("lambert:R,G,B"), std::string::npos);
    EXPECT_NE(messageOf([] { loadBrdfInput("lambert:2"); }).find("[0, 1]"), std::string::npos);
    EXPECT_NE(messageOf([] { loadBrdfInput("some/file.xyz"); }).find("some/file.xyz"), std::string::npos);
    EXPECT_NE(messageOf([] { loadBrdfInput("/nonexistent/x.brdf"); }).find("/nonexistent/x.brdf"), std::string::npos);
    EXPECT_NE(messageOf([] { loadBrdfInput("/nonexistent/x.binary"); }).find("/nonexistent/x.binary"),
              std::string::npos);
}

TEST(BrdfInput, MerlFileIsReadAndFitted) {
    // A MERL file made from the ABC model (io/brdf.h), read back through loadBrdfInput.
    srbf::io::AbcFit abc;
    abc.kd = glm::dvec3(0.2, 0.1, 0.05);
    abc.a = glm::dvec3(0.5, 0.5, 0.5);
    abc.b = 300;
    abc.c = 0.8;
    const auto table = srbf::io::tabulate(srbf::io::kMerlThetaH, srbf::io::kMerlThetaD, srbf::io::kMerlPhiD,
                                          [&](const glm::dvec3& wi, const glm::dvec3& wo) { return evalAbc(abc, wi, wo); },
                                          "abc");
    fs::create_directories(SRBF_TMP);
    const fs::path p = fs::path(SRBF_TMP) / "abc.binary";
    srbf::io::writeMerl(p, table);
    const auto merl = loadBrdfInput(p.string());
    EXPECT_EQ(hashBrdfTable(merl), hashBrdfTable(table));
    const BrdfFitData d = makeBrdfFitData(merl, BrdfBinLayout{3, 20, 40});
    BrdfFitOptions o;
    o.lobes = 3;
    const BrdfFitResult r = fitBrdf(d, o);
    std::printf("ABC model via MERL, 3 bins, N=3: relative error %.4f\n", r.relativeError);
    for (const auto& b : r.bins) expectSane(b.lobes, o, r.lambdaMax);
    EXPECT_LT(r.relativeError, 0.3);
    EXPECT_EQ(makeBrdfLobeFile(d, o, r).inputSource, "abc.binary");
}

// ---- Lafortune ------------------------------------------------------------------------

TEST(Lafortune, AnalyticGradientsMatchFiniteDifferences) {
    const BrdfFitData d = makeBrdfFitData(loadBrdfInput("lambert:0.5,0.4,0.3"), BrdfBinLayout{4, 16, 32});
    // alpha, ln(1 + n), rgb / scale per lobe; alphas away from the kinks at odd multiples of pi/4
    const std::vector<double> x{2.0, std::log1p(12.0), 0.3, 0.2, 0.1, 1.2, std::log1p(0.5), 0.05, 0.1, 0.2,
                                0.4, std::log1p(3.0), 0.1, 0.1, 0.1};
    std::vector<double> g;
    detail::lafortuneObjective(d, x, &g);
    for (std::size_t k = 0; k < x.size(); ++k) {
        const double h = 1e-5;
        auto xp = x, xm = x;
        xp[k] += h;
        xm[k] -= h;
        const double fd = (detail::lafortuneObjective(d, xp, nullptr) - detail::lafortuneObjective(d, xm, nullptr)) / (2 * h);
        EXPECT_NEAR(g[k], fd, 1e-5 * std::abs(fd) + 1e-8) << "variable " << k;
    }
    // The variables describe the model that lafortuneRelativeError measures.
    double scale = 0;
    const double e = detail::lafortuneObjective(d, x, nullptr, &scale);
    EXPECT_NEAR(std::sqrt(e), lafortuneRelativeError(d, detail::lafortuneModelOf(x, scale)), 1e-9);
}

TEST(Lafortune, RecoversASyntheticLafortuneBrdf) {
    LafortuneModel truth;
    truth.lobes = {{-1.0, 0.9, 25.0, {0.9, 0.8, 0.7}},   // forward (specular-like)
                   {0.0, 1.0, 1.0, {0.1, 0.05, 0.02}},   // broad: cos theta_i cos theta_o
                   {0.6, 1.0, 3.0, {0.05, 0.05, 0.1}}};  // retro-reflective
    const srbf::io::BrdfFunction f = [&](const glm::dvec3& wi, const glm::dvec3& wo) { return truth.eval(wi, wo); };
    const BrdfFitData d = makeBrdfFitData(f, BrdfBinLayout{8, 24, 48});
    LafortuneFitOptions o;
    o.restarts = 24;
    o.coarse = BrdfBinLayout{6, 12, 24};
    const LafortuneFitResult r = fitLafortune(f, d, o);
    std::printf("Lafortune recovery: relative error %.3g (%d restarts, %.1f s)\n", r.relativeError, r.restarts,
                r.seconds);
    EXPECT_LT(r.relativeError, 1e-3);
    EXPECT_NEAR(r.relativeError, lafortuneRelativeError(d, r.model), 1e-12);
    for (const auto& l : r.model.lobes) {
        EXPECT_GE(l.rgb.x, 0.0);
        EXPECT_GE(l.n, 0.0);
    }
    EXPECT_LT(lafortuneRelativeError(d, LafortuneModel{}), 1.0 + 1e-12);
}

TEST(Lafortune, FitsCornellNoBetterThanSrbfWithMoreParameters) {
    // Not a claim of the paper's numbers: on real data both fits are finite, below 100%,
    // and the SRBF fit with N = 5 (more parameters per bin) beats 3 global Lafortune lobes.
    const BrdfFitData d = makeBrdfFitData(garnet(), BrdfBinLayout{4, 24, 48});
    LafortuneFitOptions lo;
    lo.restarts = 8;
    lo.coarse = BrdfBinLayout{4, 12, 24};
    const auto lr = fitLafortune(garnet(), d, lo);
    BrdfFitOptions o;
    o.lobes = 5;
    const auto sr = fitBrdf(d, o);
    std::printf("garnet_red, 4 bins: Lafortune %.4f, SRBF N=5 %.4f\n", lr.relativeError, sr.relativeError);
    EXPECT_LT(lr.relativeError, 1.0);
    EXPECT_LT(sr.relativeError, lr.relativeError);
}

// ---- the measurements themselves (Table 1) --------------------------------------------

namespace {

const std::vector<srbf::io::CornellSample>& garnetSamples() {
    static const std::vector<srbf::io::CornellSample> s = srbf::io::readCornellSamples(kGarnet);
    return s;
}

// The garnet configurations with rho replaced by f(scattered, fixed).
std::vector<srbf::io::CornellSample> synthetic(const std::function<glm::dvec3(glm::dvec3, glm::dvec3)>& f) {
    std::vector<srbf::io::CornellSample> out = garnetSamples();
    for (auto& s : out) {
        const glm::dvec3 wi(std::sin(s.thetaS) * std::cos(s.phiS), std::sin(s.thetaS) * std::sin(s.phiS),
                            std::cos(s.thetaS));
        const glm::dvec3 wo(std::sin(s.thetaI), 0.0, std::cos(s.thetaI));
        s.rgb = f(wi, wo);
    }
    return out;
}

}  // namespace

TEST(BrdfMeasured, GarnetConfigurationsBecomeBinsGridAndWeights) {
    const BrdfFitData d = makeMeasuredBrdfFitData(garnetSamples(), kGarnet);
    ASSERT_EQ(d.layout.bins, 8);
    ASSERT_EQ(d.grid.size(), 190u);  // 1 + 5 + 9 + ... + 37 directions on 10 rings
    for (int b = 0; b < 8; ++b) EXPECT_NEAR(d.thetaO[std::size_t(b)], (10.0 + 10.0 * b) * kPi / 180, 1e-5);
    // Cells tile the cap up to the outer ring's outer boundary (79.05 + (79.05 - 68.90) / 2),
    // the bins the ring of theta_o in [5, 85] degrees.
    double cells = 0, bins = 0;
    for (double w : d.grid.weight) cells += w;
    for (double w : d.binWeight) bins += w;
    const double outer = (1.5 * 79.05 - 0.5 * 68.90) * kPi / 180;
    EXPECT_NEAR(cells, 2 * kPi * (1 - std::cos(outer)), 2e-3);
    // (the files print angles to 1e-6 rad: 10 degrees is 0.174533)
    EXPECT_NEAR(bins, 2 * kPi * (std::cos(5 * kPi / 180) - std::cos(85 * kPi / 180)), 2e-5);
    EXPECT_NEAR(d.grid.delta, 79.05 / 9 * kPi / 180, 1e-4);
    // Every row is one (bin, point) with weight; the retro-reflection configurations are not.
    std::size_t measured = 0;
    for (int b = 0; b < 8; ++b)
        for (std::size_t i = 0; i < d.grid.size(); ++i) {
            const bool has = d.weight(b, i) > 0;
            measured += has;
            if (has) EXPECT_EQ(d.weight(b, i), d.grid.weight[i]);
            else EXPECT_EQ(d.binTarget(b)[i], glm::vec3(0.0f));
            if (glm::dot(d.grid.dir[i], d.wo[std::size_t(b)]) > std::cos(2 * kPi / 180)) {
                EXPECT_FALSE(has);
            }
        }
    EXPECT_EQ(measured, garnetSamples().size());
    // The target of the first row: rho * cos theta_s at its scattered direction, mirrored into y >= 0.
    const auto& s0 = garnetSamples()[0];
    const glm::vec3 w0(float(std::sin(s0.thetaS) * std::cos(s0.phiS)), float(std::abs(std::sin(s0.thetaS) * std::sin(s0.phiS))),
                       float(std::cos(s0.thetaS)));
    int b0 = int(std::lround((s0.thetaI * 180 / kPi - 10) / 10));
    bool found = false;
    for (std::size_t i = 0; i < d.grid.size(); ++i)
        if (glm::length(d.grid.dir[i] - w0) < 1e-4f) {
            found = true;
            const glm::vec3 want(s0.rgb * std::cos(s0.thetaS));
            EXPECT_NEAR(d.binTarget(b0)[i].x, want.x, 1e-6f * want.x);
            EXPECT_NEAR(d.binTarget(b0)[i].z, want.z, 1e-6f * want.z);
        }
    EXPECT_TRUE(found);
}

TEST(BrdfMeasured, BadStructureIsAClearError) {
    EXPECT_NE(messageOf([] { makeMeasuredBrdfFitData({}, "x.brdf"); }).find("x.brdf: no measurements"), std::string::npos);
    auto s = garnetSamples();
    s[3].phiI = 0.5;
    EXPECT_NE(messageOf([&] { makeMeasuredBrdfFitData(s, "y.brdf"); }).find("y.brdf: a measurement with phi_i"),
              std::string::npos);
}

TEST(BrdfMeasured, BothModelsRecoverSyntheticDataOnTheMeasuredConfigurations) {
    // SRBF lobes that are reciprocal in (wi, wo) are hard to write down; each bin is fitted on
    // its own, so any per-bin lobes will do: a lobe at the mirror direction and a broad one.
    const auto srbfTruth = [](glm::dvec3 wi, glm::dvec3 wo) {
        const std::vector<SrbfLobe> lobes = {{glm::vec3(float(-wo.x), 0.0f, float(wo.z)), 40.0f, {0.9f, 0.5f, 0.3f}},
                                             {glm::vec3(0.0f, 0.0f, 1.0f), 2.0f, {0.05f, 0.1f, 0.2f}}};
        return glm::dvec3(evalLobes(lobes, glm::vec3(wi))) / wi.z;
    };
    const BrdfFitData sd = makeMeasuredBrdfFitData(synthetic(srbfTruth), "synthetic");
    BrdfFitOptions o;
    o.lobes = 2;
    const auto sr = fitBrdf(sd, o);
    EXPECT_LT(sr.relativeError, 1e-3);

    LafortuneModel truth;
    truth.lobes = {{-1.0, 0.9, 25.0, {0.9, 0.8, 0.7}}, {0.0, 1.0, 1.0, {0.1, 0.05, 0.02}}};
    const BrdfFitData ld =
        makeMeasuredBrdfFitData(synthetic([&](glm::dvec3 wi, glm::dvec3 wo) { return truth.eval(wi, wo); }), "synthetic");
    LafortuneFitOptions lo;
    lo.lobes = 2;
    lo.restarts = 16;
    const auto lr = fitLafortune(ld, ld, lo);
    std::printf("measured configurations, synthetic: SRBF %.3g, Lafortune %.3g\n", sr.relativeError, lr.relativeError);
    EXPECT_LT(lr.relativeError, 1e-3);
}

TEST(BrdfMeasured, GarnetSrbfBeatsLafortuneAsInTable1) {
    // Table 1's ordering on the measurements of Garnet Red (bench_brdf_fit: SRBF 11.8 %,
    // Lafortune 34.8 % with 100 restarts; 20 restarts here).
    const BrdfFitData d = makeMeasuredBrdfFitData(garnetSamples(), kGarnet);
    BrdfFitOptions o;
    o.lobes = 5;
    const auto sr = fitBrdf(d, o);
    LafortuneFitOptions lo;
    lo.restarts = 20;
    const auto lr = fitLafortune(d, d, lo);
    std::printf("garnet_red measurements: SRBF N=5 %.4f, Lafortune %.4f\n", sr.relativeError, lr.relativeError);
    EXPECT_NEAR(sr.relativeError, brdfLobesRelativeError(d, sr.bins), 1e-12);
    EXPECT_LT(sr.relativeError, 0.5 * lr.relativeError);
    for (const auto& b : sr.bins) expectSane(b.lobes, o, sr.lambdaMax);
}

// ---- the lobe file --------------------------------------------------------------------

namespace {

BrdfLobeFile sampleFile() {
    BrdfLobeFile f;
    f.inputHash = 0x0123456789abcdefull;
    f.inputSource = "garnet_red.brdf";
    f.layout = BrdfBinLayout{3, 16, 32, 80.0};
    f.lobes = 2;
    f.lambdaMin = 0.05f;
    f.lambdaMax = 1000.0f;
    f.maxRounds = 30;
    f.threshold = 1e-3;
    f.rounds = 17;
    f.relativeError = 0.0412345678;
    for (int b = 0; b < 3; ++b) {
        BrdfBinFit bin;
        bin.thetaO = brdfBinThetaO(b, 3);
        bin.relativeError = 0.01 * (b + 1);
        bin.lobes = {{inPlaneAxis(-0.3 * b), 12.5f + float(b), {0.1f, 0.2f, 0.3f}},
                     {inPlaneAxis(0.1), 1.0f / 3.0f, {0.0f, 1e-7f, 0.7f}}};
        f.bins.push_back(bin);
    }
    return f;
}

std::string text(const BrdfLobeFile& f) {
    std::ostringstream s;
    writeBrdfLobes(s, f);
    return s.str();
}

std::string readError(const std::string& contents) {
    std::istringstream in(contents);
    return messageOf([&] { readBrdfLobes(in, "test.lobes"); });
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
    const auto p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    if (p != std::string::npos) s.replace(p, from.size(), to);
    return s;
}

}  // namespace

TEST(BrdfLobeFile, RoundTripIsExact) {
    const BrdfLobeFile f = sampleFile();
    std::istringstream in(text(f));
    const BrdfLobeFile g = readBrdfLobes(in, "mem");
    EXPECT_EQ(g.inputHash, f.inputHash);
    EXPECT_EQ(g.inputSource, f.inputSource);
    EXPECT_EQ(g.layout.bins, 3);
    EXPECT_EQ(g.layout.gridTheta, 16);
    EXPECT_EQ(g.layout.gridPhi, 32);
    EXPECT_EQ(g.layout.maxThetaDeg, 80.0);
    EXPECT_EQ(g.lobes, 2);
    EXPECT_EQ(g.lambdaMax, f.lambdaMax);
    EXPECT_EQ(g.threshold, f.threshold);
    EXPECT_EQ(g.rounds, 17);
    EXPECT_EQ(g.relativeError, f.relativeError);
    ASSERT_EQ(g.bins.size(), 3u);
    for (std::size_t b = 0; b < 3; ++b) {
        EXPECT_EQ(g.bins[b].thetaO, f.bins[b].thetaO);
        EXPECT_EQ(g.bins[b].relativeError, f.bins[b].relativeError);
        ASSERT_EQ(g.bins[b].lobes.size(), 2u);
        for (std::size_t j = 0; j < 2; ++j) {
            EXPECT_EQ(g.bins[b].lobes[j].sharpness, f.bins[b].lobes[j].sharpness);
            EXPECT_EQ(g.bins[b].lobes[j].rgb, f.bins[b].lobes[j].rgb);
            EXPECT_NEAR(glm::distance(g.bins[b].lobes[j].axis, f.bins[b].lobes[j].axis), 0.0f, 1e-7f);
        }
    }
    EXPECT_EQ(text(g), text(f));  // write(read(write(f))) == write(f)
}

TEST(BrdfLobeFile, FromAFitAndAtomicFileRoundTrip) {
    const auto lambert = srbf::io::makeLambert(glm::vec3(0.6f, 0.5f, 0.4f));
    const BrdfFitData d = makeBrdfFitData(lambert, BrdfBinLayout{3, 12, 24});
    BrdfFitOptions o;
    o.lobes = 2;
    const BrdfFitResult r = fitBrdf(d, o);
    const BrdfLobeFile f = makeBrdfLobeFile(d, o, r);
    EXPECT_EQ(f.inputHash, hashBrdfTable(lambert));
    EXPECT_NE(hashBrdfTable(lambert), hashBrdfTable(srbf::io::makeLambert(glm::vec3(0.6f, 0.5f, 0.41f))));
    fs::create_directories(SRBF_TMP);
    const fs::path p = fs::path(SRBF_TMP) / "lambert.lobes";
    writeBrdfLobeFile(p, f);
    const BrdfLobeFile g = readBrdfLobeFile(p);
    EXPECT_EQ(text(g), text(f));
    EXPECT_EQ(g.relativeError, r.relativeError);
    EXPECT_NE(messageOf([&] { readBrdfLobeFile(fs::path(SRBF_TMP) / "missing.lobes"); }).find("missing.lobes"),
              std::string::npos);
}

TEST(BrdfLobeFile, CorruptFilesAreClearErrors) {
    const std::string good = text(sampleFile());
    EXPECT_EQ(readError(good), "");
    // truncated anywhere after the header: every prefix that cuts a line off fails
    for (std::size_t cut : {good.size() / 5, good.size() / 2, good.size() - 6, good.size() - 30}) {
        const std::string m = readError(good.substr(0, cut));
        EXPECT_NE(m, "") << "cut at " << cut;
    }
    EXPECT_NE(readError(good.substr(0, good.size() - 4)).find("truncated"), std::string::npos);
    EXPECT_NE(readError("").find("empty"), std::string::npos);
    EXPECT_NE(readError(replaced(good, "srbf-brdf-lobes 1", "srbf-brdf-lobes 2")).find("version 2"),
              std::string::npos);
    EXPECT_NE(readError(replaced(good, "srbf-brdf-lobes 1", "srbf-env-lobes 1")).find("not an SRBF BRDF lobe file"),
              std::string::npos);
    EXPECT_NE(readError(replaced(good, "0.1 0.2 0.3", "nan 0.2 0.3")).find("nan"), std::string::npos);
    EXPECT_NE(readError(replaced(good, "0.1 0.2 0.3", "0.1 -0.2 0.3")).find("negative coefficient"),
              std::string::npos);
    EXPECT_NE(readError(replaced(good, "bin_count 3", "bin_count 4")).find("bin_count 4"), std::string::npos);
    EXPECT_NE(readError(replaced(good, "lobe_count 2", "lobe_count 3")).find("lobe_count 3"), std::string::npos);
    // one lobe line dropped from bin 1
    {
        std::string s = good;
        const auto b1 = s.find("bin 1 ");
        const auto l0 = s.find('\n', b1) + 1;
        const auto l1 = s.find('\n', l0) + 1;
        s.erase(l0, l1 - l0);
        EXPECT_NE(readError(s).find("only 1 lobes"), std::string::npos) << readError(s);
    }
    // an extra lobe line in the last bin
    EXPECT_NE(readError(replaced(good, "end\n", "0 0 1 1 0 0 0\nend\n")), "");
    EXPECT_NE(readError(replaced(good, "12.5", "1e9")).find("outside"), std::string::npos);
    EXPECT_NE(readError(replaced(good, "bin 2 ", "bin 1 ")).find("out of order"), std::string::npos);
    EXPECT_NE(readError(replaced(good, "grid_theta=16", "grid_theta=0")).find("grid-theta"), std::string::npos);
    EXPECT_NE(readError(good + "junk\n").find("after 'end'"), std::string::npos);
}
