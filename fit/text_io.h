#pragma once
// Number formatting and line parsing shared by the two lobe-file formats (fit/lobe_file.h,
// fit/brdf_lobe_file.h): shortest round-trip numbers, one line of tokens at a time.

#include <charconv>
#include <cmath>
#include <cstdint>
#include <istream>
#include <ostream>
#include <map>
#include <string>
#include <system_error>
#include <type_traits>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

namespace srbf::fit {

// The shortest text that reads back to exactly `v` (std::to_chars).
std::string formatShortest(float v);
std::string formatShortest(double v);
// 16 lower-case hex digits, zero-padded.
std::string formatHex64(std::uint64_t v);
// Whitespace-separated tokens.
std::vector<std::string> splitTokens(const std::string& line);

// One lobe's line, `axis_x axis_y axis_z sharpness r g b` (SrbfLobe).
template <class Lobe>
void writeLobeLine(std::ostream& out, const Lobe& l) {
    out << formatShortest(l.axis.x) << ' ' << formatShortest(l.axis.y) << ' ' << formatShortest(l.axis.z) << ' '
        << formatShortest(l.sharpness) << ' ' << formatShortest(l.rgb.x) << ' ' << formatShortest(l.rgb.y) << ' '
        << formatShortest(l.rgb.z) << '\n';
}

// Reads a lobe file line by line; errors are thrown as `Error`, prefixed by the file's name
// and the line number.
template <class Error>
class LineParser {
public:
    LineParser(std::istream& in, std::string name) : in_(in), name_(std::move(name)) {}

    [[noreturn]] void fail(const std::string& what) const {
        throw Error(name_ + (line_ ? ":" + std::to_string(line_) : std::string()) + ": " + what);
    }

    // Next line that is neither empty nor a # comment, split into tokens; false at the end.
    bool next(std::vector<std::string>& tokens) {
        std::string line;
        while (std::getline(in_, line)) {
            ++line_;
            if (!line.empty() && line.back() == '\r') line.pop_back();
            tokens = splitTokens(line);
            if (!tokens.empty() && tokens[0][0] != '#') return true;
        }
        return false;
    }

    // A whole token as a number (std::uint64_t in hex); floating-point values must be finite.
    template <class T>
    T number(const std::string& token, const std::string& what) const {
        T v{};
        const char* b = token.data();
        const char* e = b + token.size();
        std::from_chars_result r;
        if constexpr (std::is_same_v<T, std::uint64_t>) r = std::from_chars(b, e, v, 16);
        else r = std::from_chars(b, e, v);
        if (r.ec != std::errc() || r.ptr != e) fail(what + ": '" + token + "' is not a valid number");
        if constexpr (std::is_floating_point_v<T>)
            if (!std::isfinite(v)) fail(what + " is " + token + " (must be finite)");
        return v;
    }

    // key=value tokens of the field `field` (named in errors).
    std::map<std::string, std::string> keyValues(const std::vector<std::string>& tokens,
                                                 const std::string& field) const {
        std::map<std::string, std::string> kv;
        for (const auto& tok : tokens) {
            const auto eq = tok.find('=');
            if (eq == std::string::npos) fail(field + ": '" + tok + "' is not key=value");
            kv[tok.substr(0, eq)] = tok.substr(eq + 1);
        }
        return kv;
    }

    // A lobe line's 7 tokens (see writeLobeLine; the caller checks the count), named `which`
    // in errors: a unit axis, a sharpness in [lambdaMin, lambdaMax], rgb >= 0.
    template <class Lobe>
    Lobe lobe(const std::vector<std::string>& t, const std::string& which, float lambdaMin, float lambdaMax) const {
        float v[7];
        for (int i = 0; i < 7; ++i) v[i] = number<float>(t[std::size_t(i)], which);
        Lobe l;
        l.axis = glm::vec3(v[0], v[1], v[2]);
        const float len = glm::length(l.axis);
        if (!(std::abs(len - 1.0f) < 1e-4f)) fail(which + ": axis is not unit length (|axis| = " + formatShortest(len) + ")");
        // Written from unit axes: renormalise only what a hand edit left off (keeps a
        // round trip exact).
        if (std::abs(len - 1.0f) > 1e-6f) l.axis /= len;
        l.sharpness = v[3];
        if (!(l.sharpness > 0)) fail(which + ": sharpness " + t[3] + " must be positive");
        if (!(l.sharpness >= lambdaMin * (1 - 1e-6f) && l.sharpness <= lambdaMax * (1 + 1e-6f)))
            fail(which + ": sharpness " + t[3] + " outside the fit's bounds");
        l.rgb = glm::vec3(v[4], v[5], v[6]);
        if (!(l.rgb.x >= 0 && l.rgb.y >= 0 && l.rgb.z >= 0)) fail(which + ": negative coefficient");
        return l;
    }

