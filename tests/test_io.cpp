// Image I/O: EXR (every compression, half/float, RGB/RGBA/Y), Radiance .hdr, the texel
// policy, EXR/PNG output and atomic writes. Reference values come from the OpenEXR API used
// directly, from a Radiance RGBE decoder written here, and from formulas computed here.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <csignal>
#include <unistd.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <Imath/half.h>
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfRgbaFile.h>
#include <ImfTiledOutputFile.h>

#include <stb/stb_image.h>

#include "cli_util.h"
#include "io/atomic_file.h"
#include "io/image.h"

namespace fs = std::filesystem;
using srbf::io::Image;
using srbf::io::ImageError;
using srbf::io::readImage;
using srbf::io::TexelPolicy;
using srbf::io::TexelReport;
using srbf::test::scratch;

namespace {

fs::path scene(const std::string& rel) { return fs::path(SRBF_SCENES) / rel; }

std::vector<unsigned char> readBytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void writeBytes(const fs::path& p, const void* data, std::size_t n) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
}

void writeText(const fs::path& p, const std::string& s) { writeBytes(p, s.data(), s.size()); }

// Smooth HDR test pattern (about 0.06 .. 14): channel c of texel (x, y).
float pattern(int x, int y, int c, int w) {
    return float(std::exp2(6.0 * x / w - 3.0 + 0.5 * c) * (0.75 + 0.25 * std::sin(0.3 * y + c)));
}

// Writes an EXR through the OpenEXR API (not through srbf's writer). `layout` is "RGB",
// "RGBA" or "Y"; values[ch] holds width*height floats of channel ch, row 0 at the top of the
// data window, which starts at `origin`.
void writeTestExr(const fs::path& path, int w, int h, const std::string& layout, Imf::PixelType type,
                  Imf::Compression compression, const std::vector<std::vector<float>>& values,
                  Imath::V2i origin = {0, 0}, Imf::LineOrder order = Imf::INCREASING_Y) {
    const Imath::Box2i dw(origin, origin + Imath::V2i(w - 1, h - 1));
    Imf::Header header(dw, dw);
    header.compression() = compression;
    header.lineOrder() = order;
    Imf::FrameBuffer fb;
    std::vector<std::vector<half>> halves(layout.size());
    for (std::size_t ch = 0; ch < layout.size(); ++ch) {
        const std::string name(1, layout[ch]);
        header.channels().insert(name, Imf::Channel(type));
        if (type == Imf::HALF) {
            halves[ch].assign(values[ch].begin(), values[ch].end());
            fb.insert(name, Imf::Slice::Make(Imf::HALF, halves[ch].data(), dw, sizeof(half), sizeof(half) * w));
        } else {
            fb.insert(name, Imf::Slice::Make(Imf::FLOAT, values[ch].data(), dw, sizeof(float), sizeof(float) * w));
        }
    }
    Imf::OutputFile file(path.c_str(), header);
    file.setFrameBuffer(fb);
    file.writePixels(h);
}

std::vector<std::vector<float>> patternChannels(int w, int h, int n) {
    std::vector<std::vector<float>> v(n, std::vector<float>(std::size_t(w) * h));
    for (int c = 0; c < n; ++c)
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) v[c][std::size_t(y) * w + x] = pattern(x, y, c, w);
    return v;
}

float asStored(float v, Imf::PixelType type) { return type == Imf::HALF ? float(half(v)) : v; }

