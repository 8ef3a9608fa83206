#pragma once
// A render's sum of samples, exact and independent of the order it is formed in: each pass's
// per-pixel float sums (as the GPU formed them, the same for a given pass whichever process
// renders it) become 128-bit fixed-point integers, 2^-48 the unit, and are added as integers.
// So a render split into sample ranges (shards, or an interrupted render and its resumption)
// adds up to the very bits of one render, whatever the grouping, provided the passes are the
// same (`srbf render --samples`, `srbf merge`). The range is +-6e23 per pixel and channel;
// values below 2^-48 (3.6e-15) in a pass sum are truncated.
//
// Stored in an EXR (io::Image::sums) as kSumWords (13) uint32 per pixel: for R, G and B the four
// little-endian 32-bit words of the two's-complement integer, then the number of non-finite
// samples that were dropped.
#include <glm/glm.hpp>

#include <cstdint>
#include "io/image.h"
#include <span>
#include <vector>

namespace srbf::render {

inline constexpr int kSumWords = io::kSumWordsPerPixel;

class Accumulation {
public:
    explicit Accumulation(std::size_t pixels) : sum_(3 * pixels, 0), dropped_(pixels, 0) {}
    // From io::Image::sums; throws std::invalid_argument if the size is not pixels * kSumWords.
    Accumulation(std::span<const std::uint32_t> words, std::size_t pixels);

    std::size_t pixels() const { return dropped_.size(); }
    // Adds one pass of the pixels from `at` on: per pixel rgb sums and the dropped count in w
    // (renderPass's buffer). Throws std::range_error on a non-finite sum or one beyond the range.
    void addPass(std::span<const glm::vec4> pass, std::size_t at = 0);
    void add(const Accumulation& other);  // same size
    std::vector<std::uint32_t> words() const;

    // The image of `samples` samples: rgb the float nearest to sum / samples, and the
    // accumulation itself (io::Image::sums). `image` has this many pixels. Returns the number
    // of dropped (non-finite) samples.
    std::uint64_t writeImage(io::Image& image, std::uint64_t samples) const;

private:
    std::vector<__int128> sum_;
    std::vector<std::uint64_t> dropped_;
};

}  // namespace srbf::render
