// RGL measured BSDFs (io/rgl_bsdf.h): the Warp2D distributions, a tensor file this test writes
// from an analytic microfacet model (GGX, so that every value is known), the reader's errors.
#include <gtest/gtest.h>

#include <glm/glm.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "io/brdf.h"
#include "io/rgl_bsdf.h"
#include "file_util.h"
#include "rgl_util.h"
#include "stats_util.h"

namespace fs = std::filesystem;
using namespace srbf;
using glm::dvec2;
using glm::dvec3;
using test::TensorField;
using test::bytes;
using test::floats;
using test::tensorFile;
using test::modelF;

namespace {

using test::tmpDir;
using test::writeText;

fs::path modelFile() {
    static const fs::path p = [] {
        const fs::path file = tmpDir() / "ggx_rgb.bsdf";
        writeText(file, tensorFile(test::ggxModelFields()));
        return file;
    }();
    return p;
}

dvec3 dir(double theta, double phi) {
    return dvec3(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
}

}  // namespace

TEST(Warp2D, SampleAndInvertAreInversesAndThePdfIsTheDensity) {
    // A random positive 7 x 5 grid, conditioned on two parameters (3 and 2 values).
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.05f, 1.0f);
    const std::uint32_t nx = 7, ny = 5;
    std::vector<float> data(3 * 2 * nx * ny);
    for (float& v : data) v = u(rng);
    const io::Warp2D w(data, nx, ny, {{0.0f, 1.0f, 3.0f}, {-1.0f, 1.0f}}, true);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    for (const std::array<double, 2> param : {std::array<double, 2>{0.4, -0.2}, {2.5, 0.9}, {-1.0, 5.0}}) {
        // The density integrates to 1 (midpoint rule: a bilinear density is resolved exactly in
        // x and y separately, leaving only the midpoint rule's error on products).
        double integral = 0.0;
        const int q = 280;
        for (int i = 0; i < q; ++i)
            for (int j = 0; j < q; ++j) integral += w.eval(dvec2((i + 0.5) / q, (j + 0.5) / q), param);
        integral /= q * q;
        EXPECT_NEAR(integral, 1.0, 1e-5);
        double worstU = 0.0, worstPdf = 0.0;
        for (int k = 0; k < 2000; ++k) {
            const dvec2 s(U(rng), U(rng));
            const io::Warp2D::Sample a = w.sample(s, param);
            const io::Warp2D::Sample b = w.invert(a.p, param);
            worstU = std::max(worstU, glm::length(b.p - s));
            worstPdf = std::max({worstPdf, std::abs(a.pdf - b.pdf) / a.pdf, std::abs(a.pdf - w.eval(a.p, param)) / a.pdf});
        }
        std::printf("param (%g, %g): integral %.7f, worst |invert(sample(u)) - u| %.2g, pdf mismatch %.2g\n", param[0],
                    param[1], integral, worstU, worstPdf);
        EXPECT_LT(worstU, 1e-6);
        EXPECT_LT(worstPdf, 1e-6);
    }
}

TEST(Warp2D, SamplesFollowTheDensity) {
    // Chi-square over a 12 x 10 histogram of a conditioned warp, expected counts from eval.
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    const std::uint32_t nx = 6, ny = 9;
    std::vector<float> data(2 * nx * ny);
    for (float& v : data) v = u(rng) * u(rng);  // some nodes near 0
    const io::Warp2D w(data, nx, ny, {{0.0f, 1.0f}}, true);
    const double param[1] = {0.3};
    const int bx = 12, by = 10, sub = 16, samples = 200000;
    std::vector<double> expected(bx * by), observed(bx * by, 0.0);
    for (int i = 0; i < bx; ++i)
        for (int j = 0; j < by; ++j) {
            double acc = 0.0;
            for (int a = 0; a < sub; ++a)
                for (int b = 0; b < sub; ++b)
                    acc += w.eval(dvec2((i + (a + 0.5) / sub) / bx, (j + (b + 0.5) / sub) / by), param);
            expected[j * bx + i] = acc / (sub * sub) / (bx * by) * samples;
        }
    std::uniform_real_distribution<double> U(0.0, 1.0);
    for (int k = 0; k < samples; ++k) {
        const dvec2 p = w.sample(dvec2(U(rng), U(rng)), param).p;
        observed[std::min(by - 1, int(p.y * by)) * bx + std::min(bx - 1, int(p.x * bx))] += 1.0;
    }
    const test::Chi2 r = test::chi2Test(observed, expected);
    std::printf("chi2 %.1f (dof %d), p = %.3g\n", r.stat, r.dof, r.p);
    EXPECT_GT(r.p, 1e-3);  // false failure probability 1e-3 (fixed seed: deterministic)
}

