#pragma once
// The environment lobe file (`srbf fit env --out FILE`): a small, versioned text file.
//
//   srbf-env-lobes 1
//   input_hash 0123456789abcdef          hashImage() of the map that was fitted (hex)
//   input_size 1024 512
//   fit_size 256 128                     the grid the lobes were fitted on
//   settings lobes=100 max_error=0 lambda_min=0.05 lambda_max=20000 max_rounds=30 threshold=0.0001 init=greedy
//   rounds 12
//   relative_error 0.0123                 sqrt(E / sum dOmega |D|^2) on the full map
//   fit_relative_error 0.0101             the same on the fitting grid
//   lobe_count 100
//   # axis_x axis_y axis_z sharpness r g b
//   <lobe_count lines of 7 numbers>
//   end
//
// Numbers are written in the shortest form that reads back to the same float. Axes follow
// shaders/lib/latlong.glsl (y up); a lobe is rgb * exp(sharpness * (dot(w, axis) - 1)).
// Unknown `key value` lines before lobe_count are ignored (room for additions without a
// version bump); a change of meaning bumps the version.
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include "fit/env_fit.h"

namespace srbf::fit {

class LobeFileError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct EnvLobeFile {
    static constexpr int kVersion = 1;
    static constexpr int kMaxLobes = 1 << 16;

    std::uint64_t inputHash = 0;
    int inputWidth = 0;
    int inputHeight = 0;
    int fitWidth = 0;
    int fitHeight = 0;
    // The settings of the fit (those that change its result).
    int requestedLobes = 0;
    double maxError = 0;
    float lambdaMin = 0;
    float lambdaMax = 0;
    int maxRounds = 0;
    double threshold = 0;
    std::string init = "greedy";
    int rounds = 0;
    double relativeError = 0;
    double fitRelativeError = 0;
    std::vector<SrbfLobe> lobes;
};

// Builds the file's contents from a fit.
EnvLobeFile makeEnvLobeFile(const io::Image& map, const EnvFitOptions& options, const EnvFitResult& result);

void writeEnvLobes(std::ostream& out, const EnvLobeFile& file);
// `name` is used in error messages.
EnvLobeFile readEnvLobes(std::istream& in, const std::string& name);

// Written to a temporary name and renamed (io/atomic_file.h).
void writeEnvLobeFile(const std::filesystem::path& path, const EnvLobeFile& file);
// Throws LobeFileError naming the path and the problem: missing file, wrong magic or version,
// bad or missing fields, a count that does not match, NaN/Inf, negative coefficients or
// sharpness, an axis that is not unit length, a truncated file.
EnvLobeFile readEnvLobeFile(const std::filesystem::path& path);

}  // namespace srbf::fit
