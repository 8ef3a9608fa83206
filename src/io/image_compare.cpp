#include "io/image_compare.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace srbf::io {

namespace {

void countNonFinite(const Image& img, std::size_t& nan, std::size_t& inf) {
    for (float v : img.rgb) {
        if (std::isnan(v)) ++nan;
        else if (std::isinf(v)) ++inf;
    }
}

bool finiteTexel(const float* t) { return std::isfinite(t[0]) && std::isfinite(t[1]) && std::isfinite(t[2]); }

}  // namespace

CompareResult compareImages(const Image& a, const Image& b) {
    if (a.width != b.width || a.height != b.height)
        throw std::invalid_argument("image sizes differ: " + std::to_string(a.width) + "x" +
                                    std::to_string(a.height) + " vs " + std::to_string(b.width) + "x" +
                                    std::to_string(b.height));
    const std::size_t n = std::size_t(a.width) * std::size_t(a.height);
    if (a.rgb.size() != n * 3 || b.rgb.size() != n * 3)
        throw std::invalid_argument("image pixel buffer does not match its size");

    CompareResult r;
    r.width = a.width;
    r.height = a.height;
    r.pixelsTotal = n;
    countNonFinite(a, r.nanA, r.infA);
    countNonFinite(b, r.nanB, r.infB);

    double sumSq = 0.0, sumRel = 0.0, maxAbs = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        const float* ta = &a.rgb[i * 3];
        const float* tb = &b.rgb[i * 3];
        if (!finiteTexel(ta) || !finiteTexel(tb)) continue;
        ++r.pixelsCompared;
        for (int c = 0; c < 3; ++c) {
            const double d = double(ta[c]) - double(tb[c]);
            const double bb = double(tb[c]);
            sumSq += d * d;
            sumRel += d * d / (bb * bb + kRelMseEpsilon);
            maxAbs = std::max(maxAbs, std::abs(d));
        }
    }
    if (r.pixelsCompared == 0) {
        r.rmse = r.relMse = r.maxAbs = std::numeric_limits<double>::quiet_NaN();
    } else {
        const double count = 3.0 * double(r.pixelsCompared);
        r.rmse = std::sqrt(sumSq / count);
        r.relMse = sumRel / count;
        r.maxAbs = maxAbs;
    }
    return r;
}

Image relMseMap(const Image& a, const Image& b) {
    if (a.width != b.width || a.height != b.height || a.rgb.size() != b.rgb.size())
        throw std::invalid_argument("image sizes differ: " + std::to_string(a.width) + "x" +
                                    std::to_string(a.height) + " vs " + std::to_string(b.width) + "x" +
                                    std::to_string(b.height));
    Image map(a.width, a.height);
    for (std::size_t i = 0; i < a.rgb.size() / 3; ++i) {
        const float* ta = &a.rgb[i * 3];
        const float* tb = &b.rgb[i * 3];
        double e = std::numeric_limits<double>::quiet_NaN();
        if (finiteTexel(ta) && finiteTexel(tb)) {
            e = 0.0;
            for (int c = 0; c < 3; ++c) {
                const double d = double(ta[c]) - double(tb[c]);
                e += d * d / (double(tb[c]) * double(tb[c]) + kRelMseEpsilon) / 3.0;
            }
        }
        for (int c = 0; c < 3; ++c) map.rgb[i * 3 + c] = float(e);
    }
    return map;
}

}  // namespace srbf::io
