#include "render/distribution.h"

#include <algorithm>
#include <stdexcept>

namespace srbf::render {

namespace {

// CDF of `w` (n entries) into out[0..n]; uniform when the sum is zero.
double appendCdf(const double* w, std::uint32_t n, std::vector<float>& out) {
    double sum = 0.0;
    for (std::uint32_t i = 0; i < n; ++i) sum += w[i];
    out.push_back(0.0f);
    double acc = 0.0;
    float prev = 0.0f;
    for (std::uint32_t i = 1; i <= n; ++i) {
        acc += w[i - 1];
        float c = i == n ? 1.0f : float(sum > 0.0 ? acc / sum : double(i) / n);
        if (c < prev) c = prev;  // float rounding must not make it decrease
        out.push_back(c);
        prev = c;
    }
    return sum;
}

}  // namespace

double appendDistribution2D(std::span<const double> weights, std::uint32_t width, std::uint32_t height,
                            std::vector<float>& out) {
    if (width == 0 || height == 0 || weights.size() != std::size_t(width) * height)
        throw std::invalid_argument("appendDistribution2D: weights do not match the grid");
    std::vector<double> rows(height, 0.0);
    for (std::uint32_t y = 0; y < height; ++y)
        for (std::uint32_t x = 0; x < width; ++x) {
            const double w = weights[std::size_t(y) * width + x];
            if (!(w >= 0.0)) throw std::invalid_argument("appendDistribution2D: negative or NaN weight");
            rows[y] += w;
        }
    const double total = appendCdf(rows.data(), height, out);
    for (std::uint32_t y = 0; y < height; ++y) appendCdf(&weights[std::size_t(y) * width], width, out);
    return total;
}

namespace {

// Resamples n cells of [0, 1) (in[0], in[stride], ...) into m: out[X] gets each in[x] in
// proportion to the share of cell x's interval that lies in cell X's.
std::vector<double> resampleCells(const double* in, std::size_t stride, std::uint32_t n, std::uint32_t m) {
    std::vector<double> out(m, 0.0);
    std::uint32_t X = 0;
    for (std::uint32_t x = 0; x < n; ++x) {
        // Cell x is [x m, (x + 1) m) in units of 1 / (n m); cell X is [X n, (X + 1) n).
        std::uint64_t lo = std::uint64_t(x) * m;
        const std::uint64_t hi = lo + m;
        while (lo < hi) {
            const std::uint64_t end = std::min<std::uint64_t>(hi, std::uint64_t(X + 1) * n);
            out[X] += in[std::size_t(x) * stride] * double(end - lo) / double(m);
            lo = end;
            if (lo == std::uint64_t(X + 1) * n && X + 1 < m) ++X;
        }
    }
    return out;
}

}  // namespace

std::vector<double> resampleGrid(std::span<const double> weights, std::uint32_t width, std::uint32_t height,
                                 std::uint32_t outWidth, std::uint32_t outHeight) {
    if (width == 0 || height == 0 || outWidth == 0 || outHeight == 0 || weights.size() != std::size_t(width) * height)
        throw std::invalid_argument("resampleGrid: weights do not match the grid");
    std::vector<double> rows(std::size_t(outWidth) * height);  // each row to outWidth cells
    for (std::uint32_t y = 0; y < height; ++y) {
        const std::vector<double> r = resampleCells(&weights[std::size_t(y) * width], 1, width, outWidth);
        std::copy(r.begin(), r.end(), rows.begin() + std::ptrdiff_t(std::size_t(y) * outWidth));
    }
    std::vector<double> out(std::size_t(outWidth) * outHeight);
    for (std::uint32_t x = 0; x < outWidth; ++x) {
        const std::vector<double> c = resampleCells(&rows[x], outWidth, height, outHeight);
        for (std::uint32_t y = 0; y < outHeight; ++y) out[std::size_t(y) * outWidth + x] = c[y];
    }
    return out;
}

}  // namespace srbf::render
