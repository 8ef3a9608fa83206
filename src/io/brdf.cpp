#include "io/brdf.h"

#include "io/rgl_bsdf.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <string_view>

#include "io/atomic_file.h"
#include "io/files.h"

namespace srbf::io {

namespace {
constexpr std::uintmax_t kMaxTextBytes = 256u << 20;  // Cornell and fit files are a few MB
}  // namespace

namespace {

constexpr double kPiD = 3.14159265358979323846;

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
    throw BrdfError(path.string() + ": " + what);
}

std::vector<char> readWholeFile(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary | std::ios::ate);
    if (!in) fail(path, "cannot open file");
    const std::streamoff size = in.tellg();
    if (size < 0) fail(path, "cannot determine the file size");
    std::vector<char> bytes(static_cast<std::size_t>(size));
    in.seekg(0);
    if (!in.read(bytes.data(), size)) fail(path, "read error");
    return bytes;
}

// ---- colour ---------------------------------------------------------------------------------

// CIE 1931 2-degree standard observer and CIE D65, 400..700 nm by 10 nm (CIE 018:2019 /
// ISO 11664-1 and ISO 11664-2 tabulations; the 10 nm entries are the 5 nm table's every
// other entry, y(550) = 0.994950, y(560) = 0.995000).
constexpr CieTables kCie = {
    {0.014310, 0.043510, 0.134380, 0.283900, 0.348280, 0.336200, 0.290800, 0.195360,
     0.095640, 0.032010, 0.004900, 0.009300, 0.063270, 0.165500, 0.290400, 0.433450,
     0.594500, 0.762100, 0.916300, 1.026300, 1.062200, 1.002600, 0.854450, 0.642400,
     0.447900, 0.283500, 0.164900, 0.087400, 0.046770, 0.022700, 0.011359},
    {0.000396, 0.001210, 0.004000, 0.011600, 0.023000, 0.038000, 0.060000, 0.090980,
     0.139020, 0.208020, 0.323000, 0.503000, 0.710000, 0.862000, 0.954000, 0.994950,
     0.995000, 0.952000, 0.870000, 0.757000, 0.631000, 0.503000, 0.381000, 0.265000,
     0.175000, 0.107000, 0.061000, 0.032000, 0.017000, 0.008210, 0.004102},
    {0.067850, 0.207400, 0.645600, 1.385600, 1.747060, 1.772110, 1.669200, 1.287640,
     0.812950, 0.465180, 0.272000, 0.158200, 0.078250, 0.042160, 0.020300, 0.008750,
     0.003900, 0.002100, 0.001650, 0.001100, 0.000800, 0.000340, 0.000190, 0.000050,
     0.000020, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000},
    {82.7549, 91.4860, 93.4318, 86.6823, 104.865, 117.008, 117.812, 114.861, 115.923,
     108.811, 109.354, 107.802, 104.790, 107.689, 104.405, 104.046, 100.000, 96.3342,
     95.7880, 88.6856, 90.0062, 89.5991, 87.6987, 83.2886, 83.6992, 80.0268, 80.2146,
     82.2778, 78.2842, 69.7213, 71.6091},
};

// XYZ -> linear sRGB (IEC 61966-2-1, D65 white).
constexpr double kXyzToSrgb[3][3] = {
    {3.2404542, -1.5371385, -0.4985314},
    {-0.9692660, 1.8760108, 0.0415560},
    {0.0556434, -0.2040259, 1.0572252},
};

// rgb_c = sum_l w[c][l] * value_l: reflectance under D65, to XYZ (normalised to Y = 1 for a
// perfect white), to sRGB, then white-balanced so that value_l == 1 gives (1, 1, 1).
struct SpectralWeights {
    double w[3][kCornellWavelengths];
    SpectralWeights() {
        double norm = 0.0;
        for (int l = 0; l < kCornellWavelengths; ++l) norm += kCie.y[l] * kCie.d65[l];
        for (int c = 0; c < 3; ++c) {
            double sum = 0.0;
            for (int l = 0; l < kCornellWavelengths; ++l) {
                double e = kCie.d65[l] / norm;
                w[c][l] = (kXyzToSrgb[c][0] * kCie.x[l] + kXyzToSrgb[c][1] * kCie.y[l] +
                           kXyzToSrgb[c][2] * kCie.z[l]) * e;
                sum += w[c][l];
            }
            for (int l = 0; l < kCornellWavelengths; ++l) w[c][l] /= sum;
        }
    }
};

