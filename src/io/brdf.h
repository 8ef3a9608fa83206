#pragma once
// Measured isotropic BRDFs: Cornell .brdf (spectral, scattered samples), MERL .binary (dense),
// RGL .bsdf (io/rgl_bsdf.h) and Lambert, all turned into one in-memory form, a dense RGB table in half/difference angles
// that the GPU kernels and the CPU reference evaluate with the same code
// (shaders/lib/brdf_table.glsl). Also a MERL writer and the ABC analytic model of the MERL
// fits, so that tests can make MERL files from a known function.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "lib/brdf_table.glsl"

namespace srbf::io {

// Bad input: the message names the file and what is wrong with it.
class BrdfError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// MERL's resolution (theta_h, theta_d, phi_d).
inline constexpr std::uint32_t kMerlThetaH = 90;
inline constexpr std::uint32_t kMerlThetaD = 90;
inline constexpr std::uint32_t kMerlPhiD = 180;
// MERL's per-channel scales: stored double * scale = BRDF value in 1/sr.
inline constexpr double kMerlScale[3] = {1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0};
// Bytes of a MERL file: 3 int32 dimensions, then 3 planes of doubles.
inline constexpr std::uint64_t kMerlFileBytes =
    12ull + 3ull * 8ull * kMerlThetaH * kMerlThetaD * kMerlPhiD;

// Value of a cell without data (below the horizon at the cell centre, or missing in a MERL
// file, which may hold other negative values: any negative channel means missing).
inline constexpr float kBrdfMissing = -1.0f;

// The one in-memory form. Layout and lookup: shaders/lib/brdf_table.glsl. rgb holds
// 3 floats per cell (interleaved), cell (ih, id, ip) at ((ih * nThetaD + id) * nPhiD + ip).
// The GPU form is these floats as they are: 12 bytes a cell, so 17,496,000 bytes (16.7 MiB)
// at MERL's 90 x 90 x 180 and 12 bytes for Lambert.
struct BrdfTable {
    std::uint32_t nThetaH = 0;
    std::uint32_t nThetaD = 0;
    std::uint32_t nPhiD = 0;
    std::vector<float> rgb;
    std::string source;  // file or model it came from, for messages
    // How eval (and so the fits and sampling distributions made from it) and the kernels look it
    // up: kBrdfLookup* (brdf_table.glsl). Not part of the data (hashBrdfTable).
    std::uint32_t lookup = kBrdfLookupLinear;