// Expects readImage to throw ImageError whose message starts with the path.
void expectImageError(const fs::path& p, const std::string& mentions = "") {
    try {
        (void)readImage(p, TexelPolicy::Raw);
        ADD_FAILURE() << "no error reading " << p;
    } catch (const ImageError& e) {
        const std::string what = e.what();
        EXPECT_EQ(what.rfind(p.string(), 0), 0u) << "message does not start with the path: " << what;
        EXPECT_GT(what.size(), p.string().size() + 5) << "message says nothing beyond the path: " << what;
        if (!mentions.empty()) {
            EXPECT_NE(what.find(mentions), std::string::npos) << what;
        }
    }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// EXR round trips: every compression x half/float x RGB/RGBA/Y.

struct ExrCase {
    Imf::Compression compression;
    const char* name;
    Imf::PixelType type;
    const char* layout;
};

std::string caseName(const ::testing::TestParamInfo<ExrCase>& info) {
    return std::string(info.param.name) + (info.param.type == Imf::HALF ? "_half_" : "_float_") + info.param.layout;
}

class ExrRoundTrip : public ::testing::TestWithParam<ExrCase> {};

// Tolerances, as the relative error |read - stored| / max(|stored|, 1e-3) on a smooth pattern:
//  - NONE, RLE, ZIPS, ZIP, PIZ are lossless: exact.
//  - PXR24 keeps half exactly and rounds float to 24 bits (15-bit mantissa): 2^-15.
//  - B44/B44A leave float channels alone; half goes through 4x4 blocks of 6-bit log-domain
//    differences: under 1% on smooth data (measured 0.39% max, 0.1% mean).
//  - DWAA/DWAB: lossy DCT (level 45) on R, G, B and Y whether half or float: a few percent
//    (measured 1.3% max, 0.18% mean).
// A reader that mixed up channels, rows or alpha would be off by tens of percent.
struct Tolerance {
    double maxRel;
    double meanRel;
};

Tolerance toleranceFor(const ExrCase& c) {
    switch (c.compression) {
        case Imf::PXR24_COMPRESSION:
            return c.type == Imf::HALF ? Tolerance{0, 0} : Tolerance{std::ldexp(1.0, -15), std::ldexp(1.0, -15)};
        case Imf::B44_COMPRESSION:
        case Imf::B44A_COMPRESSION:
            return c.type == Imf::HALF ? Tolerance{0.01, 0.002} : Tolerance{0, 0};
        case Imf::DWAA_COMPRESSION:
        case Imf::DWAB_COMPRESSION:
            return Tolerance{0.03, 0.005};
        default:
            return Tolerance{0, 0};
    }
}

TEST_P(ExrRoundTrip, ReadsWhatOpenExrWrote) {
    const ExrCase c = GetParam();
    // Not a multiple of the 4x4 (B44), 8x8 (DWA) or 16/32-line (ZIP, PIZ, DWA) blocks.
    const int w = 67, h = 45;
    const std::string layout = c.layout;
    auto values = patternChannels(w, h, int(layout.size()));
    if (layout == "RGBA")  // alpha must be ignored, not mixed in
        for (float& a : values[3]) a = 0.25f;
    const fs::path p = scratch() / "in.exr";
    writeTestExr(p, w, h, layout, c.type, c.compression, values);

    TexelReport report;
    const Image img = readImage(p, TexelPolicy::Radiance, &report);
    ASSERT_EQ(img.width, w);
    ASSERT_EQ(img.height, h);
    EXPECT_EQ(report.nan + report.inf + report.negative, 0u);

    const Tolerance tol = toleranceFor(c);
    double maxRel = 0, sumRel = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int ch = 0; ch < 3; ++ch) {
                const int src = layout == "Y" ? 0 : ch;
                const float stored = asStored(values[src][std::size_t(y) * w + x], c.type);
                const float got = img.texel(x, y)[ch];
                const double rel = std::abs(double(got) - stored) / std::max(std::abs(double(stored)), 1e-3);
                maxRel = std::max(maxRel, rel);
                sumRel += rel;
                if (tol.maxRel == 0) {
                    ASSERT_EQ(got, stored) << "texel " << x << "," << y << " channel " << ch;
                }
            }
    const double meanRel = sumRel / (3.0 * w * h);
    RecordProperty("max_rel_error", std::to_string(maxRel));
    RecordProperty("mean_rel_error", std::to_string(meanRel));
    EXPECT_LE(maxRel, tol.maxRel);
    EXPECT_LE(meanRel, tol.meanRel);
    if (tol.maxRel > 0) {
        std::printf("  %s: max rel error %.3g, mean %.3g\n", caseName({c, 0}).c_str(), maxRel, meanRel);
    }
}

std::vector<ExrCase> allExrCases() {
    const std::pair<Imf::Compression, const char*> comps[] = {
        {Imf::NO_COMPRESSION, "NONE"},  {Imf::RLE_COMPRESSION, "RLE"},     {Imf::ZIPS_COMPRESSION, "ZIPS"},
        {Imf::ZIP_COMPRESSION, "ZIP"},  {Imf::PIZ_COMPRESSION, "PIZ"},     {Imf::PXR24_COMPRESSION, "PXR24"},
        {Imf::B44_COMPRESSION, "B44"},  {Imf::B44A_COMPRESSION, "B44A"},   {Imf::DWAA_COMPRESSION, "DWAA"},
        {Imf::DWAB_COMPRESSION, "DWAB"}};
    std::vector<ExrCase> cases;
    for (auto [comp, name] : comps)
        for (Imf::PixelType t : {Imf::HALF, Imf::FLOAT})
            for (const char* layout : {"RGB", "RGBA", "Y"}) cases.push_back({comp, name, t, layout});
    return cases;
}

INSTANTIATE_TEST_SUITE_P(AllCompressions, ExrRoundTrip, ::testing::ValuesIn(allExrCases()), caseName);

// A data window that does not start at (0,0), stored bottom-up: row 0 is still the top row.
TEST(Exr, DataWindowOffsetAndDecreasingY) {
    const int w = 9, h = 6;
    auto values = patternChannels(w, h, 3);
    const fs::path p = scratch() / "offset.exr";
    writeTestExr(p, w, h, "RGB", Imf::FLOAT, Imf::ZIP_COMPRESSION, values, {-4, 7}, Imf::DECREASING_Y);
    const Image img = readImage(p);
    ASSERT_EQ(img.width, w);
    ASSERT_EQ(img.height, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) ASSERT_EQ(img.texel(x, y)[c], values[c][std::size_t(y) * w + x]);
}

