// Measured-BRDF loaders (Cornell, MERL, Lambert), the shared table lookup
// (shaders/lib/brdf_table.glsl) and the albedo quadrature.
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "file_util.h"
#include "fit/brdf_fit.h"
#include "io/brdf.h"

namespace fs = std::filesystem;
using namespace srbf::io;
using glm::dvec3;
using glm::vec3;

namespace {

constexpr double kPi = 3.14159265358979323846;

fs::path scenes() { return fs::path(SRBF_SCENES); }
using srbf::test::tmpDir;

std::vector<char> readBytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::vector<char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}
void writeBytes(const fs::path& p, const void* data, std::size_t n) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), std::streamsize(n));
}

// Uniform direction on the upper hemisphere.
dvec3 randomUpper(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(0.0, 1.0);
    double z = u(rng), phi = 2.0 * kPi * u(rng);
    double s = std::sqrt(std::max(0.0, 1.0 - z * z));
    return {s * std::cos(phi), s * std::sin(phi), z};
}

// Expects fn to throw BrdfError whose message names `file` and contains `what`.
template <class Fn>
void expectBrdfError(Fn fn, const fs::path& file, const std::string& what) {
    try {
        fn();
        ADD_FAILURE() << "no exception for " << file;
    } catch (const BrdfError& e) {
        std::string msg = e.what();
        EXPECT_NE(msg.find(file.filename().string()), std::string::npos) << msg;
        EXPECT_NE(msg.find(what), std::string::npos) << msg;
        std::printf("  error: %s\n", msg.c_str());
    }
}

// ---- an independent MERL lookup, after the MERL reference reader (BRDFRead.cpp) ----------------
// The standard code in double precision, with its rotations written out with trigonometry
// (rotate_vector about z by -phi_h, then about y by -theta_h), reading the raw doubles.
dvec3 rotateVector(dvec3 v, dvec3 axis, double angle) {
    double c = std::cos(angle), s = std::sin(angle);
    return v * c + axis * (glm::dot(axis, v) * (1.0 - c)) + glm::cross(axis, v) * s;
}
dvec3 merlReferenceLookup(const std::vector<double>& raw, dvec3 wi, dvec3 wo) {
    dvec3 h = glm::normalize(wi + wo);
    double thetaH = std::acos(std::clamp(h.z, -1.0, 1.0));
    double phiH = std::atan2(h.y, h.x);
    dvec3 d = rotateVector(rotateVector(wi, {0, 0, 1}, -phiH), {0, 1, 0}, -thetaH);
    double thetaD = std::acos(std::clamp(d.z, -1.0, 1.0));
    double phiD = std::atan2(d.y, d.x);
    int ih = thetaH <= 0.0 ? 0 : int(std::sqrt(thetaH / (kPi / 2) * 90.0 * 90.0));
    ih = std::clamp(ih, 0, 89);
    int id = std::clamp(int(thetaD / (kPi * 0.5) * 90.0), 0, 89);
    if (phiD < 0.0) phiD += kPi;
    int ip = std::clamp(int(phiD / kPi * 360.0 / 2.0), 0, 179);
    std::size_t idx = std::size_t(ip) + std::size_t(id) * 180 + std::size_t(ih) * 180 * 90;
    const std::size_t n = 90 * 90 * 180;
    dvec3 rgb(raw[idx] * kMerlScale[0], raw[idx + n] * kMerlScale[1], raw[idx + 2 * n] * kMerlScale[2]);
    if (rgb.x < 0.0 || rgb.y < 0.0 || rgb.z < 0.0) return dvec3(0.0);
    return rgb;
}

std::vector<double> readMerlRaw(const fs::path& p) {
    std::vector<char> bytes = readBytes(p);
    std::vector<double> raw((bytes.size() - 12) / 8);
    std::memcpy(raw.data(), bytes.data() + 12, raw.size() * 8);
    return raw;
}

AbcFit abcFit(const std::string& name) {
    for (const AbcFit& f : readAbcFits(scenes() / "brdf/abc_merl_fits.txt"))
        if (f.name == name) return f;
    ADD_FAILURE() << "no ABC fit " << name;
    return {};
}

// Reciprocity of a table through its lookup: fraction of random pairs where f(wi, wo) and
// f(wo, wi) differ by more than `tolerance` (relative), and the largest relative difference.
// The linear lookup's reciprocity holds to float rounding of the coordinates, which a steep
// measured peak (a factor of 100 between neighbouring cells) turns into ~1e-3 relative.
constexpr double kLinearReciprocityTolerance = 1e-3;
struct Reciprocity {
    double mismatchFraction = 0.0;
    double maxRelDiff = 0.0;
};
Reciprocity reciprocity(const BrdfTable& t, int n, std::uint64_t seed, double tolerance = 0.0) {
    std::mt19937_64 rng(seed);
    int mismatches = 0;
    double maxRel = 0.0;
    for (int k = 0; k < n; ++k) {
        vec3 wi(randomUpper(rng)), wo(randomUpper(rng));
        vec3 a = t.eval(wi, wo), b = t.eval(wo, wi);
        double rel = 0.0;
        for (int c = 0; c < 3; ++c)
            if (a[c] != b[c]) rel = std::max(rel, double(std::abs(a[c] - b[c])) / double(std::max(a[c], b[c])));
        if (rel > tolerance) ++mismatches;
        maxRel = std::max(maxRel, rel);
    }
    return {double(mismatches) / n, maxRel};
}

}  // namespace

// ---- colour -----------------------------------------------------------------------------------

