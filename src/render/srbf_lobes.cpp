#include "render/srbf_lobes.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "fit/brdf_fit.h"
#include "fit/brdf_lobe_file.h"
#include "fit/env_fit.h"
#include "fit/hash.h"
#include "fit/text_io.h"
#include "fit/lobe_file.h"
#include "io/image.h"

namespace srbf::render {

namespace {

std::string key(std::uint64_t input, const std::string& settings) {
    fit::Fnv1a h{input};
    h.bytes(settings.data(), settings.size());
    return fit::formatHex64(h.value);
}

double secondsSince(std::chrono::steady_clock::time_point t) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// A cache entry is used only if it reads and holds the fit asked for (`check` returns why
// not, or ""); otherwise it is fitted again and replaced.
template <class File>
std::optional<File> readCacheEntry(const std::filesystem::path& file, File (*read)(const std::filesystem::path&),
                                   const std::function<std::string(const File&)>& check) {
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) return std::nullopt;
    std::string problem;
    try {
        File f = read(file);
        problem = check(f);
        if (problem.empty()) return f;
    } catch (const std::exception& e) {
        problem = e.what();
    }
    std::fprintf(stderr, "srbf: warning: ignoring the cached fit %s (%s); fitting again\n", file.string().c_str(),
                 problem.c_str());
    return std::nullopt;
}

// A cache that cannot be written costs the next run a fit, not this run its image.
void writeCacheEntry(const std::filesystem::path& dir, const std::function<void()>& write) {
    try {
        std::filesystem::create_directories(dir);
        write();
    } catch (const std::exception& e) {
        std::fprintf(stderr, "srbf: warning: cannot write the fit cache (%s); continuing without it\n", e.what());
    }
}

// The cache key hashes the decoded map (what the fit sees), so the file is not read again.
std::vector<fit::SrbfLobe> envLobes(const scene::EnvMap& e, const io::Image& map, const SrbfFitSettings& s,
                                   const std::filesystem::path& dir) {
    if (!e.lobes.empty()) {  // the scene names a lobe file of `srbf fit env`: it must be of this map
        const fit::EnvLobeFile f = fit::readEnvLobeFile(e.lobes);
        if (f.inputWidth != map.width || f.inputHeight != map.height || f.inputHash != fit::hashImage(map))
            throw std::runtime_error(e.lobes.string() + ": fitted to another map (" + std::to_string(f.inputWidth) + "x" +
                                     std::to_string(f.inputHeight) + ", input_hash " + fit::formatHex64(f.inputHash) +
                                     ") than " + e.file.string() + " (" + std::to_string(map.width) + "x" +
                                     std::to_string(map.height) + ", " + fit::formatHex64(fit::hashImage(map)) + ")");
        std::printf("srbf: %s: %zu env lobes from %s (the scene's; --env-lobes does not apply), relative error %.4f\n",
                    e.file.string().c_str(), f.lobes.size(), e.lobes.string().c_str(), f.relativeError);
        return f.lobes;
    }
    std::ostringstream settings;
    settings << "env v3 lobes=" << s.envLobes << " max_error=" << s.envMaxError;
    const bool capped = map.width > s.envFitWidth;  // (keys of maps fitted whole are unchanged)
    if (capped) settings << " fit_width=" << s.envFitWidth;
    const std::filesystem::path file = dir / ("env-" + key(fit::hashImage(map), settings.str()) + ".lobes");
    const auto cached = !s.useCache ? std::nullopt
                                    : readCacheEntry<fit::EnvLobeFile>(file, &fit::readEnvLobeFile, [&](const fit::EnvLobeFile& f) {
                                          if (f.requestedLobes != s.envLobes || f.maxError != s.envMaxError)
                                              return std::string("fitted with other settings");
                                          if (f.inputWidth != map.width || f.inputHeight != map.height ||
                                              f.inputHash != fit::hashImage(map))
                                              return std::string("fitted to another map");
                                          return std::string();
                                      });
    if (cached) {
        std::printf("srbf: %s: %zu env lobes from the cache (%s), relative error %.4f\n", e.file.string().c_str(),
                    cached->lobes.size(), file.string().c_str(), cached->relativeError);
        return cached->lobes;
    }
    fit::EnvFitOptions options;
    options.lobes = s.envLobes;
    options.maxError = s.envMaxError;
    if (capped) options.refineWidth = s.envFitWidth;
    const auto start = std::chrono::steady_clock::now();
    std::printf("srbf: %s: fitting %d env lobes (no cached fit%s)...\n", e.file.string().c_str(), s.envLobes,
                capped ? (", on its pyramid up to " + std::to_string(s.envFitWidth) + " wide").c_str() : "");
    std::fflush(stdout);
    const fit::EnvFitResult r = fit::fitEnv(map, options);
    std::printf("srbf: %s: %zu env lobes, relative error %.4f, %.1f s\n", e.file.string().c_str(), r.lobes.size(),
                r.relativeError, secondsSince(start));
    if (s.useCache) writeCacheEntry(dir, [&] { fit::writeEnvLobeFile(file, fit::makeEnvLobeFile(map, options, r)); });
    return r.lobes;
}

// `table`: the measured material's table as already loaded (nullptr for Lambert).
std::vector<fit::BrdfBinFit> brdfLobes(const scene::Material& m, const io::BrdfTable* table, const SrbfFitSettings& s,
                                       const std::filesystem::path& dir) {
    if (!m.lobes.empty()) {  // the scene names a lobe file of `srbf fit brdf`: it must be of this table
        const fit::BrdfLobeFile f = fit::readBrdfLobeFile(m.lobes);
        const std::uint64_t hash = fit::hashBrdfTable(table ? *table : fit::loadBrdfInput(m.file.string()));
        if (f.inputHash != hash)
            throw std::runtime_error(m.lobes.string() + ": fitted to another BRDF (" + f.inputSource + ", input_hash " +
                                     fit::formatHex64(f.inputHash) + ") than material " + m.name + "'s " + m.file.string() +
                                     " (" + fit::formatHex64(hash) + ")");
        std::printf("srbf: material %s: %d x %d BRDF lobes from %s (the scene's; --brdf-lobes and --brdf-bins do not "
                    "apply), relative error %.4f\n",
                    m.name.c_str(), f.layout.bins, f.lobes, m.lobes.string().c_str(), f.relativeError);
        return f.bins;
    }
    std::ostringstream settings;
    settings << "brdf v2 lobes=" << s.brdfLobes << " bins=" << s.brdfBins;
    if (table && table->lookup == kBrdfLookupLinear) settings << " lookup=linear";  // (nearest: the older key)
    if (m.spectrumToRgb == io::SpectrumToRgb::PbrtV2) settings << " rgb=pbrt-v2";
    std::string spec;
    std::uint64_t input;
    if (m.type == scene::Material::Type::Lambert) {
        std::ostringstream l;
        l.precision(9);
        l << "lambert:" << m.albedo.x << "," << m.albedo.y << "," << m.albedo.z;
        spec = l.str();
        fit::Fnv1a h;
        h.bytes(spec.data(), spec.size());
        input = h.value;
    } else {
        spec = m.file.string();
        input = fit::hashFiles({m.file});
    }
    const std::filesystem::path file = dir / ("brdf-" + key(input, settings.str()) + ".lobes");
    // The fit's own record of its input: a measured file's name (the key already hashes its
    // bytes), a Lambert table's hash (cheap to make: one cell).
    const std::string source = fit::lobeFileSource(m.type == scene::Material::Type::Lambert ? "lambert" : m.file.string());
    const auto cached = !s.useCache ? std::nullopt
                                    : readCacheEntry<fit::BrdfLobeFile>(file, &fit::readBrdfLobeFile, [&](const fit::BrdfLobeFile& f) {
                                          if (f.layout.bins != s.brdfBins || f.lobes != s.brdfLobes)
                                              return std::string("fitted with other settings");
                                          if (f.inputSource != source ||
                                              (m.type == scene::Material::Type::Lambert &&
                                               f.inputHash != fit::hashBrdfTable(fit::loadBrdfInput(spec))))
                                              return "fitted to another " + f.inputSource + " material";
                                          return std::string();
                                      });
    if (cached) {
        std::printf("srbf: material %s: %d x %d BRDF lobes from the cache (%s), relative error %.4f\n", m.name.c_str(),
                    cached->layout.bins, cached->lobes, file.string().c_str(), cached->relativeError);
        return cached->bins;
    }
    fit::BrdfBinLayout layout;  // the default domain, as `srbf fit brdf`'s (BrdfBinLayout::maxThetaDeg)
    layout.bins = s.brdfBins;
    const fit::BrdfFitData data = fit::makeBrdfFitData(table ? *table : fit::loadBrdfInput(spec), layout);
    fit::BrdfFitOptions options;
    options.lobes = s.brdfLobes;
    const auto start = std::chrono::steady_clock::now();
    std::printf("srbf: material %s: fitting %d x %d BRDF lobes (no cached fit)...\n", m.name.c_str(), s.brdfBins,
                s.brdfLobes);
    std::fflush(stdout);
    const fit::BrdfFitResult r = fit::fitBrdf(data, options);
    std::printf("srbf: material %s: relative error %.4f, %.1f s\n", m.name.c_str(), r.relativeError, secondsSince(start));
    if (s.useCache) writeCacheEntry(dir, [&] { fit::writeBrdfLobeFile(file, fit::makeBrdfLobeFile(data, options, r)); });
    return r.bins;
}

}  // namespace