TEST(Rgl, EvalMatchesTheModelItWasWrittenFrom) {
    const io::RglBsdf b(modelFile());
    EXPECT_EQ(b.description(), "GGX test model");
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    double worst = 0.0;
    int tested = 0;
    for (int k = 0; k < 4000; ++k) {
        const dvec3 wi = dir(std::acos(U(rng)), 2 * M_PI * U(rng)), wo = dir(std::acos(U(rng)), 2 * M_PI * U(rng));
        const dvec3 want = modelF(wi, wo), got = b.eval(wi, wo);
        if (want.x < 1e-3 * modelF(dvec3(0, 0, 1), dvec3(0, 0, 1)).x) continue;  // far tails: absolute error only
        worst = std::max(worst, glm::length(got - want) / glm::length(want));
        ++tested;
    }
    std::printf("eval against the model at %d direction pairs: worst relative error %.4f\n", tested, worst);
    // Bilinear interpolation of D and sigma between 65 nodes in sqrt(theta).
    EXPECT_LT(worst, 0.02);
    EXPECT_GT(tested, 1000);
    EXPECT_EQ(b.eval(dir(1.0, 0.0), dvec3(0.3, 0.0, -0.9)), dvec3(0.0));  // below the horizon
}

TEST(Rgl, SamplesFollowThePdfWhichIntegratesToOne) {
    const io::RglBsdf b(modelFile());
    const int nCos = 24, nPhi = 48, sub = 6, samples = 300000;
    const std::vector<double> views = {0.0, 0.6, 1.1, 1.45};
    const double alpha = test::sidak(0.01, int(views.size()));
    std::mt19937 rng(2);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    for (double thetaO : views) {
        const dvec3 wo = dir(thetaO, 0.4);
        std::vector<double> expected(nCos * nPhi), observed(nCos * nPhi, 0.0);
        double integral = 0.0;
        for (int i = 0; i < nCos; ++i)
            for (int j = 0; j < nPhi; ++j) {
                double acc = 0.0;
                for (int a = 0; a < sub; ++a)
                    for (int c = 0; c < sub; ++c)
                        acc += b.pdf(dir(std::acos((i + (a + 0.5) / sub) / nCos), 2 * M_PI * (j + (c + 0.5) / sub) / nPhi), wo);
                const double p = acc / (sub * sub) * (1.0 / nCos) * (2 * M_PI / nPhi);
                integral += p;
                expected[i * nPhi + j] = p * samples;
            }
        int failed = 0;
        double worstPdf = 0.0;
        dvec3 albedo(0.0);
        for (int k = 0; k < samples; ++k) {
            const io::RglBsdf::Sample s = b.sample(wo, dvec2(U(rng), U(rng)));
            if (s.pdf <= 0.0) {
                ++failed;
                continue;
            }
            worstPdf = std::max(worstPdf, std::abs(b.pdf(s.wi, wo) - s.pdf) / s.pdf);
            albedo += s.f * s.wi.z / s.pdf;
            double phi = std::atan2(s.wi.y, s.wi.x);
            if (phi < 0.0) phi += 2 * M_PI;
            observed[std::min(nCos - 1, int(s.wi.z * nCos)) * nPhi + std::min(nPhi - 1, int(phi / (2 * M_PI) * nPhi))] += 1.0;
        }
        albedo /= samples;
        const test::Chi2 r = test::chi2Test(observed, expected);
        // The albedo of the model by independent quadrature (its own f, not the file's).
        const dvec3 quad = io::directionalAlbedo([](const dvec3& wi, const dvec3& w) { return modelF(wi, w); }, thetaO, 384, 384);
        std::printf("theta_o %.2f: pdf integral %.5f + failed %.5f, chi2 %.1f (dof %d) p = %.3g, pdf mismatch %.2g, "
                    "albedo sampled %.4f model quadrature %.4f\n",
                    thetaO, integral, double(failed) / samples, r.stat, r.dof, r.p, worstPdf, albedo.x, quad.x);
        // Samples reflected below the horizon are failures: with them the total is 1.
        EXPECT_NEAR(integral + double(failed) / samples, 1.0, 5e-3);
        EXPECT_GT(r.p, alpha);
        EXPECT_LT(worstPdf, 1e-6);
        EXPECT_NEAR(albedo.x, quad.x, 0.02 * quad.x);
    }
}

