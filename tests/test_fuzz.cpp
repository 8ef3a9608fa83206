// Mutation fuzzing of every input reader: scene JSON, glTF, EXR, Radiance .hdr, Cornell .brdf
// and env lobe files. Each target starts from a small valid input made here (or cut from a
// bundled file), applies random mutations (bit flips, special bytes and numbers, deletions,
// duplications, truncation, splices) and reads the result: a reader may refuse the input with
// an exception, but must not crash, hang or touch memory it does not own. Under
// tools/test_sanitized.sh (ASan, UBSan) every access is checked; elsewhere a crash fails the
// test. SRBF_FUZZ_ITERATIONS (default 2000) sets the mutations per target.
//
// Built with clang and -DSRBF_LIBFUZZER=ON, the same targets are libFuzzer entry points
// instead (one binary per target, fuzz_<target>; see tests/CMakeLists.txt).
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "fit/brdf_fit.h"
#include "fit/brdf_lobe_file.h"
#include "fit/lobe_file.h"
#include "io/brdf.h"
#include "io/image.h"
#include "io/rgl_bsdf.h"
#include "rgl_util.h"
#include "scene/mesh_file.h"
#include "scene/scene.h"

#ifndef SRBF_LIBFUZZER
#include <gtest/gtest.h>
#endif

namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;

namespace {

fs::path fuzzDir() {
    const fs::path d = fs::path(SRBF_TMP) / "fuzz";
    fs::create_directories(d);
    return d;
}

void writeBytes(const fs::path& p, const Bytes& b) {
    std::ofstream f(p, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(b.data()), std::streamsize(b.size()));
}

Bytes readBytes(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return Bytes(std::istreambuf_iterator<char>(f), {});
}

Bytes text(const std::string& s) { return Bytes(s.begin(), s.end()); }

std::string base64(const Bytes& b) {
    static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    for (std::size_t i = 0; i < b.size(); i += 3) {
        const std::uint32_t v = std::uint32_t(b[i]) << 16 | (i + 1 < b.size() ? std::uint32_t(b[i + 1]) << 8 : 0u) |
                                (i + 2 < b.size() ? std::uint32_t(b[i + 2]) : 0u);
        out += k[v >> 18 & 63];
        out += k[v >> 12 & 63];
        out += i + 1 < b.size() ? k[v >> 6 & 63] : '=';
        out += i + 2 < b.size() ? k[v & 63] : '=';
    }
    return out;
}

// A one-triangle glTF with its buffer embedded as a data URI.
std::string gltfText() {
    const float positions[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    Bytes buffer(sizeof positions);
    std::memcpy(buffer.data(), positions, sizeof positions);
    return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0, "translation": [0, 0.5, 0]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                 "min": [0, 0, 0], "max": [1, 1, 0]}],
  "bufferViews": [{"buffer": 0, "byteLength": 36}],
  "buffers": [{"byteLength": 36, "uri": "data:application/octet-stream;base64,)" +
           base64(buffer) + R"("}]})";
}

// An 8 x 4 Radiance file, flat (not run-length encoded) RGBE scanlines.
Bytes hdrBytes() {
    Bytes b = text("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=1.0\n\n-Y 4 +X 8\n");
    for (int i = 0; i < 32; ++i)
        for (std::uint8_t v : {std::uint8_t(100 + i), std::uint8_t(50 + 2 * i), std::uint8_t(200 - i), std::uint8_t(128)})
            b.push_back(v);
    return b;
}

// The support files every scene seed names: a map and a mesh beside it.
void writeSceneSupport() {
    writeBytes(fuzzDir() / "env.hdr", hdrBytes());
    writeBytes(fuzzDir() / "tri.gltf", text(gltfText()));
}

// Every mesh format's reader: loadMesh tells them apart by content.
void readMesh(const fs::path& p) {
    srbf::scene::ObjectGeometry geometry;
    srbf::scene::MeshStats stats;
    srbf::scene::loadMesh(p, glm::dmat4(1.0), geometry, stats);
}

// One fuzz target: its seed and the reader that must survive any mutation of it.
struct Target {
    const char* name;
    const char* extension;  // of the file the reader is given
    std::function<Bytes()> seed;
    std::function<void(const fs::path&)> read;
    int iterations = 2000;  // of the test (SRBF_FUZZ_ITERATIONS overrides every target's)
};

