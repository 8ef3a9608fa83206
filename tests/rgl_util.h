#pragma once
// Writes RGL tensor files (the format as io/rgl_bsdf.h describes it) for the tests, and an
// analytic model as one.
#include <glm/glm.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace srbf::test {

struct TensorField {
    std::string name;
    std::uint8_t dtype;  // 1 u8, 10 f32
    std::vector<std::uint64_t> shape;
    std::vector<unsigned char> data;
};

inline TensorField floats(const std::string& name, std::vector<std::uint64_t> shape, const std::vector<float>& v) {
    TensorField f{name, 10, std::move(shape), std::vector<unsigned char>(v.size() * 4)};
    std::memcpy(f.data.data(), v.data(), f.data.size());
    return f;
}

inline TensorField bytes(const std::string& name, const std::string& s) {
    return TensorField{name, 1, {s.size()}, std::vector<unsigned char>(s.begin(), s.end())};
}

inline std::string tensorFile(const std::vector<TensorField>& fields) {
    std::string header = std::string("tensor_file", 12) + std::string("\x01\x00", 2);
    auto put = [](std::string& s, const void* p, std::size_t n) { s.append(static_cast<const char*>(p), n); };
    const std::uint32_t count = std::uint32_t(fields.size());
    put(header, &count, 4);
    std::size_t headerSize = header.size();
    for (const TensorField& f : fields) headerSize += 2 + f.name.size() + 2 + 1 + 8 + 8 * f.shape.size();
    std::string data;
    std::vector<std::uint64_t> offsets;
    for (const TensorField& f : fields) {
        while ((headerSize + data.size()) % 8) data.push_back('\0');
        offsets.push_back(headerSize + data.size());
        put(data, f.data.data(), f.data.size());
    }
    for (std::size_t i = 0; i < fields.size(); ++i) {
        const TensorField& f = fields[i];
        const std::uint16_t nameLength = std::uint16_t(f.name.size()), rank = std::uint16_t(f.shape.size());
        put(header, &nameLength, 2);
        header += f.name;
        put(header, &rank, 2);
        put(header, &f.dtype, 1);
        put(header, &offsets[i], 8);
        for (std::uint64_t n : f.shape) put(header, &n, 8);
    }
    return header + data;
}

// ---- an analytic model as an RGL file: isotropic GGX, f = R D(m) / (4 sigma(wo) cos theta_i) ----

inline constexpr double kAlpha = 0.35;
inline const glm::dvec3 kR(0.8, 0.6, 0.4);

inline double ggxD(double cosM) {
    if (cosM <= 0.0) return 0.0;
    const double c2 = cosM * cosM, t2 = (1.0 - c2) / c2, a2 = kAlpha * kAlpha;
    return a2 / (M_PI * c2 * c2 * (a2 + t2) * (a2 + t2));
}
// The projected area of the microsurface towards wo: cos (1 + Lambda) for GGX.
inline double ggxSigma(double cosO) {
    const double c = std::max(cosO, 0.0);
    return 0.5 * (c + std::sqrt(c * c + kAlpha * kAlpha * (1.0 - c * c)));
}
inline glm::dvec3 modelF(glm::dvec3 wi, glm::dvec3 wo) {
    if (wi.z <= 0.0 || wo.z <= 0.0) return glm::dvec3(0.0);
    const glm::dvec3 m = glm::normalize(wi + wo);
    return kR * (ggxD(m.z) / (4.0 * ggxSigma(wo.z) * wi.z));
}

inline double u2theta(double u) { return u * u * M_PI / 2; }
inline double u2phi(double u) { return (2 * u - 1) * M_PI; }

// The model as an RGL file: D and sigma on 65-node grids in theta's unit coordinate, the
// visible normals of each measured theta_o as a density on the warp's unit square (which the
// sampling warp inverts), uniform luminance and a constant reflectance R.
inline std::vector<TensorField> ggxModelFields() {
    const std::vector<float> thetaI = {0.0f, 0.35f, 0.7f, 1.0f, 1.25f, 1.45f, 1.5707963f};
    const int n = 65, nv = 48, nl = 8;
    std::vector<float> ndf, sigma, vndf, lum, rgb;
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < n; ++x) {
            const double t = u2theta(double(x) / (n - 1));
            ndf.push_back(float(ggxD(std::cos(t))));
            sigma.push_back(float(ggxSigma(std::cos(t))));
        }
    for (float to : thetaI) {
        const glm::dvec3 wo(std::sin(to), 0.0, std::cos(to));
        for (int y = 0; y < nv; ++y)
            for (int x = 0; x < nv; ++x) {
                const double ux = double(x) / (nv - 1), t = u2theta(ux), p = u2phi(double(y) / (nv - 1));
                const glm::dvec3 m(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t));
                // D_wo(m) = <wo, m> D(m) / sigma(wo) per solid angle, times d omega / d u.
                vndf.push_back(float(std::max(0.0, glm::dot(wo, m)) * ggxD(m.z) / ggxSigma(wo.z) * 2 * M_PI * M_PI * ux *
                                     std::sin(t)));
            }
        for (int k = 0; k < nl * nl; ++k) lum.push_back(1.0f);
        for (int c = 0; c < 3; ++c)
            for (int k = 0; k < nl * nl; ++k) rgb.push_back(float(kR[c]));
    }
    const std::uint64_t nt = thetaI.size();
    return {bytes("description", std::string("GGX test model") + '\0'),
            floats("phi_i", {1}, {0.0f}),
            floats("theta_i", {nt}, thetaI),
            floats("sigma", {2, std::uint64_t(n)}, sigma),
            floats("ndf", {2, std::uint64_t(n)}, ndf),
            floats("vndf", {1, nt, std::uint64_t(nv), std::uint64_t(nv)}, vndf),
            floats("luminance", {1, nt, std::uint64_t(nl), std::uint64_t(nl)}, lum),
            floats("rgb", {1, nt, 3, std::uint64_t(nl), std::uint64_t(nl)}, rgb),
            bytes("jacobian", std::string("\x01", 1))};
}

// The GGX model's fields with a luminance warp that is not uniform (a positive ramp in both
// coordinates, different for each theta_i), so that tests of the sampling warps exercise the
// luminance warp and its interpolation between theta_i. f no longer depends on it.
inline std::vector<TensorField> ggxShapedLuminanceFields() {
    std::vector<TensorField> fields = ggxModelFields();
    for (TensorField& f : fields) {
        if (f.name != "luminance") continue;
        const std::uint64_t nt = f.shape[1], ny = f.shape[2], nx = f.shape[3];
        std::vector<float> v;
        for (std::uint64_t t = 0; t < nt; ++t)
            for (std::uint64_t y = 0; y < ny; ++y)
                for (std::uint64_t x = 0; x < nx; ++x)
                    v.push_back(float(0.2 + double(x) / double(nx - 1) * (1.0 + double(t)) + 2.0 * double(y) / double(ny - 1)));
        f = floats("luminance", f.shape, v);
    }
    return fields;
}

}  // namespace srbf::test
