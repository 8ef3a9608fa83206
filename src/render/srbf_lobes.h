#pragma once
// The lobes `--method srbf` samples with: fitted by fit/ (env maps: fitEnv; materials:
// fitBrdf) or reused from the fit cache, then installed with setSrbfLobes.
//
// The cache is a folder of lobe files (the formats of fit/lobe_file.h and
// fit/brdf_lobe_file.h), one per input and settings, named
//   env-<key>.lobes, brdf-<key>.lobes
// where <key> is the FNV-1a hash of the input (an env map's decoded texels, fit::hashImage; a
// measured file's bytes; a Lambert albedo) and of the settings that change the fit. Default folder: $SRBF_CACHE, else $XDG_CACHE_HOME/srbf,
// else ~/.cache/srbf; `--cache DIR` overrides. Deleting the folder is always safe.
#include <filesystem>

#include "render/prepared_scene.h"
#include "scene/scene.h"

namespace srbf::render {

struct SrbfFitSettings {
    int envLobes = 100;       // M (with envMaxError > 0: the most the search may use)
    double envMaxError = 0;   // > 0: the smallest M reaching this relative error
    // A map wider than this is fitted on its pyramid up to this width (fit::EnvFitOptions::
    // refineWidth), its error reported on the full map: an 8192 x 4096 map fits in 43 s instead
    // of 265 s (README).
    int envFitWidth = 2048;
    int brdfLobes = 5;        // N per theta_o bin
    int brdfBins = 32;        // theta_o bins
    std::filesystem::path cacheDir;  // empty: defaultCacheDir()
    bool useCache = true;
};

std::filesystem::path defaultCacheDir();

// Fits or loads every env map's and material's lobes (printing which, and the fit errors) and
// installs them in `prepared` (world-space env lobes: each map's rotation and scale applied).
// envImages: the maps as prepareScene decoded them (else each is read again); a measured
// material's table is taken from `prepared`, so no input is decoded twice.
void prepareSrbfLobes(const scene::Scene& scene, PreparedScene& prepared, const SrbfFitSettings& settings,
                      const std::vector<io::Image>* envImages = nullptr);

}  // namespace srbf::render