namespace {

// For 20 random spectra, the luminance `row` . spectrumToRgb(s, mode) is within `tolerance`
// (relative) of Y = sum s y E / sum y E, E the illuminant, from the 10 nm tables.
void expectLuminanceIsY(srbf::io::SpectrumToRgb mode, const double (&illuminant)[kCornellWavelengths], dvec3 row,
                        double tolerance, std::uint64_t seed) {
    const CieTables& t = cieTables();
    double norm = 0.0;
    for (int l = 0; l < kCornellWavelengths; ++l) norm += t.y[l] * illuminant[l];
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int trial = 0; trial < 20; ++trial) {
        double s[kCornellWavelengths];
        double Y = 0.0;
        for (int l = 0; l < kCornellWavelengths; ++l) {
            s[l] = u(rng);
            Y += s[l] * t.y[l] * illuminant[l] / norm;
        }
        EXPECT_NEAR(glm::dot(row, spectrumToRgb(s, mode)), Y, tolerance * Y);
    }
}

}  // namespace

TEST(Colour, CieTablesGiveTheStandardWhitePoints) {
    const CieTables& t = cieTables();
    // Spot values of the CIE 1931 2-degree table (CIE 018:2019).
    EXPECT_DOUBLE_EQ(t.y[15], 0.994950);  // 550 nm
    EXPECT_DOUBLE_EQ(t.y[16], 0.995000);  // 560 nm
    EXPECT_DOUBLE_EQ(t.x[20], 1.062200);  // 600 nm
    EXPECT_DOUBLE_EQ(t.z[4], 1.747060);   // 440 nm
    EXPECT_DOUBLE_EQ(t.d65[16], 100.0);   // D65 is normalised at 560 nm
    // Chromaticity of the equal-energy white (1/3, 1/3) and of D65 (0.3127, 0.3290): a typo in
    // any large entry moves these by more than the 400-700 nm truncation does (< 0.0005).
    double X = 0, Y = 0, Z = 0, Xd = 0, Yd = 0, Zd = 0;
    for (int l = 0; l < kCornellWavelengths; ++l) {
        X += t.x[l]; Y += t.y[l]; Z += t.z[l];
        Xd += t.x[l] * t.d65[l]; Yd += t.y[l] * t.d65[l]; Zd += t.z[l] * t.d65[l];
    }
    EXPECT_NEAR(X / (X + Y + Z), 1.0 / 3.0, 1e-3);
    EXPECT_NEAR(Y / (X + Y + Z), 1.0 / 3.0, 1e-3);
    EXPECT_NEAR(Xd / (Xd + Yd + Zd), 0.3127, 1e-3);
    EXPECT_NEAR(Yd / (Xd + Yd + Zd), 0.3290, 1e-3);
}

TEST(Colour, FlatSpectrumIsWhiteAndLuminanceIsPreserved) {
    double flat[kCornellWavelengths];
    std::fill(std::begin(flat), std::end(flat), 1.0);
    dvec3 white = spectrumToRgb(flat);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(white[c], 1.0, 1e-12);
    std::fill(std::begin(flat), std::end(flat), 0.25);
    dvec3 grey = spectrumToRgb(flat);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(grey[c], 0.25, 1e-12);

    // For any spectrum, the sRGB luminance 0.2126 R + 0.7152 G + 0.0722 B equals the CIE Y
    // under D65 (Y = 1 for white) up to the white balance, which moves each channel < 0.3%.
    expectLuminanceIsY(srbf::io::SpectrumToRgb::Balanced, cieTables().d65, dvec3(0.2126, 0.7152, 0.0722), 0.005, 7);
    // A long-wavelength spectrum is red.
    double red[kCornellWavelengths] = {};
    for (int l = 22; l < kCornellWavelengths; ++l) red[l] = 1.0;  // 620..700 nm
    dvec3 r = spectrumToRgb(red);
    EXPECT_GT(r.x, 5.0 * std::max(r.y, r.z));
}

TEST(Colour, PbrtV2ConversionIsAnEqualEnergyWhiteWithoutBalance) {
    const auto pbrt = srbf::io::SpectrumToRgb::PbrtV2;
    double flat[kCornellWavelengths];
    std::fill(std::begin(flat), std::end(flat), 1.0);
    // pbrt-v2 itself turns a flat spectrum into 1.205, 0.948, 0.909 (its sRGB matrix applied to
    // the equal-energy white, X and Z within 4e-4 of Y).
    const dvec3 white = spectrumToRgb(flat, pbrt);
    EXPECT_NEAR(white.x, 1.2049, 2e-4);
    EXPECT_NEAR(white.y, 0.9482, 2e-4);
    EXPECT_NEAR(white.z, 0.9093, 2e-4);
    // Its luminance (the middle row of pbrt-v2's RGB-to-XYZ) is Y under an equal-energy
    // illuminant: checked against the 10 nm y table (400-700 nm, the ends held), which carries
    // about 1% of y outside that range and coarser steps.
    double equalEnergy[kCornellWavelengths];
    std::fill(std::begin(equalEnergy), std::end(equalEnergy), 1.0);
    expectLuminanceIsY(pbrt, equalEnergy, dvec3(0.212671, 0.715160, 0.072169), 0.02, 11);
    double red[kCornellWavelengths] = {};
    for (int l = 22; l < kCornellWavelengths; ++l) red[l] = 1.0;  // 620..700 nm
    const dvec3 r = spectrumToRgb(red, pbrt);
    EXPECT_GT(r.x, 5.0 * std::max(r.y, r.z));
}