// Tiled files (InputFile reads their full-resolution level) with partial edge tiles.
TEST(Exr, TiledFile) {
    const int w = 37, h = 21;
    auto values = patternChannels(w, h, 3);
    const fs::path p = scratch() / "tiled.exr";
    {
        Imf::Header header(w, h);
        header.compression() = Imf::PIZ_COMPRESSION;
        header.setTileDescription(Imf::TileDescription(16, 8, Imf::ONE_LEVEL));
        Imf::FrameBuffer fb;
        for (int c = 0; c < 3; ++c) {
            const char* name = c == 0 ? "R" : c == 1 ? "G" : "B";
            header.channels().insert(name, Imf::Channel(Imf::FLOAT));
            fb.insert(name, Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(values[c].data()), sizeof(float),
                                       sizeof(float) * w));
        }
        Imf::TiledOutputFile file(p.c_str(), header);
        file.setFrameBuffer(fb);
        file.writeTiles(0, file.numXTiles() - 1, 0, file.numYTiles() - 1);
    }
    const Image img = readImage(p);
    ASSERT_EQ(img.width, w);
    ASSERT_EQ(img.height, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) ASSERT_EQ(img.texel(x, y)[c], values[c][std::size_t(y) * w + x]);
}

// An EXR with neither RGB nor Y is refused with the channel names.
TEST(Exr, NoColourChannelsIsAnError) {
    const fs::path p = scratch() / "z.exr";
    writeTestExr(p, 4, 4, "Z", Imf::FLOAT, Imf::ZIP_COMPRESSION, {std::vector<float>(16, 1.0f)});
    expectImageError(p, "Z");
}

// ---------------------------------------------------------------------------------------------
// The real DWAB map with ringing around the sun.

TEST(RealData, DwabNegativesCountedAndClampedUnderRadiance) {
    const fs::path p = scene("envmaps/park_512_dwab_negatives.exr");

    // Independent reference: OpenEXR's RGBA interface, not srbf's reader.
    Imf::RgbaInputFile ref(p.c_str());
    const Imath::Box2i dw = ref.dataWindow();
    const int w = dw.max.x - dw.min.x + 1, h = dw.max.y - dw.min.y + 1;
    ASSERT_EQ(ref.header().compression(), Imf::DWAB_COMPRESSION);
    std::vector<Imf::Rgba> px(std::size_t(w) * h);
    ref.setFrameBuffer(px.data() - dw.min.x - std::size_t(dw.min.y) * w, 1, w);
    ref.readPixels(dw.min.y, dw.max.y);
    std::size_t refNegative = 0;
    float refMin = std::numeric_limits<float>::infinity(), refMax = -refMin;
    for (const auto& t : px)
        for (float v : {float(t.r), float(t.g), float(t.b)}) {
            refNegative += v < 0;
            refMin = std::min(refMin, v);
            refMax = std::max(refMax, v);
        }

    TexelReport raw, rad;
    const Image a = readImage(p, TexelPolicy::Raw, &raw);
    const Image b = readImage(p, TexelPolicy::Radiance, &rad);
    ASSERT_EQ(a.width, 512);
    ASSERT_EQ(a.height, 256);
    ASSERT_EQ(b.width, 512);
    ASSERT_EQ(b.height, 256);

    EXPECT_GT(refNegative, 0u);
    EXPECT_LT(refMin, -1800.0f);  // the data README: texels down to about -1876
    EXPECT_GT(refMin, -1950.0f);
    std::printf("  DWAB map: %zu negative values, min %.6g, max %.6g\n", refNegative, refMin, refMax);
    for (const TexelReport* r : {&raw, &rad}) {
        EXPECT_EQ(r->negative, refNegative);
        EXPECT_EQ(r->nan, 0u);
        EXPECT_EQ(r->inf, 0u);
        EXPECT_EQ(r->minValue, refMin);
        EXPECT_EQ(r->maxValue, refMax);
    }
    std::size_t clamped = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const Imf::Rgba& t = px[std::size_t(y) * w + x];
            const float want[3] = {float(t.r), float(t.g), float(t.b)};
            for (int c = 0; c < 3; ++c) {
                ASSERT_EQ(a.texel(x, y)[c], want[c]) << "Raw must keep the stored value";
                ASSERT_EQ(b.texel(x, y)[c], std::max(want[c], 0.0f)) << "Radiance clamps negatives to 0 only";
                clamped += want[c] < 0 && b.texel(x, y)[c] == 0.0f;
            }
        }
    EXPECT_EQ(clamped, refNegative);
}

// ---------------------------------------------------------------------------------------------
// Radiance .hdr, checked against a decoder written here from the format description
// (Greg Ward, "Real Pixels", Graphics Gems II; value = mantissa * 2^(exponent - 136)).

