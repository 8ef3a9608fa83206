#include "fit/brdf_lobe_file.h"

#include <cmath>
#include <fstream>
#include <map>
#include <ostream>

#include "fit/text_io.h"
#include "io/atomic_file.h"

namespace srbf::fit {
namespace {

constexpr const char* kMagic = "srbf-brdf-lobes";

using Parser = LineParser<BrdfLobeFileError>;

}  // namespace

std::string lobeFileSource(const std::string& source) {
    std::string src = std::filesystem::path(source).filename().string();
    for (char& c : src)
        if (std::isspace(static_cast<unsigned char>(c))) c = '_';
    return src.empty() ? "-" : src;
}

BrdfLobeFile makeBrdfLobeFile(const BrdfFitData& data, const BrdfFitOptions& options, const BrdfFitResult& result) {
    BrdfLobeFile f;
    f.inputHash = data.inputHash;
    f.inputSource = lobeFileSource(data.source);
    f.layout = data.layout;
    f.lobes = options.lobes;
    f.lambdaMin = options.lambdaMin;
    f.lambdaMax = result.lambdaMax;
    f.maxRounds = options.maxRounds;
    f.threshold = options.threshold;
    f.rounds = result.rounds;
    f.relativeError = result.relativeError;
    f.bins = result.bins;
    return f;
}

void writeBrdfLobes(std::ostream& out, const BrdfLobeFile& f) {
    out << kMagic << ' ' << BrdfLobeFile::kVersion << '\n'
        << "input_hash " << formatHex64(f.inputHash) << '\n'
        << "input_source " << (f.inputSource.empty() ? std::string("-") : f.inputSource) << '\n'
        << "layout bins=" << f.layout.bins << " grid_theta=" << f.layout.gridTheta
        << " grid_phi=" << f.layout.gridPhi << " max_theta=" << formatShortest(f.layout.maxThetaDeg) << '\n'
        << "settings lobes=" << f.lobes << " lambda_min=" << formatShortest(f.lambdaMin)
        << " lambda_max=" << formatShortest(f.lambdaMax)
        << " max_rounds=" << f.maxRounds << " threshold=" << formatShortest(f.threshold) << '\n'
        << "rounds " << f.rounds << '\n'
        << "relative_error " << formatShortest(f.relativeError) << '\n'
        << "bin_count " << f.bins.size() << '\n'
        << "lobe_count " << f.lobes << '\n'
        << "# per bin: bin INDEX THETA_O RELATIVE_ERROR, then lobe_count lines of\n"
        << "# axis_x axis_y axis_z sharpness r g b\n";
    for (std::size_t b = 0; b < f.bins.size(); ++b) {
        const auto& bin = f.bins[b];
        out << "bin " << b << ' ' << formatShortest(bin.thetaO) << ' ' << formatShortest(bin.relativeError) << '\n';
        for (const auto& l : bin.lobes)
            writeLobeLine(out, l);
    }
    out << "end\n";
}

BrdfLobeFile readBrdfLobes(std::istream& in, const std::string& name) {
    Parser p(in, name);
    BrdfLobeFile f;
    p.header(kMagic, "SRBF BRDF lobe", BrdfLobeFile::kVersion);
    std::vector<std::string> t;

    long long binCount = -1;
    const auto fields = p.readFields("bin_count", 1, BrdfLobeFile::kMaxBins, binCount);
    auto field = [&](const std::string& key, std::size_t n) -> const std::vector<std::string>& {
        return p.field(fields, key, n);
    };
    f.inputHash = p.number<std::uint64_t>(field("input_hash", 1)[0], "input_hash");
    f.inputSource = field("input_source", 1)[0];
    f.rounds = p.number<int>(field("rounds", 1)[0], "rounds");
    f.relativeError = p.number<double>(field("relative_error", 1)[0], "relative_error");
    if (f.relativeError < 0) p.fail("relative_error must not be negative");
    {
        const auto layout = p.group(fields, "layout", 4);
        f.layout.bins = layout.number<int>("bins");
        f.layout.gridTheta = layout.number<int>("grid_theta");
        f.layout.gridPhi = layout.number<int>("grid_phi");
        f.layout.maxThetaDeg = layout.number<double>("max_theta");
        try {
            validateLayout(f.layout);
        } catch (const std::exception& e) {
            p.fail(std::string("layout: ") + e.what());
        }
    }
    {
        const auto settings = p.group(fields, "settings");
        f.lobes = settings.number<int>("lobes");
        readOptimiserSettings(settings, f.lambdaMin, f.lambdaMax, f.maxRounds, f.threshold);
        if (f.lobes < 1 || f.lobes > kMaxBrdfLobes)
            p.fail("settings: lobes " + std::to_string(f.lobes) + " out of range (1.." + std::to_string(kMaxBrdfLobes) + ")");
    }
    if (binCount != f.layout.bins)
        p.fail("bin_count " + std::to_string(binCount) + " does not match layout bins=" + std::to_string(f.layout.bins));
    if (!p.next(t) || t[0] != "lobe_count" || t.size() != 2) p.fail("expected 'lobe_count N' after bin_count");
    const long long lobeCount = p.number<long long>(t[1], "lobe_count");
    if (lobeCount != f.lobes)
        p.fail("lobe_count " + t[1] + " does not match settings lobes=" + std::to_string(f.lobes));

    for (long long b = 0; b < binCount; ++b) {
        const std::string bw = "bin " + std::to_string(b);
        if (!p.next(t)) p.fail("truncated: " + std::to_string(b) + " of " + std::to_string(binCount) + " bins");
        if (t[0] != "bin") {
            if (t.size() == 7) p.fail(bw + ": expected 'bin " + std::to_string(b) + " ...' (more lobes than lobe_count?)");
            p.fail("expected 'bin " + std::to_string(b) + " THETA_O ERROR', got '" + t[0] + "'" +
                   (t[0] == "end" ? " (fewer bins than bin_count)" : ""));
        }
        if (t.size() != 4) p.fail(bw + ": expected 'bin INDEX THETA_O RELATIVE_ERROR'");
        if (p.number<long long>(t[1], "bin index") != b) p.fail("bins out of order: expected bin " + std::to_string(b));
        BrdfBinFit bin;
        bin.thetaO = p.number<double>(t[2], bw + " theta_o");
        if (std::abs(bin.thetaO - brdfBinThetaO(int(b), f.layout.bins)) > 1e-6)
            p.fail(bw + ": theta_o " + t[2] + " is not the centre of bin " + std::to_string(b) + " of " +
                   std::to_string(f.layout.bins));
        bin.relativeError = p.number<double>(t[3], bw + " relative error");
        if (bin.relativeError < 0) p.fail(bw + ": negative relative error");
        for (long long j = 0; j < lobeCount; ++j) {
            const std::string which = bw + " lobe " + std::to_string(j);
            if (!p.next(t)) p.fail("truncated: " + which + " missing");
            if (t.size() != 7) {
                if (t[0] == "bin" || t[0] == "end")
                    p.fail("lobe_count says " + std::to_string(lobeCount) + " but " + bw + " has only " +
                           std::to_string(j) + " lobes");
                p.fail(which + ": expected 7 numbers (axis xyz, sharpness, rgb), got " + std::to_string(t.size()));
            }
            bin.lobes.push_back(p.lobe<SrbfLobe>(t, which, f.lambdaMin, f.lambdaMax));
        }
        f.bins.push_back(std::move(bin));
    }
    if (!p.next(t) || t.size() != 1 || t[0] != "end")
        p.fail("expected 'end' after " + std::to_string(binCount) + " bins (more lobes than lobe_count, or a truncated file)");
    if (p.next(t)) p.fail("unexpected data after 'end'");
    return f;
}

void writeBrdfLobeFile(const std::filesystem::path& path, const BrdfLobeFile& file) {
    io::writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
        std::ofstream out(tmp, std::ios::binary);
        if (!out) throw BrdfLobeFileError(tmp.string() + ": cannot open for writing");
        writeBrdfLobes(out, file);
        out.flush();
        if (!out) throw BrdfLobeFileError(tmp.string() + ": write failed");
    });
}

BrdfLobeFile readBrdfLobeFile(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw BrdfLobeFileError(path.string() + ": cannot open BRDF lobe file");
    return readBrdfLobes(in, path.string());
}

}  // namespace srbf::fit
