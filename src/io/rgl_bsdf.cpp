#include "io/rgl_bsdf.h"

#include "io/files.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <numbers>

namespace srbf::io {
namespace {

constexpr double kPiD = std::numbers::pi;

// The largest index i in [0, size - 2] with pred(i) true (pred true then false along i), or 0.
template <class Pred>
std::uint32_t findInterval(std::uint32_t size, const Pred& pred) {
    std::uint32_t lo = 0, hi = size - 1;  // invariant: the answer is in [lo, hi)
    while (hi - lo > 1) {
        const std::uint32_t mid = lo + (hi - lo) / 2;
        if (pred(mid)) lo = mid;
        else hi = mid;
    }
    return std::min(lo, size >= 2 ? size - 2 : 0u);
}

// The t in [0, 1] where the integral of the linear density a0 (1 - t) + a1 t from 0 reaches s
// (the root of a0 t + (a1 - a0) t^2 / 2 = s, in the form without cancellation).
double solveLinear(double a0, double a1, double s) {
    const double d = a0 + std::sqrt(std::max(0.0, a0 * a0 + 2.0 * s * (a1 - a0)));
    return d > 0.0 ? std::clamp(2.0 * s / d, 0.0, 1.0) : 0.0;
}

// p clamped to [0, 1], NaN (from a degenerate file's slices) to 0, before it becomes a cell index.
double unitClamp(double p) { return p >= 0.0 ? std::min(p, 1.0) : 0.0; }

double theta2u(double theta) { return std::sqrt(std::max(0.0, theta) * (2.0 / kPiD)); }
double phi2u(double phi) { return phi * (0.5 / kPiD) + 0.5; }
double u2theta(double u) { return u * u * (kPiD / 2.0); }
double u2phi(double u) { return (2.0 * u - 1.0) * kPiD; }

// ---- the tensor file ----

struct Field {
    std::uint8_t dtype = 0;
    std::vector<std::uint64_t> shape;
    std::size_t offset = 0, bytes = 0;
};

constexpr std::uint8_t kUInt8 = 1, kUInt32 = 5, kFloat32 = 10;

std::size_t dtypeSize(std::uint8_t t) {
    static const std::size_t sizes[] = {0, 1, 1, 2, 2, 4, 4, 8, 8, 2, 4, 8};  // invalid, u8, i8, ... f16, f32, f64
    return t < std::size(sizes) ? sizes[t] : 0;
}

class TensorFile {
public:
    explicit TensorFile(const std::filesystem::path& path) : path_(path.string()) {
        if (const std::string problem = readInputFile(path, std::uintmax_t(1) << 30, bytes_); !problem.empty()) fail(problem);
        std::size_t at = 0;
        auto take = [&](void* out, std::size_t n, const char* what) {
            if (bytes_.size() - at < n) fail(std::string("the file ends inside its header (") + what + ")");
            std::memcpy(out, bytes_.data() + at, n);
            at += n;
        };
        char magic[12];
        take(magic, 12, "magic");
        if (std::memcmp(magic, "tensor_file", 12) != 0) fail("not a tensor file (RGL .bsdf files start with \"tensor_file\")");
        std::uint8_t version[2];
        take(version, 2, "version");
        if (version[0] != 1 || version[1] != 0)
            fail("tensor file version " + std::to_string(version[0]) + "." + std::to_string(version[1]) + " (only 1.0 is read)");
        std::uint32_t count = 0;
        take(&count, 4, "field count");
        if (count > 1000) fail("the header declares " + std::to_string(count) + " fields");
        for (std::uint32_t i = 0; i < count; ++i) {
            std::uint16_t nameLength = 0, rank = 0;
            take(&nameLength, 2, "field name length");
            std::string name(nameLength, '\0');
            take(name.data(), nameLength, "field name");
            take(&rank, 2, "field rank");
            Field f;
            take(&f.dtype, 1, "field dtype");
            std::uint64_t offset = 0;
            take(&offset, 8, "field offset");
            if (rank > 8) fail("field \"" + printable(name) + "\" has rank " + std::to_string(rank));
            const std::size_t size = dtypeSize(f.dtype);
            if (size == 0) fail("field \"" + printable(name) + "\" has unknown dtype " + std::to_string(f.dtype));
            std::uint64_t total = size;
            for (std::uint16_t k = 0; k < rank; ++k) {
                std::uint64_t n = 0;
                take(&n, 8, "field shape");
                f.shape.push_back(n);
                if (n != 0 && total > bytes_.size() / n)
                    fail("field \"" + printable(name) + "\" is larger than the file (" + std::to_string(bytes_.size()) +
                         " bytes): truncated?");
                total *= n;
            }
            if (offset > bytes_.size() || total > bytes_.size() - offset)
                fail("field \"" + printable(name) + "\" (" + std::to_string(total) + " bytes at offset " +
                     std::to_string(offset) + ") runs past the end of the file (" + std::to_string(bytes_.size()) +
                     " bytes): truncated?");
            f.offset = std::size_t(offset);
            f.bytes = std::size_t(total);
            fields_[name] = f;
        }
    }