namespace {

struct Rgbe {
    int width = 0, height = 0;
    std::vector<float> rgb;
};

float rgbeToFloat(unsigned char m, unsigned char e) { return e == 0 ? 0.0f : std::ldexp(float(m), int(e) - 136); }

Rgbe decodeRgbe(const std::vector<unsigned char>& bytes) {
    Rgbe out;
    std::size_t pos = 0;
    auto line = [&] {
        std::string s;
        while (pos < bytes.size() && bytes[pos] != '\n') s += char(bytes[pos++]);
        ++pos;
        return s;
    };
    if (line().rfind("#?", 0) != 0) throw std::runtime_error("no #? signature");
    while (!line().empty()) {
    }
    std::istringstream res(line());
    std::string ay, ax;
    res >> ay >> out.height >> ax >> out.width;
    if (ay != "-Y" || ax != "+X") throw std::runtime_error("unexpected orientation");
    out.rgb.resize(std::size_t(out.width) * out.height * 3);
    std::vector<unsigned char> scan(std::size_t(out.width) * 4);
    for (int y = 0; y < out.height; ++y) {
        const bool rle = out.width >= 8 && out.width < 32768 && bytes[pos] == 2 && bytes[pos + 1] == 2 &&
                         !(bytes[pos + 2] & 0x80);
        if (rle) {
            if (((bytes[pos + 2] << 8) | bytes[pos + 3]) != out.width) throw std::runtime_error("bad scanline");
            pos += 4;
            for (int c = 0; c < 4; ++c)  // each component separately: runs (>128) or literals
                for (int x = 0; x < out.width;) {
                    int n = bytes.at(pos++);
                    if (n > 128) {
                        n -= 128;
                        const unsigned char v = bytes.at(pos++);
                        for (int i = 0; i < n; ++i) scan[std::size_t(x++) * 4 + c] = v;
                    } else {
                        for (int i = 0; i < n; ++i) scan[std::size_t(x++) * 4 + c] = bytes.at(pos++);
                    }
                }
        } else {
            for (int i = 0; i < out.width * 4; ++i) scan[i] = bytes.at(pos++);
        }
        for (int x = 0; x < out.width; ++x)
            for (int c = 0; c < 3; ++c)
                out.rgb[(std::size_t(y) * out.width + x) * 3 + c] = rgbeToFloat(scan[x * 4 + c], scan[x * 4 + 3]);
    }
    return out;
}

// A flat (not run-length encoded) .hdr; stb and Radiance use flat scanlines below width 8.
std::string flatHdr(int w, int h, const std::vector<unsigned char>& rgbe, const std::string& format = "32-bit_rle_rgbe",
                    const std::string& resolution = "") {
    std::string s = "#?RADIANCE\nFORMAT=" + format + "\n\n" +
                    (resolution.empty() ? "-Y " + std::to_string(h) + " +X " + std::to_string(w) : resolution) + "\n";
    s.append(rgbe.begin(), rgbe.end());
    return s;
}

}  // namespace

TEST(RealData, GraceHdrMatchesOwnRgbeDecoder) {
    const fs::path p = scene("envmaps/grace.hdr");
    const Rgbe ref = decodeRgbe(readBytes(p));
    ASSERT_EQ(ref.width, 256);
    ASSERT_EQ(ref.height, 128);

    TexelReport report;
    const Image img = readImage(p, TexelPolicy::Radiance, &report);
    ASSERT_EQ(img.width, 256);
    ASSERT_EQ(img.height, 128);
    ASSERT_EQ(img.rgb.size(), ref.rgb.size());
    std::size_t refMaxAt = 0, gotMaxAt = 0;
    for (std::size_t i = 0; i < ref.rgb.size(); ++i) {
        ASSERT_EQ(img.rgb[i], ref.rgb[i]) << "value " << i % 3 << " of texel " << i / 3;
        if (ref.rgb[i] > ref.rgb[refMaxAt]) refMaxAt = i;
        if (img.rgb[i] > img.rgb[gotMaxAt]) gotMaxAt = i;
    }
    EXPECT_EQ(gotMaxAt, refMaxAt);  // same place: same orientation (row 0 = first scanline = top)
    EXPECT_EQ(report.maxValue, ref.rgb[refMaxAt]);
    EXPECT_NEAR(report.maxValue, 3504.0f, 10.0f);  // the data README: max 3504
    EXPECT_EQ(report.minValue, 0.0f);
    EXPECT_EQ(report.negative + report.nan + report.inf, 0u);
    std::printf("  grace.hdr: max %.6g at texel (%zu, %zu) channel %zu\n", report.maxValue, (refMaxAt / 3) % 256,
                (refMaxAt / 3) / 256, refMaxAt % 3);
}

