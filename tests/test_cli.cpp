// The srbf command line, run as a subprocess: exit codes, error messages, `srbf compare`
// numbers against metrics computed here.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "io/image.h"
#include "rgl_util.h"

namespace fs = std::filesystem;
using srbf::io::Image;
using srbf::test::Result;
using srbf::test::quote;
using srbf::test::readText;
using srbf::test::runSrbf;
using srbf::test::scratch;
using srbf::test::writeText;

namespace {

void expectFailsNaming(const Result& r, const fs::path& file) {
    EXPECT_NE(r.rc, 0);
    EXPECT_EQ(r.err.rfind("srbf: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(file.string()), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;  // no partial report on stdout
}

// The number printed after `label` in compare's text output.
double field(const std::string& out, const std::string& label) {
    const std::regex re(label + R"(\s*([-+0-9.eEinfa]+))");
    std::smatch m;
    if (!std::regex_search(out, m, re)) {
        ADD_FAILURE() << "no '" << label << "' in:\n" << out;
        return std::numeric_limits<double>::quiet_NaN();
    }
    return std::stod(m[1].str());
}

// A valid EXR from srbf's writer (itself tested in test_io).
fs::path goodExr(const fs::path& dir, const std::string& name, int w = 5, int h = 4) {
    Image img(w, h);
    for (std::size_t i = 0; i < img.rgb.size(); ++i) img.rgb[i] = 0.1f * float(i % 17);
    const fs::path p = dir / name;
    srbf::io::writeExr(p, img);
    return p;
}

}  // namespace

TEST(Cli, HelpExitsZero) {
    const fs::path dir = scratch();
    const Result top = runSrbf({"--help"}, dir);
    EXPECT_EQ(top.rc, 0) << top.err;
    EXPECT_NE(top.out.find("compare"), std::string::npos) << top.out;
    EXPECT_NE(top.out.find("info"), std::string::npos) << top.out;

    const Result cmp = runSrbf({"compare", "--help"}, dir);
    EXPECT_EQ(cmp.rc, 0) << cmp.err;
    EXPECT_NE(cmp.out.find("relMSE"), std::string::npos) << cmp.out;
    EXPECT_NE(cmp.out.find("reference"), std::string::npos) << cmp.out;
    EXPECT_NE(cmp.out.find("--json"), std::string::npos) << cmp.out;

    const Result info = runSrbf({"info", "--help"}, dir);
    EXPECT_EQ(info.rc, 0) << info.err;

    const Result none = runSrbf({}, dir);  // a subcommand is required
    EXPECT_NE(none.rc, 0);
}

TEST(Cli, CompareBadInputsFailNamingTheFile) {
    const fs::path dir = scratch();
    const fs::path good = goodExr(dir, "good.exr", 64, 64);

    const fs::path missing = dir / "missing.exr";
    expectFailsNaming(runSrbf({"compare", missing.string(), good.string()}, dir), missing);
    expectFailsNaming(runSrbf({"compare", good.string(), missing.string()}, dir), missing);

    const std::string bytes = readText(good);
    const fs::path cut = dir / "truncated.exr";
    writeText(cut, bytes.substr(0, bytes.size() / 2));
    expectFailsNaming(runSrbf({"compare", cut.string(), good.string()}, dir), cut);

    const fs::path text = dir / "text.exr";
    writeText(text, "just some text\n");
    expectFailsNaming(runSrbf({"compare", good.string(), text.string()}, dir), text);

    const fs::path hdr = dir / "bad.hdr";
    writeText(hdr, "#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 64 +X 64\n" + std::string(64 * 64 * 4, '\x80'));
    expectFailsNaming(runSrbf({"compare", hdr.string(), good.string()}, dir), hdr);

    const fs::path small = goodExr(dir, "small.exr", 3, 2);
    const Result sizes = runSrbf({"compare", small.string(), good.string()}, dir);
    expectFailsNaming(sizes, small);
    EXPECT_NE(sizes.err.find("sizes differ"), std::string::npos) << sizes.err;
    EXPECT_NE(sizes.err.find("3x2"), std::string::npos) << sizes.err;
    EXPECT_NE(sizes.err.find("64x64"), std::string::npos) << sizes.err;
}

TEST(Cli, CompareMetricsMatchIndependentComputation) {
    const fs::path dir = scratch();
    const int w = 23, h = 11;
    Image b(w, h), a(w, h);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) {
                const float ref = 0.05f * float(x) + 0.3f * float(y * c) + (c == 2 ? 0.0f : 0.01f);
                b.texel(x, y)[c] = ref;
                // Known differences: a relative one everywhere, one big outlier, one sign flip.
                a.texel(x, y)[c] = ref * (1.0f + 0.01f * float((x + y + c) % 5 - 2));
            }
    a.texel(4, 3)[1] = b.texel(4, 3)[1] + 7.5f;  // the max abs error
    a.texel(9, 9)[0] = -b.texel(9, 9)[0];
    // Non-finite texels are counted and their pixels left out.
    a.texel(2, 5)[2] = std::numeric_limits<float>::quiet_NaN();
    a.texel(6, 1)[0] = std::numeric_limits<float>::infinity();
    b.texel(15, 7)[1] = -std::numeric_limits<float>::infinity();
    b.texel(15, 8)[1] = std::numeric_limits<float>::quiet_NaN();
    b.texel(15, 8)[2] = std::numeric_limits<float>::quiet_NaN();

    // Reference metrics, written out here.
    double sumSq = 0, sumRel = 0, maxAbs = 0;
    std::size_t compared = 0;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            bool finite = true;
            for (int c = 0; c < 3; ++c)
                finite = finite && std::isfinite(a.texel(x, y)[c]) && std::isfinite(b.texel(x, y)[c]);
            if (!finite) continue;
            ++compared;
            for (int c = 0; c < 3; ++c) {
                const double d = double(a.texel(x, y)[c]) - double(b.texel(x, y)[c]);
                const double r = b.texel(x, y)[c];
                sumSq += d * d;
                sumRel += d * d / (r * r + 0.01);
                maxAbs = std::max(maxAbs, std::abs(d));
            }
        }
    ASSERT_EQ(compared, std::size_t(w * h - 4));
    const double rmse = std::sqrt(sumSq / (3.0 * compared));
    const double relMse = sumRel / (3.0 * compared);
    std::printf("  expected RMSE %.9g relMSE %.9g max %.9g over %zu pixels\n", rmse, relMse, maxAbs, compared);

    const fs::path pa = dir / "a.exr", pb = dir / "b.exr";
    srbf::io::writeExr(pa, a);
    srbf::io::writeExr(pb, b);

