#pragma once

#include <string>
#include <utility>
#include <vector>

namespace carve::geometry {

// Robust losses for IRLS. Huber bounds the influence of an outlier but never removes it;
// the redescending ones (Cauchy, Geman-McClure, Tukey) drive gross outliers' weight to ~0,
// which is what survives outliers whose confidence says nothing.
enum class RobustLoss { kL2, kHuber, kCauchy, kGemanMcClure, kTukey };

// {"l2", "huber", "cauchy", "geman_mcclure", "tukey"}.
const std::vector<std::pair<std::string, RobustLoss>>& robustLossNames();
// Throws carve::Error listing the valid names.
RobustLoss robustLossFromName(const std::string& name);
std::string robustLossName(RobustLoss loss);

// IRLS weight psi(r)/r for a residual r >= 0 and loss scale c > 0, in [0, 1].
double robustWeight(RobustLoss loss, double residual, double c);

}  // namespace carve::geometry