TEST(Hdr, FlatScanlinesRowZeroIsTop) {
    // 3x2 texels; texel (x, y) has mantissas (10x+1, 20y+2, 7) and exponent 128+y+x.
    std::vector<unsigned char> bytes;
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 3; ++x)
            bytes.insert(bytes.end(), {(unsigned char)(10 * x + 1), (unsigned char)(20 * y + 2), 7,
                                       (unsigned char)(128 + x + y)});
    const fs::path p = scratch() / "flat.exr";  // the name lies: the magic number decides
    writeText(p, flatHdr(3, 2, bytes));
    const Image img = readImage(p);
    ASSERT_EQ(img.width, 3);
    ASSERT_EQ(img.height, 2);
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 3; ++x) {
            const float s = std::ldexp(1.0f, x + y - 8);
            EXPECT_EQ(img.texel(x, y)[0], float(10 * x + 1) * s);
            EXPECT_EQ(img.texel(x, y)[1], float(20 * y + 2) * s);
            EXPECT_EQ(img.texel(x, y)[2], 7.0f * s);
        }
}

// ---------------------------------------------------------------------------------------------
// Texel policy.

TEST(TexelPolicy, NanInfRejectedUnderRadianceKeptUnderRaw) {
    const int w = 8, h = 5;
    for (Imf::PixelType type : {Imf::FLOAT, Imf::HALF}) {
        auto v = patternChannels(w, h, 3);
        v[1][2 * w + 3] = std::numeric_limits<float>::quiet_NaN();  // first bad texel: (3, 2)
        v[0][4 * w + 6] = std::numeric_limits<float>::infinity();
        v[2][4 * w + 7] = -std::numeric_limits<float>::infinity();
        v[2][0] = -2.5f;
        const fs::path p = scratch() / (type == Imf::HALF ? "bad_half.exr" : "bad_float.exr");
        writeTestExr(p, w, h, "RGB", type, Imf::ZIP_COMPRESSION, v);

        try {
            (void)readImage(p, TexelPolicy::Radiance);
            ADD_FAILURE() << "NaN/Inf accepted under Radiance";
        } catch (const ImageError& e) {
            const std::string what = e.what();
            EXPECT_EQ(what.rfind(p.string(), 0), 0u) << what;
            EXPECT_NE(what.find("3 non-finite"), std::string::npos) << what;
            EXPECT_NE(what.find("1 NaN"), std::string::npos) << what;
            EXPECT_NE(what.find("2 Inf"), std::string::npos) << what;
            EXPECT_NE(what.find("(3, 2)"), std::string::npos) << what;
        }

        TexelReport r;
        const Image img = readImage(p, TexelPolicy::Raw, &r);
        EXPECT_EQ(r.nan, 1u);
        EXPECT_EQ(r.inf, 2u);
        EXPECT_EQ(r.negative, 1u);
        EXPECT_EQ(r.minValue, -2.5f);
        EXPECT_TRUE(std::isnan(img.texel(3, 2)[1]));
        EXPECT_EQ(img.texel(6, 4)[0], std::numeric_limits<float>::infinity());
        EXPECT_EQ(img.texel(7, 4)[2], -std::numeric_limits<float>::infinity());
        EXPECT_EQ(img.texel(0, 0)[2], -2.5f);
        EXPECT_EQ(img.texel(1, 1)[0], asStored(v[0][w + 1], type));
    }
}

TEST(TexelPolicy, TexelsBeyondTheAcceptedRangeAreRefused) {
    // Finite floats near the float maximum overflow the renderer's sums and ratios: refused
    // under Radiance, naming the texel; kept under Raw.
    const int w = 8, h = 5;
    auto v = patternChannels(w, h, 3);
    v[2][3 * w + 6] = 3e38f;
    const fs::path p = scratch() / "huge.exr";
    writeTestExr(p, w, h, "RGB", Imf::FLOAT, Imf::ZIP_COMPRESSION, v);
    try {
        (void)readImage(p, TexelPolicy::Radiance);
        ADD_FAILURE() << "3e38 accepted under Radiance";
    } catch (const ImageError& e) {
        const std::string what = e.what();
        EXPECT_EQ(what.rfind(p.string(), 0), 0u) << what;
        EXPECT_NE(what.find("texel (6, 3)"), std::string::npos) << what;
        EXPECT_NE(what.find("1e20"), std::string::npos) << what;
    }
    EXPECT_EQ(readImage(p, TexelPolicy::Raw).texel(6, 3)[2], 3e38f);
}