    const Result text = runSrbf({"compare", pa.string(), pb.string()}, dir);
    ASSERT_EQ(text.rc, 0) << text.err;
    EXPECT_NEAR(field(text.out, "RMSE:"), rmse, 1e-7 * rmse);
    EXPECT_NEAR(field(text.out, "relMSE:"), relMse, 1e-7 * relMse);
    EXPECT_NEAR(field(text.out, "max abs error:"), maxAbs, 1e-7 * maxAbs);
    EXPECT_EQ(field(text.out, "pixels compared:"), double(compared));
    EXPECT_EQ(field(text.out, "A NaN values:"), 1.0);
    EXPECT_EQ(field(text.out, "A Inf values:"), 1.0);
    EXPECT_EQ(field(text.out, "B NaN values:"), 2.0);
    EXPECT_EQ(field(text.out, "B Inf values:"), 1.0);

    const Result js = runSrbf({"compare", "--json", pa.string(), pb.string()}, dir);
    ASSERT_EQ(js.rc, 0) << js.err;
    nlohmann::json j;
    ASSERT_NO_THROW(j = nlohmann::json::parse(js.out)) << js.out;
    EXPECT_NEAR(j.at("rmse").get<double>(), rmse, 1e-12 * rmse);
    EXPECT_NEAR(j.at("relmse").get<double>(), relMse, 1e-12 * relMse);
    EXPECT_NEAR(j.at("max_abs").get<double>(), maxAbs, 1e-12 * maxAbs);
    EXPECT_EQ(j.at("pixels_compared").get<std::size_t>(), compared);
    EXPECT_EQ(j.at("pixels_total").get<std::size_t>(), std::size_t(w * h));
    EXPECT_EQ(j.at("width").get<int>(), w);
    EXPECT_EQ(j.at("height").get<int>(), h);
    EXPECT_EQ(j.at("a").at("nan").get<int>(), 1);
    EXPECT_EQ(j.at("a").at("inf").get<int>(), 1);
    EXPECT_EQ(j.at("b").at("nan").get<int>(), 2);
    EXPECT_EQ(j.at("b").at("inf").get<int>(), 1);
    EXPECT_EQ(j.at("a").at("path").get<std::string>(), pa.string());
    EXPECT_EQ(j.at("b").at("path").get<std::string>(), pb.string());

    // The error map holds each pixel's relMSE (NaN where a channel is not finite), and --worst
    // ranks the pixels by it.
    const fs::path map = dir / "map.exr";
    const Result mapped = runSrbf({"compare", "--json", "--worst", "3", "--error-map", map.string(), pa.string(), pb.string()}, dir);
    ASSERT_EQ(mapped.rc, 0) << mapped.err;
    const Image m = srbf::io::readImage(map, srbf::io::TexelPolicy::Raw);
    ASSERT_EQ(m.width, w);
    ASSERT_EQ(m.height, h);
    std::vector<std::pair<double, int>> pixels;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            double e = 0.0;
            bool finite = true;
            for (int c = 0; c < 3; ++c) {
                finite = finite && std::isfinite(a.texel(x, y)[c]) && std::isfinite(b.texel(x, y)[c]);
                const double d = double(a.texel(x, y)[c]) - double(b.texel(x, y)[c]);
                e += d * d / (double(b.texel(x, y)[c]) * b.texel(x, y)[c] + 0.01) / 3.0;
            }
            if (!finite) {
                EXPECT_TRUE(std::isnan(m.texel(x, y)[0])) << x << ", " << y;
                continue;
            }
            EXPECT_NEAR(m.texel(x, y)[0], e, 1e-6 * e + 1e-12) << x << ", " << y;
            pixels.push_back({e, y * w + x});
        }
    std::sort(pixels.rbegin(), pixels.rend());
    const auto worst = nlohmann::json::parse(mapped.out).at("worst");
    ASSERT_EQ(worst.size(), 3u);
    for (int i = 0; i < 3; ++i) {
        EXPECT_EQ(worst[i].at("x").get<int>(), pixels[i].second % w) << "rank " << i;
        EXPECT_EQ(worst[i].at("y").get<int>(), pixels[i].second / w) << "rank " << i;
        EXPECT_NEAR(worst[i].at("share").get<double>(), pixels[i].first / (relMse * compared), 1e-6) << "rank " << i;
    }

    // Swapping the reference changes relMSE (B is the denominator) but not RMSE or max.
    const Result swapped = runSrbf({"compare", "--json", pb.string(), pa.string()}, dir);
    ASSERT_EQ(swapped.rc, 0) << swapped.err;
    const auto k = nlohmann::json::parse(swapped.out);
    EXPECT_NEAR(k.at("rmse").get<double>(), rmse, 1e-12 * rmse);
    EXPECT_GT(std::abs(k.at("relmse").get<double>() - relMse), 1e-3 * relMse);
}

// Across formats: the bundled .hdr against an EXR copy of it is identical, and the DWAB
// map's negatives are compared as stored (Raw), not clamped.
TEST(Cli, CompareAcrossFormatsAndRawTexels) {
    const fs::path dir = scratch();
    const fs::path hdr = fs::path(SRBF_SCENES) / "envmaps/grace.hdr";
    const fs::path copy = dir / "grace_copy.exr";
    srbf::io::writeExr(copy, srbf::io::readImage(hdr));
    const Result same = runSrbf({"compare", "--json", copy.string(), hdr.string()}, dir);
    ASSERT_EQ(same.rc, 0) << same.err;
    const auto j = nlohmann::json::parse(same.out);
    EXPECT_EQ(j.at("rmse").get<double>(), 0.0);
    EXPECT_EQ(j.at("max_abs").get<double>(), 0.0);
    EXPECT_EQ(j.at("pixels_compared").get<int>(), 256 * 128);

    const fs::path dwab = fs::path(SRBF_SCENES) / "envmaps/park_512_dwab_negatives.exr";
    const fs::path clamped = dir / "park_clamped.exr";
    const Image rad = srbf::io::readImage(dwab, srbf::io::TexelPolicy::Radiance);
    const Image raw = srbf::io::readImage(dwab, srbf::io::TexelPolicy::Raw);
    srbf::io::writeExr(clamped, rad);
    double maxAbs = 0;
    for (std::size_t i = 0; i < raw.rgb.size(); ++i) maxAbs = std::max(maxAbs, std::abs(double(raw.rgb[i]) - rad.rgb[i]));
    ASSERT_GT(maxAbs, 1000.0);  // the most negative texel, about -1876
    const Result diff = runSrbf({"compare", "--json", clamped.string(), dwab.string()}, dir);
    ASSERT_EQ(diff.rc, 0) << diff.err;
    EXPECT_EQ(nlohmann::json::parse(diff.out).at("max_abs").get<double>(), maxAbs);
}

// ---- srbf render ----------------------------------------------------------------------------

namespace {

// A tiny valid scene in `dir` using the bundled grace.hdr and garnet_red.brdf; `patch` edits
// the JSON text (to inject one mistake).
fs::path writeScene(const fs::path& dir, const std::string& material = "\"type\": \"lambert\"") {
    const fs::path scenes(SRBF_SCENES);
    const std::string text = R"({
  "camera": {"eye": [0, 0.5, 3], "target": [0, 0, 0], "fov_y": 40, "width": 24, "height": 16},
  "envmaps": [{"file": ")" + (scenes / "envmaps" / "grace.hdr").string() + R"("}],
  "materials": {"m": {)" + material + R"(}},
  "objects": [{"sphere": {"radius": 0.8, "subdivisions": 2}, "material": "m"}]
})";
    const fs::path file = dir / "scene.json";
    writeText(file, text);
    return file;
}

}  // namespace