    std::size_t cells() const { return std::size_t(nThetaH) * nThetaD * nPhiD; }
    std::size_t bytes() const { return rgb.size() * sizeof(float); }
    BrdfTableDesc desc(std::uint32_t base = 0) const { return {nThetaH, nThetaD, nPhiD, base, lookup}; }
    // f_r(wi, wo) in 1/sr, local frame (z = normal): the shared brdfTableEval.
    glm::vec3 eval(glm::vec3 wi, glm::vec3 wo) const {
        return brdfTableEval(std::span<const float>(rgb), desc(), wi, wo);
    }
};

// A BRDF as a function of (wi, wo) in the local frame, for tabulation and quadrature.
using BrdfFunction = std::function<glm::dvec3(const glm::dvec3& wi, const glm::dvec3& wo)>;

// Evaluates f at every cell centre (brdfTableCellCenter); cells whose centre has wi or wo
// at or below the horizon get kBrdfMissing.
BrdfTable tabulate(std::uint32_t nThetaH, std::uint32_t nThetaD, std::uint32_t nPhiD,
                   const BrdfFunction& f, std::string source);

// ---- MERL ----------------------------------------------------------------------------------
// Reads a MERL .binary: int32 dimensions (90, 90, 180), then the red, green and blue planes
// of doubles (phi_d fastest, then theta_d, then theta_h), times kMerlScale. Little-endian, as
// the files are. Negative values are missing data and are kept (they evaluate to 0).
// Throws BrdfError on a missing file, other dimensions, a size other than kMerlFileBytes,
// or a NaN/Inf value.
BrdfTable loadMerl(const std::filesystem::path& path);

// Writes a 90 x 90 x 180 table as MERL .binary (atomically: temporary name, then rename).
// Each double is float / scale, so loadMerl gives back the same floats bit for bit, and
// write(load(write(t))) is byte-identical to write(t).
void writeMerl(const std::filesystem::path& path, const BrdfTable& table);

// ---- Cornell -------------------------------------------------------------------------------
// Spectral reflectance at 400, 410, ..., 700 nm to linear sRGB: reflectance under CIE D65,
// CIE 1931 2-degree matching functions, IEC 61966-2-1 XYZ-to-sRGB matrix, then a per-channel
// white balance so that a flat spectrum of 1 maps to exactly (1, 1, 1) (the 10 nm, 400-700 nm
// sums leave D65 white about 1% off (1, 1, 1) before it). Linear: the same weights apply to
// BRDF values. May return negative channels for colours outside the sRGB gamut.
//
// SpectrumToRgb::PbrtV2 is pbrt-v2's conversion instead (RGBSpectrum::FromSampled, as its
// MeasuredMaterial reads these files): an equal-energy illuminant, its sRGB matrix, no white
// balance, so a flat spectrum of 1 maps to (1.2049, 0.9482, 0.9093); for comparing with
// pbrt-v2 and the paper's era.
inline constexpr int kCornellWavelengths = 31;
enum class SpectrumToRgb { Balanced, PbrtV2 };
glm::dvec3 spectrumToRgb(std::span<const double, kCornellWavelengths> values,
                         SpectrumToRgb mode = SpectrumToRgb::Balanced);

// The tables used (exposed for tests): CIE 1931 2-degree x, y, z and CIE D65 at 400..700/10.
struct CieTables {
    double x[kCornellWavelengths];
    double y[kCornellWavelengths];
    double z[kCornellWavelengths];
    double d65[kCornellWavelengths];
};
const CieTables& cieTables();

// One measurement row, converted to RGB (negative channels clamped to 0).
struct CornellSample {
    double thetaI, phiI, thetaS, phiS;  // radians, both directions pointing away
    glm::dvec3 rgb;                     // BRDF, 1/sr
};

struct CornellReport {
    std::string name;             // header comment lines, joined
    std::size_t rows = 0;
    std::size_t clampedChannels = 0;  // RGB channels < 0 after the conversion, set to 0
};

// Reads a Cornell .brdf: '#' comment lines, the number of wavelengths (31), the wavelengths
// (400..700 by 10), then rows of theta_i phi_i theta_s phi_s and 31 values. Throws BrdfError
// naming the file and line on a missing file, a row of the wrong length (truncated file),
// a non-number, NaN/Inf, angles out of range, other wavelengths, or no rows at all.
std::vector<CornellSample> readCornellSamples(const std::filesystem::path& path,
                                              CornellReport* report = nullptr,
                                              SpectrumToRgb mode = SpectrumToRgb::Balanced);

// Interpolation of scattered isotropic samples. Each sample becomes a point in Marschner's
// parameterisation, as in pbrt-v2's IrregIsotropicBRDF,
//   (sin theta_i sin theta_o, |phi_i - phi_o| / pi, cos theta_i cos theta_o),
// which is unchanged by swapping wi and wo (so every sample serves its reciprocal
// configuration too) and by mirroring phi. A query is the modified Shepard (inverse-distance)
// interpolant of its K = kNeighbors nearest samples there,
//   sum w_k v_k / sum w_k,  w_k = ((R - d_k) / (R d_k))^2,
// R the distance of the (K+1)-th nearest sample (2 x the farthest's if there are K or fewer):
// a convex combination (non-negative and finite), continuous (a sample enters or leaves the
// neighbour set with weight 0), with zero slope at each sample, and equal to the data at a
// measured configuration (the mean where samples coincide exactly).
//
// Why (measured on the four paper materials, scenes/brdf/; metric: fit::brdfRelativeError of
// rho * cos on fit::makeMeasuredBrdfFitData, i.e. the relative RMS over the 1,439 measured
// configurations; "at samples" is loadCornell's 90 x 90 x 180 table looked up there, "LOO"
// predicts each configuration from the others (eval with exclude2), here and in the old one):
//
//   material      at samples: old   new    LOO: old   new    load s: old  new
//   acryl_blue          77.1%  4.0%         1.093  1.061           0.40  0.44
//   garnet_red          57.2%  1.3%         0.771  0.739           0.36  0.38
//   krylon_blue         66.6%  1.0%         0.902  0.881           0.35  0.39
//   cayman              75.9%  0.3%         1.016  1.001           0.38  0.38
//
// (load: the whole loadCornell, 2-core development machine, second of two runs; the first
// runs varied 0.4-0.85 s for both.) The interpolant itself is exact at the samples; what
// remains at them is the table's nearest-cell lookup (1 degree cells in theta_d and phi_d).
// Distinct samples are at least 4.5e-3 apart in these coordinates (reciprocal pairs are not
// measured at exactly the same point), so leave-one-out with exclude2 = 1e-9 removes only
// the queried configuration.
//
// "old" is pbrt-v2's scheme, used until this change: Gaussian weights exp(-100 d^2) within
// r^2 = 0.001 doubled until >= 3 samples. Its kernel is as wide as the sample spacing, so
// every peak sample was averaged with much darker neighbours, and its neighbour set jumps
// where the doubled radius changes, which shows as steps in rho * cos around the mirror
// direction. A narrower Gaussian also reproduces the samples (exp(-3000 d^2) over all samples:
// the interpolant itself 4.6/3.6/3.5/0.5% from them, LOO 1.075/0.716/0.867/1.001), but
// between samples it is close to nearest-neighbour: flat plateaus with steps between them.
// Shepard with K = 4, 8, 16, 32 (exponent 2) and K = 16 with exponent 1 or 3 differ in LOO
// by at most 0.06 (K = 8, exponent 2 is within 0.03 of the best on each material); exponent 2
// has zero slope at the samples, so the nearest-cell lookup next to a sample still returns
// about its value. No scheme predicts held-out peak samples (LOO ~1 for acryl and cayman with
// all of them): the rings do not resolve the peaks. A residual-correction pass was not tried,
// because LOO leaves nothing for it to gain.
class CornellInterpolator {
public:
    static constexpr int kNeighbors = 8;
    explicit CornellInterpolator(std::vector<CornellSample> samples);
    // Samples within squared Marschner distance exclude2 of the query are ignored (< 0: none;
    // 1e-9 leaves out just the sample(s) at a queried measured configuration: leave-one-out).
    glm::dvec3 eval(const glm::dvec3& wi, const glm::dvec3& wo, double exclude2 = -1.0) const;
    std::size_t size() const { return v_.size(); }

private:
    std::vector<double> x_, y_, z_;  // Marschner coordinates, sorted by x, one entry per sample
    std::vector<glm::dvec3> v_;
};

// Reads a Cornell file and resamples it into a dense table (default MERL's resolution) by
// CornellInterpolator at the cell centres; cells whose centre lies below the horizon are
// kBrdfMissing. nPhiD must be even (the mirror symmetry phi_d -> pi - phi_d halves the work).
BrdfTable loadCornell(const std::filesystem::path& path, CornellReport* report = nullptr,
                      std::uint32_t nThetaH = kMerlThetaH, std::uint32_t nThetaD = kMerlThetaD,
                      std::uint32_t nPhiD = kMerlPhiD, SpectrumToRgb mode = SpectrumToRgb::Balanced);

// ---- Any measured file ---------------------------------------------------------------------
// Reads a measured BRDF as a table, by its extension (any case): .brdf (Cornell, loadCornell),
// .binary (MERL, loadMerl) or .bsdf (RGL, loadRgl in io/rgl_bsdf.h). Throws BrdfError naming
// the file, for an unknown extension too. `mode` applies to Cornell files (the spectral ones).
BrdfTable loadMeasured(const std::filesystem::path& path, SpectrumToRgb mode = SpectrumToRgb::Balanced);
// The extension loadMeasured goes by, lower case (".brdf", ".binary", ".bsdf", ...).
std::string measuredExtension(const std::filesystem::path& path);

// ---- Lambert -------------------------------------------------------------------------------
// albedo / pi everywhere: a 1 x 1 x 1 table.
BrdfTable makeLambert(glm::vec3 albedo);

// ---- Albedo --------------------------------------------------------------------------------
// Directional albedo rho(theta_o) = integral over the hemisphere of f(wi, wo) cos theta_i
// d(wi), wo = (sin theta_o, 0, cos theta_o): midpoint rule in theta_i (nTheta) and phi_i
// (nPhi). Exact to ~1e-6 relative for Lambert; for a table, the bins are resolved as long as
// the steps are finer than them (defaults: 0.18 and 0.7 degrees).
glm::dvec3 directionalAlbedo(const BrdfFunction& f, double thetaO, int nTheta = 512,
                             int nPhi = 512);
glm::dvec3 directionalAlbedo(const BrdfTable& table, double thetaO, int nTheta = 512,
                             int nPhi = 512);

// ---- ABC model of the MERL fits (Low et al. 2012, parameters from dj_brdf) -----------------
// f = kd / pi + F(cos theta_d; ior) D(h) G / (pi cos theta_i cos theta_o),
// D = A / (1 + B (1 - cos theta_h))^C per channel, F the unpolarised dielectric Fresnel
// factor, G = min(1, 2 cos theta_h cos theta_i / cos theta_d, 2 cos theta_h cos theta_o /
// cos theta_d) (Cook-Torrance). Reciprocal and isotropic.
struct AbcFit {
    std::string name;
    glm::dvec3 kd{0.0};
    glm::dvec3 a{0.0};
    double b = 0.0;
    double c = 0.0;
    double ior = 1.5;
};
// Reads abc_merl_fits.txt: lines `{ "name", {kd}, {A}, B, C, ior },`.
std::vector<AbcFit> readAbcFits(const std::filesystem::path& path);
glm::dvec3 evalAbc(const AbcFit& fit, const glm::dvec3& wi, const glm::dvec3& wo);

}  // namespace srbf::io
