#include "carve_ros/core/geometry/robust_loss.h"

#include "carve_ros/core/common/enum_names.h"
#include "carve_ros/core/common/error.h"

namespace carve::geometry {

const std::vector<std::pair<std::string, RobustLoss>>& robustLossNames() {
  static const std::vector<std::pair<std::string, RobustLoss>> kNames = {
      {"l2", RobustLoss::kL2},
      {"huber", RobustLoss::kHuber},
      {"cauchy", RobustLoss::kCauchy},
      {"geman_mcclure", RobustLoss::kGemanMcClure},
      {"tukey", RobustLoss::kTukey}};
  return kNames;
}

RobustLoss robustLossFromName(const std::string& name) {
  return enumFromName(robustLossNames(), name, "robust loss");
}

std::string robustLossName(RobustLoss loss) { return enumName(robustLossNames(), loss); }

double robustWeight(RobustLoss loss, double residual, double c) {
  const double r = residual < 0.0 ? -residual : residual;
  if (!(c > 0.0)) return loss == RobustLoss::kL2 ? 1.0 : 0.0;
  const double u = r / c;
  switch (loss) {
    case RobustLoss::kL2:
      return 1.0;
    case RobustLoss::kHuber:
      return u <= 1.0 ? 1.0 : 1.0 / u;
    case RobustLoss::kCauchy:
      return 1.0 / (1.0 + u * u);
    case RobustLoss::kGemanMcClure: {
      const double q = 1.0 + u * u;
      return 1.0 / (q * q);
    }
    case RobustLoss::kTukey: {
      if (u >= 1.0) return 0.0;
      const double q = 1.0 - u * u;
      return q * q;
    }
  }
  return 1.0;
}

}  // namespace carve::geometry
