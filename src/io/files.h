#pragma once
// Checks on the files a run reads and writes and on the values they hold, shared by every
// loader and command.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace srbf::io {

// The largest magnitude a radiance texel or BRDF value may have. The renderer sums a map's
// texels (up to ~1e8 of them), divides by pdfs down to ~1e-8 and multiplies radiance by BRDF
// values in fp32 (max 3.4e38): values beyond this overflow there, and no real measurement or
// HDR capture comes near it (an unclipped sun is ~1e5-1e9).
inline constexpr double kMaxInputValue = 1e20;

// Why `path` cannot be read as an input ("no such file", "a directory", "not a regular file
// (a FIFO, socket or device)", or a file larger than maxBytes), or "" if it can. Checked before
// opening, so that a FIFO never blocks a run and /dev/zero is never read to exhaustion.
std::string inputFileProblem(const std::filesystem::path& path, std::uintmax_t maxBytes = UINTMAX_MAX);

// Reads the whole of an input file into `bytes` after inputFileProblem's checks: "" on
// success, else the problem (those above, "cannot open it", "error while reading it").
std::string readInputFile(const std::filesystem::path& path, std::uintmax_t maxBytes, std::vector<unsigned char>& bytes);

// Whether a and b name the same existing file (device and inode, after links): false if
// either does not exist.
bool sameFile(const std::filesystem::path& a, const std::filesystem::path& b);

// Throws std::runtime_error naming the option if an output would overwrite one of the
// inputs or another output: outputs are (option, path) pairs.
void checkOutputs(const std::vector<std::pair<std::string, std::filesystem::path>>& outputs,
                  const std::vector<std::filesystem::path>& inputs);

}  // namespace srbf::io
