#pragma once
// The options `srbf render` and `srbf preview` share (estimator, SRBF fits, device), and the
// scene loading both do, so that the two commands cannot drift apart.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>

#include <CLI/CLI.hpp>

#include "render/prepared_scene.h"
#include "render/srbf_lobes.h"

namespace srbf::cli {

struct RenderArgs {
    std::string scene, method = "mis", heuristic = "power", sampler = "sobol-joint", aov = "none", device, cache;
    std::string srbfTechnique = "ris", risTarget = "true", srbfTarget = "true", srbfProposal = "srbf", srbfBroad = "mis";
    std::uint32_t seed = 0, keep = 8, candidates = kRisDefaultCandidates, oracleCandidates = kOracleCandidates;
    std::uint32_t risPicks = 1, srbfPicks = kSrbfPicks;
    float srbfEnvShare = kSrbfEnvShare, srbfMinSharpness = kSrbfMinBrdfSharpness, srbfCompensation = kSrbfCompensation;
    float brdfCosineShare = kBrdfDefensive;
    std::string envTexels = "auto";
    std::string brdfLookup = "linear";
    std::uint64_t envSamplingCells = render::kDefaultEnvSamplingCells;
    bool validate = false, noCache = false, misCompensation = false, srbfSplit = true, backgroundPass = true;
    render::SrbfFitSettings fit;
};

// Adds the positional scene, --method and --aov (unless !withMethod), --heuristic, --sampler, --seed, the technique options
// (--candidates, --oracle-candidates, --srbf-technique, --keep, --srbf-env-share,
// --srbf-min-sharpness), the srbf fit
// options (--env-lobes, --env-max-error, --brdf-lobes, --brdf-bins, --cache, --no-cache),
// --device and --validate. Sample counts are each command's own.
void addRenderArgs(CLI::App* cmd, RenderArgs& args, bool withMethod = true);

// The options above as the renderer takes them (spp and sppPerPass left at their defaults).
render::RenderOptions renderOptions(const RenderArgs& args);

// "A:B" with 0 <= A < B <= 2^20 (a render's sample range, as --samples and srbf:samples
// write it), or nullopt.
std::optional<std::pair<std::uint32_t, std::uint32_t>> parseSampleRange(const std::string& text);

// The key=value tokens in which two srbf:settings strings differ, as "was (now now)", ...
std::string settingsDifference(const std::string& was, const std::string& now);

// Loads and prepares args.scene, prints a one-line summary, and fits (or loads from the cache)
// the SRBF lobes when `options` asks for --method srbf. checkScene, if given, sees the loaded
// scene before anything is prepared or fitted (and may throw).
render::PreparedScene loadPreparedScene(const RenderArgs& args, const render::RenderOptions& options,
                                        const std::function<void(const scene::Scene&)>& checkScene = {});
render::PreparedScene loadPreparedScene(const RenderArgs& args, bool fitLobes,
                                        const std::function<void(const scene::Scene&)>& checkScene = {});

}  // namespace srbf::cli