const SpectralWeights& spectralWeights() {
    static const SpectralWeights weights;
    return weights;
}

// CIE 1931 2-degree colour matching functions x, y, z at 360, 365, ..., 830 nm (CIE 015; the
// 10 nm table above is every other entry of these from 400 to 700 nm).
constexpr int kCie5nmCount = 95;
constexpr double kCie5nm[3][kCie5nmCount] = {
    {0.0001299, 0.0002321, 0.0004149, 0.0007416, 0.001368, 0.002236, 0.004243, 0.00765,
     0.01431, 0.02319, 0.04351, 0.07763, 0.13438, 0.21477, 0.2839, 0.3285,
     0.34828, 0.34806, 0.3362, 0.3187, 0.2908, 0.2511, 0.19536, 0.1421,
     0.09564, 0.05795001, 0.03201, 0.0147, 0.0049, 0.0024, 0.0093, 0.0291,
     0.06327, 0.1096, 0.1655, 0.2257499, 0.2904, 0.3597, 0.4334499, 0.5120501,
     0.5945, 0.6784, 0.7621, 0.8425, 0.9163, 0.9786, 1.0263, 1.0567,
     1.0622, 1.0456, 1.0026, 0.9384, 0.8544499, 0.7514, 0.6424, 0.5419,
     0.4479, 0.3608, 0.2835, 0.2187, 0.1649, 0.1212, 0.0874, 0.0636,
     0.04677, 0.0329, 0.0227, 0.01584, 0.01135916, 0.008110916, 0.005790346, 0.004109457,
     0.002899327, 0.00204919, 0.001439971, 0.0009999493, 0.0006900786, 0.0004760213, 0.0003323011, 0.0002348261,
     0.0001661505, 0.000117413, 8.307527e-05, 5.870652e-05, 4.150994e-05, 2.935326e-05, 2.067383e-05, 1.455977e-05,
     1.025398e-05, 7.221456e-06, 5.085868e-06, 3.581652e-06, 2.522525e-06, 1.776509e-06, 1.251141e-06},
    {3.917e-06, 6.965e-06, 1.239e-05, 2.202e-05, 3.9e-05, 6.4e-05, 0.00012, 0.000217,
     0.000396, 0.00064, 0.00121, 0.00218, 0.004, 0.0073, 0.0116, 0.01684,
     0.023, 0.0298, 0.038, 0.048, 0.06, 0.0739, 0.09098, 0.1126,
     0.13902, 0.1693, 0.20802, 0.2586, 0.323, 0.4073, 0.503, 0.6082,
     0.71, 0.7932, 0.862, 0.9148501, 0.954, 0.9803, 0.9949501, 1.0,
     0.995, 0.9786, 0.952, 0.9154, 0.87, 0.8163, 0.757, 0.6949,
     0.631, 0.5668, 0.503, 0.4412, 0.381, 0.321, 0.265, 0.217,
     0.175, 0.1382, 0.107, 0.0816, 0.061, 0.04458, 0.032, 0.0232,
     0.017, 0.01192, 0.00821, 0.005723, 0.004102, 0.002929, 0.002091, 0.001484,
     0.001047, 0.00074, 0.00052, 0.0003611, 0.0002492, 0.0001719, 0.00012, 8.48e-05,
     6e-05, 4.24e-05, 3e-05, 2.12e-05, 1.499e-05, 1.06e-05, 7.4657e-06, 5.2578e-06,
     3.7029e-06, 2.6078e-06, 1.8366e-06, 1.2934e-06, 9.1093e-07, 6.4153e-07, 4.5181e-07},
    {0.0006061, 0.001086, 0.001946, 0.003486, 0.006450001, 0.01054999, 0.02005001, 0.03621,
     0.06785001, 0.1102, 0.2074, 0.3713, 0.6456, 1.0390501, 1.3856, 1.62296,
     1.74706, 1.7826, 1.77211, 1.7441, 1.6692, 1.5281, 1.28764, 1.0419,
     0.8129501, 0.6162, 0.46518, 0.3533, 0.272, 0.2123, 0.1582, 0.1117,
     0.07824999, 0.05725001, 0.04216, 0.02984, 0.0203, 0.0134, 0.008749999, 0.005749999,
     0.0039, 0.002749999, 0.0021, 0.0018, 0.001650001, 0.0014, 0.0011, 0.001,
     0.0008, 0.0006, 0.00034, 0.00024, 0.00019, 0.0001, 4.999999e-05, 3e-05,
     2e-05, 1e-05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
     0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
     0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
     0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
     0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
};

// pbrt-v2's XYZToRGB (its sRGB matrix, no chromatic adaptation).
constexpr double kPbrtV2XyzToRgb[3][3] = {
    {3.240479, -1.537150, -0.498535},
    {-0.969256, 1.875991, 0.041556},
    {0.055648, -0.204043, 1.057311},
};

// rgb_c = sum_l w[c][l] * value_l as pbrt-v2's RGBSpectrum::FromSampled computes it: the 31
// samples interpolated linearly (held at the end values outside 400-700 nm), summed against
// the matching functions over 360-830 nm, divided by the sum of y (an equal-energy
// illuminant), then kPbrtV2XyzToRgb. pbrt-v2 sums at 1 nm, these at 5 nm (a flat spectrum:
// 1.2049, 0.9482, 0.9093).
struct PbrtV2Weights {
    double w[3][kCornellWavelengths] = {};
    PbrtV2Weights() {
        double xyz[3][kCornellWavelengths] = {};
        double sumY = 0.0;
        for (int j = 0; j < kCie5nmCount; ++j) sumY += kCie5nm[1][j];
        for (int j = 0; j < kCie5nmCount; ++j) {
            const double t = std::clamp((360.0 + 5.0 * j - 400.0) / 10.0, 0.0, double(kCornellWavelengths - 1));
            const int k = std::min(int(t), kCornellWavelengths - 2);
            const double f = t - k;
            for (int c = 0; c < 3; ++c) {
                xyz[c][k] += (1.0 - f) * kCie5nm[c][j] / sumY;
                xyz[c][k + 1] += f * kCie5nm[c][j] / sumY;
            }
        }
        for (int c = 0; c < 3; ++c)
            for (int l = 0; l < kCornellWavelengths; ++l)
                for (int i = 0; i < 3; ++i) w[c][l] += kPbrtV2XyzToRgb[c][i] * xyz[i][l];
    }
};

const PbrtV2Weights& pbrtV2Weights() {
    static const PbrtV2Weights weights;
    return weights;
}

// ---- text parsing ---------------------------------------------------------------------------

std::vector<std::string_view> splitWhitespace(std::string_view s) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
        std::size_t j = i;
        while (j < s.size() && !std::isspace(static_cast<unsigned char>(s[j]))) ++j;
        if (j > i) out.push_back(s.substr(i, j - i));
        i = j;
    }
    return out;
}

