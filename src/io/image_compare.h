#pragma once
// Image difference metrics for `srbf compare` and the image regression tests.
#include <cstddef>

#include "io/image.h"

namespace srbf::io {

struct CompareResult {
    int width = 0;
    int height = 0;
    std::size_t pixelsTotal = 0;
    std::size_t pixelsCompared = 0;  // pixels whose 3 channels are finite in both images
    // Over the compared pixels and their 3 channels (NaN when no pixel is comparable):
    double rmse = 0.0;    // sqrt(mean (a-b)^2)
    double relMse = 0.0;  // mean (a-b)^2 / (b^2 + kRelMseEpsilon); b is the reference
    double maxAbs = 0.0;  // max |a-b|
    // Non-finite channel values in each image, over all pixels:
    std::size_t nanA = 0, infA = 0, nanB = 0, infB = 0;
};

inline constexpr double kRelMseEpsilon = 1e-2;

// `a` is the test image, `b` the reference. Throws std::invalid_argument if the sizes differ.
// A pixel with any NaN/Inf channel in either image is left out of the metrics (so one bad
// texel cannot poison them) and shows up in the counts instead.
CompareResult compareImages(const Image& a, const Image& b);

// The relMSE of each pixel (its 3 channels averaged), in every channel of the image returned;
// NaN where either image has a non-finite channel. The mean over the finite pixels is
// CompareResult::relMse. Throws as compareImages.
Image relMseMap(const Image& a, const Image& b);

}  // namespace srbf::io
