// `srbf merge OUT.exr SHARD.exr...`: adds up renders of sample ranges of one render (`srbf render
// --samples A:B`, on one machine or many) into the render of their union, exactly: the shards'
// accumulations are integers (render/accumulation.h), so the result is bit-identical to one
// process rendering the whole range on the same device, where every boundary between shards is
// a multiple of --spp-per-pass.
#include "commands.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/atomic_file.h"
#include "io/files.h"
#include "io/image.h"
#include "render/accumulation.h"
#include "render_args.h"

namespace srbf::cli {

void addMerge(CLI::App& app) {
    struct Args {
        std::string out, png;
        std::vector<std::string> shards;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand("merge", "Add renders of sample ranges of one render (srbf render --samples) into one, exactly");
    cmd->add_option("OUT", args->out, "Output EXR")->required();
    cmd->add_option("SHARD", args->shards, "EXRs written by srbf render --samples A:B (any order)")->required();
    cmd->add_option("--png", args->png, "Also write a PNG preview here");
    cmd->callback([args] {
        const std::filesystem::path out = args->out;
        if (out.extension() != ".exr") throw std::runtime_error("merge: " + out.string() + ": the output must be an .exr");
        std::vector<std::pair<std::string, std::filesystem::path>> outputs = {{"OUT", out}};
        if (!args->png.empty()) outputs.emplace_back("--png", args->png);
        io::checkOutputs(outputs, std::vector<std::filesystem::path>(args->shards.begin(), args->shards.end()));

        struct Shard {
            std::string file;
            io::Image image;
            std::uint32_t first, end;
        };
        std::vector<Shard> shards;
        for (const std::string& f : args->shards) {
            io::Image image = io::readImage(f, io::TexelPolicy::Raw);
            const auto range = parseSampleRange(image.metadataValue("srbf:samples"));
            if (image.sums.empty() || image.metadataValue("srbf:settings").empty() || !range)
                throw std::runtime_error("merge: " + f + ": not a render srbf wrote (no accumulation, settings or sample range)");
            if (!shards.empty()) {
                const Shard& s0 = shards.front();
                if (image.width != s0.image.width || image.height != s0.image.height)
                    throw std::runtime_error("merge: " + f + " is " + std::to_string(image.width) + "x" +
                                             std::to_string(image.height) + ", " + s0.file + " " +
                                             std::to_string(s0.image.width) + "x" + std::to_string(s0.image.height));
                const std::string a = s0.image.metadataValue("srbf:settings"), b = image.metadataValue("srbf:settings");
                if (a != b)
                    throw std::runtime_error("merge: " + f + " was rendered with other settings than " + s0.file + ": " +
                                             settingsDifference(a, b));
            }
            shards.push_back({f, std::move(image), range->first, range->second});
        }
        std::sort(shards.begin(), shards.end(), [](const Shard& a, const Shard& b) { return a.first < b.first; });
        const std::string settings = shards.front().image.metadataValue("srbf:settings");
        const std::size_t at = settings.find("spp_per_pass=");
        const std::uint32_t perPass = at == std::string::npos ? 0u : std::uint32_t(std::stoul(settings.substr(at + 13)));
        for (std::size_t i = 1; i < shards.size(); ++i) {
            const Shard &a = shards[i - 1], &b = shards[i];
            auto range = [](const Shard& s) { return s.file + " (samples " + std::to_string(s.first) + ":" + std::to_string(s.end) + ")"; };
            if (b.first < a.end) throw std::runtime_error("merge: " + range(a) + " and " + range(b) + " overlap");
            if (b.first > a.end)
                throw std::runtime_error("merge: samples " + std::to_string(a.end) + ":" + std::to_string(b.first) +
                                         " are in no shard (between " + range(a) + " and " + range(b) + ")");
            if (perPass == 0 || a.end % perPass != 0)
                std::fprintf(stderr, "srbf: merge: warning: the boundary %u is not a multiple of --spp-per-pass (%u): the "
                             "result is exact but not bit-identical to one render\n", a.end, perPass);
            if (a.image.metadataValue("srbf:device") != b.image.metadataValue("srbf:device"))
                std::fprintf(stderr, "srbf: merge: warning: %s and %s were rendered on different devices: the result is "
                             "exact but not bit-identical to one render\n", a.file.c_str(), b.file.c_str());
        }

        const Shard& s0 = shards.front();
        const std::size_t pixels = std::size_t(s0.image.width) * std::size_t(s0.image.height);
        render::Accumulation sum(pixels);
        double gpuMs = 0.0;
        for (const Shard& s : shards) {
            sum.add(render::Accumulation(s.image.sums, pixels));
            gpuMs += std::atof(s.image.metadataValue("srbf:gpu_ms").c_str());
        }
        const std::uint32_t first = s0.first, end = shards.back().end, spp = end - first;
        io::Image merged(s0.image.width, s0.image.height);
        const std::uint64_t dropped = sum.writeImage(merged, spp);
        merged.originX = s0.image.originX;  // a crop stays where it was (settings' crop= is common)
        merged.originY = s0.image.originY;
        merged.fullWidth = s0.image.fullWidth;
        merged.fullHeight = s0.image.fullHeight;
        merged.metadata = s0.image.metadata;
        auto set = [&](const std::string& key, const std::string& value) {
            for (auto& [k, v] : merged.metadata)
                if (k == key) {
                    v = value;
                    return;
                }
            merged.metadata.emplace_back(key, value);
        };
        set("srbf:samples", std::to_string(first) + ":" + std::to_string(end));
        set("srbf:spp", std::to_string(spp));
        set("srbf:spp_requested", std::to_string(spp));
        set("srbf:partial", "no");
        set("srbf:gpu_ms", std::to_string(gpuMs));
        set("srbf:merged_from", std::to_string(shards.size()));
        if (dropped > 0)
            std::fprintf(stderr, "srbf: warning: %llu non-finite samples were replaced by 0\n", static_cast<unsigned long long>(dropped));
        if (!out.parent_path().empty()) std::filesystem::create_directories(out.parent_path());
        std::vector<std::pair<std::filesystem::path, io::Writer>> files = {
            {out, [&](const std::filesystem::path& tmp) { io::writeExr(tmp, merged); }}};
        if (!args->png.empty())
            files.emplace_back(args->png, [&](const std::filesystem::path& tmp) { io::writePngPreview(tmp, merged); });
        io::writeFilesTogether(files);
        std::printf("merged %zu shards: samples %u:%u (%u spp), GPU %.1f ms in all\n", shards.size(), first, end, spp, gpuMs);
        for (const auto& f : files) std::printf("wrote %s\n", f.first.string().c_str());
    });
}

}  // namespace srbf::cli