TEST(TexelPolicy, NegativesClampedAndCountedUnderRadiance) {
    const int w = 4, h = 3;
    auto v = patternChannels(w, h, 3);
    v[0][1] = -0.5f;
    v[2][5] = -3.0f;
    v[1][11] = -1e-6f;
    const fs::path p = scratch() / "neg.exr";
    writeTestExr(p, w, h, "RGB", Imf::FLOAT, Imf::NO_COMPRESSION, v);
    TexelReport r;
    const Image img = readImage(p, TexelPolicy::Radiance, &r);
    EXPECT_EQ(r.negative, 3u);
    EXPECT_EQ(r.minValue, -3.0f);
    EXPECT_EQ(img.texel(1, 0)[0], 0.0f);
    EXPECT_EQ(img.texel(1, 1)[2], 0.0f);
    EXPECT_EQ(img.texel(3, 2)[1], 0.0f);
    EXPECT_EQ(img.texel(2, 2)[1], v[1][10]);  // neighbours untouched
}

// ---------------------------------------------------------------------------------------------
// Writers.

TEST(WriteExr, FloatRoundTripIsExact) {
    const int w = 31, h = 17;
    Image img(w, h);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-50.0f, 5000.0f);
    for (float& v : img.rgb) v = u(rng);
    img.texel(0, 0)[0] = 1e-40f;  // a denormal
    img.texel(1, 0)[1] = 3.0e38f;
    img.texel(2, 0)[2] = std::numeric_limits<float>::quiet_NaN();
    img.metadata = {{"srbf:spp", "64"}, {"srbf:method", "srbf (ris)"}};
    img.sums.resize(std::size_t(w) * h * srbf::io::kSumWordsPerPixel);
    for (std::uint32_t& v : img.sums) v = std::uint32_t(rng());
    const fs::path p = scratch() / "out.exr";
    srbf::io::writeExr(p, img);

    Imf::InputFile check(p.c_str());  // what was promised: float RGB, ZIP
    EXPECT_EQ(check.header().compression(), Imf::ZIP_COMPRESSION);
    for (const char* c : {"R", "G", "B"}) {
        ASSERT_NE(check.header().channels().findChannel(c), nullptr);
        EXPECT_EQ(check.header().channels().findChannel(c)->type, Imf::FLOAT);
    }

    const Image back = readImage(p, TexelPolicy::Raw);
    ASSERT_EQ(back.width, w);
    ASSERT_EQ(back.height, h);
    ASSERT_EQ(std::memcmp(back.rgb.data(), img.rgb.data(), img.rgb.size() * sizeof(float)), 0);
    auto sorted = [](auto m) {
        std::sort(m.begin(), m.end());
        return m;
    };
    EXPECT_EQ(sorted(back.metadata), sorted(img.metadata));
    ASSERT_EQ(back.sums.size(), img.sums.size());
    EXPECT_EQ(back.sums, img.sums);
    EXPECT_EQ(std::distance(fs::directory_iterator(p.parent_path()), fs::directory_iterator()), 1);
}

TEST(WriteExr, ACropIsItsDataWindowInTheWholeDisplayWindow) {
    Image img(5, 3);
    for (std::size_t i = 0; i < img.rgb.size(); ++i) img.rgb[i] = float(i);
    img.originX = 7;
    img.originY = 2;
    img.fullWidth = 20;
    img.fullHeight = 10;
    img.sums.assign(std::size_t(5) * 3 * srbf::io::kSumWordsPerPixel, 0u);
    for (std::size_t i = 0; i < img.sums.size(); ++i) img.sums[i] = std::uint32_t(i * 2654435761u);
    const fs::path p = scratch() / "crop.exr";
    srbf::io::writeExr(p, img);
    Imf::InputFile check(p.c_str());
    EXPECT_EQ(check.header().dataWindow(), Imath::Box2i(Imath::V2i(7, 2), Imath::V2i(11, 4)));
    EXPECT_EQ(check.header().displayWindow(), Imath::Box2i(Imath::V2i(0, 0), Imath::V2i(19, 9)));
    const Image back = readImage(p, TexelPolicy::Raw);
    EXPECT_EQ(back.width, 5);
    EXPECT_EQ(back.originX, 7);
    EXPECT_EQ(back.originY, 2);
    EXPECT_EQ(back.fullWidth, 20);
    EXPECT_EQ(back.fullHeight, 10);
    EXPECT_EQ(back.rgb, img.rgb);
    EXPECT_EQ(back.sums, img.sums);
}