std::filesystem::path defaultCacheDir() {
    if (const char* c = std::getenv("SRBF_CACHE"); c && *c) return c;
    if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return std::filesystem::path(x) / "srbf";
    if (const char* h = std::getenv("HOME"); h && *h) return std::filesystem::path(h) / ".cache" / "srbf";
    return std::filesystem::temp_directory_path() / "srbf-cache";
}

void prepareSrbfLobes(const scene::Scene& scene, PreparedScene& prepared, const SrbfFitSettings& settings,
                      const std::vector<io::Image>* envImages) {
    const std::filesystem::path dir = settings.cacheDir.empty() ? defaultCacheDir() : settings.cacheDir;
    if (envImages && envImages->size() != scene.envmaps.size())
        throw std::invalid_argument("prepareSrbfLobes: one decoded image per env map expected");
    std::vector<SrbfLobe> env;
    for (std::size_t k = 0; k < scene.envmaps.size(); ++k) {
        const scene::EnvMap& e = scene.envmaps[k];
        const io::Image map = envImages ? io::Image() : io::readImage(e.file);
        for (const fit::SrbfLobe& l : envLobes(e, envImages ? (*envImages)[k] : map, settings, dir))
            env.push_back(SrbfLobe{e.rotation * l.axis, l.sharpness, l.rgb * e.scale});
    }
    std::vector<std::vector<std::vector<SrbfLobe>>> materials;
    for (std::size_t i = 0; i < scene.materials.size(); ++i) {
        const scene::Material& m = scene.materials[i];
        // A measured material's table, from the prepared scene's texels (MaterialGpu's table fields).
        std::optional<io::BrdfTable> table;
        if (m.type == scene::Material::Type::Measured && i < prepared.materials.size()) {
            const MaterialGpu& g = prepared.materials[i];
            io::BrdfTable b;
            b.nThetaH = g.nThetaH;
            b.nThetaD = g.nThetaD;
            b.nPhiD = g.nPhiD;
            b.lookup = g.brdfLookup;
            b.source = m.file.string();
            const auto first = prepared.brdfTexels.begin() + std::ptrdiff_t(3 * std::size_t(g.firstTexel));
            b.rgb.assign(first, first + std::ptrdiff_t(3 * b.cells()));
            table = std::move(b);
        }
        std::vector<std::vector<SrbfLobe>> bins;
        for (fit::BrdfBinFit& b : brdfLobes(m, table ? &*table : nullptr, settings, dir)) bins.push_back(std::move(b.lobes));
        materials.push_back(std::move(bins));
    }
    setSrbfLobes(prepared, env, materials);
}

}  // namespace srbf::render