    bool has(const std::string& name) const { return fields_.count(name) != 0; }

    // The field as the given dtype and shape (0 in `shape`: any extent); throws otherwise.
    const Field& field(const std::string& name, std::uint8_t dtype, std::vector<std::uint64_t> shape) const {
        auto it = fields_.find(name);
        if (it == fields_.end()) fail("no field \"" + name + "\"");
        const Field& f = it->second;
        bool ok = f.dtype == dtype && f.shape.size() == shape.size();
        for (std::size_t k = 0; ok && k < shape.size(); ++k) ok = shape[k] == 0 || shape[k] == f.shape[k];
        if (!ok) {
            std::string want, got;
            for (auto n : shape) want += (want.empty() ? "" : ", ") + (n ? std::to_string(n) : std::string("*"));
            for (auto n : f.shape) got += (got.empty() ? "" : ", ") + std::to_string(n);
            fail("field \"" + name + "\" has dtype " + std::to_string(f.dtype) + " and shape [" + got + "]; expected dtype " +
                 std::to_string(dtype) + " and shape [" + want + "]");
        }
        return f;
    }

    // A float32 field's values, each finite and within [lo, kMaxInputValue].
    std::vector<float> floats(const std::string& name, const Field& f, double lo) const {
        std::vector<float> v(f.bytes / 4);
        if (!v.empty()) std::memcpy(v.data(), bytes_.data() + f.offset, v.size() * 4);
        for (std::size_t i = 0; i < v.size(); ++i)
            if (!(v[i] >= lo && std::abs(v[i]) <= kMaxInputValue))
                fail("field \"" + name + "\" value " + std::to_string(i) + " is " + std::to_string(v[i]) +
                     (lo > -kMaxInputValue ? " (must be finite and >= " + std::to_string(lo) + ")" : " (must be finite)"));
        return v;
    }

    std::vector<unsigned char> raw(const Field& f) const {
        return std::vector<unsigned char>(bytes_.begin() + std::ptrdiff_t(f.offset),
                                          bytes_.begin() + std::ptrdiff_t(f.offset + f.bytes));
    }

    [[noreturn]] void fail(const std::string& what) const { throw BrdfError(path_ + ": " + what); }

private:
    static std::string printable(const std::string& s) {
        std::string out;
        for (char c : s.substr(0, 64)) out += (c >= 32 && c < 127) ? c : '?';
        return out;
    }