const std::vector<Target>& targets() {
    static const std::vector<Target> all = {
        {"scene", ".json",
         [] {
             writeSceneSupport();
             return text(R"({"camera": {"eye": [0, 1, 3], "target": [0, 0.5, 0], "fov_y": 40, "width": 8, "height": 6},
 "envmaps": [{"file": "env.hdr", "rotation": [10, 30, 0], "scale": 2}],
 "materials": {"white": {"type": "lambert", "albedo": [0.8, 0.8, 0.8]}},
 "objects": [{"sphere": {"center": [0, 0.5, 0], "radius": 0.5, "subdivisions": 1}, "material": "white"},
             {"plane": {"center": [0, 0, 0], "normal": [0, 1, 0], "size": 4}, "material": "white"},
             {"mesh": "tri.gltf", "material": "white", "transform": {"translate": [0, 1, 0], "scale": 0.5}}]})");
         },
         [](const fs::path& p) { (void)srbf::scene::loadScene(p); }},
        {"gltf", ".gltf", [] { return text(gltfText()); },
         readMesh},
        {"ply", ".ply",
         [] {
             // A binary little-endian PLY (float positions, a quad and a triangle), after an
             // ASCII one: mutations reach both readers' paths.
             std::string t = "ply\nformat binary_little_endian 1.0\ncomment fuzz seed\nelement vertex 4\n"
                             "property float x\nproperty float y\nproperty float z\nelement face 2\n"
                             "property list uchar int vertex_indices\nend_header\n";
             const float v[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0.5f};
             t.append(reinterpret_cast<const char*>(v), sizeof(v));
             const unsigned char quad[17] = {4, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0};
             t.append(reinterpret_cast<const char*>(quad), sizeof(quad));
             const unsigned char tri[13] = {3, 0, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0};
             t.append(reinterpret_cast<const char*>(tri), sizeof(tri));
             return text(t);
         },
         readMesh},
        {"ply_ascii", ".ply",
         [] {
             return text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                         "property float nx\nproperty float ny\nproperty float nz\nelement face 2\n"
                         "property list uchar int vertex_indices\nend_header\n0 0 0 0 0 1\n1 0 0 0 0 1\n1 1 0 0 0 1\n"
                         "0 1 0.5 0 0 1\n4 0 1 2 3\n3 0 2 3\n");
         },
         readMesh},
        {"obj", ".obj",
         [] {
             return text("# fuzz seed\no quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0.5\nvn 0 0 1\nvt 0 0\n"
                         "f 1//1 2//1 3//1 4//1\nf -4 -2 -1\nl 1 2\n");
         },
         readMesh},
        {"exr", ".exr",
         [] {
             srbf::io::Image image(8, 4);
             for (std::size_t i = 0; i < image.rgb.size(); ++i) image.rgb[i] = 0.1f * float(i % 17);
             const fs::path p = fuzzDir() / "seed.exr";
             srbf::io::writeExr(p, image);
             return readBytes(p);
         },
         [](const fs::path& p) { (void)srbf::io::readImage(p); }},
        {"hdr", ".hdr", [] { return hdrBytes(); }, [](const fs::path& p) { (void)srbf::io::readImage(p); }},
        {"cornell", ".brdf",
         [] {
             // The header and first rows of a bundled measurement.
             std::ifstream f(fs::path(SRBF_SCENES) / "brdf" / "garnet_red.brdf");
             std::string line, out;
             for (int i = 0; i < 24 && std::getline(f, line); ++i) out += line + "\n";
             return text(out);
         },
         [](const fs::path& p) { (void)srbf::io::readCornellSamples(p); }},
        {"merl", ".binary",
         [] {
             // A MERL file of a smooth made-up BRDF (every file has MERL's exact size): most
             // mutants change the size and must be refused by it, the rest parsed whole.
             const srbf::io::BrdfTable t = srbf::io::tabulate(
                 90, 90, 180, [](const glm::dvec3& wi, const glm::dvec3& wo) { return glm::dvec3(0.1 + 0.05 * wi.z * wo.z); },
                 "fuzz seed");
             const fs::path p = fuzzDir() / "seed_table.binary";
             srbf::io::writeMerl(p, t);
             return readBytes(p);
         },
         [](const fs::path& p) { (void)srbf::io::loadMerl(p); }, 40},
        {"rgl", ".bsdf",
         [] {
             // A small isotropic RGB file: 2 measured theta_o, 3 x 3 and 4 x 4 grids.
             using srbf::test::floats;
             const std::vector<float> grid9(9, 0.5f), grid2x16(2 * 16, 1.0f), rgb(2 * 3 * 9, 0.3f);
             return text(srbf::test::tensorFile(
                 {srbf::test::bytes("description", std::string("fuzz seed") + '\0'), floats("phi_i", {1}, {0.0f}),
                  floats("theta_i", {2}, {0.0f, 1.2f}), floats("sigma", {2, 3}, {1, 0.8f, 0.5f, 1, 0.8f, 0.5f}),
                  floats("ndf", {2, 3}, {2, 1, 0.1f, 2, 1, 0.1f}), floats("vndf", {1, 2, 4, 4}, grid2x16),
                  floats("luminance", {1, 2, 3, 3}, std::vector<float>(18, 1.0f)), floats("rgb", {1, 2, 3, 3, 3}, rgb),
                  srbf::test::bytes("jacobian", std::string("\x01", 1))}));
         },
         [](const fs::path& p) {
             // The parser, then every lookup path (tabulating the whole table is too slow here).
             const srbf::io::RglBsdf b(p);
             const glm::dvec3 wo(0.3, 0.2, 0.93), wi(-0.5, 0.1, 0.86);
             (void)b.eval(wi, wo);
             (void)b.pdf(wi, wo);
             (void)b.sample(wo, glm::dvec2(0.3, 0.7));
         }},
        {"brdf_lobes", ".lobes",
         [] {
             srbf::fit::BrdfLobeFile f;
             f.inputHash = 0x1234;
             f.inputSource = "garnet_red.brdf";
             f.layout = srbf::fit::BrdfBinLayout{2, 8, 16, 80.0};
             f.lobes = 2;
             f.lambdaMin = 0.05f;
             f.lambdaMax = 1000.0f;
             f.maxRounds = 3;
             f.threshold = 1e-3;
             f.relativeError = 0.04;
             for (int b = 0; b < 2; ++b) {
                 srbf::fit::BrdfBinFit bin;
                 bin.thetaO = srbf::fit::brdfBinThetaO(b, 2);
                 bin.relativeError = 0.01;
                 const double a = 0.3 * b;
                 bin.lobes = {{glm::vec3(float(std::sin(a)), 0.0f, float(std::cos(a))), 12.5f, glm::vec3(0.1f, 0.2f, 0.3f)},
                              {glm::vec3(0.0f, 0.0f, 1.0f), 0.5f, glm::vec3(0.0f, 1e-7f, 0.7f)}};
                 f.bins.push_back(bin);
             }
             std::ostringstream out;
             srbf::fit::writeBrdfLobes(out, f);
             return text(out.str());
         },
         [](const fs::path& p) { (void)srbf::fit::readBrdfLobeFile(p); }},
        {"env_lobes", ".lobes",
         [] {
             srbf::fit::EnvLobeFile file;
             file.inputHash = 0x1234;
             file.inputWidth = file.fitWidth = 64;
             file.inputHeight = file.fitHeight = 32;
             file.requestedLobes = 2;
             file.lambdaMin = 1.0f;
             file.lambdaMax = 1000.0f;
             file.maxRounds = 3;
             file.lobes = {{glm::vec3(0, 1, 0), 4.0f, glm::vec3(0.5f)}, {glm::vec3(1, 0, 0), 300.0f, glm::vec3(20.0f)}};
             std::ostringstream out;
             srbf::fit::writeEnvLobes(out, file);
             return text(out.str());
         },
         [](const fs::path& p) { (void)srbf::fit::readEnvLobeFile(p); }},
    };
    return all;
}

