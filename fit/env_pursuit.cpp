// The env fit's lobe insertion (fit/env_pursuit.h): the greedy pursuit on the residual, the
// naive start it is measured against, and the choice of the lobes a fit may trade.
#include "fit/env_pursuit.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "fit/parallel.h"
#include "lib/latlong.glsl"
#include "lib/sg.glsl"

namespace srbf::fit::envfit {

void greedyAdd(const Grid& g, std::vector<SrbfLobe>& lobes, int target, const Bounds& bounds, int threads) {
    std::vector<glm::vec3> residual(g.value.size());
    {
        // residual = D - model(lobes)
        const auto rows = activeRows(g, lobes);
        parallelFor(threads, [&](int t) {
            for (int y = t; y < g.height; y += threads)
                for (int x = 0; x < g.width; ++x) {
                    const std::size_t i = std::size_t(y) * std::size_t(g.width) + std::size_t(x);
                    glm::vec3 model(0.0f);
                    for (int j : rows[std::size_t(y)]) {
                        const SrbfLobe& l = lobes[std::size_t(j)];
                        if (l.sharpness * oneMinusDot(g.dir[i], l.axis) > kLobeCutoff) continue;
                        model += l.rgb * sgKernel(l.axis, l.sharpness, g.dir[i]);
                    }
                    residual[i] = g.value[i] - model;
                }
        });
    }
    StageTrace trace("pursuit", fitTraceOn());
    const std::size_t nc = sharpnessCandidates(bounds.lo, bounds.hi).size();
    // Skip texels already tried and found useless, so the loop always advances.
    std::vector<char> tried(g.value.size(), 0);
    while (int(lobes.size()) < target) {
        std::size_t peak = 0;
        float peakValue = 0.0f;
        for (std::size_t i = 0; i < residual.size(); ++i) {
            const float v = residual[i].x + residual[i].y + residual[i].z;
            if (!tried[i] && v > peakValue) {
                peakValue = v;
                peak = i;
            }
        }
        if (!(peakValue > 0.0f)) break;
        const glm::vec3 axis = g.dir[peak];
        // Up to what this texel resolves (the isotropic cap except on the full map).
        const auto candidates = sharpnessCandidates(bounds.lo, bounds.cap(g, axis));
        const float thetaAxis = g.rowTheta[peak / std::size_t(g.width)];
        // Per candidate: sum dOmega k R (rgb) and sum dOmega k^2.
        std::vector<std::vector<glm::dvec4>> part(std::size_t(threads), std::vector<glm::dvec4>(nc, glm::dvec4(0.0)));
        parallelFor(threads, [&](int t) {
            auto& acc = part[std::size_t(t)];
            for (int y = t; y < g.height; y += threads) {
                const double w = g.rowWeight[std::size_t(y)];
                const float dTheta = std::abs(g.rowTheta[std::size_t(y)] - thetaAxis);
                const float rowS = 1.0f - std::cos(dTheta);  // smallest 1 - dot in this row
                for (int x = 0; x < g.width; ++x) {
                    const std::size_t i = std::size_t(y) * std::size_t(g.width) + std::size_t(x);
                    const float s = oneMinusDot(g.dir[i], axis);
                    for (std::size_t c = 0; c < nc; ++c) {
                        const float lam = candidates[c];
                        if (lam * rowS > kLobeCutoff + 1.0f) break;  // candidates ascend
                        if (lam * s > kLobeCutoff) continue;
                        const double k = sgKernel(axis, lam, g.dir[i]);
                        const glm::dvec3 r(residual[i]);
                        acc[c] += w * glm::dvec4(k * r, k * k);
                    }
                }
            }
        });
        double bestGain = 0;
        int bestC = -1;
        glm::vec3 bestRgb(0.0f);
        for (std::size_t c = 0; c < nc; ++c) {
            glm::dvec4 a(0.0);
            for (const auto& p : part) a += p[c];
            glm::dvec3 rgb(0.0);
            const double gain = projectionGain(glm::dvec3(a), a.w, rgb);
            if (gain > bestGain) {
                bestGain = gain;
                bestC = int(c);
                bestRgb = glm::vec3(rgb);
            }
        }
        if (bestC < 0) {
            tried[peak] = 1;
            continue;
        }
        SrbfLobe l;
        l.axis = axis;
        l.sharpness = candidates[std::size_t(bestC)];
        l.rgb = bestRgb;
        lobes.push_back(l);
        // One lobe per texel and pursuit: when a lobe cannot take a texel's whole peak (a lamp
        // narrower than the sharpest lobe allowed), more lobes on the same axis only duplicate
        // it, and the NNLS zeroes them (grace.hdr, M = 200: 191 of 200 lobes).
        tried[peak] = 1;
        const std::vector<SrbfLobe> one{l};
        const auto rows = activeRows(g, one);
        parallelFor(threads, [&](int t) {
            for (int y = t; y < g.height; y += threads) {
                if (rows[std::size_t(y)].empty()) continue;
                for (int x = 0; x < g.width; ++x) {
                    const std::size_t i = std::size_t(y) * std::size_t(g.width) + std::size_t(x);
                    if (l.sharpness * oneMinusDot(g.dir[i], l.axis) > kLobeCutoff) continue;
                    residual[i] -= l.rgb * sgKernel(l.axis, l.sharpness, g.dir[i]);
                }
            }
        });
    }
}

std::vector<SrbfLobe> naiveStart(int count, float lambdaMin, float lambdaMax) {
    std::vector<SrbfLobe> lobes(static_cast<std::size_t>(count));
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    const float lam = std::clamp(0.44f * float(count), lambdaMin, lambdaMax);
    for (int i = 0; i < count; ++i) {
        const double y = 1.0 - 2.0 * (i + 0.5) / count;
        const double r = std::sqrt(std::max(0.0, 1.0 - y * y));
        const double phi = golden * i;
        lobes[std::size_t(i)].axis = glm::normalize(glm::vec3(float(r * std::cos(phi)), float(y), float(-r * std::sin(phi))));
        lobes[std::size_t(i)].sharpness = lam;
        lobes[std::size_t(i)].rgb = glm::vec3(0.0f);
    }
    return lobes;
}

std::vector<char> negligibleLobes(const std::vector<SrbfLobe>& lobes, double fraction) {
    double total = 0;
    std::vector<double> energy(lobes.size());
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        energy[j] = double(lobes[j].rgb.x + lobes[j].rgb.y + lobes[j].rgb.z) * sgIntegral(lobes[j].sharpness);
        total += energy[j];
    }
    std::vector<char> out(lobes.size(), 0);
    for (std::size_t j = 0; j < lobes.size(); ++j) out[j] = !(energy[j] > fraction * total && energy[j] > 0);
    return out;
}

std::vector<SrbfLobe> withoutWeakest(const std::vector<SrbfLobe>& lobes, std::size_t k) {
    std::vector<std::pair<double, std::size_t>> e;
    for (std::size_t j = 0; j < lobes.size(); ++j)
        e.push_back({double(lobes[j].rgb.x + lobes[j].rgb.y + lobes[j].rgb.z) * sgIntegral(lobes[j].sharpness), j});
    std::sort(e.begin(), e.end());
    std::vector<char> drop(lobes.size(), 0);
    for (std::size_t i = 0; i < std::min(k, e.size()); ++i) drop[e[i].second] = 1;
    std::vector<SrbfLobe> out;
    for (std::size_t j = 0; j < lobes.size(); ++j)
        if (!drop[j]) out.push_back(lobes[j]);
    return out;
}

}  // namespace srbf::fit::envfit