TEST(Cli, RenderWritesExrAndPng) {
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir, "\"type\": \"measured\", \"file\": \"" +
                                               (fs::path(SRBF_SCENES) / "brdf" / "garnet_red.brdf").string() + "\"");
    for (const char* method : {"cosine", "env", "brdf", "mis", "ris", "oracle"}) {
        const fs::path out = dir / "out" / (std::string(method) + ".exr");
        const Result r = runSrbf({"render", scene.string(), "--out", out.string(), "--spp", "2", "--method", method,
                                  "--sampler", method == std::string("mis")   ? "independent"
                                              : method == std::string("env") ? "sobol"
                                                                             : "sobol-joint",
                                  "--validate"},
                                 dir);
        ASSERT_EQ(r.rc, 0) << r.err;
        const Image img = srbf::io::readImage(out);
        EXPECT_EQ(img.width, 24);
        EXPECT_EQ(img.height, 16);
        EXPECT_TRUE(fs::exists(fs::path(out).replace_extension(".png")));
    }
}

TEST(Cli, TheRglDragonSceneRendersWithEveryMethod) {
    // scenes/rgl/dragon_rgl.json (the dragon as a gzipped PLY in an RGL material, beside a Cornell
    // sphere) with the test's own RGL file (rgl_util.h's GGX model) for the felt, which is not
    // bundled: every method, the product sampler's two techniques included, renders finite
    // images; those that sample the map agree with mis's image mean within 1% at 16 spp (they
    // are within 0.15%). cosine and brdf find Grace's small lamps by chance (5-17% off at 16
    // spp): finite only; the estimator tests check them for bias.
    const fs::path dir = scratch(), scenes(SRBF_SCENES);
    writeText(dir / "ggx_rgb.bsdf", srbf::test::tensorFile(srbf::test::ggxShapedLuminanceFields()));
    std::string text = readText(scenes / "rgl" / "dragon_rgl.json");
    text = std::regex_replace(text, std::regex("\"\\.\\./"), "\"" + scenes.string() + "/");
    text = std::regex_replace(text, std::regex("acrylic_felt_green_rgb\\.bsdf"), (dir / "ggx_rgb.bsdf").string());
    ASSERT_NE(text.find("dragon_res4.ply.gz"), std::string::npos);
    writeText(dir / "scene.json", text);
    const std::vector<std::vector<std::string>> methods = {
        {"mis"}, {"cosine"}, {"env"}, {"brdf"}, {"mis", "--mis-compensation"}, {"ris"}, {"brdf-srbf"}, {"oracle"},
        {"srbf"}, {"srbf", "--srbf-technique", "products"}};
    double misMean = 0.0;
    for (const auto& m : methods) {
        std::vector<std::string> args = {"render", (dir / "scene.json").string(), "--method"};
        args.insert(args.end(), m.begin(), m.end());
        const fs::path out = dir / "out.exr";
        for (const char* a : {"--spp", "16", "--env-lobes", "8", "--brdf-lobes", "2", "--brdf-bins", "4", "--no-png"})
            args.push_back(a);
        args.insert(args.end(), {"--cache", (dir / "cache").string(), "--out", out.string()});
        const Result r = runSrbf(args, dir);
        ASSERT_EQ(r.rc, 0) << m[0] << ": " << r.err;
        EXPECT_NE(r.out.find("RGL warps"), std::string::npos) << r.out;
        const Image img = srbf::io::readImage(out);
        double sum = 0.0;
        for (float v : img.rgb) {
            ASSERT_TRUE(std::isfinite(v) && v >= 0.0f) << m[0];
            sum += v;
        }
        const double mean = sum / double(img.rgb.size());
        if (misMean == 0.0) misMean = mean;
        std::printf("%s%s: image mean %.5f (mis %.5f)\n", m[0].c_str(), m.size() > 1 ? " (option)" : "", mean, misMean);
        if (m[0] != "cosine" && m[0] != "brdf") {
            EXPECT_NEAR(mean, misMean, 0.01 * misMean) << m[0];
        }
    }
}