double parseNumber(const std::filesystem::path& path, std::size_t line, std::string_view token) {
    double v = 0.0;
    const char* end = token.data() + token.size();
    auto [ptr, ec] = std::from_chars(token.data(), end, v);
    if (ec != std::errc() || ptr != end)
        fail(path, "line " + std::to_string(line) + ": '" + std::string(token) + "' is not a number");
    if (!std::isfinite(v))
        fail(path, "line " + std::to_string(line) + ": non-finite value '" + std::string(token) + "' (NaN/Inf)");
    if (std::abs(v) > kMaxInputValue)
        fail(path, "line " + std::to_string(line) + ": value '" + std::string(token) +
                       "' beyond the largest accepted (1e20)");
    return v;
}

double sqrDiff(double a, double b) { return (a - b) * (a - b); }

// Marschner's parameterisation of an isotropic configuration (pbrt-v2's BRDFRemap).
glm::dvec3 marschner(double sinI, double cosI, double sinO, double cosO, double dPhi) {
    double d = std::fmod(std::abs(dPhi), 2.0 * kPiD);
    if (d > kPiD) d = 2.0 * kPiD - d;
    return {sinI * sinO, d / kPiD, cosI * cosO};
}

}  // namespace

// ---- tables -----------------------------------------------------------------------------------