const Target& targetNamed(const std::string& name) {
    for (const Target& t : targets())
        if (name == t.name) return t;
    std::fprintf(stderr, "unknown fuzz target %s\n", name.c_str());
    std::abort();
}

// Reads `input` as target t does; an exception is a refusal, which is fine.
void runOne(const Target& t, const Bytes& input) {
    const fs::path p = fuzzDir() / (std::string("input_") + t.name + t.extension);
    writeBytes(p, input);
    try {
        t.read(p);
    } catch (const std::exception&) {
    }
}

// 1-4 random edits of `b`.
Bytes mutate(Bytes b, const Bytes& seed, std::mt19937& rng) {
    auto pick = [&](std::size_t n) { return std::size_t(std::uniform_int_distribution<std::size_t>(0, n - 1)(rng)); };
    static const std::uint8_t special[] = {0, 1, 0x7f, 0x80, 0xff, '0', '9', '-', '+', '.', 'e', '"', '[', ']', '{', '}', ',', ':', '\n', ' '};
    static const char* numbers[] = {"1e308", "-1", "0", "nan", "inf", "99999999999", "-1e-320", "4294967296", "1e39", "65536"};
    const int edits = 1 + int(pick(4));
    for (int e = 0; e < edits; ++e) {
        if (b.empty()) b.push_back(0);
        const std::size_t at = pick(b.size());
        switch (pick(8)) {
            case 0: b[at] ^= std::uint8_t(1u << pick(8)); break;
            case 1: b[at] = special[pick(sizeof special)]; break;
            case 2: b.erase(b.begin() + std::ptrdiff_t(at), b.begin() + std::ptrdiff_t(std::min(b.size(), at + 1 + pick(16)))); break;
            case 3: {  // duplicate a range
                const std::size_t n = std::min(b.size() - at, 1 + pick(64));
                const Bytes chunk(b.begin() + std::ptrdiff_t(at), b.begin() + std::ptrdiff_t(at + n));
                b.insert(b.begin() + std::ptrdiff_t(pick(b.size())), chunk.begin(), chunk.end());
                break;
            }
            case 4: b.resize(at); break;  // truncate
            case 5: {  // a number where a digit was
                const std::string n = numbers[pick(std::size(numbers))];
                b.insert(b.begin() + std::ptrdiff_t(at), n.begin(), n.end());
                break;
            }
            case 6: {  // splice in a piece of the seed from elsewhere
                const std::size_t from = pick(seed.size()), n = std::min(seed.size() - from, 1 + pick(32));
                b.insert(b.begin() + std::ptrdiff_t(at), seed.begin() + std::ptrdiff_t(from), seed.begin() + std::ptrdiff_t(from + n));
                break;
            }
            default: b.insert(b.begin() + std::ptrdiff_t(at), std::uint8_t(pick(256))); break;
        }
    }
    return b;
}

}  // namespace