TEST(Cli, BenchMethodsKeepsTheAspectAndWritesEveryRun) {
    // 24x16 at --scale 0.5: 12x8, not square. 2 methods x 2 spp levels x 2 seeds at equal spp,
    // then 2 methods x 2 seeds at equal time: 12 CSV rows after the header.
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir);
    const fs::path csv = dir / "runs.csv", json = dir / "study.json", images = dir / "images";
    const Result r = runSrbf({"bench", "methods", scene.string(), "--methods", "mis,ris:4", "--spp", "2,4", "--seeds",
                              "2", "--scale", "0.5", "--reference-spp", "32", "--csv", csv.string(), "--json",
                              json.string(), "--images", images.string()},
                             dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.out.find("at 12x8"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("equal time"), std::string::npos) << r.out;
    std::istringstream lines(readText(csv));
    std::string line;
    int rows = 0, timeRows = 0;
    std::getline(lines, line);
    EXPECT_EQ(line.rfind("scene,width,height,method,mode,seed,spp,gpu_ms", 0), 0u) << line;
    while (std::getline(lines, line)) {
        ++rows;
        timeRows += line.find(",time,") != std::string::npos;
        EXPECT_NE(line.find(",12,8,"), std::string::npos) << line;
    }
    EXPECT_EQ(rows, 12);
    EXPECT_EQ(timeRows, 4);

    // The JSON holds the same runs, and tables whose relMSE is their runs' mean with the
    // reference's noise subtracted.
    const auto j = nlohmann::json::parse(readText(json));
    EXPECT_EQ(j.at("width").get<int>(), 12);
    EXPECT_EQ(j.at("height").get<int>(), 8);
    ASSERT_EQ(j.at("runs").size(), 12u);
    ASSERT_EQ(j.at("tables").size(), 3u);  // 2 and 4 spp, equal time
    for (const auto& t : j.at("tables")) {
        ASSERT_EQ(t.at("rows").size(), 2u);
        for (const auto& row : t.at("rows")) {
            double sum = 0.0;
            int n = 0;
            for (const auto& run : j.at("runs"))
                if (run.at("method") == row.at("method") && run.at("mode") == t.at("mode") &&
                    (t.at("mode") == "time" || run.at("spp") == t.at("spp"))) {
                    sum += run.at("relmse_minus_ref_noise").get<double>();
                    ++n;
                }
            EXPECT_EQ(n, 2) << t.dump();
            EXPECT_NEAR(row.at("relmse").get<double>(), sum / n, 1e-9 * std::abs(sum)) << t.dump();
        }
    }
    // Efficiency is 1 / (relMSE x GPU ms) relative to the table's baseline row, relMSE the same.
    for (const auto& t : j.at("tables")) {
        const nlohmann::json* base = nullptr;
        for (const auto& row : t.at("rows"))
            if (row.at("method") == t.at("baseline")) base = &row;
        ASSERT_NE(base, nullptr) << t.dump();
        for (const auto& row : t.at("rows")) {
            const double b = base->at("relmse").get<double>() * base->at("gpu_ms").get<double>();
            const double x = row.at("relmse").get<double>() * row.at("gpu_ms").get<double>();
            EXPECT_NEAR(row.at("efficiency").get<double>(), b / x, 1e-9 * b / x) << row.dump();
            EXPECT_NEAR(row.at("relmse_over_baseline").get<double>(),
                        row.at("relmse").get<double>() / base->at("relmse").get<double>(), 1e-9) << row.dump();
        }
    }
    // Equal time: every run stops at the pass that reaches the GPU budget (within one pass of it).
    double budget = 0.0;
    for (const auto& t : j.at("tables"))
        if (t.at("mode") == "time") budget = t.at("gpu_ms_budget").get<double>();
    ASSERT_GT(budget, 0.0);
    for (const auto& run : j.at("runs")) {
        if (run.at("mode") != "time") continue;
        const double ms = run.at("gpu_ms").get<double>(), last = run.at("last_pass_gpu_ms").get<double>();
        EXPECT_GE(ms, budget) << run.dump();
        EXPECT_LT(ms - last, budget) << run.dump();
    }
    // The images of the first seed (equal time) with their error maps, and the reference.
    for (const char* name : {"reference", "mis", "ris:4"}) {
        const Image img = srbf::io::readImage(images / (std::string(name) + ".exr"));
        EXPECT_EQ(img.width, 12) << name;
        EXPECT_TRUE(fs::exists(images / (std::string(name) + ".png"))) << name;
    }
    EXPECT_TRUE(fs::exists(images / "mis_error.png"));
    EXPECT_TRUE(fs::exists(images / "ris:4_error.png"));

    // tools/plot_study.py draws the figures and the report from these files (no re-rendering):
    // every file it promises, PNGs with a PNG signature, and an HTML page that links only files
    // that exist.
    const fs::path figures = dir / "figures", tool = fs::path(SRBF_SCENES).parent_path() / "tools" / "plot_study.py";
    for (const std::string& args : {quote(figures.string()) + " " + quote(csv.string()),
                                    quote(figures.string()) + " --images " + quote(images.string()),
                                    quote(figures.string()) + " --report " + quote(json.string())}) {
        const std::string cmd = "/usr/bin/python3 " + quote(tool.string()) + " " + args + " > " +
                                quote((dir / "plot.txt").string()) + " 2>&1";
        ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd << "\n" << readText(dir / "plot.txt");
    }
    for (const char* name : {"scene.png", "scene.pdf", "images_images.png", "images_images.pdf", "index.html"})
        EXPECT_TRUE(fs::exists(figures / name)) << name;
    for (const char* name : {"scene.png", "images_images.png"})
        EXPECT_EQ(readText(figures / name).substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << name;
    const std::string page = readText(figures / "index.html");
    EXPECT_NE(page.find("equal time"), std::string::npos);
    int links = 0;
    for (std::size_t at = page.find("src='"); at != std::string::npos; at = page.find("src='", at + 1)) {
        const std::size_t end = page.find('\'', at + 5);
        const std::string file = page.substr(at + 5, end - at - 5);
        EXPECT_TRUE(fs::exists(figures / file)) << file;
        ++links;
    }
    EXPECT_EQ(links, 1);  // scene.png; the image grid is named after its folder, not the scene
}

TEST(Cli, OutputsNeverReplaceInputsAndComeAsOneUnit) {
    const fs::path dir = scratch();
    const fs::path env = goodExr(dir, "env.exr", 8, 4);
    std::string text = readText(writeScene(dir));
    text.replace(text.find("\"file\": \"") + 9, text.find("grace.hdr") + 9 - (text.find("\"file\": \"") + 9), env.string());
    const fs::path scene = dir / "scene.json";
    writeText(scene, text);
    const std::string envBytes = readText(env), sceneBytes = readText(scene);
    auto fails = [&](const std::vector<std::string>& extra, const std::string& mentions) {
        std::vector<std::string> args = {"render", scene.string(), "--spp", "1"};
        args.insert(args.end(), extra.begin(), extra.end());
        const Result r = runSrbf(args, dir);
        EXPECT_NE(r.rc, 0) << r.out;
        EXPECT_NE(r.err.find(mentions), std::string::npos) << r.err;
        EXPECT_EQ(readText(env), envBytes);
        EXPECT_EQ(readText(scene), sceneBytes);
    };
    fails({"--out", env.string()}, "--out " + env.string() + ": is an input");
    fails({"--out", (dir / "x.exr").string(), "--png", scene.string()}, "--png");
    fails({"--out", (dir / "x.exr").string(), "--png", (dir / "x.exr").string()}, "is also the --out output");
    fs::create_symlink(env, dir / "alias.exr");
    fails({"--out", (dir / "alias.exr").string()}, "is an input");
    EXPECT_FALSE(fs::exists(dir / "x.exr"));
    // The PNG cannot be put in place (its path is a directory): neither file is written.
    fs::create_directories(dir / "taken.png");
    fails({"--out", (dir / "y.exr").string(), "--png", (dir / "taken.png").string()}, "taken.png");
    EXPECT_FALSE(fs::exists(dir / "y.exr"));
    // A temporary left by a process that no longer exists (killed mid-write) is removed.
    const pid_t child = fork();
    if (child == 0) _exit(0);
    ASSERT_GT(child, 0);
    waitpid(child, nullptr, 0);
    const fs::path stale = dir / (".z.exr.tmp." + std::to_string(child) + ".0");
    writeText(stale, "half-written");
    const Result ok = runSrbf({"render", scene.string(), "--spp", "1", "--out", (dir / "z.exr").string()}, dir);
    ASSERT_EQ(ok.rc, 0) << ok.err;
    EXPECT_FALSE(fs::exists(stale));
    EXPECT_TRUE(fs::exists(dir / "z.exr") && fs::exists(dir / "z.png"));
    for (const auto& e : fs::directory_iterator(dir))
        EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
}

TEST(Cli, BlackMapRendersBlackWithEveryMethod) {
    // No light: the env fit has no lobes, and srbf renders with env sampling, as mis does.
    const fs::path dir = scratch();
    const fs::path env = dir / "black.exr";
    srbf::io::writeExr(env, Image(8, 4));
    std::string text = readText(writeScene(dir));
    const std::size_t at = text.find("\"file\": \"") + 9;
    text.replace(at, text.find('"', at) - at, env.string());
    writeText(dir / "scene.json", text);
    for (const char* method : {"mis", "srbf", "brdf-srbf"}) {
        const fs::path out = dir / (std::string(method) + ".exr");
        const Result r = runSrbf({"render", (dir / "scene.json").string(), "--method", method, "--spp", "2", "--out",
                                  out.string(), "--env-lobes", "2", "--brdf-lobes", "1", "--brdf-bins", "2", "--no-cache"},
                                 dir);
        ASSERT_EQ(r.rc, 0) << method << ": " << r.err;
        const Image img = srbf::io::readImage(out);
        EXPECT_EQ(*std::max_element(img.rgb.begin(), img.rgb.end()), 0.0f) << method;
    }
    const Result r = runSrbf({"render", (dir / "scene.json").string(), "--aov", "", "--out", (dir / "a.exr").string()}, dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_NE(r.err.find("--aov"), std::string::npos) << r.err;
}

TEST(Cli, FitCacheEntriesAreCheckedAndRefittedWhenWrong) {
    const fs::path dir = scratch();
    const fs::path cache = dir / "cache";
    // Two scenes: their own maps and Lambert albedos, so their cache keys differ.
    auto scene = [&](const std::string& name, float albedo) {
        const fs::path env = goodExr(dir, name + ".exr", 16 + int(albedo * 10), 8);
        std::string text = readText(writeScene(dir, "\"type\": \"lambert\", \"albedo\": [" + std::to_string(albedo) +
                                                         ", " + std::to_string(albedo) + ", " + std::to_string(albedo) + "]"));
        const std::size_t at = text.find("\"file\": \"") + 9;
        text.replace(at, text.find('"', at) - at, env.string());
        writeText(dir / (name + ".json"), text);
        return dir / (name + ".json");
    };
    const fs::path a = scene("a", 0.3f), b = scene("b", 0.6f);
    auto render = [&](const fs::path& s, const fs::path& cacheDir) {
        return runSrbf({"render", s.string(), "--method", "srbf", "--spp", "1", "--out", (dir / "o.exr").string(),
                        "--env-lobes", "2", "--brdf-lobes", "1", "--brdf-bins", "2", "--cache", cacheDir.string()},
                       dir);
    };
    auto entries = [&](const std::string& prefix) {
        std::vector<fs::path> out;
        for (const auto& e : fs::directory_iterator(cache))
            if (e.path().filename().string().rfind(prefix, 0) == 0) out.push_back(e.path());
        std::sort(out.begin(), out.end());
        return out;
    };
    Result r = render(a, cache);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.out.find("fitting"), std::string::npos) << r.out;
    const fs::path envA = entries("env-").at(0), brdfA = entries("brdf-").at(0);
    r = render(a, cache);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_EQ(r.out.find("fitting"), std::string::npos) << r.out;  // both from the cache
    // A corrupt entry: refitted and replaced.
    const std::string good = readText(envA);
    writeText(envA, good.substr(0, good.size() / 2));
    r = render(a, cache);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.err.find("ignoring the cached fit " + envA.string()), std::string::npos) << r.err;
    EXPECT_EQ(readText(envA), good);
    // Entries that parse but hold another input's fit, under b's keys.
    r = render(b, cache);
    ASSERT_EQ(r.rc, 0) << r.err;
    for (const std::string prefix : {"env-", "brdf-"}) {
        const auto all = entries(prefix);
        ASSERT_EQ(all.size(), 2u);
        const fs::path& mine = prefix == "env-" ? envA : brdfA;
        const fs::path other = all[0] == mine ? all[1] : all[0];
        writeText(other, readText(mine));
        r = render(b, cache);
        ASSERT_EQ(r.rc, 0) << r.err;
        EXPECT_NE(r.err.find("ignoring the cached fit " + other.string() + " (fitted to another"), std::string::npos)
            << r.err;
        EXPECT_NE(readText(other), readText(mine));
    }
    // A cache folder that cannot be made: the render still succeeds.
    writeText(dir / "file", "x");
    r = render(a, dir / "file" / "cache");
    EXPECT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.err.find("cannot write the fit cache"), std::string::npos) << r.err;
}

