#include "render/accumulation.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace srbf::render {
namespace {

constexpr int kFractionBits = 48;

// v * 2^48 as an integer: v = m 2^(e - 24) with m a 24-bit integer, so the product is m shifted
// by e + 24 bits, exact unless that shift is negative (|v| < 2^-24: bits below 2^-48 dropped,
// rounding towards zero).
__int128 toFixed(float v) {
    if (!std::isfinite(v)) throw std::range_error("a pass sum is not finite");
    if (v == 0.0f) return 0;
    int e = 0;
    const float fr = std::frexp(v, &e);
    const auto m = static_cast<std::int64_t>(std::ldexp(fr, 24));  // exact, |m| < 2^24
    const int shift = e - 24 + kFractionBits;
    if (shift > 126 - 24) throw std::range_error("a pass sum of " + std::to_string(v) + " is beyond the exact accumulation's range");
    if (shift >= 0) return static_cast<__int128>(m) * (static_cast<__int128>(1) << shift);
    if (shift <= -63) return 0;
    return m >= 0 ? static_cast<__int128>(m >> -shift) : -static_cast<__int128>((-m) >> -shift);
}

}  // namespace

Accumulation::Accumulation(std::span<const std::uint32_t> words, std::size_t pixels) : Accumulation(pixels) {
    if (words.size() != pixels * kSumWords)
        throw std::invalid_argument("an accumulation of " + std::to_string(words.size()) + " words for " +
                                    std::to_string(pixels) + " pixels (expected " + std::to_string(kSumWords) + " per pixel)");
    for (std::size_t i = 0; i < pixels; ++i) {
        const std::uint32_t* w = words.data() + i * kSumWords;
        for (int c = 0; c < 3; ++c) {
            unsigned __int128 u = 0;
            for (int k = 3; k >= 0; --k) u = (u << 32) | w[4 * c + k];
            sum_[3 * i + std::size_t(c)] = static_cast<__int128>(u);
        }
        dropped_[i] = w[12];
    }
}

void Accumulation::addPass(std::span<const glm::vec4> pass, std::size_t at) {
    if (at > pixels() || pass.size() > pixels() - at) throw std::invalid_argument("a pass beyond the accumulation's pixels");
    for (std::size_t k = 0; k < pass.size(); ++k) {
        const std::size_t i = at + k;
        for (int c = 0; c < 3; ++c) sum_[3 * i + std::size_t(c)] += toFixed(pass[k][c]);
        dropped_[i] += static_cast<std::uint64_t>(pass[k].w);
    }
}

void Accumulation::add(const Accumulation& other) {
    if (other.pixels() != pixels()) throw std::invalid_argument("accumulations of different sizes");
    for (std::size_t i = 0; i < sum_.size(); ++i) sum_[i] += other.sum_[i];
    for (std::size_t i = 0; i < dropped_.size(); ++i) dropped_[i] += other.dropped_[i];
}

std::vector<std::uint32_t> Accumulation::words() const {
    std::vector<std::uint32_t> out(pixels() * kSumWords);
    for (std::size_t i = 0; i < pixels(); ++i) {
        std::uint32_t* w = out.data() + i * kSumWords;
        for (int c = 0; c < 3; ++c) {
            auto u = static_cast<unsigned __int128>(sum_[3 * i + std::size_t(c)]);
            for (int k = 0; k < 4; ++k, u >>= 32) w[4 * c + k] = static_cast<std::uint32_t>(u);
        }
        w[12] = static_cast<std::uint32_t>(std::min<std::uint64_t>(dropped_[i], 0xFFFFFFFFu));
    }
    return out;
}

std::uint64_t Accumulation::writeImage(io::Image& image, std::uint64_t samples) const {
    if (image.rgb.size() != 3 * pixels()) throw std::invalid_argument("an image of another size than the accumulation");
    std::uint64_t dropped = 0;
    for (std::size_t i = 0; i < pixels(); ++i) {
        for (int c = 0; c < 3; ++c)
            image.rgb[3 * i + std::size_t(c)] = static_cast<float>(
                std::ldexp(static_cast<double>(sum_[3 * i + std::size_t(c)]), -kFractionBits) / double(samples));
        dropped += dropped_[i];
    }
    image.sums = words();
    return dropped;
}

}  // namespace srbf::render