#ifdef SRBF_LIBFUZZER
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    static const Target& t = targetNamed(SRBF_FUZZ_TARGET);
    static const bool seeded = (writeSceneSupport(), true);
    (void)seeded;
    runOne(t, Bytes(data, data + size));
    return 0;
}
#else
class Fuzz : public ::testing::TestWithParam<std::string> {};

TEST_P(Fuzz, ReaderSurvivesMutatedInputs) {
    const Target& t = targetNamed(GetParam());
    const Bytes seed = t.seed();
    // The seed itself must be read without an error, or the mutations would start from a refusal.
    const fs::path p = fuzzDir() / (std::string("seed_") + t.name + t.extension);
    writeBytes(p, seed);
    ASSERT_NO_THROW(t.read(p)) << t.name << ": the seed is not a valid input";
    const char* env = std::getenv("SRBF_FUZZ_ITERATIONS");
    const int iterations = env ? std::atoi(env) : t.iterations;
    std::mt19937 rng(std::uint32_t(std::hash<std::string>{}(t.name)));
    Bytes current = seed;
    for (int i = 0; i < iterations; ++i) {
        // Mostly fresh mutants of the seed, sometimes a mutant of the last one (deeper edits).
        current = mutate(i % 4 == 3 ? current : seed, seed, rng);
        runOne(t, current);
    }
    std::printf("%s: %d mutated inputs read or refused\n", t.name, iterations);
}

INSTANTIATE_TEST_SUITE_P(Readers, Fuzz, ::testing::Values("scene", "gltf", "ply", "ply_ascii", "obj", "exr", "hdr", "cornell",
                                                            "merl", "rgl", "brdf_lobes", "env_lobes"),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });
#endif