TEST(WritePng, PreviewHasRightSizeAndSrgbValues) {
    const int w = 37, h = 23;
    Image img(w, h);
    const float values[] = {0.0f, 0.25f, 1.0f, 2.0f, -1.0f, 0.001f, 0.6f};
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) img.texel(x, y)[c] = values[(x + 2 * y + c) % 7];
    img.texel(5, 6)[1] = std::numeric_limits<float>::quiet_NaN();
    img.texel(7, 8)[0] = std::numeric_limits<float>::infinity();

    for (float exposure : {0.0f, -1.0f}) {
        const fs::path p = scratch() / "preview.png";
        srbf::io::writePngPreview(p, img, exposure);
        const auto bytes = readBytes(p);
        ASSERT_GE(bytes.size(), 33u);
        EXPECT_EQ(std::memcmp(bytes.data(), "\x89PNG\r\n\x1a\n", 8), 0);
        EXPECT_EQ(std::memcmp(bytes.data() + 12, "IHDR", 4), 0);
        auto be32 = [&](std::size_t o) {
            return (uint32_t(bytes[o]) << 24) | (uint32_t(bytes[o + 1]) << 16) | (uint32_t(bytes[o + 2]) << 8) |
                   uint32_t(bytes[o + 3]);
        };
        EXPECT_EQ(be32(16), uint32_t(w));
        EXPECT_EQ(be32(20), uint32_t(h));

        int pw = 0, ph = 0, pc = 0;
        unsigned char* px = stbi_load(p.c_str(), &pw, &ph, &pc, 3);
        ASSERT_NE(px, nullptr) << stbi_failure_reason();
        ASSERT_EQ(pw, w);
        ASSERT_EQ(ph, h);
        const double scale = std::exp2(double(exposure));
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const unsigned char* t = px + (std::size_t(y) * w + x) * 3;
                if ((x == 5 && y == 6) || (x == 7 && y == 8)) {
                    EXPECT_EQ(t[0], 255);  // magenta
                    EXPECT_EQ(t[1], 0);
                    EXPECT_EQ(t[2], 255);
                    continue;
                }
                for (int c = 0; c < 3; ++c) {
                    const double v = std::clamp(double(img.texel(x, y)[c]) * scale, 0.0, 1.0);
                    const double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
                    EXPECT_NEAR(double(t[c]), s * 255.0, 0.51) << x << "," << y << " c" << c;
                }
            }
        stbi_image_free(px);
    }
}

// ---------------------------------------------------------------------------------------------
// Atomic writes.

TEST(AtomicWrite, FailedWriterLeavesNothingAndKeepsOlderFile) {
    const fs::path dir = scratch();
    const fs::path target = dir / "result.exr";
    fs::path seenTmp;
    auto failing = [&](const fs::path& tmp) {
        seenTmp = tmp;
        writeText(tmp, "half-written");
        throw std::runtime_error("writer failed");
    };

    EXPECT_THROW(srbf::io::writeFileAtomically(target, failing), std::runtime_error);
    EXPECT_EQ(seenTmp.parent_path(), target.parent_path());  // beside the target: same file system
    EXPECT_NE(seenTmp, target);
    EXPECT_FALSE(fs::exists(target));
    EXPECT_FALSE(fs::exists(seenTmp));
    EXPECT_TRUE(fs::is_empty(dir));

    writeText(target, "older good file");
    EXPECT_THROW(srbf::io::writeFileAtomically(target, failing), std::runtime_error);
    EXPECT_EQ(readBytes(target), std::vector<unsigned char>({'o', 'l', 'd', 'e', 'r', ' ', 'g', 'o', 'o', 'd', ' ',
                                                             'f', 'i', 'l', 'e'}));
    EXPECT_FALSE(fs::exists(seenTmp));
    EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);

    srbf::io::writeFileAtomically(target, [](const fs::path& tmp) { writeText(tmp, "new"); });
    EXPECT_EQ(readBytes(target), std::vector<unsigned char>({'n', 'e', 'w'}));
    EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

TEST(AtomicWrite, SignalDuringTheWriteLeavesNoTemporary) {
    // A child writes two files together and is sent SIGTERM (then SIGINT) mid-write: it dies of
    // the signal, and neither file nor any temporary remains.
    for (int sig : {SIGTERM, SIGINT}) {
        const fs::path dir = scratch() / ("signal" + std::to_string(sig));
        fs::create_directories(dir);
        const pid_t child = fork();
        ASSERT_GE(child, 0);
        if (child == 0) {
            srbf::io::writeFilesTogether({{dir / "a.exr", [](const fs::path& tmp) { writeText(tmp, "a"); }},
                                          {dir / "a.png", [&](const fs::path& tmp) {
                                               writeText(tmp, "half");
                                               ::raise(sig);
                                           }}});
            _exit(0);  // not reached
        }
        int status = 0;
        ASSERT_EQ(waitpid(child, &status, 0), child);
        EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == sig) << status;
        EXPECT_TRUE(fs::is_empty(dir)) << fs::directory_iterator(dir)->path();
    }
}

TEST(AtomicWrite, FailedImageWritesLeaveNothing) {
    const fs::path dir = scratch();
    writeText(dir / "keep.exr", "older");
    EXPECT_THROW(srbf::io::writeExr(dir / "keep.exr", Image{}), ImageError);  // zero-size
    Image bad(4, 4);
    bad.rgb.resize(5);
    EXPECT_THROW(srbf::io::writePngPreview(dir / "keep.png", bad), ImageError);
    EXPECT_THROW(srbf::io::writeExr(dir / "no_such_dir" / "x.exr", Image(2, 2)), ImageError);
    EXPECT_EQ(readBytes(dir / "keep.exr"), std::vector<unsigned char>({'o', 'l', 'd', 'e', 'r'}));
    EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
}