BrdfTable tabulate(std::uint32_t nThetaH, std::uint32_t nThetaD, std::uint32_t nPhiD,
                   const BrdfFunction& f, std::string source) {
    BrdfTable t;
    t.nThetaH = nThetaH;
    t.nThetaD = nThetaD;
    t.nPhiD = nPhiD;
    t.source = std::move(source);
    t.rgb.assign(t.cells() * 3, kBrdfMissing);
    const BrdfTableDesc desc = t.desc();
    std::size_t cell = 0;
    for (std::uint32_t ih = 0; ih < nThetaH; ++ih)
        for (std::uint32_t id = 0; id < nThetaD; ++id)
            for (std::uint32_t ip = 0; ip < nPhiD; ++ip, ++cell) {
                glm::vec3 wi, wo;
                brdfDirectionsFromHalfDiff(brdfTableCellCenter(desc, ih, id, ip), wi, wo);
                if (wi.z <= 0.0f || wo.z <= 0.0f) continue;
                glm::dvec3 v = f(glm::dvec3(wi), glm::dvec3(wo));
                for (int c = 0; c < 3; ++c) t.rgb[3 * cell + c] = float(v[c]);
            }
    return t;
}

std::string measuredExtension(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return ext;
}

BrdfTable loadMeasured(const std::filesystem::path& path, SpectrumToRgb mode) {
    const std::string ext = measuredExtension(path);
    if (ext == ".brdf") return loadCornell(path, nullptr, kMerlThetaH, kMerlThetaD, kMerlPhiD, mode);
    if (ext == ".binary") return loadMerl(path);
    if (ext == ".bsdf") return loadRgl(path);
    throw BrdfError(path.string() + ": unknown measured BRDF format '" + path.extension().string() +
                    "' (known: .brdf Cornell, .binary MERL, .bsdf RGL)");
}

BrdfTable makeLambert(glm::vec3 albedo) {
    BrdfTable t;
    t.nThetaH = t.nThetaD = t.nPhiD = 1;
    t.source = "lambert";
    t.lookup = kBrdfLookupNearest;  // one cell: nothing to interpolate
    for (int c = 0; c < 3; ++c) t.rgb.push_back(float(double(albedo[c]) / kPiD));
    return t;
}

glm::dvec3 directionalAlbedo(const BrdfFunction& f, double thetaO, int nTheta, int nPhi) {
    const glm::dvec3 wo(std::sin(thetaO), 0.0, std::cos(thetaO));
    const double dTheta = 0.5 * kPiD / nTheta;
    const double dPhi = 2.0 * kPiD / nPhi;
    glm::dvec3 sum(0.0);
    for (int i = 0; i < nTheta; ++i) {
        double theta = (i + 0.5) * dTheta;
        double s = std::sin(theta), c = std::cos(theta);
        glm::dvec3 ring(0.0);
        for (int j = 0; j < nPhi; ++j) {
            double phi = (j + 0.5) * dPhi;
            ring += f(glm::dvec3(s * std::cos(phi), s * std::sin(phi), c), wo);
        }
        sum += ring * (c * s);
    }
    return sum * (dTheta * dPhi);
}

glm::dvec3 directionalAlbedo(const BrdfTable& table, double thetaO, int nTheta, int nPhi) {
    return directionalAlbedo(
        [&table](const glm::dvec3& wi, const glm::dvec3& wo) {
            return glm::dvec3(table.eval(glm::vec3(wi), glm::vec3(wo)));
        },
        thetaO, nTheta, nPhi);
}

// ---- MERL -------------------------------------------------------------------------------------