TEST(Rgl, TabulatedFormKeepsTheAlbedo) {
    const io::BrdfTable t = io::loadMeasured(modelFile());
    const io::RglBsdf b(modelFile());
    for (double thetaO : {0.2, 0.8, 1.2}) {
        const dvec3 direct = io::directionalAlbedo([&](const dvec3& wi, const dvec3& wo) { return b.eval(wi, wo); }, thetaO, 256, 256);
        const dvec3 table = io::directionalAlbedo(t, thetaO);
        std::printf("theta_o %.1f: albedo %.4f direct, %.4f tabulated\n", thetaO, direct.y, table.y);
        // The table every measured format shares is looked up by nearest cell (1 degree in
        // theta_d and phi_d, non-uniform in theta_h): on this lobe that costs up to 3.3%.
        EXPECT_NEAR(table.y, direct.y, 0.04 * direct.y);
    }
}

TEST(Rgl, BrokenFilesAreClearErrors) {
    const std::vector<TensorField> good = test::ggxModelFields();
    auto expectError = [&](const std::string& name, const std::string& bytes, const std::string& detail) {
        const fs::path p = tmpDir() / (name + ".bsdf");
        writeText(p, bytes);
        try {
            io::RglBsdf b(p);
            ADD_FAILURE() << name << ": read without an error";
        } catch (const io::BrdfError& e) {
            const std::string msg = e.what();
            EXPECT_NE(msg.find(p.string()), std::string::npos) << msg;
            EXPECT_NE(msg.find(detail), std::string::npos) << name << ": " << msg;
        }
    };
    auto with = [&](const std::string& field, const TensorField& replacement) {
        std::vector<TensorField> f = good;
        for (TensorField& x : f)
            if (x.name == field) x = replacement;
        return tensorFile(f);
    };
    const std::string file = tensorFile(good);
    expectError("truncated", file.substr(0, file.size() / 2), "truncated?");
    expectError("header_cut", file.substr(0, 40), "ends inside its header");
    expectError("magic", "tensor_fyle" + file.substr(11), "not a tensor file");
    expectError("channels", with("rgb", floats("rgb", {1, 7, 4, 8, 8}, std::vector<float>(7 * 4 * 64, 0.5f))), "field \"rgb\"");
    expectError("anisotropic", with("phi_i", floats("phi_i", {4}, {0, 1, 2, 3})), "");
    std::vector<TensorField> spectral = good;
    for (TensorField& x : spectral)
        if (x.name == "rgb") x.name = "spectra";
    expectError("spectral", tensorFile(spectral), "spectral RGL file");
    std::vector<float> vndf(7 * 48 * 48, 1.0f);
    vndf[100] = std::nanf("");
    expectError("nan", with("vndf", floats("vndf", {1, 7, 48, 48}, vndf)), "field \"vndf\" value 100");
    expectError("sigma_zero", with("sigma", floats("sigma", {2, 4}, {1, 1, 0, 1, 1, 1, 1, 1})), "zero value");
    expectError("jacobian", with("jacobian", bytes("jacobian", std::string("\x00", 1))), "jacobian flag 0");
    // Found by fuzzing (UBSan): an empty theta_i (a zero-length copy from nowhere), and a VNDF
    // so faint that its slices' 1 / integral overflows float (then inf densities and NaN
    // coordinates, which became cell indices).
    expectError("theta_empty", with("theta_i", floats("theta_i", {0}, {})), "at least one value");
    expectError("vndf_faint", with("vndf", floats("vndf", {1, 7, 48, 48}, std::vector<float>(7 * 48 * 48, 1e-44f))),
                "integrates to 0");
    std::vector<TensorField> missing(good.begin(), good.end() - 1);
    expectError("missing", tensorFile(missing), "no field \"jacobian\"");
    EXPECT_THROW(io::loadMeasured(tmpDir() / "material.xyz"), io::BrdfError);
}