// ---- the shared parameterisation ------------------------------------------------------------------

TEST(BrdfTableLookup, HalfDiffAnglesMatchTheMerlReferenceRotations) {
    std::mt19937_64 rng(1);
    for (int k = 0; k < 20000; ++k) {
        dvec3 wi = randomUpper(rng), wo = randomUpper(rng);
        vec3 a = srbf::brdfHalfDiffAngles(vec3(wi), vec3(wo));
        dvec3 h = glm::normalize(wi + wo);
        double thetaH = std::acos(h.z);
        dvec3 d = rotateVector(rotateVector(wi, {0, 0, 1}, -std::atan2(h.y, h.x)), {0, 1, 0}, -thetaH);
        EXPECT_NEAR(a.x, thetaH, 1e-5);
        EXPECT_NEAR(a.y, std::acos(std::clamp(d.z, -1.0, 1.0)), 1e-4);
        double dphi = std::remainder(double(a.z) - std::atan2(d.y, d.x), 2.0 * kPi);
        // phi_d is ill-conditioned where theta_d or theta_h vanishes; skip those.
        if (std::hypot(d.x, d.y) > 1e-2 && thetaH > 1e-2) {
            EXPECT_NEAR(dphi, 0.0, 1e-3);
        }
    }
}

TEST(BrdfTableLookup, EveryCellCentreMapsBackToItsCell) {
    BrdfTable shape;  // only the dimensions matter
    shape.nThetaH = kMerlThetaH;
    shape.nThetaD = kMerlThetaD;
    shape.nPhiD = kMerlPhiD;
    const srbf::BrdfTableDesc desc = shape.desc();
    std::size_t checked = 0, wrong = 0, cell = 0;
    for (std::uint32_t ih = 0; ih < desc.nThetaH; ++ih)
        for (std::uint32_t id = 0; id < desc.nThetaD; ++id)
            for (std::uint32_t ip = 0; ip < desc.nPhiD; ++ip, ++cell) {
                vec3 wi, wo;
                srbf::brdfDirectionsFromHalfDiff(srbf::brdfTableCellCenter(desc, ih, id, ip), wi, wo);
                if (wi.z <= 0.0f || wo.z <= 0.0f) continue;
                ++checked;
                if (srbf::brdfTableIndex(desc, srbf::brdfHalfDiffAngles(wi, wo)) != cell) ++wrong;
                // Swapping the directions lands in the same cell (phi_d folded by reciprocity).
                if (srbf::brdfTableIndex(desc, srbf::brdfHalfDiffAngles(wo, wi)) != cell) ++wrong;
            }
    std::printf("  %zu of %zu cells have their centre above the horizon\n", checked, cell);
    EXPECT_GT(checked, cell / 3);
    EXPECT_EQ(wrong, 0u);
}

TEST(BrdfTableLookup, LinearIsExactForValuesLinearInTheCellCoordinates) {
    // Cells (ih, id, ip) hold a + b ih + c id + e g(ip + 1/2), g the distance from 1/2 around the
    // circle of nPhiD (kinks at cell centres, so piecewise linear between them, across the
    // wrap too): the lookup must return the same function of the query's coordinates, clamped
    // to the outermost centres in theta_h and theta_d.
    BrdfTable t;
    t.nThetaH = 12;
    t.nThetaD = 10;
    t.nPhiD = 16;
    const double n = t.nPhiD;
    auto g = [&](double x) {
        const double m = std::fmod(std::fmod(x - 0.5, n) + n, n);
        return std::min(m, n - m);
    };
    auto value = [&](double h, double d, double p) { return 1.0 + 0.01 * h + 0.02 * d + 0.001 * g(p); };
    for (std::uint32_t ih = 0; ih < t.nThetaH; ++ih)
        for (std::uint32_t id = 0; id < t.nThetaD; ++id)
            for (std::uint32_t ip = 0; ip < t.nPhiD; ++ip)
                for (int c = 0; c < 3; ++c) t.rgb.push_back(float((c + 1) * value(ih, id, ip + 0.5)));
    const srbf::BrdfTableDesc desc = t.desc();
    std::mt19937_64 rng(17);
    double maxRel = 0.0;
    for (int k = 0; k < 20000; ++k) {
        const vec3 wi(randomUpper(rng)), wo(randomUpper(rng));
        const vec3 x = srbf::brdfTableCoords(desc, srbf::brdfHalfDiffAngles(wi, wo));
        const double want = value(std::clamp(x.x - 0.5, 0.0, t.nThetaH - 1.0), std::clamp(x.y - 0.5, 0.0, t.nThetaD - 1.0), x.z);
        const vec3 got = t.eval(wi, wo);
        for (int c = 0; c < 3; ++c) maxRel = std::max(maxRel, std::abs(got[c] / (c + 1) - want) / want);
    }
    std::printf("  largest relative error %.2e\n", maxRel);
    EXPECT_LT(maxRel, 1e-6);
}

