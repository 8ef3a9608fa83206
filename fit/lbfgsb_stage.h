#pragma once
// The L-BFGS-B call shared by the fits' stages (fit/srbf_fit_core.cpp, fit/lafortune.cpp), its
// settings and the variable scaling of the SRBF stages.

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <LBFGSB.h>

namespace srbf::fit {

// L-BFGS-B that keeps the best point it evaluated: LBFGSpp throws on some line-search
// failures (and its line search may end on a worse point than one it tried). `f(x, grad)`
// returns the objective and fills the gradient. Returns the best value (infinity when none
// was finite) and leaves its point in `x`.
template <class F>
double minimizeKeepBest(F&& f, Eigen::VectorXd& x, const Eigen::VectorXd& lb, const Eigen::VectorXd& ub,
                        const LBFGSpp::LBFGSBParam<double>& param) {
    double best = std::numeric_limits<double>::infinity();
    Eigen::VectorXd bestX = x;
    auto tracked = [&](const Eigen::VectorXd& v, Eigen::VectorXd& grad) {
        const double fx = f(v, grad);
        if (std::isfinite(fx) && fx < best) {
            best = fx;
            bestX = v;
        }
        return fx;
    };
    LBFGSpp::LBFGSBSolver<double> solver(param);
    double fx = 0;
    try {
        solver.minimize(tracked, x, fx, lb, ub);
    } catch (const std::exception&) {
        // keep the best point seen so far
    }
    x = bestX;
    return best;
}

// The settings of one SRBF fit stage; `delta` is the relative decrease over one iteration
// below which it stops.
inline LBFGSpp::LBFGSBParam<double> stageParam(int iterations, double delta) {
    LBFGSpp::LBFGSBParam<double> p;
    p.m = 8;
    p.max_iterations = iterations;
    p.epsilon = 1e-10;
    p.epsilon_rel = 1e-10;
    p.past = 1;
    p.delta = delta;
    p.max_linesearch = 30;
    return p;
}

// sqrt of a Gauss-Newton diagonal, relative to the error, floored: the variable scaling
// that makes a strong lobe and a weak one equally well conditioned.
inline std::vector<double> preconditioner(const std::vector<double>& diag, double e0) {
    double maxS = 0;
    std::vector<double> s(diag.size());
    for (std::size_t j = 0; j < diag.size(); ++j) {
        s[j] = std::sqrt(std::max(0.0, diag[j]) / e0);
        maxS = std::max(maxS, s[j]);
    }
    const double floor = maxS > 0 ? 1e-6 * maxS : 1.0;
    for (double& v : s) v = std::max(v, floor);
    return s;
}

}  // namespace srbf::fit