    using Fields = std::map<std::string, std::vector<std::string>>;

    // The `KEY VALUE...` lines up to the line `countKey N`, by key (each once); N, in
    // [minCount, maxCount], goes to `count`.
    Fields readFields(const std::string& countKey, long long minCount, long long maxCount, long long& count) {
        Fields fields;
        std::vector<std::string> t;
        count = -1;
        while (next(t)) {
            const std::string key = t[0];
            if (key == countKey) {
                if (t.size() != 2) fail("bad " + countKey + " line");
                count = number<long long>(t[1], countKey);
                if (count < minCount || count > maxCount)
                    fail(countKey + " " + t[1] + " out of range (" + std::to_string(minCount) + ".." +
                         std::to_string(maxCount) + ")");
                break;
            }
            if (fields.count(key)) fail("duplicate field '" + key + "'");
            fields[key] = std::vector<std::string>(t.begin() + 1, t.end());
        }
        if (count < 0) fail("truncated: no " + countKey + " line");
        return fields;
    }

    // The `n` values of the field `key`.
    const std::vector<std::string>& field(const Fields& fields, const std::string& key, std::size_t n) const {
        auto it = fields.find(key);
        if (it == fields.end()) fail("missing field '" + key + "'");
        if (it->second.size() != n) fail("field '" + key + "' needs " + std::to_string(n) + " value(s)");
        return it->second;
    }

    // The first line, `MAGIC VERSION`: a `what` file of this version.
    void header(const std::string& magic, const std::string& what, int version) {
        std::vector<std::string> t;
        if (!next(t)) fail("empty file, not an " + what + " file");
        if (t[0] != magic) fail("not an " + what + " file (expected '" + magic + "')");
        if (t.size() != 2) fail("bad header line");
        const int v = number<int>(t[1], "version");
        if (v != version)
            fail("unsupported " + what + " file version " + std::to_string(v) + " (this build reads version " +
                 std::to_string(version) + ")");
    }

    // A field of key=value tokens (`settings lobes=5 ...`), read by key; a missing key fails
    // naming the field.
    struct Group {
        const LineParser& parser;
        std::string name;
        std::map<std::string, std::string> values;
        const std::string& text(const std::string& key) const {
            auto i = values.find(key);
            if (i == values.end()) parser.fail(name + ": missing '" + key + "'");
            return i->second;
        }
        template <class T>
        T number(const std::string& key) const {
            return parser.template number<T>(text(key), name + " " + key);
        }
    };
    // `n` > 0: the field must have exactly n tokens.
    Group group(const Fields& fields, const std::string& key, std::size_t n = 0) const {
        auto it = fields.find(key);
        if (it == fields.end()) fail("missing field '" + key + "'");
        if (n > 0) field(fields, key, n);
        return Group{*this, key, keyValues(it->second, key)};
    }

private:
    std::istream& in_;
    std::string name_;
    int line_ = 0;
};

// The optimiser settings both lobe files record in their `settings` group: the sharpness bounds
// (positive, ordered), the round limit and the stopping threshold.
template <class Group>
void readOptimiserSettings(const Group& settings, float& lambdaMin, float& lambdaMax, int& maxRounds, double& threshold) {
    lambdaMin = settings.template number<float>("lambda_min");
    lambdaMax = settings.template number<float>("lambda_max");
    maxRounds = settings.template number<int>("max_rounds");
    threshold = settings.template number<double>("threshold");
    if (!(lambdaMin > 0 && lambdaMax > lambdaMin)) settings.parser.fail(settings.name + ": bad sharpness bounds");
}

}  // namespace srbf::fit