TEST(BrdfTableLookup, LinearLeavesMissingCornersOut) {
    BrdfTable t = tabulate(8, 8, 16, [](const dvec3&, const dvec3&) { return dvec3(0.1, 0.2, 0.3); }, "constant");
    // Near the horizon the corners whose centres lie below it are missing: the value stays.
    std::mt19937_64 rng(23);
    int checked = 0;
    for (int k = 0; k < 20000; ++k) {
        const vec3 wi(randomUpper(rng)), wo(randomUpper(rng));
        const vec3 v = t.eval(wi, wo);
        if (!(v.x > 0.0f)) continue;  // every corner missing (grazing pairs)
        ++checked;
        EXPECT_NEAR(v.y, 0.2f, 1e-6f);
    }
    EXPECT_GT(checked, 19000);
    std::fill(t.rgb.begin(), t.rgb.end(), kBrdfMissing);
    EXPECT_EQ(t.eval(vec3(0.0f, 0.0f, 1.0f), glm::normalize(vec3(0.3f, 0.0f, 1.0f))), vec3(0.0f));
}

// ---- Lambert ----------------------------------------------------------------------------------

TEST(Lambert, AlbedoIsExactAtEveryAngle) {
    const vec3 albedo(0.8f, 0.5f, 0.2f);
    BrdfTable t = makeLambert(albedo);
    EXPECT_EQ(t.bytes(), 12u);
    for (double deg : {0.0, 30.0, 60.0, 85.0}) {
        dvec3 a = directionalAlbedo(t, deg * kPi / 180.0);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], albedo[c], 1e-5 * albedo[c]) << deg;
    }
    EXPECT_EQ(t.eval(vec3(0, 0, 1), vec3(0.6f, 0, -0.8f)), vec3(0.0f));  // below the horizon
    EXPECT_FLOAT_EQ(t.eval(vec3(0, 0, 1), vec3(0.6f, 0, 0.8f)).x, float(0.8 / kPi));
}

// ---- ABC model --------------------------------------------------------------------------------

TEST(AbcModel, FitsFileAndClosedForms) {
    std::vector<AbcFit> fits = readAbcFits(scenes() / "brdf/abc_merl_fits.txt");
    EXPECT_EQ(fits.size(), 100u);
    AbcFit f = abcFit("delrin");
    EXPECT_DOUBLE_EQ(f.kd.x, 0.296617);
    EXPECT_DOUBLE_EQ(f.b, 526.069458);
    // At wi = wo = n: h = n, G = 1, D = A and F = ((n - 1) / (n + 1))^2.
    dvec3 n(0, 0, 1);
    double f0 = std::pow((f.ior - 1.0) / (f.ior + 1.0), 2.0);
    dvec3 v = evalAbc(f, n, n);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(v[c], f.kd[c] / kPi + f0 * f.a[c] / kPi, 1e-12 * v[c]);
    // Reciprocal.
    std::mt19937_64 rng(3);
    for (int k = 0; k < 10000; ++k) {
        dvec3 wi = randomUpper(rng), wo = randomUpper(rng);
        dvec3 a = evalAbc(f, wi, wo), b = evalAbc(f, wo, wi);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-12 * a[c]);
    }
}

// ---- MERL -------------------------------------------------------------------------------------

TEST(Merl, WriteReadRoundTripIsExact) {
    const AbcFit fit = abcFit("blue-acrylic");
    BrdfFunction f = [&](const dvec3& wi, const dvec3& wo) { return evalAbc(fit, wi, wo); };
    BrdfTable t = tabulate(kMerlThetaH, kMerlThetaD, kMerlPhiD, f, "abc blue-acrylic");
    EXPECT_EQ(t.bytes(), 17496000u);  // the GPU form: 90 x 90 x 180 x RGB x float
    const fs::path p1 = tmpDir() / "abc_blue_acrylic.binary";
    const fs::path p2 = tmpDir() / "abc_blue_acrylic_again.binary";
    writeMerl(p1, t);
    EXPECT_EQ(fs::file_size(p1), kMerlFileBytes);
    EXPECT_EQ(kMerlFileBytes, 34992012u);
    std::vector<char> bytes1 = readBytes(p1);
    std::int32_t dims[3];
    std::memcpy(dims, bytes1.data(), 12);
    EXPECT_EQ(dims[0], 90);
    EXPECT_EQ(dims[1], 90);
    EXPECT_EQ(dims[2], 180);

    BrdfTable back = loadMerl(p1);
    ASSERT_EQ(back.rgb.size(), t.rgb.size());
    EXPECT_EQ(std::memcmp(back.rgb.data(), t.rgb.data(), t.bytes()), 0) << "floats differ after a round trip";
    writeMerl(p2, back);
    EXPECT_TRUE(readBytes(p2) == bytes1) << "write(read(write(t))) differs from write(t)";

    // The file read with the MERL reference lookup agrees with the shared nearest lookup, except
    // where float and double rounding fall on either side of a bin edge.
    back.lookup = srbf::kBrdfLookupNearest;
    const std::vector<double> raw = readMerlRaw(p1);
    std::mt19937_64 rng(11);
    int n = 200000, differ = 0;
    double maxRelErrToModel = 0.0;
    for (int k = 0; k < n; ++k) {
        dvec3 wi = randomUpper(rng), wo = randomUpper(rng);
        dvec3 ref = merlReferenceLookup(raw, wi, wo);
        dvec3 got(back.eval(vec3(wi), vec3(wo)));
        bool same = true;
        for (int c = 0; c < 3; ++c) same = same && std::abs(ref[c] - got[c]) <= 1e-6 * std::abs(ref[c]);
        if (!same) ++differ;
    }
    std::printf("  MERL reference lookup vs shared lookup: %d of %d random pairs in another bin\n", differ, n);
    EXPECT_LT(differ, n / 1000);

    // At the cell centres the table holds the model itself.
    const srbf::BrdfTableDesc desc = t.desc();
    std::mt19937_64 pick(5);
    for (int k = 0; k < 20000; ++k) {
        std::uint32_t ih = pick() % 90, id = pick() % 90, ip = pick() % 180;
        vec3 wi, wo;
        srbf::brdfDirectionsFromHalfDiff(srbf::brdfTableCellCenter(desc, ih, id, ip), wi, wo);
        if (wi.z <= 0.0f || wo.z <= 0.0f) continue;
        dvec3 model = f(dvec3(wi), dvec3(wo));
        dvec3 got(back.eval(wi, wo));
        for (int c = 0; c < 3; ++c)
            maxRelErrToModel = std::max(maxRelErrToModel, std::abs(got[c] - model[c]) / model[c]);
    }
    EXPECT_LT(maxRelErrToModel, 1e-6);

    Reciprocity r = reciprocity(back, 200000, 21);
    std::printf("  reciprocity (MERL ABC blue-acrylic), nearest: %.2e of pairs differ, max rel diff %.3g\n",
                r.mismatchFraction, r.maxRelDiff);
    EXPECT_LT(r.mismatchFraction, 1e-3);
    // Linear: the swapped pair's coordinates differ by float rounding only (phi_d folded by pi).
    back.lookup = srbf::kBrdfLookupLinear;
    r = reciprocity(back, 200000, 21, kLinearReciprocityTolerance);
    std::printf("  reciprocity (MERL ABC blue-acrylic), linear: %.2e of pairs beyond %.0e, max rel diff %.3g\n",
                r.mismatchFraction, kLinearReciprocityTolerance, r.maxRelDiff);
    EXPECT_LT(r.mismatchFraction, 1e-3);
    fs::remove(p1);
    fs::remove(p2);
}

