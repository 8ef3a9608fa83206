#pragma once
// RGL measured BSDFs (Dupuy and Jakob 2018, "An Adaptive Parameterization for Efficient
// Material Acquisition and Rendering"; the `.bsdf` files of the RGL material database, as
// pbrt-v4's `measured` material and Mitsuba 3's `measured` plugin read them), written from the
// format's public description:
//
// - The container is a tensor file: "tensor_file\0", version 1.0, a u32 field count, then per
//   field its name (u16 length + bytes), u16 rank, u8 dtype, u64 offset and u64 shape[rank];
//   the data of each field lies at its offset, little endian, C order.
// - The BSDF is a microfacet-style factorisation parameterised by the outgoing direction wo
//   (theta_o, phi_o; the fields theta_i and phi_i list the measured values):
//     f(wi, wo) = S(R^-1(u_m); wo) D(u_m) / (4 sigma(u_o) cos theta_i),
//   with u_m = (sqrt(theta_m 2/pi), phi_m/2pi + 1/2) the unit-square coordinates of the half
//   vector (phi_m relative to phi_o for isotropic files), u_o those of wo, D (`ndf`) and sigma
//   (`sigma`, projected area) bilinear tables, R the sample warp of the visible normals
//   (`vndf`, a 2D distribution conditioned on wo) and S (`rgb`) the reflectance tabulated on the
//   warp's own unit square, conditioned on wo and the channel.
// - Sampling: a 2D uniform point is warped by `luminance` (conditioned on wo), then by R to a
//   half vector, which wo is reflected about; its pdf is exact for this warp.
//
// Every 2D table is a Warp2D: values at the nodes of a regular grid on [0,1]^2, bilinear in
// between, its conditional parameters interpolated linearly between the measured values.
//
// Supported: isotropic RGB files (`rgb`, e.g. *_rgb.bsdf). Refused with a clear error:
// spectral files (`spectra` and `wavelengths` without `rgb`), anisotropic files and files whose
// `jacobian` flag is not 1.
#include <glm/glm.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "io/brdf.h"

namespace srbf::io {

// A 2D distribution or table on [0,1]^2 (x fastest in `data`, then y, then the parameter
// slices, the last parameter varying fastest), conditioned on params.size() parameters.
class Warp2D {
public:
    struct Sample {
        glm::dvec2 p;
        double pdf;
    };

    Warp2D() = default;
    // normalized: a distribution (each slice scaled to integrate to 1; sample and invert
    // available); otherwise a table that eval interpolates as it is.
    Warp2D(std::span<const float> data, std::uint32_t nx, std::uint32_t ny,
           std::vector<std::vector<float>> params, bool normalized);

    double eval(glm::dvec2 p, std::span<const double> param) const;
    Sample sample(glm::dvec2 u, std::span<const double> param) const;  // p and its density
    Sample invert(glm::dvec2 p, std::span<const double> param) const;  // u and p's density

    // The grid, the parameter values and the tables as sample, invert and eval read them
    // (normalised; marginal and conditional are empty unless the warp is a distribution).
    std::uint32_t nx() const { return nx_; }
    std::uint32_t ny() const { return ny_; }
    const std::vector<std::vector<float>>& params() const { return params_; }
    const std::vector<float>& data() const { return data_; }
    const std::vector<float>& marginal() const { return marginal_; }
    const std::vector<float>& conditional() const { return conditional_; }

private:
    struct Slices {
        std::array<std::uint32_t, 8> offset{};  // slice index of each corner
        std::array<double, 8> weight{};
        int count = 1;
    };
    Slices slices(std::span<const double> param) const;
    double lookup(const std::vector<float>& a, const Slices& s, std::size_t at, std::size_t sliceSize) const;

    std::uint32_t nx_ = 0, ny_ = 0;
    std::vector<std::vector<float>> params_;
    std::vector<std::uint32_t> strides_;
    bool normalized_ = false;
    std::vector<float> data_, marginal_, conditional_;
};

class RglBsdf {
public:
    explicit RglBsdf(const std::filesystem::path& path);  // throws BrdfError

    // f_r in 1/sr, local frame (z = normal), both directions pointing away; 0 below the horizon.
    glm::dvec3 eval(glm::dvec3 wi, glm::dvec3 wo) const;
    struct Sample {
        glm::dvec3 wi;
        glm::dvec3 f;
        double pdf = 0.0;  // solid angle; 0: no sample (wi below the horizon)
    };
    Sample sample(glm::dvec3 wo, glm::dvec2 u) const;
    double pdf(glm::dvec3 wi, glm::dvec3 wo) const;
    const std::string& description() const { return description_; }
    // The warps (vndf, luminance) and tables (rgb, conditioned on phi_o, theta_o and the
    // channel; ndf; sigma) that eval, sample and pdf read.
    const Warp2D& vndf() const { return vndf_; }
    const Warp2D& luminance() const { return luminance_; }
    const Warp2D& rgb() const { return rgb_; }
    const Warp2D& ndf() const { return ndf_; }
    const Warp2D& sigma() const { return sigma_; }

private:
    std::string description_;
    Warp2D ndf_, sigma_, vndf_, luminance_, rgb_;
};

// Tabulates an RGL BSDF at MERL's resolution like the other measured formats (eval at the cell
// centres, wo = the table's outgoing direction); `path` names it in errors. loadRgl reads the file.
BrdfTable tabulateRgl(const RglBsdf& bsdf, const std::filesystem::path& path);
BrdfTable loadRgl(const std::filesystem::path& path);

}  // namespace srbf::io