BrdfTable loadMerl(const std::filesystem::path& path) {
    if (const std::string problem = inputFileProblem(path, kMerlFileBytes); !problem.empty()) fail(path, problem);
    const std::vector<char> bytes = readWholeFile(path);
    if (bytes.size() < 12)
        fail(path, "expected " + std::to_string(kMerlFileBytes) + " bytes (MERL 90x90x180), got " +
                       std::to_string(bytes.size()));
    std::int32_t dims[3];
    std::memcpy(dims, bytes.data(), 12);
    const std::string dimText =
        std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" + std::to_string(dims[2]);
    if (dims[0] <= 0 || dims[1] <= 0 || dims[2] <= 0)
        fail(path, "invalid MERL dimensions " + dimText);
    if (std::uint32_t(dims[0]) != kMerlThetaH || std::uint32_t(dims[1]) != kMerlThetaD ||
        std::uint32_t(dims[2]) != kMerlPhiD)
        fail(path, "MERL dimensions " + dimText + ", expected 90x90x180");
    if (bytes.size() != kMerlFileBytes)
        fail(path, "expected " + std::to_string(kMerlFileBytes) + " bytes (12 + 3x90x90x180 doubles), got " +
                       std::to_string(bytes.size()));

    BrdfTable t;
    t.nThetaH = kMerlThetaH;
    t.nThetaD = kMerlThetaD;
    t.nPhiD = kMerlPhiD;
    t.source = path.string();
    const std::size_t n = t.cells();
    t.rgb.resize(3 * n);
    const char* planes = bytes.data() + 12;
    for (int c = 0; c < 3; ++c)
        for (std::size_t i = 0; i < n; ++i) {
            double v;
            std::memcpy(&v, planes + (c * n + i) * sizeof(double), sizeof(double));
            if (!std::isfinite(v))
                fail(path, "non-finite value (NaN/Inf) in plane " + std::to_string(c) + " at entry " +
                               std::to_string(i));
            if (std::abs(v * kMerlScale[c]) > kMaxInputValue)
                fail(path, "plane " + std::to_string(c) + ", entry " + std::to_string(i) +
                               ": magnitude beyond the largest value accepted (1e20 after MERL's scale)");
            t.rgb[3 * i + c] = float(v * kMerlScale[c]);
        }
    return t;
}

void writeMerl(const std::filesystem::path& path, const BrdfTable& table) {
    if (table.nThetaH != kMerlThetaH || table.nThetaD != kMerlThetaD || table.nPhiD != kMerlPhiD ||
        table.rgb.size() != 3 * table.cells())
        fail(path, "cannot write a " + std::to_string(table.nThetaH) + "x" + std::to_string(table.nThetaD) +
                       "x" + std::to_string(table.nPhiD) + " table as MERL (needs 90x90x180)");
    const std::size_t n = table.cells();
    std::vector<char> bytes(kMerlFileBytes);
    const std::int32_t dims[3] = {std::int32_t(kMerlThetaH), std::int32_t(kMerlThetaD),
                                  std::int32_t(kMerlPhiD)};
    std::memcpy(bytes.data(), dims, 12);
    char* planes = bytes.data() + 12;
    for (int c = 0; c < 3; ++c)
        for (std::size_t i = 0; i < n; ++i) {
            double v = double(table.rgb[3 * i + c]) / kMerlScale[c];
            std::memcpy(planes + (c * n + i) * sizeof(double), &v, sizeof(double));
        }
    writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
        std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
        if (!out) fail(tmp, "cannot create file");
        out.write(bytes.data(), std::streamsize(bytes.size()));
        out.close();
        if (!out) fail(tmp, "write failed");
    });
}

// ---- Cornell ----------------------------------------------------------------------------------

const CieTables& cieTables() { return kCie; }

glm::dvec3 spectrumToRgb(std::span<const double, kCornellWavelengths> values, SpectrumToRgb mode) {
    const double(&w)[3][kCornellWavelengths] = mode == SpectrumToRgb::PbrtV2 ? pbrtV2Weights().w : spectralWeights().w;
    glm::dvec3 rgb(0.0);
    for (int c = 0; c < 3; ++c)
        for (int l = 0; l < kCornellWavelengths; ++l) rgb[c] += w[c][l] * values[l];
    return rgb;
}