TEST(Merl, NegativeValuesAreMissingData) {
    BrdfTable t = tabulate(kMerlThetaH, kMerlThetaD, kMerlPhiD,
                           [](const dvec3&, const dvec3&) { return dvec3(0.1, 0.2, 0.3); }, "constant");
    const srbf::BrdfTableDesc desc = t.desc();
    const std::uint32_t ih = 40, id = 20, ip = 33;
    const std::size_t cell = (std::size_t(ih) * 90 + id) * 180 + ip;
    t.rgb[3 * cell + 1] = -0.5f;  // one channel missing
    const fs::path p = tmpDir() / "missing.binary";
    writeMerl(p, t);
    BrdfTable back = loadMerl(p);
    EXPECT_EQ(back.rgb[3 * cell + 1], -0.5f);  // kept as read
    vec3 wi, wo;
    srbf::brdfDirectionsFromHalfDiff(srbf::brdfTableCellCenter(desc, ih, id, ip), wi, wo);
    back.lookup = srbf::kBrdfLookupNearest;
    EXPECT_EQ(back.eval(wi, wo), vec3(0.0f));
    // Linear: the missing corner is left out, the neighbours' value remains.
    back.lookup = srbf::kBrdfLookupLinear;
    EXPECT_NEAR(back.eval(wi, wo).y, 0.2f, 1e-6f);
    srbf::brdfDirectionsFromHalfDiff(srbf::brdfTableCellCenter(desc, ih, id, ip + 1), wi, wo);
    back.lookup = srbf::kBrdfLookupNearest;
    EXPECT_FLOAT_EQ(back.eval(wi, wo).y, 0.2f);
    fs::remove(p);
    // Albedo of the constant 0.1 / 0.2 / 0.3 table is pi times it, less what the cells without
    // data at the horizon (centre below it) and the one missing cell take away: < 0.1%.
    for (double deg : {0.0, 60.0, 85.0}) {
        dvec3 a = directionalAlbedo(back, deg * kPi / 180.0);
        EXPECT_NEAR(a.x, 0.1 * kPi, 1e-3 * 0.1 * kPi) << deg;
        EXPECT_NEAR(a.z, 0.3 * kPi, 1e-3 * 0.3 * kPi) << deg;
    }
}

TEST(Merl, TableAlbedoMatchesTheModel) {
    // A broad lobe (delrin), so that the quadrature resolves the model as well as the table:
    // the same midpoint rule on the analytic model and on its MERL file agree to 0.2%.
    const AbcFit fit = abcFit("delrin");
    BrdfFunction f = [&](const dvec3& wi, const dvec3& wo) { return evalAbc(fit, wi, wo); };
    const fs::path p = tmpDir() / "abc_delrin.binary";
    writeMerl(p, tabulate(kMerlThetaH, kMerlThetaD, kMerlPhiD, f, "abc delrin"));
    BrdfTable t = loadMerl(p);
    fs::remove(p);
    for (double deg : {0.0, 30.0, 60.0, 80.0}) {
        dvec3 table = directionalAlbedo(t, deg * kPi / 180.0);
        dvec3 model = directionalAlbedo(f, deg * kPi / 180.0);
        std::printf("  delrin albedo at %2.0f deg: table %.5f %.5f %.5f, model %.5f %.5f %.5f\n", deg, table.x,
                    table.y, table.z, model.x, model.y, model.z);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(table[c], model[c], 2e-3 * model[c]) << deg;
    }
}

