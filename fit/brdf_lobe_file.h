#pragma once
// The BRDF lobe file (`srbf fit brdf FILE --out OUT`): a small, versioned text file, in the
// style of the environment lobe file (fit/lobe_file.h) but its own format.
//
//   srbf-brdf-lobes 1
//   input_hash 0123456789abcdef          hashBrdfTable() of the table that was fitted (hex)
//   input_source garnet_red.brdf         file name of the input (informational)
//   layout bins=32 grid_theta=40 grid_phi=80 max_theta=90   (BrdfBinLayout, degrees)
//   settings lobes=5 lambda_min=0.05 lambda_max=2594 max_rounds=30 threshold=0.0001
//   rounds 187                           summed over the bins
//   relative_error 0.0401                 the Table 1 metric over all bins (brdf_fit.h)
//   bin_count 32
//   lobe_count 5                          lobes per bin
//   # per bin: bin INDEX THETA_O RELATIVE_ERROR, then lobe_count lines of
//   # axis_x axis_y axis_z sharpness r g b   (local frame, z = normal, wo at phi_o = 0)
//   bin 0 0.0245436926 0.0123
//   <lobe_count lines of 7 numbers>
//   ...
//   end
//
// Bin b holds theta_o = (b + 1/2) / bins * pi/2 (brdfBinThetaO); a lobe is
// rgb * exp(sharpness * (dot(wi, axis) - 1)) and models rho(wi, wo) cos(theta_i).
// lambda_max is the effective bound (after the grid cap). Numbers are written in the
// shortest form that reads back to the same float. Unknown `key value` lines before
// bin_count are ignored; a change of meaning bumps the version.
#include <cstdint>
#include <filesystem>
#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include "fit/brdf_fit.h"

namespace srbf::fit {

class BrdfLobeFileError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

struct BrdfLobeFile {
    static constexpr int kVersion = 1;
    static constexpr int kMaxBins = 1024;

    std::uint64_t inputHash = 0;
    std::string inputSource;  // one token (no spaces); "-" if unknown
    BrdfBinLayout layout;
    int lobes = 0;            // per bin
    float lambdaMin = 0;
    float lambdaMax = 0;
    int maxRounds = 0;
    double threshold = 0;
    int rounds = 0;
    double relativeError = 0;
    std::vector<BrdfBinFit> bins;  // thetaO, lobes, relativeError (rounds not stored)
};

BrdfLobeFile makeBrdfLobeFile(const BrdfFitData& data, const BrdfFitOptions& options, const BrdfFitResult& result);

// The input_source token a fit of `source` (a path, or a table's source name) records: its
// file name with spaces made '_', "-" if empty.
std::string lobeFileSource(const std::string& source);

void writeBrdfLobes(std::ostream& out, const BrdfLobeFile& file);
// `name` is used in error messages.
BrdfLobeFile readBrdfLobes(std::istream& in, const std::string& name);

// Written to a temporary name and renamed (io/atomic_file.h).
void writeBrdfLobeFile(const std::filesystem::path& path, const BrdfLobeFile& file);
// Throws BrdfLobeFileError naming the path, the line and the problem: missing file, wrong
// magic or version, bad or missing fields, counts that do not match (bins or lobes),
// NaN/Inf, negative coefficients, sharpness outside the bounds, a non-unit axis, a bin's
// theta_o that is not its layout's, a truncated file.
BrdfLobeFile readBrdfLobeFile(const std::filesystem::path& path);

}  // namespace srbf::fit