std::vector<CornellSample> readCornellSamples(const std::filesystem::path& path, CornellReport* report,
                                              SpectrumToRgb mode) {
    if (const std::string problem = inputFileProblem(path, kMaxTextBytes); !problem.empty()) fail(path, problem);
    std::ifstream in(path);
    if (!in) fail(path, "cannot open file");

    CornellReport rep;
    std::vector<CornellSample> samples;
    int count = -1;            // number of wavelengths, once read
    std::vector<double> wls;   // wavelengths read so far
    std::string line;
    std::size_t lineNo = 0;
    bool inHeader = true;
    while (std::getline(in, line)) {
        ++lineNo;
        std::string_view view(line);
        std::size_t hash = view.find('#');
        if (hash != std::string_view::npos) {
            if (inHeader && count < 0) {
                std::string_view comment = view.substr(hash + 1);
                while (!comment.empty() && std::isspace(static_cast<unsigned char>(comment.front())))
                    comment.remove_prefix(1);
                while (!comment.empty() && std::isspace(static_cast<unsigned char>(comment.back())))
                    comment.remove_suffix(1);
                // Field labels ("num wls", "wls", ...) are not part of the name.
                if (!comment.empty() && comment != "num wls" && comment != "wls" &&
                    comment.find("theta") == std::string_view::npos)
                    rep.name += (rep.name.empty() ? "" : "; ") + std::string(comment);
            }
            view = view.substr(0, hash);
        }
        std::vector<std::string_view> tokens = splitWhitespace(view);
        if (tokens.empty()) continue;
        std::size_t next = 0;
        if (count < 0) {
            double c = parseNumber(path, lineNo, tokens[next++]);
            if (c != kCornellWavelengths)
                fail(path, "line " + std::to_string(lineNo) + ": " + std::string(tokens[0]) +
                               " wavelengths, expected 31 (400..700 nm by 10)");
            count = kCornellWavelengths;
        }
        while (inHeader && next < tokens.size() && int(wls.size()) < count)
            wls.push_back(parseNumber(path, lineNo, tokens[next++]));
        if (inHeader) {
            if (int(wls.size()) < count) continue;
            inHeader = false;
            for (int l = 0; l < count; ++l)
                if (std::abs(wls[l] - (400.0 + 10.0 * l)) > 1e-6)
                    fail(path, "wavelength " + std::to_string(l) + " is " + std::to_string(wls[l]) +
                                   " nm, expected 400..700 nm by 10");
            if (next == tokens.size()) continue;
            fail(path, "line " + std::to_string(lineNo) + ": extra values after the wavelengths");
        }
        if (tokens.size() != std::size_t(4 + count))
            fail(path, "line " + std::to_string(lineNo) + ": " + std::to_string(tokens.size()) +
                           " values, expected " + std::to_string(4 + count) + " (truncated file?)");
        double v[4 + kCornellWavelengths];
        for (std::size_t k = 0; k < tokens.size(); ++k) v[k] = parseNumber(path, lineNo, tokens[k]);
        constexpr double kEps = 1e-6;
        for (int k : {0, 2})
            if (v[k] < -kEps || v[k] > 0.5 * kPiD + kEps)
                fail(path, "line " + std::to_string(lineNo) + ": polar angle " + std::to_string(v[k]) +
                               " outside [0, pi/2]");
        for (int k : {1, 3})
            if (std::abs(v[k]) > 2.0 * kPiD + kEps)
                fail(path, "line " + std::to_string(lineNo) + ": azimuth " + std::to_string(v[k]) +
                               " outside [-2 pi, 2 pi]");
        CornellSample s;
        s.thetaI = v[0];
        s.phiI = v[1];
        s.thetaS = v[2];
        s.phiS = v[3];
        s.rgb = spectrumToRgb(std::span<const double, kCornellWavelengths>(v + 4, kCornellWavelengths), mode);
        for (int c = 0; c < 3; ++c)
            if (s.rgb[c] < 0.0) {
                s.rgb[c] = 0.0;
                ++rep.clampedChannels;
            }
        samples.push_back(s);
    }
    if (in.bad()) fail(path, "read error");
    if (count < 0 || inHeader) fail(path, "header incomplete: no wavelength list (truncated file?)");
    if (samples.empty()) fail(path, "no measurement rows (truncated file?)");
    rep.rows = samples.size();
    if (report) *report = rep;
    return samples;
}

CornellInterpolator::CornellInterpolator(std::vector<CornellSample> samples) {
    struct Point {
        glm::dvec3 m;
        glm::dvec3 v;
    };
    std::vector<Point> points;
    for (const CornellSample& s : samples)
        points.push_back({marschner(std::sin(s.thetaI), std::cos(s.thetaI), std::sin(s.thetaS),
                                    std::cos(s.thetaS), s.phiS - s.phiI),
                          s.rgb});
    // Sorted by the first coordinate, so that a query scans outward from its own x and stops
    // once (x_k - x)^2 alone exceeds the distance of the farthest neighbour it keeps.
    std::sort(points.begin(), points.end(), [](const Point& a, const Point& b) { return a.m.x < b.m.x; });
    for (const Point& p : points) {
        x_.push_back(p.m.x);
        y_.push_back(p.m.y);
        z_.push_back(p.m.z);
        v_.push_back(p.v);
    }
}