TEST(Merl, BadFilesAreClearErrors) {
    const fs::path dir = tmpDir();
    expectBrdfError([&] { loadMerl(dir / "does_not_exist.binary"); }, "does_not_exist.binary", "no such file");

    std::vector<char> buf(12 + 1000, 0);
    std::int32_t dims[3] = {90, 90, 180};
    std::memcpy(buf.data(), dims, 12);
    writeBytes(dir / "short.binary", buf.data(), buf.size());
    expectBrdfError([&] { loadMerl(dir / "short.binary"); }, "short.binary", "expected 34992012 bytes");
    expectBrdfError([&] { loadMerl(dir / "short.binary"); }, "short.binary", "got 1012");

    writeBytes(dir / "tiny.binary", buf.data(), 5);
    expectBrdfError([&] { loadMerl(dir / "tiny.binary"); }, "tiny.binary", "expected 34992012 bytes");

    std::int32_t negative[3] = {-90, 90, 180};
    std::memcpy(buf.data(), negative, 12);
    writeBytes(dir / "negative.binary", buf.data(), buf.size());
    expectBrdfError([&] { loadMerl(dir / "negative.binary"); }, "negative.binary", "invalid MERL dimensions -90x90x180");

    std::int32_t other[3] = {90, 90, 360};
    std::memcpy(buf.data(), other, 12);
    writeBytes(dir / "other.binary", buf.data(), buf.size());
    expectBrdfError([&] { loadMerl(dir / "other.binary"); }, "other.binary", "expected 90x90x180");

    // A NaN among the doubles.
    BrdfTable t = tabulate(kMerlThetaH, kMerlThetaD, kMerlPhiD,
                           [](const dvec3&, const dvec3&) { return dvec3(0.1); }, "constant");
    writeMerl(dir / "nan.binary", t);
    std::vector<char> bytes = readBytes(dir / "nan.binary");
    double nan = std::nan("");
    std::memcpy(bytes.data() + 12 + 8 * 1000, &nan, 8);
    writeBytes(dir / "nan.binary", bytes.data(), bytes.size());
    expectBrdfError([&] { loadMerl(dir / "nan.binary"); }, "nan.binary", "NaN");
    fs::remove(dir / "nan.binary");
    // Finite, but beyond float range once scaled.
    const double huge = 1e300;
    std::memcpy(bytes.data() + 12 + 8 * 1000, &huge, 8);
    writeBytes(dir / "huge.binary", bytes.data(), bytes.size());
    expectBrdfError([&] { loadMerl(dir / "huge.binary"); }, "huge.binary", "beyond the largest value accepted");
    fs::remove(dir / "huge.binary");

    // Only MERL's resolution can be written.
    expectBrdfError([&] { writeMerl(dir / "lambert.binary", makeLambert(vec3(0.5f))); }, "lambert.binary",
                    "needs 90x90x180");
    EXPECT_FALSE(fs::exists(dir / "lambert.binary"));
}

// ---- Cornell ----------------------------------------------------------------------------------

TEST(Cornell, PaperMaterialsLoadWithAlbedoBelowOne) {
    for (const char* name : {"garnet_red", "krylon_blue", "cayman", "acryl_blue"}) {
        CornellReport rep;
        const fs::path p = scenes() / "brdf" / (std::string(name) + ".brdf");
        BrdfTable t = loadCornell(p, &rep);
        EXPECT_EQ(rep.rows, 1439u) << name;
        EXPECT_EQ(t.bytes(), 17496000u);
        std::printf("  %s (%s): %zu rows, %zu RGB channels clamped at 0\n", name, rep.name.c_str(), rep.rows,
                    rep.clampedChannels);
        for (double deg : {0.0, 30.0, 60.0}) {
            dvec3 a = directionalAlbedo(t, deg * kPi / 180.0);
            std::printf("    albedo at theta_o = %2.0f deg: %.4f %.4f %.4f\n", deg, a.x, a.y, a.z);
            for (int c = 0; c < 3; ++c) {
                EXPECT_GT(a[c], 0.0) << name << " " << deg;
                EXPECT_LT(a[c], 1.0) << name << " " << deg;
            }
        }
        Reciprocity r = reciprocity(t, 100000, 31, kLinearReciprocityTolerance);
        std::printf("    reciprocity, linear: %.2e of pairs beyond %.0e, max rel diff %.3g\n", r.mismatchFraction,
                    kLinearReciprocityTolerance, r.maxRelDiff);
        EXPECT_LT(r.mismatchFraction, 1e-3);
        t.lookup = srbf::kBrdfLookupNearest;
        r = reciprocity(t, 100000, 31);
        std::printf("    reciprocity, nearest: %.2e of pairs differ, max rel diff %.3g\n", r.mismatchFraction, r.maxRelDiff);
        EXPECT_LT(r.mismatchFraction, 1e-3);
    }
}

