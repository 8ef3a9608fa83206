#include "fit/lobe_file.h"

#include <cmath>
#include <fstream>
#include <map>
#include <ostream>

#include "fit/text_io.h"
#include "io/atomic_file.h"

namespace srbf::fit {
namespace {

constexpr const char* kMagic = "srbf-env-lobes";

using Parser = LineParser<LobeFileError>;

}  // namespace

EnvLobeFile makeEnvLobeFile(const io::Image& map, const EnvFitOptions& options, const EnvFitResult& result) {
    EnvLobeFile f;
    f.inputHash = hashImage(map);
    f.inputWidth = map.width;
    f.inputHeight = map.height;
    f.fitWidth = result.fitWidth;
    f.fitHeight = result.fitHeight;
    f.requestedLobes = options.lobes;
    f.maxError = options.maxError;
    f.lambdaMin = options.lambdaMin;
    f.lambdaMax = options.lambdaMax;
    f.maxRounds = options.maxRounds;
    f.threshold = options.threshold;
    f.init = toString(options.init);
    f.rounds = result.rounds;
    f.relativeError = result.relativeError;
    f.fitRelativeError = result.fitRelativeError;
    f.lobes = result.lobes;
    return f;
}

void writeEnvLobes(std::ostream& out, const EnvLobeFile& f) {
    out << kMagic << ' ' << EnvLobeFile::kVersion << '\n'
        << "input_hash " << formatHex64(f.inputHash) << '\n'
        << "input_size " << f.inputWidth << ' ' << f.inputHeight << '\n'
        << "fit_size " << f.fitWidth << ' ' << f.fitHeight << '\n'
        << "settings lobes=" << f.requestedLobes << " max_error=" << formatShortest(f.maxError)
        << " lambda_min=" << formatShortest(f.lambdaMin) << " lambda_max=" << formatShortest(f.lambdaMax)
        << " max_rounds=" << f.maxRounds << " threshold=" << formatShortest(f.threshold) << " init=" << f.init << '\n'
        << "rounds " << f.rounds << '\n'
        << "relative_error " << formatShortest(f.relativeError) << '\n'
        << "fit_relative_error " << formatShortest(f.fitRelativeError) << '\n'
        << "lobe_count " << f.lobes.size() << '\n'
        << "# axis_x axis_y axis_z sharpness r g b\n";
    for (const auto& l : f.lobes)
        writeLobeLine(out, l);
    out << "end\n";
}

EnvLobeFile readEnvLobes(std::istream& in, const std::string& name) {
    Parser p(in, name);
    EnvLobeFile f;
    p.header(kMagic, "SRBF environment lobe", EnvLobeFile::kVersion);
    std::vector<std::string> t;

    long long count = -1;
    const auto fields = p.readFields("lobe_count", 0, EnvLobeFile::kMaxLobes, count);
    auto field = [&](const std::string& key, std::size_t n) -> const std::vector<std::string>& {
        return p.field(fields, key, n);
    };
    f.inputHash = p.number<std::uint64_t>(field("input_hash", 1)[0], "input_hash");
    f.inputWidth = p.number<int>(field("input_size", 2)[0], "input_size");
    f.inputHeight = p.number<int>(field("input_size", 2)[1], "input_size");
    f.fitWidth = p.number<int>(field("fit_size", 2)[0], "fit_size");
    f.fitHeight = p.number<int>(field("fit_size", 2)[1], "fit_size");
    if (f.inputWidth < 1 || f.inputHeight < 1 || f.fitWidth < 1 || f.fitHeight < 1)
        p.fail("input_size and fit_size must be positive");
    f.rounds = p.number<int>(field("rounds", 1)[0], "rounds");
    f.relativeError = p.number<double>(field("relative_error", 1)[0], "relative_error");
    f.fitRelativeError = p.number<double>(field("fit_relative_error", 1)[0], "fit_relative_error");
    {
        const auto settings = p.group(fields, "settings");
        f.requestedLobes = settings.number<int>("lobes");
        f.maxError = settings.number<double>("max_error");
        readOptimiserSettings(settings, f.lambdaMin, f.lambdaMax, f.maxRounds, f.threshold);
        f.init = settings.text("init");
    }

    f.lobes.reserve(std::size_t(count));
    while (f.lobes.size() < std::size_t(count)) {
        if (!p.next(t)) p.fail("truncated: " + std::to_string(f.lobes.size()) + " of " + std::to_string(count) + " lobes");
        const std::string which = "lobe " + std::to_string(f.lobes.size());
        if (t.size() != 7) {
            if (t[0] == "end") p.fail("lobe_count says " + std::to_string(count) + " but only " + std::to_string(f.lobes.size()) + " lobes follow");
            p.fail(which + ": expected 7 numbers (axis xyz, sharpness, rgb), got " + std::to_string(t.size()));
        }
        f.lobes.push_back(p.lobe<SrbfLobe>(t, which, f.lambdaMin, f.lambdaMax));
    }
    if (!p.next(t) || t.size() != 1 || t[0] != "end") p.fail("expected 'end' after " + std::to_string(count) + " lobes (more lobes than lobe_count, or a truncated file)");
    if (p.next(t)) p.fail("unexpected data after 'end'");
    return f;
}

void writeEnvLobeFile(const std::filesystem::path& path, const EnvLobeFile& file) {
    io::writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
        std::ofstream out(tmp, std::ios::binary);
        if (!out) throw LobeFileError(path.string() + ": cannot open for writing (temporary " + tmp.string() + ")");
        writeEnvLobes(out, file);
        out.flush();
        if (!out) throw LobeFileError(path.string() + ": write failed");
    });
}

EnvLobeFile readEnvLobeFile(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw LobeFileError(path.string() + ": cannot open lobe file");
    return readEnvLobes(in, path.string());
}

}  // namespace srbf::fit
