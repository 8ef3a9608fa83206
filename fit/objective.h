#pragma once
// What the env and BRDF fitters' objectives produce: E = sum dOmega |model - D|^2 and, on
// request (EvalFlags), its derivatives and Gauss-Newton diagonals per lobe, accumulated per
// thread and summed; and the relative error sqrt(E / sum dOmega |D|^2) both fitters report.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include <glm/glm.hpp>

namespace srbf::fit {

enum EvalFlags : unsigned { kGradAxis = 1u, kGradSharpness = 2u, kGradCoef = 4u, kDiag = 8u };

struct EvalOut {
    double error = 0;
    std::vector<glm::dvec3> gradAxis;      // dE/d axis (before projection on the tangent plane)
    std::vector<double> gradSharpness;     // dE/d lambda
    std::vector<double> diagAxis;          // Gauss-Newton diagonal, per tangent direction
    std::vector<double> diagLogSharpness;  // Gauss-Newton diagonal for ln lambda
    std::vector<glm::dvec3> gradCoef;      // dE/d rgb
    std::vector<double> diagCoef;          // Gauss-Newton diagonal for each of rgb

    void reset(std::size_t m) {
        error = 0;
        gradAxis.assign(m, glm::dvec3(0.0));
        gradSharpness.assign(m, 0.0);
        diagAxis.assign(m, 0.0);
        diagLogSharpness.assign(m, 0.0);
        gradCoef.assign(m, glm::dvec3(0.0));
        diagCoef.assign(m, 0.0);
    }
    void add(const EvalOut& o) {
        error += o.error;
        for (std::size_t j = 0; j < gradAxis.size(); ++j) {
            gradAxis[j] += o.gradAxis[j];
            gradSharpness[j] += o.gradSharpness[j];
            diagAxis[j] += o.diagAxis[j];
            diagLogSharpness[j] += o.diagLogSharpness[j];
            gradCoef[j] += o.gradCoef[j];
            diagCoef[j] += o.diagCoef[j];
        }
    }
};

inline double relative(double error, double norm2) {
    if (norm2 <= 0) return error > 0 ? std::numeric_limits<double>::infinity() : 0.0;
    return std::sqrt(std::max(0.0, error) / norm2);
}

}  // namespace srbf::fit