TEST(Cornell, TableFollowsTheMeasurements) {
    const fs::path p = scenes() / "brdf/garnet_red.brdf";
    std::vector<CornellSample> samples = readCornellSamples(p);
    ASSERT_EQ(samples.size(), 1439u);
    // Rows in file order: the first one's angles.
    EXPECT_NEAR(samples[0].thetaI, 0.872665, 1e-12);
    EXPECT_NEAR(samples[0].thetaS, 0.573513, 1e-12);
    const CornellInterpolator interp(samples);
    BrdfTable t = loadCornell(p);
    // The table, looked up at each measured configuration, stays within 10% of the measured
    // luminance for most rows (the interpolant equals the data at the samples; the lookup is
    // the nearest bin's centre, a little away from them).
    std::vector<double> rel;
    for (const CornellSample& s : samples) {
        dvec3 wi(std::sin(s.thetaI) * std::cos(s.phiI), std::sin(s.thetaI) * std::sin(s.phiI), std::cos(s.thetaI));
        dvec3 wo(std::sin(s.thetaS) * std::cos(s.phiS), std::sin(s.thetaS) * std::sin(s.phiS), std::cos(s.thetaS));
        if (wi.z < 0.2 || wo.z < 0.2) continue;  // grazing rows reach into cells without data
        double lum = 0.2126 * s.rgb.x + 0.7152 * s.rgb.y + 0.0722 * s.rgb.z;
        dvec3 v(t.eval(vec3(wi), vec3(wo)));
        double got = 0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z;
        rel.push_back(std::abs(got - lum) / lum);
    }
    std::sort(rel.begin(), rel.end());
    double median = rel[rel.size() / 2];
    double p90 = rel[rel.size() * 9 / 10];
    std::printf("  garnet_red, table vs %zu measured rows: median rel. error %.3f, 90th percentile %.3f\n",
                rel.size(), median, p90);
    EXPECT_LT(median, 0.10);
    // Reciprocity of the interpolator itself: exact (Marschner's coordinates are symmetric).
    std::mt19937_64 rng(17);
    for (int k = 0; k < 1000; ++k) {
        dvec3 wi = randomUpper(rng), wo = randomUpper(rng);
        dvec3 a = interp.eval(wi, wo), b = interp.eval(wo, wi);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], b[c], 1e-9 * std::max(a[c], 1e-12));
    }
}

// pbrt-v2's IrregIsotropicBRDF lookup, the scheme loadCornell used before (Gaussian weights
// exp(-100 d^2) in Marschner's coordinates within r^2 = 0.001 doubled until >= 3 samples),
// by brute force, skipping samples within exclude2 of the query: the leave-one-out baseline.
namespace {

dvec3 marschnerPoint(const dvec3& wi, const dvec3& wo) {
    const double sinI = std::hypot(wi.x, wi.y), sinO = std::hypot(wo.x, wo.y);
    double dPhi = 0.0;
    if (sinI > 0.0 && sinO > 0.0)
        dPhi = std::acos(std::clamp((wi.x * wo.x + wi.y * wo.y) / (sinI * sinO), -1.0, 1.0));
    return {sinI * sinO, dPhi / kPi, wi.z * wo.z};
}
dvec3 sampleDir(double theta, double phi) {
    return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}
dvec3 pbrtV2Lookup(const std::vector<dvec3>& m, const std::vector<CornellSample>& samples, const dvec3& q,
                   double exclude2) {
    std::vector<double> d2(m.size());
    std::vector<double> sorted;
    for (std::size_t k = 0; k < m.size(); ++k) {
        const dvec3 d = m[k] - q;
        d2[k] = glm::dot(d, d);
        if (d2[k] > exclude2) sorted.push_back(d2[k]);
    }
    std::sort(sorted.begin(), sorted.end());
    const double needed = sorted[std::min<std::size_t>(2, sorted.size() - 1)];
    double r2 = 0.001;
    while (needed > r2 && r2 <= 1.5) r2 *= 2.0;
    dvec3 sum(0.0);
    double sumW = 0.0;
    for (std::size_t k = 0; k < m.size(); ++k) {
        if (d2[k] <= exclude2 || d2[k] > r2) continue;
        const double w = std::exp(-100.0 * d2[k]);
        sum += w * samples[k].rgb;
        sumW += w;
    }
    return sumW > 0.0 ? sum / sumW : dvec3(0.0);
}

}  // namespace

TEST(Cornell, TableReproducesTheMeasurementsAndPredictsHeldOutOnesNoWorse) {
    // The metric of Table 1 (fit::brdfRelativeError on the measured configurations, relative
    // RMS of rho * cos): loadCornell's table looked up at the measured configurations is within
    // 5% of the data (measured 4.0/1.3/1.0/0.3%; pbrt-v2's kernel was at 77/57/67/76%), and
    // the interpolant predicts each configuration from the others (leave-one-out) no worse
    // than pbrt-v2's scheme does (measured 1.061/0.739/0.881/1.001 against
    // 1.093/0.771/0.902/1.016). Every cell is finite and non-negative or kBrdfMissing.
    for (const char* name : {"acryl_blue", "garnet_red", "krylon_blue", "cayman"}) {
        const fs::path p = scenes() / "brdf" / (std::string(name) + ".brdf");
        const std::vector<CornellSample> samples = readCornellSamples(p);
        const srbf::fit::BrdfFitData data = srbf::fit::makeMeasuredBrdfFitData(samples, p.string());
        BrdfTable t = loadCornell(p);
        t.lookup = srbf::kBrdfLookupNearest;  // the cells themselves
        std::size_t bad = 0;
        for (float v : t.rgb) bad += !(std::isfinite(v) && (v >= 0.0f || v == kBrdfMissing));
        EXPECT_EQ(bad, 0u) << name;
        const double atSamples = srbf::fit::brdfRelativeError(data, [&](int b, std::size_t i) {
            const vec3 wi = data.grid.dir[i];
            return dvec3(t.eval(wi, data.wo[std::size_t(b)])) * double(wi.z);
        });
        const CornellInterpolator interp(samples);
        std::vector<dvec3> m;
        for (const CornellSample& s : samples)
            m.push_back(marschnerPoint(sampleDir(s.thetaI, s.phiI), sampleDir(s.thetaS, s.phiS)));
        constexpr double kExclude2 = 1e-9;  // the queried configuration only (neighbours >= 4.5e-3 away)
        const double loo = srbf::fit::brdfRelativeError(data, [&](int b, std::size_t i) {
            const dvec3 wi(data.grid.dir[i]);
            return interp.eval(wi, dvec3(data.wo[std::size_t(b)]), kExclude2) * wi.z;
        });
        const double looPbrt = srbf::fit::brdfRelativeError(data, [&](int b, std::size_t i) {
            const dvec3 wi(data.grid.dir[i]);
            return pbrtV2Lookup(m, samples, marschnerPoint(wi, dvec3(data.wo[std::size_t(b)])), kExclude2) * wi.z;
        });
        std::printf("  %s: table at the measurements %.4f; leave-one-out %.4f (pbrt-v2 kernel %.4f)\n", name,
                    atSamples, loo, looPbrt);
        EXPECT_LT(atSamples, 0.05) << name;
        EXPECT_LE(loo, looPbrt) << name;
    }
}

