// srbf compare A B: difference metrics between a test image and a reference.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "io/atomic_file.h"
#include "io/files.h"
#include "io/image.h"
#include "io/image_compare.h"

namespace srbf::cli {

namespace {

struct CompareOptions {
    std::string a;
    std::string b;
    std::string errorMap;
    std::uint32_t worst = 0;
    bool json = false;
};

void runCompare(const CompareOptions& o) {
    // Raw: compare what the files hold; NaN/Inf/negatives are counted, not rejected or clamped.
    const io::Image a = io::readImage(o.a, io::TexelPolicy::Raw);
    const io::Image b = io::readImage(o.b, io::TexelPolicy::Raw);
    if (a.width != b.width || a.height != b.height)
        throw std::runtime_error("image sizes differ: " + o.a + " is " + std::to_string(a.width) + "x" +
                                 std::to_string(a.height) + ", " + o.b + " is " + std::to_string(b.width) + "x" +
                                 std::to_string(b.height));
    if (!o.errorMap.empty()) io::checkOutputs({{"--error-map", o.errorMap}}, {o.a, o.b});
    const io::CompareResult r = io::compareImages(a, b);
    const io::Image map = o.errorMap.empty() && o.worst == 0 ? io::Image() : io::relMseMap(a, b);
    if (!o.errorMap.empty())
        io::writeFilesTogether({{o.errorMap, [&](const std::filesystem::path& tmp) { io::writeExr(tmp, map); }}});
    // The pixels with the largest relMSE, largest first (non-finite ones are not ranked).
    std::vector<std::size_t> worst;
    if (o.worst > 0) {
        for (std::size_t i = 0; i < map.rgb.size() / 3; ++i)
            if (std::isfinite(map.rgb[3 * i])) worst.push_back(i);
        const std::size_t n = std::min<std::size_t>(o.worst, worst.size());
        std::partial_sort(worst.begin(), worst.begin() + std::ptrdiff_t(n), worst.end(),
                          [&](std::size_t x, std::size_t y) { return map.rgb[3 * x] > map.rgb[3 * y]; });
        worst.resize(n);
    }
    const double total = r.relMse * double(r.pixelsCompared);  // the sum of the pixels' relMSE

    if (o.json) {
        // NaN metrics (no comparable pixel) become null.
        nlohmann::json j = {
            {"a", {{"path", o.a}, {"nan", r.nanA}, {"inf", r.infA}}},
            {"b", {{"path", o.b}, {"nan", r.nanB}, {"inf", r.infB}}},
            {"width", r.width},
            {"height", r.height},
            {"pixels_total", r.pixelsTotal},
            {"pixels_compared", r.pixelsCompared},
            {"rmse", r.rmse},
            {"relmse", r.relMse},
            {"max_abs", r.maxAbs},
        };
        if (o.worst > 0) {
            j["worst"] = nlohmann::json::array();
            for (std::size_t i : worst)
                j["worst"].push_back({{"x", i % std::size_t(a.width)}, {"y", i / std::size_t(a.width)},
                                      {"relmse", map.rgb[3 * i]}, {"share", map.rgb[3 * i] / total},
                                      {"a", {a.rgb[3 * i], a.rgb[3 * i + 1], a.rgb[3 * i + 2]}},
                                      {"b", {b.rgb[3 * i], b.rgb[3 * i + 1], b.rgb[3 * i + 2]}}});
        }
        std::printf("%s\n", j.dump(2).c_str());
        return;
    }
    std::printf("A:               %s (%dx%d)\n", o.a.c_str(), r.width, r.height);
    std::printf("B (reference):   %s\n", o.b.c_str());
    std::printf("pixels compared: %zu of %zu (both finite)\n", r.pixelsCompared, r.pixelsTotal);
    std::printf("RMSE:            %.9g\n", r.rmse);
    std::printf("relMSE:          %.9g\n", r.relMse);
    std::printf("max abs error:   %.9g\n", r.maxAbs);
    std::printf("A NaN values:    %zu\n", r.nanA);
    std::printf("A Inf values:    %zu\n", r.infA);
    std::printf("B NaN values:    %zu\n", r.nanB);
    std::printf("B Inf values:    %zu\n", r.infB);
    if (!worst.empty()) std::printf("worst pixels (x, y: relMSE, share of the total; A; B):\n");
    for (std::size_t i : worst)
        std::printf("  %4zu %4zu: %.4g, %.2f%%; A (%.5g, %.5g, %.5g); B (%.5g, %.5g, %.5g)\n", i % std::size_t(a.width),
                    i / std::size_t(a.width), map.rgb[3 * i], 100.0 * map.rgb[3 * i] / total, a.rgb[3 * i],
                    a.rgb[3 * i + 1], a.rgb[3 * i + 2], b.rgb[3 * i], b.rgb[3 * i + 1], b.rgb[3 * i + 2]);
    if (!o.errorMap.empty()) std::printf("wrote %s (relMSE per pixel)\n", o.errorMap.c_str());
}

}  // namespace

void addCompare(CLI::App& app) {
    auto opts = std::make_shared<CompareOptions>();
    CLI::App* sub = app.add_subcommand("compare", "Compare an image A against a reference image B");
    sub->footer(
        "Metrics, over the pixels whose three channels are finite in both images (channels "
        "averaged):\n"
        "  RMSE     sqrt(mean (A-B)^2)\n"
        "  relMSE   mean (A-B)^2 / (B^2 + 0.01)   (B is the reference)\n"
        "  max abs  max |A-B|\n"
        "NaN and Inf channel values of each image are counted and left out of the metrics.\n"
        "Reads EXR (any compression) and Radiance .hdr; texel values are compared as stored.");
    sub->add_option("A", opts->a, "Test image (EXR or .hdr)")->required();
    sub->add_option("B", opts->b, "Reference image (EXR or .hdr)")->required();
    sub->add_flag("--json", opts->json, "Print one JSON object instead of text");
    sub->add_option("--error-map", opts->errorMap, "Write each pixel's relMSE (channels averaged) to this EXR");
    sub->add_option("--worst", opts->worst, "List the N pixels of largest relMSE with their values")->check(CLI::Range(0u, 1000000u));
    sub->callback([opts] { runCompare(*opts); });
}

}  // namespace srbf::cli