glm::dvec3 CornellInterpolator::eval(const glm::dvec3& wi, const glm::dvec3& wo, double exclude2) const {
    const double sinI = std::hypot(wi.x, wi.y), sinO = std::hypot(wo.x, wo.y);
    double dPhi = 0.0;
    if (sinI > 0.0 && sinO > 0.0)
        dPhi = std::acos(std::clamp((wi.x * wo.x + wi.y * wo.y) / (sinI * sinO), -1.0, 1.0));
    const glm::dvec3 q = marschner(sinI, wi.z, sinO, wo.z, dPhi);
    const std::ptrdiff_t n = std::ptrdiff_t(v_.size());
    if (n == 0) return glm::dvec3(0.0);
    const std::ptrdiff_t start = std::lower_bound(x_.begin(), x_.end(), q.x) - x_.begin();

    // The kNeighbors + 1 nearest samples (squared distance, index), ascending; samples within
    // exclude2 of the query are skipped (leave-one-out).
    constexpr int kKeep = kNeighbors + 1;
    const double inf = std::numeric_limits<double>::infinity();
    double bestD[kKeep];
    std::ptrdiff_t bestK[kKeep];
    for (int j = 0; j < kKeep; ++j) bestD[j] = inf, bestK[j] = -1;
    auto consider = [&](std::ptrdiff_t k) {
        const double dx = x_[k] - q.x, dy = y_[k] - q.y, dz = z_[k] - q.z;
        const double d2 = dx * dx + dy * dy + dz * dz;
        if (d2 >= bestD[kKeep - 1] || d2 <= exclude2) return;
        int j = kKeep - 1;
        for (; j > 0 && bestD[j - 1] > d2; --j) bestD[j] = bestD[j - 1], bestK[j] = bestK[j - 1];
        bestD[j] = d2;
        bestK[j] = k;
    };
    for (std::ptrdiff_t k = start; k < n && sqrDiff(x_[k], q.x) < bestD[kKeep - 1]; ++k) consider(k);
    for (std::ptrdiff_t k = start - 1; k >= 0 && sqrDiff(x_[k], q.x) < bestD[kKeep - 1]; --k) consider(k);
    int found = 0;
    while (found < kKeep && bestK[found] >= 0) ++found;
    if (found == 0) return glm::dvec3(0.0);

    // At a measured configuration (up to rounding): the mean of the samples there.
    constexpr double kCoincident2 = 1e-20;
    if (bestD[0] <= kCoincident2) {
        glm::dvec3 sum(0.0);
        int m = 0;
        for (; m < found && bestD[m] <= kCoincident2; ++m) sum += v_[bestK[m]];
        return sum / double(m);
    }
    // Modified Shepard weights w = ((R - d) / (R d))^2, R the distance of the (K+1)-th nearest
    // sample (weight 0, so the interpolant is continuous where the neighbour set changes).
    // With K or fewer samples in all, R is twice the farthest one's distance.
    const int used = found == kKeep ? kNeighbors : found;
    const double r = found == kKeep ? std::sqrt(bestD[kNeighbors]) : 2.0 * std::sqrt(bestD[found - 1]);
    glm::dvec3 sum(0.0);
    double sumW = 0.0;
    for (int j = 0; j < used; ++j) {
        const double d = std::sqrt(bestD[j]);
        const double t = std::max(0.0, r - d) / (r * d);
        const double w = t * t;
        sum += w * v_[bestK[j]];
        sumW += w;
    }
    // All neighbours at the same distance as the (K+1)-th: their plain mean.
    if (!(sumW > 0.0) || !std::isfinite(sumW)) {
        sum = glm::dvec3(0.0);
        for (int j = 0; j < used; ++j) sum += v_[bestK[j]];
        return sum / double(used);
    }
    return sum / sumW;
}