TEST(Cornell, LinearLookupFollowsTheInterpolantBetweenCells) {
    // The table stands for the interpolant (CornellInterpolator) everywhere, not only at cell
    // centres: relative RMS of luminance rho * cos over pairs uniform in solid angle (measured:
    // linear 0.058/0.026/0.027/0.028, nearest 0.145/0.130/0.130/0.133).
    for (const char* name : {"acryl_blue", "garnet_red", "krylon_blue", "cayman"}) {
        const fs::path p = scenes() / "brdf" / (std::string(name) + ".brdf");
        const CornellInterpolator interp(readCornellSamples(p));
        BrdfTable t = loadCornell(p);
        double err[2] = {0.0, 0.0}, ref2 = 0.0;
        std::mt19937_64 rng(29);
        for (int k = 0; k < 50000; ++k) {
            const dvec3 wi = randomUpper(rng), wo = randomUpper(rng);
            const double r = double(srbf::luminance(vec3(interp.eval(wi, wo)))) * wi.z;
            ref2 += r * r;
            for (int mode = 0; mode < 2; ++mode) {
                t.lookup = mode == 0 ? srbf::kBrdfLookupLinear : srbf::kBrdfLookupNearest;
                const double v = double(srbf::luminance(t.eval(vec3(wi), vec3(wo)))) * wi.z;
                err[mode] += (v - r) * (v - r);
            }
        }
        const double linear = std::sqrt(err[0] / ref2), nearest = std::sqrt(err[1] / ref2);
        std::printf("  %s: relative RMS linear %.4f, nearest %.4f\n", name, linear, nearest);
        EXPECT_LT(linear, 0.08) << name;
        EXPECT_LT(linear, 0.5 * nearest) << name;
    }
}

TEST(Cornell, BadFilesAreClearErrors) {
    const fs::path dir = tmpDir();
    const std::vector<char> good = readBytes(scenes() / "brdf/garnet_red.brdf");
    expectBrdfError([&] { loadCornell(dir / "missing.brdf"); }, "missing.brdf", "no such file");

    // Truncated in the middle of a row.
    std::size_t cut = good.size() * 3 / 5;
    while (good[cut] == '\n' || good[cut - 1] == '\n') ++cut;
    writeBytes(dir / "truncated.brdf", good.data(), cut);
    expectBrdfError([&] { readCornellSamples(dir / "truncated.brdf"); }, "truncated.brdf", "truncated file?");

    // Truncated inside the header.
    writeBytes(dir / "header_only.brdf", good.data(), 200);
    expectBrdfError([&] { readCornellSamples(dir / "header_only.brdf"); }, "header_only.brdf", "truncated file?");

    // A NaN in a row.
    std::string text(good.begin(), good.end());
    std::size_t row = text.find("0.698132 0.000000 0.427512");
    ASSERT_NE(row, std::string::npos);
    std::size_t value = text.find("0.013516", row);
    ASSERT_NE(value, std::string::npos);
    std::string nanText = text;
    nanText.replace(value, 8, "nan");
    writeBytes(dir / "nan_row.brdf", nanText.data(), nanText.size());
    expectBrdfError([&] { readCornellSamples(dir / "nan_row.brdf"); }, "nan_row.brdf", "NaN");

    // Finite as a double, beyond float range: refused at load, not left to overflow the render.
    std::string huge = text;
    huge.replace(value, 8, "1e39");
    writeBytes(dir / "huge.brdf", huge.data(), huge.size());
    expectBrdfError([&] { readCornellSamples(dir / "huge.brdf"); }, "huge.brdf", "beyond the largest accepted");

    const fs::path fifo = dir / "fifo.brdf";
    fs::remove(fifo);
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    expectBrdfError([&] { readCornellSamples(fifo); }, "fifo.brdf", "not a regular file");
    fs::remove(fifo);

    std::string garbage = text;
    garbage.replace(value, 8, "0.01x");
    writeBytes(dir / "garbage.brdf", garbage.data(), garbage.size());
    expectBrdfError([&] { readCornellSamples(dir / "garbage.brdf"); }, "garbage.brdf", "not a number");

    std::string angle = text;
    angle.replace(row, 8, "2.500000");
    writeBytes(dir / "angle.brdf", angle.data(), angle.size());
    expectBrdfError([&] { readCornellSamples(dir / "angle.brdf"); }, "angle.brdf", "outside [0, pi/2]");

    std::string wls = text;
    std::size_t w = wls.find("400 410");
    ASSERT_NE(w, std::string::npos);
    wls.replace(w, 3, "405");
    writeBytes(dir / "wavelengths.brdf", wls.data(), wls.size());
    expectBrdfError([&] { readCornellSamples(dir / "wavelengths.brdf"); }, "wavelengths.brdf", "expected 400..700");
}