    std::string path_;
    std::vector<unsigned char> bytes_;
    std::map<std::string, Field> fields_;
};

}  // namespace

// ---- Warp2D ----

Warp2D::Warp2D(std::span<const float> data, std::uint32_t nx, std::uint32_t ny, std::vector<std::vector<float>> params,
               bool normalized)
    : nx_(nx), ny_(ny), params_(std::move(params)), normalized_(normalized), data_(data.begin(), data.end()) {
    std::uint32_t slices = 1;
    strides_.assign(params_.size(), 0);
    for (std::size_t d = params_.size(); d-- > 0;) {
        strides_[d] = params_[d].size() > 1 ? slices : 0;
        slices *= std::uint32_t(params_[d].size());
    }
    if (!normalized_) return;
    const std::size_t n = std::size_t(nx_) * ny_;
    marginal_.assign(std::size_t(slices) * ny_, 0.0f);
    conditional_.assign(std::size_t(slices) * n, 0.0f);
    for (std::uint32_t s = 0; s < slices; ++s) {
        float* d = data_.data() + s * n;
        float* cond = conditional_.data() + s * n;
        float* marg = marginal_.data() + std::size_t(s) * ny_;
        for (std::uint32_t y = 0; y < ny_; ++y) {
            double sum = 0.0;
            cond[y * nx_] = 0.0f;
            for (std::uint32_t x = 0; x + 1 < nx_; ++x) {
                sum += 0.5 * (double(d[y * nx_ + x]) + double(d[y * nx_ + x + 1]));
                cond[y * nx_ + x + 1] = float(sum);
            }
        }
        double sum = 0.0;
        marg[0] = 0.0f;
        for (std::uint32_t y = 0; y + 1 < ny_; ++y) {
            sum += 0.5 * (double(cond[(y + 1) * nx_ - 1]) + double(cond[(y + 2) * nx_ - 1]));
            marg[y + 1] = float(sum);
        }
        // (A slice too small to normalise in float is as degenerate: its 1 / sum would be inf.)
        if (!(sum > 0.0) || !(1.0 / sum < double(std::numeric_limits<float>::max())))
            throw BrdfError("a distribution slice integrates to 0");
        const float norm = float(1.0 / sum);
        for (std::size_t i = 0; i < n; ++i) {
            cond[i] *= norm;
            d[i] *= norm;
        }
        for (std::uint32_t y = 0; y < ny_; ++y) marg[y] *= norm;
    }
}

Warp2D::Slices Warp2D::slices(std::span<const double> param) const {
    Slices s;
    s.offset[0] = 0;
    s.weight[0] = 1.0;
    for (std::size_t d = 0; d < params_.size(); ++d) {
        const std::vector<float>& v = params_[d];
        const std::uint32_t n = std::uint32_t(v.size());
        if (n == 1) continue;
        const double p = param[d];
        const std::uint32_t i = findInterval(n, [&](std::uint32_t k) { return double(v[k]) <= p; });
        const double w1 = std::clamp((p - v[i]) / (double(v[i + 1]) - v[i]), 0.0, 1.0);
        for (int c = 0; c < s.count; ++c) {
            s.offset[std::size_t(c + s.count)] = s.offset[std::size_t(c)] + strides_[d] * (i + 1);
            s.weight[std::size_t(c + s.count)] = s.weight[std::size_t(c)] * w1;
            s.offset[std::size_t(c)] += strides_[d] * i;
            s.weight[std::size_t(c)] *= 1.0 - w1;
        }
        s.count *= 2;
    }
    return s;
}

double Warp2D::lookup(const std::vector<float>& a, const Slices& s, std::size_t at, std::size_t sliceSize) const {
    double v = 0.0;
    for (int c = 0; c < s.count; ++c) v += s.weight[std::size_t(c)] * a[s.offset[std::size_t(c)] * sliceSize + at];
    return v;
}

double Warp2D::eval(glm::dvec2 p, std::span<const double> param) const {
    const Slices s = slices(param);
    const double x = unitClamp(p.x) * (nx_ - 1), y = unitClamp(p.y) * (ny_ - 1);
    const std::uint32_t col = std::min(std::uint32_t(x), nx_ - 2), row = std::min(std::uint32_t(y), ny_ - 2);
    const double tx = x - col, ty = y - row;
    const std::size_t at = std::size_t(row) * nx_ + col, size = std::size_t(nx_) * ny_;
    const double v = (1 - ty) * ((1 - tx) * lookup(data_, s, at, size) + tx * lookup(data_, s, at + 1, size)) +
                     ty * ((1 - tx) * lookup(data_, s, at + nx_, size) + tx * lookup(data_, s, at + nx_ + 1, size));
    return normalized_ ? v * double(nx_ - 1) * double(ny_ - 1) : v;
}

Warp2D::Sample Warp2D::sample(glm::dvec2 u, std::span<const double> param) const {
    const Slices s = slices(param);
    const std::size_t size = std::size_t(nx_) * ny_;
    u = glm::clamp(u, glm::dvec2(1e-9), glm::dvec2(1.0 - 1e-9));
    // The row, from the marginal cdf; then the position in it, where the row totals vary linearly.
    auto marginal = [&](std::uint32_t i) { return lookup(marginal_, s, i, ny_); };
    const std::uint32_t row = findInterval(ny_, [&](std::uint32_t i) { return marginal(i) < u.y; });
    const std::size_t rowAt = std::size_t(row) * nx_;
    const double r0 = lookup(conditional_, s, rowAt + nx_ - 1, size), r1 = lookup(conditional_, s, rowAt + 2 * nx_ - 1, size);
    const double ty = solveLinear(r0, r1, u.y - marginal(row));
    // The column, from the conditional cdf interpolated at that position.
    const double target = u.x * ((1 - ty) * r0 + ty * r1);
    auto conditional = [&](std::uint32_t i) {
        return (1 - ty) * lookup(conditional_, s, rowAt + i, size) + ty * lookup(conditional_, s, rowAt + nx_ + i, size);
    };
    const std::uint32_t col = findInterval(nx_, [&](std::uint32_t i) { return conditional(i) < target; });
    const std::size_t at = rowAt + col;
    const double c0 = (1 - ty) * lookup(data_, s, at, size) + ty * lookup(data_, s, at + nx_, size);
    const double c1 = (1 - ty) * lookup(data_, s, at + 1, size) + ty * lookup(data_, s, at + nx_ + 1, size);
    const double tx = solveLinear(c0, c1, target - conditional(col));
    return {glm::dvec2((col + tx) / (nx_ - 1), (row + ty) / (ny_ - 1)),
            ((1 - tx) * c0 + tx * c1) * double(nx_ - 1) * double(ny_ - 1)};
}

Warp2D::Sample Warp2D::invert(glm::dvec2 p, std::span<const double> param) const {
    const Slices s = slices(param);
    const std::size_t size = std::size_t(nx_) * ny_;
    const double x = unitClamp(p.x) * (nx_ - 1), y = unitClamp(p.y) * (ny_ - 1);
    const std::uint32_t col = std::min(std::uint32_t(x), nx_ - 2), row = std::min(std::uint32_t(y), ny_ - 2);
    const double tx = x - col, ty = y - row;
    const std::size_t rowAt = std::size_t(row) * nx_, at = rowAt + col;
    const double c0 = (1 - ty) * lookup(data_, s, at, size) + ty * lookup(data_, s, at + nx_, size);
    const double c1 = (1 - ty) * lookup(data_, s, at + 1, size) + ty * lookup(data_, s, at + nx_ + 1, size);
    const double r0 = lookup(conditional_, s, rowAt + nx_ - 1, size), r1 = lookup(conditional_, s, rowAt + 2 * nx_ - 1, size);
    const double rowTotal = (1 - ty) * r0 + ty * r1;
    double ux = tx * (c0 + 0.5 * tx * (c1 - c0)) + (1 - ty) * lookup(conditional_, s, at, size) +
                ty * lookup(conditional_, s, at + nx_, size);
    ux = rowTotal > 0.0 ? ux / rowTotal : 0.0;
    const double uy = ty * (r0 + 0.5 * ty * (r1 - r0)) + lookup(marginal_, s, row, ny_);
    return {glm::dvec2(ux, uy), ((1 - tx) * c0 + tx * c1) * double(nx_ - 1) * double(ny_ - 1)};
}

// ---- RglBsdf ----

RglBsdf::RglBsdf(const std::filesystem::path& path) {
    const TensorFile t(path);
    if (!t.has("rgb") && t.has("spectra"))
        t.fail("a spectral RGL file: only the RGB files (*_rgb.bsdf in the RGL database) are read");
    const Field& desc = t.field("description", kUInt8, {0});
    for (unsigned char c : t.raw(desc)) {
        if (c == 0) break;
        description_ += (c >= 32 && c < 127) ? char(c) : '?';
    }
    const Field& jacobian = t.field("jacobian", kUInt8, {1});
    if (t.raw(jacobian)[0] != 1) t.fail("jacobian flag " + std::to_string(t.raw(jacobian)[0]) + " (only 1 is read)");
    const std::vector<float> thetaI = t.floats("theta_i", t.field("theta_i", kFloat32, {0}), 0.0);
    const std::vector<float> phiI = t.floats("phi_i", t.field("phi_i", kFloat32, {0}), -kMaxInputValue);
    if (thetaI.empty() || phiI.empty()) t.fail("theta_i and phi_i must list at least one value");
    if (phiI.size() > 2) t.fail("an anisotropic RGL file (" + std::to_string(phiI.size()) + " phi_i values): only isotropic ones are read");
    for (std::size_t i = 0; i < thetaI.size(); ++i)
        if (thetaI[i] > kPiD / 2 + 1e-4 || (i > 0 && !(thetaI[i] > thetaI[i - 1])))
            t.fail("theta_i must increase within [0, pi/2]");
    if (phiI.size() == 2 && !(phiI[1] > phiI[0])) t.fail("phi_i must increase");
    const std::uint64_t np = phiI.size(), nt = thetaI.size();

    auto grid = [&](const std::string& name, const Field& f, double lo) {
        const std::uint64_t ny = f.shape[f.shape.size() - 2], nx = f.shape.back();
        if (nx < 2 || ny < 2 || nx > 4096 || ny > 4096) t.fail("field \"" + name + "\" needs a grid of 2 to 4096 nodes a side");
        return t.floats(name, f, lo);
    };
    const Field& ndf = t.field("ndf", kFloat32, {0, 0});
    const Field& sigma = t.field("sigma", kFloat32, {0, 0});
    const Field& vndf = t.field("vndf", kFloat32, {np, nt, 0, 0});
    const Field& lum = t.field("luminance", kFloat32, {np, nt, 0, 0});
    const Field& rgb = t.field("rgb", kFloat32, {np, nt, 3, lum.shape[2], lum.shape[3]});
    std::vector<float> sigmaValues = grid("sigma", sigma, 0.0);
    if (std::find(sigmaValues.begin(), sigmaValues.end(), 0.0f) != sigmaValues.end())
        t.fail("field \"sigma\" (a projected area, which f divides by) has a zero value");
    try {
        ndf_ = Warp2D(grid("ndf", ndf, 0.0), std::uint32_t(ndf.shape[1]), std::uint32_t(ndf.shape[0]), {}, false);
        sigma_ = Warp2D(sigmaValues, std::uint32_t(sigma.shape[1]), std::uint32_t(sigma.shape[0]), {}, false);
        vndf_ = Warp2D(grid("vndf", vndf, 0.0), std::uint32_t(vndf.shape[3]), std::uint32_t(vndf.shape[2]), {phiI, thetaI}, true);
        luminance_ = Warp2D(grid("luminance", lum, 0.0), std::uint32_t(lum.shape[3]), std::uint32_t(lum.shape[2]),
                            {phiI, thetaI}, true);
    } catch (const BrdfError& e) {
        t.fail(e.what());
    }
    rgb_ = Warp2D(grid("rgb", rgb, -kMaxInputValue), std::uint32_t(rgb.shape[4]), std::uint32_t(rgb.shape[3]),
                  {phiI, thetaI, {0.0f, 1.0f, 2.0f}}, false);
}

namespace {

struct Spherical {
    double theta, phi;
};
Spherical spherical(glm::dvec3 w) { return {std::acos(std::clamp(w.z, -1.0, 1.0)), std::atan2(w.y, w.x)}; }

}  // namespace

glm::dvec3 RglBsdf::eval(glm::dvec3 wi, glm::dvec3 wo) const {
    if (wi.z <= 0.0 || wo.z <= 0.0) return glm::dvec3(0.0);
    const glm::dvec3 h = wi + wo;
    if (glm::dot(h, h) == 0.0) return glm::dvec3(0.0);
    const glm::dvec3 wm = glm::normalize(h);
    const Spherical o = spherical(wo), m = spherical(wm);
    const glm::dvec2 uo(theta2u(o.theta), phi2u(o.phi));
    glm::dvec2 um(theta2u(m.theta), phi2u(m.phi - o.phi));  // isotropic: phi_m relative to phi_o
    um.y -= std::floor(um.y);
    const double param[3] = {o.phi, o.theta, 0.0};
    const glm::dvec2 ui = vndf_.invert(um, std::span<const double>(param, 2)).p;
    glm::dvec3 f;
    for (int c = 0; c < 3; ++c) {
        const double pc[3] = {o.phi, o.theta, double(c)};
        f[c] = std::max(0.0, rgb_.eval(ui, pc));
    }
    const double none[1] = {0.0};
    return f * (ndf_.eval(um, std::span<const double>(none, 0)) /
                (4.0 * sigma_.eval(uo, std::span<const double>(none, 0)) * wi.z));
}

RglBsdf::Sample RglBsdf::sample(glm::dvec3 wo, glm::dvec2 u) const {
    Sample out;
    if (wo.z <= 0.0) return out;
    const Spherical o = spherical(wo);
    const double param[2] = {o.phi, o.theta};
    const Warp2D::Sample l = luminance_.sample(u, param);
    const Warp2D::Sample v = vndf_.sample(l.p, param);
    const double thetaM = u2theta(v.p.x), phiM = u2phi(v.p.y) + o.phi;
    const glm::dvec3 wm(std::sin(thetaM) * std::cos(phiM), std::sin(thetaM) * std::sin(phiM), std::cos(thetaM));
    const double cosOM = glm::dot(wo, wm);
    out.wi = 2.0 * cosOM * wm - wo;
    if (out.wi.z <= 0.0 || cosOM <= 0.0) return out;
    out.f = eval(out.wi, wo);
    out.pdf = v.pdf * l.pdf / (4.0 * cosOM * std::max(2.0 * kPiD * kPiD * v.p.x * std::sin(thetaM), 1e-6));
    return out;
}

double RglBsdf::pdf(glm::dvec3 wi, glm::dvec3 wo) const {
    if (wi.z <= 0.0 || wo.z <= 0.0) return 0.0;
    const glm::dvec3 h = wi + wo;
    if (glm::dot(h, h) == 0.0) return 0.0;
    const glm::dvec3 wm = glm::normalize(h);
    const Spherical o = spherical(wo), m = spherical(wm);
    glm::dvec2 um(theta2u(m.theta), phi2u(m.phi - o.phi));
    um.y -= std::floor(um.y);
    const double param[2] = {o.phi, o.theta};
    const Warp2D::Sample v = vndf_.invert(um, param);
    const double lum = luminance_.eval(v.p, param);
    return v.pdf * lum / (4.0 * glm::dot(wo, wm) * std::max(2.0 * kPiD * kPiD * um.x * std::sin(m.theta), 1e-6));
}

BrdfTable loadRgl(const std::filesystem::path& path) { return tabulateRgl(RglBsdf(path), path); }

BrdfTable tabulateRgl(const RglBsdf& bsdf, const std::filesystem::path& path) {
    return tabulate(
        kMerlThetaH, kMerlThetaD, kMerlPhiD,
        [&](const glm::dvec3& wi, const glm::dvec3& wo) {
            const glm::dvec3 f = bsdf.eval(wi, wo);
            if (!(std::isfinite(f.x) && std::isfinite(f.y) && std::isfinite(f.z) && std::max({f.x, f.y, f.z}) <= kMaxInputValue))
                throw BrdfError(path.string() + ": the BSDF evaluates to a non-finite or huge value (degenerate tables)");
            return f;
        },
        path.string());
}

}  // namespace srbf::io
