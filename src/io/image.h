#pragma once
// Image I/O: EXR (OpenEXR, every compression it supports) and Radiance .hdr in; float RGB
// EXR and a tone-mapped sRGB PNG preview out. Outputs are written atomically.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace srbf::io {

// Bad input: the message names the file and what is wrong with it.
class ImageError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

inline constexpr int kSumWordsPerPixel = 13;

// Linear RGB, 3 floats per texel, row-major, row 0 at the top of the image.
struct Image {
    int width = 0;
    int height = 0;
    std::vector<float> rgb;
    // Where these pixels lie in a larger image (a crop): EXR's data window within its display
    // window. fullWidth/fullHeight 0: the image is the whole.
    int originX = 0, originY = 0, fullWidth = 0, fullHeight = 0;
    // EXR string attributes named "srbf:..." (what made the image: spp, method, seed, ...),
    // written by writeExr and read back by readImage.
    std::vector<std::pair<std::string, std::string>> metadata;
    // A render's exact accumulation (render/accumulation.h: kSumWordsPerPixel words per
    // pixel), kept so that a partial render can be resumed and shards merged exactly; written
    // as UINT channels srbf.sum.{R0..R3, G0..G3, B0..B3, dropped}.
    std::vector<std::uint32_t> sums;
    // Further FLOAT channels, one value per pixel, named layer.channel (e.g. normal.X, depth.Z:
    // a render's AOVs beside its radiance); readImage reads every such channel of a file
    // except srbf.sum.*.
    std::vector<std::pair<std::string, std::vector<float>>> layers;

    // The value of metadata `key`, "" if absent.
    std::string metadataValue(const std::string& key) const {
        for (const auto& [k, v] : metadata)
            if (k == key) return v;
        return "";
    }

    Image() = default;
    Image(int w, int h) : width(w), height(h), rgb(std::size_t(w) * std::size_t(h) * 3, 0.0f) {}
    float* texel(int x, int y) { return &rgb[(std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3]; }
    const float* texel(int x, int y) const {
        return &rgb[(std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3];
    }
};

// What a read found among the texel values, counted per channel value of the returned RGB
// image (a Y texel therefore counts three times; alpha is never looked at).
struct TexelReport {
    std::size_t nan = 0;
    std::size_t inf = 0;
    std::size_t negative = 0;
    float minValue = 0.0f;  // over finite values, before any clamping
    float maxValue = 0.0f;
};

// The one policy for texels that are not finite non-negative radiance (DESIGN.md):
//  - Raw:      values are returned as stored (for `srbf compare`, which counts them).
//  - Radiance: NaN or Inf anywhere is an ImageError (the file is corrupt, nothing sane to
//              substitute); negative values (DWAB/ringing around suns) are clamped to 0
//              and counted in the report.
enum class TexelPolicy { Raw, Radiance };

// Reads .exr or .hdr (chosen by the file's magic number, not its name). EXR: half or float,
// RGB, RGBA (alpha dropped) or Y (grey, copied to RGB).
Image readImage(const std::filesystem::path& path, TexelPolicy policy = TexelPolicy::Radiance,
                TexelReport* report = nullptr);

// Float RGB EXR (ZIP compression) with the image's metadata, written to a temporary name and
// renamed.
void writeExr(const std::filesystem::path& path, const Image& image);

// 8-bit sRGB PNG preview: scaled by 2^exposure, clamped, sRGB-encoded. NaN/Inf show as magenta.
void writePngPreview(const std::filesystem::path& path, const Image& image, float exposure = 0.0f);

}  // namespace srbf::io