BrdfTable loadCornell(const std::filesystem::path& path, CornellReport* report, std::uint32_t nThetaH,
                      std::uint32_t nThetaD, std::uint32_t nPhiD, SpectrumToRgb mode) {
    if (nThetaH == 0 || nThetaD == 0 || nPhiD == 0 || nPhiD % 2 != 0)
        fail(path, "invalid table resolution for the Cornell resampling");
    const CornellInterpolator interp(readCornellSamples(path, report, mode));
    BrdfTable t;
    t.nThetaH = nThetaH;
    t.nThetaD = nThetaD;
    t.nPhiD = nPhiD;
    t.source = path.string();
    t.rgb.assign(t.cells() * 3, kBrdfMissing);
    const BrdfTableDesc desc = t.desc();
    for (std::uint32_t ih = 0; ih < nThetaH; ++ih)
        for (std::uint32_t id = 0; id < nThetaD; ++id)
            for (std::uint32_t ip = 0; ip < nPhiD / 2; ++ip) {
                glm::vec3 wi, wo;
                brdfDirectionsFromHalfDiff(brdfTableCellCenter(desc, ih, id, ip), wi, wo);
                if (wi.z <= 0.0f || wo.z <= 0.0f) continue;
                glm::dvec3 v = interp.eval(glm::dvec3(wi), glm::dvec3(wo));
                // phi_d -> pi - phi_d is wi <-> wo plus a mirror: the same Marschner point.
                const std::size_t a = (std::size_t(ih) * nThetaD + id) * nPhiD + ip;
                const std::size_t b = (std::size_t(ih) * nThetaD + id) * nPhiD + (nPhiD - 1 - ip);
                for (int c = 0; c < 3; ++c) t.rgb[3 * a + c] = t.rgb[3 * b + c] = float(v[c]);
            }
    return t;
}

// ---- ABC --------------------------------------------------------------------------------------

std::vector<AbcFit> readAbcFits(const std::filesystem::path& path) {
    if (const std::string problem = inputFileProblem(path, kMaxTextBytes); !problem.empty()) fail(path, problem);
    std::ifstream in(path);
    if (!in) fail(path, "cannot open file");
    std::vector<AbcFit> fits;
    std::string line;
    std::size_t lineNo = 0;
    while (std::getline(in, line)) {
        ++lineNo;
        std::size_t q0 = line.find('"');
        if (q0 == std::string::npos) continue;
        std::size_t q1 = line.find('"', q0 + 1);
        if (q1 == std::string::npos) fail(path, "line " + std::to_string(lineNo) + ": unterminated name");
        AbcFit fit;
        fit.name = line.substr(q0 + 1, q1 - q0 - 1);
        std::string rest = line.substr(q1 + 1);
        for (char& ch : rest)
            if (ch == '{' || ch == '}' || ch == ',') ch = ' ';
        std::vector<std::string_view> tokens = splitWhitespace(rest);
        if (tokens.size() != 9)
            fail(path, "line " + std::to_string(lineNo) + ": " + std::to_string(tokens.size()) +
                           " numbers, expected 9 (kd[3], A[3], B, C, ior)");
        double v[9];
        for (int k = 0; k < 9; ++k) v[k] = parseNumber(path, lineNo, tokens[k]);
        fit.kd = {v[0], v[1], v[2]};
        fit.a = {v[3], v[4], v[5]};
        fit.b = v[6];
        fit.c = v[7];
        fit.ior = v[8];
        fits.push_back(fit);
    }
    if (fits.empty()) fail(path, "no fits found");
    return fits;
}

glm::dvec3 evalAbc(const AbcFit& fit, const glm::dvec3& wi, const glm::dvec3& wo) {
    if (wi.z <= 0.0 || wo.z <= 0.0) return glm::dvec3(0.0);
    const glm::dvec3 h = glm::normalize(wi + wo);
    const double cosD = std::clamp(glm::dot(wi, h), 0.0, 1.0);
    // Unpolarised Fresnel reflectance of a dielectric of index ior (Cook-Torrance's form).
    const double g = std::sqrt(std::max(0.0, fit.ior * fit.ior + cosD * cosD - 1.0));
    const double a = (g - cosD) / (g + cosD);
    const double b = (cosD * (g + cosD) - 1.0) / (cosD * (g - cosD) + 1.0);
    const double fresnel = 0.5 * a * a * (1.0 + b * b);
    const double shadow = std::min({1.0, 2.0 * h.z * wi.z / cosD, 2.0 * h.z * wo.z / cosD});
    const double denom = std::pow(1.0 + fit.b * (1.0 - h.z), fit.c);
    return fit.kd / kPiD + (fresnel * shadow / (kPiD * wi.z * wo.z * denom)) * fit.a;
}

}  // namespace srbf::io