// ---------------------------------------------------------------------------------------------
// Bad inputs.

TEST(BadInput, MissingEmptyAndTextFiles) {
    const fs::path dir = scratch();
    expectImageError(dir / "missing.exr", "no such file");
    writeText(dir / "empty.exr", "");
    expectImageError(dir / "empty.exr");
    writeText(dir / "text.exr", "this is not an image\n");
    expectImageError(dir / "text.exr", "not an OpenEXR");
    expectImageError(dir, "a directory");
    const fs::path fifo = dir / "fifo.exr";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    expectImageError(fifo, "not a regular file");  // refused, not waited on
    fs::remove(fifo);
    // A PNG is a real image, but not one this reader takes (stb would guess-decode it).
    Image small(2, 2);
    srbf::io::writePngPreview(dir / "p.hdr", small);
    expectImageError(dir / "p.hdr", "not an OpenEXR");
}

TEST(BadInput, TruncatedExrAtManyLengths) {
    const fs::path dir = scratch();
    const int w = 64, h = 64;
    std::vector<std::vector<float>> v(3, std::vector<float>(w * h));
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 10.0f);
    for (auto& ch : v)
        for (float& x : ch) x = u(rng);  // noise: ZIP cannot shrink it much, so the file is long
    for (auto [comp, type] : {std::pair{Imf::ZIP_COMPRESSION, Imf::FLOAT}, std::pair{Imf::NO_COMPRESSION, Imf::HALF},
                              std::pair{Imf::DWAB_COMPRESSION, Imf::HALF}, std::pair{Imf::PIZ_COMPRESSION, Imf::FLOAT}}) {
        const fs::path full = dir / "full.exr";
        writeTestExr(full, w, h, "RGB", type, comp, v);
        const auto bytes = readBytes(full);
        ASSERT_NO_THROW((void)readImage(full));
        for (double frac : {0.02, 0.1, 0.5, 0.9, 0.99}) {
            for (std::size_t n : {std::size_t(frac * bytes.size()), bytes.size() - 1}) {
                const fs::path p = dir / ("cut_" + std::to_string(int(comp)) + "_" + std::to_string(n) + ".exr");
                writeBytes(p, bytes.data(), n);
                SCOPED_TRACE(p.string());
                expectImageError(p);
            }
        }
    }
}

TEST(BadInput, BadHdrHeaders) {
    const fs::path dir = scratch();
    const std::vector<unsigned char> px(4 * 2 * 2, 128);
    struct Case {
        const char* name;
        std::string text;
        const char* mentions;
    } cases[] = {
        {"format.hdr", flatHdr(2, 2, px, "32-bit_rle_xyze"), "FORMAT"},
        {"noformat.hdr", "#?RADIANCE\n\n-Y 2 +X 2\n" + std::string(16, '\x80'), "FORMAT"},
        {"orientation.hdr", flatHdr(2, 2, px, "32-bit_rle_rgbe", "+Y 2 +X 2"), "resolution line"},
        {"resolution.hdr", flatHdr(2, 2, px, "32-bit_rle_rgbe", "two by two"), "resolution line"},
        {"zero.hdr", flatHdr(0, 2, {}, "32-bit_rle_rgbe", "-Y 2 +X 0"), "zero-size"},
        {"signature.hdr", "#?NOTRADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 2\n" + std::string(16, '\x80'),
         "signature"},
        {"header_only.hdr", "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", "truncated"},
    };
    for (const auto& c : cases) {
        writeText(dir / c.name, c.text);
        SCOPED_TRACE(c.name);
        expectImageError(dir / c.name, c.mentions);
    }
    // Sanity: the same builder makes a good file when nothing is wrong.
    writeText(dir / "good.hdr", flatHdr(2, 2, px));
    EXPECT_EQ(readImage(dir / "good.hdr").texel(1, 1)[0], 0.5f);  // 128 * 2^(128-136)
}

// stb_image itself loops for ever on an RLE .hdr cut inside a scanline (a run count read as 0
// never advances): these must end, with an error. CTest's timeout catches a regression.
TEST(BadInput, TruncatedHdr) {
    const fs::path dir = scratch();
    const auto grace = readBytes(scene("envmaps/grace.hdr"));
    for (std::size_t n : {grace.size() / 2, grace.size() - 1, std::size_t(120)}) {
        const fs::path p = dir / ("grace_" + std::to_string(n) + ".hdr");
        writeBytes(p, grace.data(), n);
        SCOPED_TRACE(p.string());
        expectImageError(p, "truncated");
    }
    std::vector<unsigned char> px(4 * 3 * 2, 129);
    const std::string flat = flatHdr(3, 2, px);
    writeText(dir / "flat_cut.hdr", flat.substr(0, flat.size() - 5));
    expectImageError(dir / "flat_cut.hdr", "truncated");
}