TEST(Cli, TimeBudgetAndInterruptionWriteWhatWasRenderedMarkedPartial) {
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir);
    const std::string huge = std::to_string(1u << 20);
    // --time: stops at a pass boundary, exit 0, the spp reached stored.
    Result r = runSrbf({"render", scene.string(), "--spp", huge, "--time", "0.5", "--out", (dir / "t.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    Image img = srbf::io::readImage(dir / "t.exr");
    const long spp = std::stol(img.metadataValue("srbf:spp"));
    EXPECT_GE(spp, 4);
    EXPECT_LT(spp, 1l << 20);
    EXPECT_EQ(img.metadataValue("srbf:partial"), "yes");
    EXPECT_EQ(img.metadataValue("srbf:spp_requested"), huge);
    EXPECT_EQ(img.metadataValue("srbf:method"), "mis");
    EXPECT_EQ(img.metadataValue("srbf:sampler"), "sobol-joint");
    EXPECT_NE(r.out.find(std::to_string(spp) + " spp of " + huge), std::string::npos) << r.out;
    // SIGINT while rendering: the image so far, exit 130; a complete render is not partial.
    const fs::path out = dir / "i.exr", log = dir / "i.log";
    const pid_t child = fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
        const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        ::dup2(fd, 1);
        ::dup2(fd, 2);
        ::execl(SRBF_EXE, SRBF_EXE, "render", scene.c_str(), "--spp", huge.c_str(), "--out", out.c_str(), nullptr);
        _exit(127);
    }
    for (int i = 0; i < 600 && readText(log).find("scene ") == std::string::npos; ++i) ::usleep(100000);
    ::sleep(3);  // pipelines built, passes running
    ::kill(child, SIGINT);
    int status = 0;
    ASSERT_EQ(waitpid(child, &status, 0), child);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 130) << status << "\n" << readText(log);
    img = srbf::io::readImage(out);
    EXPECT_EQ(img.metadataValue("srbf:partial"), "yes");
    EXPECT_GE(std::stol(img.metadataValue("srbf:spp")), 4);
    EXPECT_TRUE(fs::exists(dir / "i.png"));
    EXPECT_NE(readText(log).find("interrupted"), std::string::npos) << readText(log);
    r = runSrbf({"render", scene.string(), "--spp", "8", "--out", (dir / "c.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    img = srbf::io::readImage(dir / "c.exr");
    EXPECT_EQ(img.metadataValue("srbf:partial"), "no");
    EXPECT_EQ(img.metadataValue("srbf:spp"), "8");
}

TEST(Cli, ResumedRenderIsBitIdenticalToAnUninterruptedOne) {
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir);
    Result r = runSrbf({"render", scene.string(), "--spp", "32", "--out", (dir / "full.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    // Stopped after its first pass (16 spp, the default pass), then continued into the same file.
    const fs::path part = dir / "part.exr";
    r = runSrbf({"render", scene.string(), "--spp", "32", "--time", "0.001", "--out", part.string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_EQ(srbf::io::readImage(part).metadataValue("srbf:spp"), "16");
    r = runSrbf({"render", scene.string(), "--spp", "32", "--resume", part.string(), "--out", part.string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    const Image full = srbf::io::readImage(dir / "full.exr"), resumed = srbf::io::readImage(part);
    EXPECT_EQ(resumed.metadataValue("srbf:spp"), "32");
    EXPECT_EQ(resumed.metadataValue("srbf:partial"), "no");
    ASSERT_EQ(full.rgb.size(), resumed.rgb.size());
    EXPECT_EQ(std::memcmp(full.rgb.data(), resumed.rgb.data(), full.rgb.size() * sizeof(float)), 0);
    // Other settings, or nothing to add: refused, naming what differs.
    r = runSrbf({"render", scene.string(), "--spp", "64", "--seed", "5", "--resume", part.string(), "--out",
                 (dir / "x.exr").string()},
                dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_NE(r.err.find("seed=0 (now seed=5)"), std::string::npos) << r.err;
    r = runSrbf({"render", scene.string(), "--spp", "32", "--resume", part.string(), "--out", (dir / "x.exr").string()}, dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_NE(r.err.find("already holds samples 0:32"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "x.exr"));
}

TEST(Cli, ShardsMergeBitIdenticalToOneRender) {
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir);
    auto render = [&](const std::vector<std::string>& extra, const fs::path& out) {
        std::vector<std::string> args = {"render", scene.string(), "--method", "mis", "--spp-per-pass", "4", "--no-png",
                                         "--out", out.string()};
        args.insert(args.end(), extra.begin(), extra.end());
        const Result r = runSrbf(args, dir);
        EXPECT_EQ(r.rc, 0) << r.err;
    };
    render({"--spp", "28"}, dir / "one.exr");
    // Three shards, the last not ending on a pass boundary, merged in any order.
    render({"--samples", "0:8"}, dir / "a.exr");
    render({"--samples", "8:20"}, dir / "b.exr");
    render({"--samples", "20:28"}, dir / "c.exr");
    Result r = runSrbf({"merge", (dir / "m.exr").string(), (dir / "c.exr").string(), (dir / "a.exr").string(),
                        (dir / "b.exr").string()},
                       dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    const Image one = srbf::io::readImage(dir / "one.exr"), merged = srbf::io::readImage(dir / "m.exr");
    ASSERT_EQ(one.rgb.size(), merged.rgb.size());
    EXPECT_EQ(std::memcmp(one.rgb.data(), merged.rgb.data(), one.rgb.size() * sizeof(float)), 0);
    EXPECT_EQ(one.sums, merged.sums);
    EXPECT_EQ(merged.metadataValue("srbf:samples"), "0:28");
    EXPECT_EQ(merged.metadataValue("srbf:spp"), "28");
    EXPECT_EQ(srbf::io::readImage(dir / "b.exr").metadataValue("srbf:spp"), "12");
    // A merged file merges again, and a shard resumes to the end of its range.
    render({"--samples", "20:24"}, dir / "c1.exr");
    render({"--samples", "20:28", "--resume", (dir / "c1.exr").string()}, dir / "c2.exr");
    r = runSrbf({"merge", (dir / "ab.exr").string(), (dir / "a.exr").string(), (dir / "b.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    r = runSrbf({"merge", (dir / "m2.exr").string(), (dir / "ab.exr").string(), (dir / "c2.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_EQ(srbf::io::readImage(dir / "m2.exr").sums, one.sums);

    // Refused, with the reason: overlap, a gap, other settings, a shard start off the pass grid,
    // an output that is a shard.
    r = runSrbf({"merge", (dir / "x.exr").string(), (dir / "a.exr").string(), (dir / "ab.exr").string()}, dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_NE(r.err.find("overlap"), std::string::npos) << r.err;
    r = runSrbf({"merge", (dir / "x.exr").string(), (dir / "a.exr").string(), (dir / "c.exr").string()}, dir);
    EXPECT_NE(r.err.find("samples 8:20 are in no shard"), std::string::npos) << r.err;
    render({"--samples", "8:20", "--seed", "3"}, dir / "b3.exr");
    r = runSrbf({"merge", (dir / "x.exr").string(), (dir / "a.exr").string(), (dir / "b3.exr").string()}, dir);
    EXPECT_NE(r.err.find("seed=0 (now seed=3)"), std::string::npos) << r.err;
    r = runSrbf({"render", scene.string(), "--samples", "2:8", "--out", (dir / "x.exr").string()}, dir);
    EXPECT_NE(r.err.find("multiple of --spp-per-pass"), std::string::npos) << r.err;
    r = runSrbf({"merge", (dir / "a.exr").string(), (dir / "a.exr").string(), (dir / "b.exr").string()}, dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_FALSE(fs::exists(dir / "x.exr"));
    // An input that changed between shards (here the scene file itself, by one byte).
    writeText(scene, readText(scene) + " ");
    render({"--samples", "8:20"}, dir / "b_changed.exr");
    r = runSrbf({"merge", (dir / "x.exr").string(), (dir / "a.exr").string(), (dir / "b_changed.exr").string()}, dir);
    EXPECT_NE(r.err.find("inputs="), std::string::npos) << r.err;
    // What made a file.
    r = runSrbf({"info", (dir / "m.exr").string()}, dir);
    EXPECT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.out.find("srbf:samples = 0:28"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("exact accumulation"), std::string::npos) << r.out;
}

TEST(Cli, CropEqualsTheSamePixelsOfTheWholeRender) {
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir);  // 24 x 16
    // Passes of 4, as the crop's shards below: sums are bit-identical at equal pass size.
    Result r = runSrbf({"render", scene.string(), "--spp", "8", "--spp-per-pass", "4", "--out", (dir / "whole.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    r = runSrbf({"render", scene.string(), "--spp", "8", "--spp-per-pass", "4", "--crop", "5", "3", "19", "12", "--out",
                 (dir / "crop.exr").string()},
                dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    const Image whole = srbf::io::readImage(dir / "whole.exr"), crop = srbf::io::readImage(dir / "crop.exr");
    ASSERT_EQ(crop.width, 14);
    ASSERT_EQ(crop.height, 9);
    // Its place in the whole image, as the EXR's data window in its display window.
    EXPECT_EQ(crop.originX, 5);
    EXPECT_EQ(crop.originY, 3);
    EXPECT_EQ(crop.fullWidth, 24);
    EXPECT_EQ(crop.fullHeight, 16);
    for (int y = 0; y < crop.height; ++y)
        for (int x = 0; x < crop.width; ++x)
            ASSERT_EQ(std::memcmp(crop.texel(x, y), whole.texel(x + 5, y + 3), 3 * sizeof(float)), 0) << x << ", " << y;
    // Shards of a crop merge into the crop, in its place.
    for (const char* range : {"0:4", "4:8"}) {
        r = runSrbf({"render", scene.string(), "--samples", range, "--spp-per-pass", "4", "--crop", "5", "3", "19", "12", "--no-png", "--out",
                     (dir / (std::string("crop_") + range[0] + ".exr")).string()},
                    dir);
        ASSERT_EQ(r.rc, 0) << r.err;
    }
    r = runSrbf({"merge", (dir / "crop_m.exr").string(), (dir / "crop_0.exr").string(), (dir / "crop_4.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    const Image merged = srbf::io::readImage(dir / "crop_m.exr");
    EXPECT_EQ(merged.originX, 5);
    EXPECT_EQ(merged.originY, 3);
    EXPECT_EQ(merged.fullWidth, 24);
    EXPECT_EQ(merged.rgb, crop.rgb);
    // A crop outside the image is refused before anything is rendered.
    r = runSrbf({"render", scene.string(), "--crop", "0", "0", "25", "16", "--out", (dir / "x.exr").string()}, dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_NE(r.err.find("x0 < x1 <= 24"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "x.exr"));
}

TEST(Cli, AovChannelsBesideTheRadianceEqualSingleAovRenders) {
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir);
    Result r = runSrbf({"render", scene.string(), "--spp", "4", "--aovs", "normal,depth,primitive", "--crop", "2", "1", "20", "15",
                        "--out", (dir / "all.exr").string()},
                       dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    const Image all = srbf::io::readImage(dir / "all.exr");
    r = runSrbf({"render", scene.string(), "--spp", "4", "--crop", "2", "1", "20", "15", "--out", (dir / "beauty.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_EQ(all.rgb, srbf::io::readImage(dir / "beauty.exr").rgb);  // the radiance is unchanged beside them
    auto layer = [&](const std::string& name) -> const std::vector<float>& {
        for (const auto& [n, v] : all.layers)
            if (n == name) return v;
        static const std::vector<float> none;
        ADD_FAILURE() << "no channel " << name;
        return none;
    };
    const std::vector<std::pair<std::string, std::vector<std::string>>> aovs = {
        {"normal", {"normal.X", "normal.Y", "normal.Z"}}, {"depth", {"depth.Z"}}, {"primitive", {"primitive.id"}}};
    for (const auto& [aov, channels] : aovs) {
        const fs::path one = dir / (aov + ".exr");
        r = runSrbf({"render", scene.string(), "--aov", aov, "--crop", "2", "1", "20", "15", "--out", one.string()}, dir);
        ASSERT_EQ(r.rc, 0) << r.err;
        const Image single = srbf::io::readImage(one, srbf::io::TexelPolicy::Raw);  // normals are negative too
        for (std::size_t c = 0; c < channels.size(); ++c) {
            const std::vector<float>& v = layer(channels[c]);
            ASSERT_EQ(v.size(), single.rgb.size() / 3) << channels[c];
            for (std::size_t i = 0; i < v.size(); ++i) ASSERT_EQ(v[i], single.rgb[3 * i + c]) << channels[c] << " pixel " << i;
        }
    }
    r = runSrbf({"render", scene.string(), "--aovs", "normal,albedo", "--out", (dir / "x.exr").string()}, dir);
    EXPECT_NE(r.err.find("--aovs albedo: unknown AOV"), std::string::npos) << r.err;
}

TEST(Cli, ABadDeviceFailsBeforeAnyFit) {
    const fs::path dir = scratch();
    const fs::path scene = writeScene(dir);
    const fs::path cache = dir / "cache";
    const Result r = runSrbf({"render", scene.string(), "--method", "srbf", "--device", "99", "--cache", cache.string(),
                              "--out", (dir / "x.exr").string()},
                             dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_NE(r.err.find("--device 99"), std::string::npos) << r.err;
    EXPECT_EQ(r.out.find("fitting"), std::string::npos) << r.out;
    EXPECT_FALSE(fs::exists(cache) && !fs::is_empty(cache));
}

TEST(Cli, FifosAreRefusedNotWaitedOn) {
    const fs::path dir = scratch();
    const fs::path fifo = dir / "fifo";
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    const fs::path exr = goodExr(dir, "a.exr");
    for (const std::vector<std::string>& args :
         {std::vector<std::string>{"render", fifo.string(), "--out", (dir / "x.exr").string()},
          {"compare", fifo.string(), exr.string()},
          {"fit", "env", fifo.string(), "--lobes", "2", "--out", (dir / "x.txt").string()}}) {
        const Result r = runSrbf(args, dir);
        expectFailsNaming(r, fifo);
        EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
    }
    // A glTF whose buffer is a FIFO: refused; whose (unused) image is one: read past.
    const float tri[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    writeText(dir / "tri.bin", std::string(reinterpret_cast<const char*>(tri), sizeof(tri)));
    auto gltf = [&](const std::string& buffer, const std::string& image) {
        return R"({"asset": {"version": "2.0"}, "buffers": [{"uri": ")" + buffer + R"(", "byteLength": 36}],
  "bufferViews": [{"buffer": 0, "byteLength": 36}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]}],
  "images": [{"uri": ")" + image + R"("}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}], "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0})";
    };
    std::string text = readText(writeScene(dir));
    text.replace(text.find("{\"sphere\""), text.find("\"material\": \"m\"}") - text.find("{\"sphere\""),
                 "{\"mesh\": \"mesh.gltf\", ");
    writeText(dir / "scene.json", text);
    writeText(dir / "mesh.gltf", gltf("fifo", "tri.bin"));
    Result r = runSrbf({"render", (dir / "scene.json").string(), "--spp", "1", "--out", (dir / "m.exr").string()}, dir);
    EXPECT_NE(r.rc, 0);
    EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << r.err;
    writeText(dir / "mesh.gltf", gltf("tri.bin", "fifo"));
    r = runSrbf({"render", (dir / "scene.json").string(), "--spp", "1", "--out", (dir / "m.exr").string()}, dir);
    EXPECT_EQ(r.rc, 0) << r.err;
}

TEST(Cli, RenderBadInputsFailWithoutOutput) {
    const fs::path dir = scratch();
    const fs::path out = dir / "never.exr";
    auto expectFails = [&](const std::vector<std::string>& args, const std::vector<std::string>& mentions) {
        const Result r = runSrbf(args, dir);
        EXPECT_NE(r.rc, 0) << r.err;
        EXPECT_EQ(r.err.rfind("srbf: error: ", 0), 0u) << r.err;
        for (const auto& m : mentions) EXPECT_NE(r.err.find(m), std::string::npos) << "no '" << m << "' in: " << r.err;
        EXPECT_FALSE(fs::exists(out));
        EXPECT_FALSE(fs::exists(fs::path(out).replace_extension(".png")));
    };
    // A scene with an unknown key, a missing scene file, a material that is not defined.
    fs::path scene = writeScene(dir);
    std::string text = readText(scene);
    text.replace(text.find("\"fov_y\""), 7, "\"fovy\"");
    writeText(scene, text);
    expectFails({"render", scene.string(), "--out", out.string()}, {scene.string(), "camera.fovy"});
    expectFails({"render", (dir / "missing.json").string(), "--out", out.string()}, {"missing.json"});
    scene = writeScene(dir);
    text = readText(scene);
    text.replace(text.find("\"material\": \"m\""), 15, "\"material\": \"gold\"");
    writeText(scene, text);
    expectFails({"render", scene.string(), "--out", out.string()}, {"objects[0].material"});
    // A truncated Cornell file and a MERL file of the wrong size as materials.
    const std::string cornell = readText(fs::path(SRBF_SCENES) / "brdf" / "garnet_red.brdf");
    writeText(dir / "cut.brdf", cornell.substr(0, cornell.size() / 2 + 7));
    scene = writeScene(dir, "\"type\": \"measured\", \"file\": \"" + (dir / "cut.brdf").string() + "\"");
    expectFails({"render", scene.string(), "--out", out.string()}, {"cut.brdf"});
    {
        // MERL's dimensions, then far too few doubles.
        std::string merl(1000, '\0');
        const std::int32_t dims[3] = {90, 90, 180};
        std::memcpy(merl.data(), dims, sizeof(dims));
        writeText(dir / "small.binary", merl);
    }
    scene = writeScene(dir, "\"type\": \"measured\", \"file\": \"" + (dir / "small.binary").string() + "\"");
    expectFails({"render", scene.string(), "--out", out.string()}, {"small.binary", "expected"});
    // Absurd parameters.
    scene = writeScene(dir);
    expectFails({"render", scene.string(), "--out", out.string(), "--method", "magic"}, {"--method"});
    expectFails({"render", scene.string(), "--out", out.string(), "--aov", "albedo"}, {"--aov"});
    expectFails({"render", scene.string(), "--out", out.string(), "--sampler", "halton"}, {"--sampler", "halton"});
    expectFails({"render", scene.string(), "--out", (dir / "x.png").string()}, {".exr"});
    expectFails({"render", scene.string(), "--out", out.string(), "--device", "no-such-device"}, {"no-such-device"});
}

TEST(Cli, SceneLobeFilesAreUsedOnlyForTheInputsTheyWereFittedTo) {
    // An env map's "lobes" (a file of `srbf fit env`) and a measured material's (`srbf fit brdf`)
    // replace the fits of --method srbf; a file fitted to another map or table is an error naming
    // it, with no output.
    const fs::path dir = scratch();
    const fs::path scenes(SRBF_SCENES);
    const fs::path grace = scenes / "envmaps" / "grace.hdr", uffizi = scenes / "envmaps" / "uffizi.hdr";
    const fs::path krylon = scenes / "brdf" / "krylon_blue.brdf", cayman = scenes / "brdf" / "cayman.brdf";
    for (const auto& [map, out] : {std::pair{grace, "grace.lobes"}, std::pair{uffizi, "uffizi.lobes"}})
        ASSERT_EQ(runSrbf({"fit", "env", map.string(), "--lobes", "3", "--out", (dir / out).string()}, dir).rc, 0);
    const Result fit = runSrbf({"fit", "brdf", krylon.string(), "--bins", "2", "--lobes", "1", "--out",
                                (dir / "krylon.lobes").string()},
                               dir);
    ASSERT_EQ(fit.rc, 0) << fit.err;
    auto scene = [&](const fs::path& map, const std::string& envLobes, const fs::path& brdf) {
        const std::string text = R"({
  "camera": {"eye": [0, 0.5, 3], "target": [0, 0, 0], "fov_y": 40, "width": 24, "height": 16},
  "envmaps": [{"file": ")" + map.string() + R"(", "lobes": ")" + envLobes + R"("}],
  "materials": {"m": {"type": "measured", "file": ")" + brdf.string() + R"(", "lobes": "krylon.lobes"}},
  "objects": [{"sphere": {"radius": 0.8, "subdivisions": 2}, "material": "m"}]
})";
        writeText(dir / "scene.json", text);
        return (dir / "scene.json").string();
    };
    const fs::path out = dir / "o.exr";
    const std::vector<std::string> flags = {"--method", "srbf", "--spp", "2", "--no-png", "--no-cache", "--out", out.string()};
    auto render = [&](const std::string& s) {
        std::vector<std::string> args = {"render", s};
        args.insert(args.end(), flags.begin(), flags.end());
        return runSrbf(args, dir);
    };
    Result r = render(scene(grace, "grace.lobes", krylon));
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.out.find("3 env lobes from " + (dir / "grace.lobes").string()), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("2 x 1 BRDF lobes from " + (dir / "krylon.lobes").string()), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("fitting"), std::string::npos) << r.out;
    EXPECT_TRUE(fs::exists(out));
    fs::remove(out);
    // (The scene's summary is printed before the lobe files are checked against the decoded inputs.)
    auto failsNaming = [&](const Result& res, const fs::path& file, const std::string& why) {
        EXPECT_NE(res.rc, 0);
        EXPECT_EQ(res.err.rfind("srbf: error: " + file.string(), 0), 0u) << res.err;
        EXPECT_NE(res.err.find(why), std::string::npos) << res.err;
        EXPECT_FALSE(fs::exists(out));
    };
    failsNaming(render(scene(grace, "uffizi.lobes", krylon)), dir / "uffizi.lobes", "fitted to another map");
    failsNaming(render(scene(grace, "grace.lobes", cayman)), dir / "krylon.lobes", "fitted to another BRDF");
    expectFailsNaming(render(scene(grace, "missing.lobes", krylon)), dir / "missing.lobes");
}

TEST(Cli, AFullDiskFailsTheRenderAndLeavesNothing) {
    // The output folder is a small tmpfs: once too small for the EXR, once for the PNG beside it.
    // Either way the render fails naming the output, and leaves neither file nor temporary.
    // Needs root to mount (skipped otherwise).
    const fs::path dir = scratch();
    const fs::path scene = fs::path(SRBF_SCENES) / "test_small.json";
    Result r = runSrbf({"render", scene.string(), "--spp", "1", "--out", (dir / "ref.exr").string()}, dir);
    ASSERT_EQ(r.rc, 0) << r.err;
    const std::uintmax_t page = 4096, exr = fs::file_size(dir / "ref.exr"), png = fs::file_size(dir / "ref.png");
    ASSERT_GT(png, 2 * page);  // so that one page more than the EXR cannot hold the PNG
    const fs::path disk = dir / "disk";
    fs::create_directories(disk);
    for (const std::uintmax_t size : {exr / 2, (exr + page - 1) / page * page + page}) {
        const std::string mount = "mount -t tmpfs -o size=" + std::to_string(size) + " tmpfs " + quote(disk.string()) + " 2>/dev/null";
        if (geteuid() != 0 || std::system(mount.c_str()) != 0) GTEST_SKIP() << "cannot mount a tmpfs here (needs root)";
        r = runSrbf({"render", scene.string(), "--spp", "1", "--out", (disk / "o.exr").string()}, dir);
        std::vector<fs::path> left;
        for (const auto& e : fs::directory_iterator(disk)) left.push_back(e.path());
        std::system(("umount " + quote(disk.string())).c_str());
        EXPECT_NE(r.rc, 0) << "tmpfs of " << size << " bytes";
        EXPECT_EQ(r.err.rfind("srbf: error: ", 0), 0u) << r.err;
        EXPECT_NE(r.err.find(size < exr ? "cannot write EXR" : "cannot write PNG"), std::string::npos) << r.err;
        EXPECT_NE(r.err.find((disk / ".o.").string()), std::string::npos) << r.err;  // the output's temporary
        EXPECT_TRUE(left.empty()) << left.size() << " files left, the first " << left.front();
    }
}
