#include "xins/engine/ins/minimizer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

namespace xins::engine {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

// Non-finite costs count as +infinity so that they are never accepted.
double Sanitize(double value) { return std::isfinite(value) ? value : kInf; }

bool AllFinite(const Eigen::VectorXd& x) { return x.allFinite(); }

}  // namespace

bool NelderMeadOptions::IsValid(std::string* why) const {
  if (!(initial_step > 0.0) || !std::isfinite(initial_step)) {
    return Fail(why, "nelder_mead.initial_step must be positive and finite");
  }
  if (max_iterations < 1)
    return Fail(why, "nelder_mead.max_iterations must be >= 1");
  if (!(cost_tolerance_abs >= 0.0) || !(cost_tolerance_rel >= 0.0) ||
      !(x_tolerance >= 0.0)) {
    return Fail(why, "nelder_mead tolerances must be >= 0");
  }
  return true;
}

bool GradientDescentOptions::IsValid(std::string* why) const {
  if (!(initial_step > 0.0) || !std::isfinite(initial_step)) {
    return Fail(why,
                "gradient_descent.initial_step must be positive and finite");
  }
  if (max_iterations < 1)
    return Fail(why, "gradient_descent.max_iterations must be >= 1");
  if (max_backtracks < 1)
    return Fail(why, "gradient_descent.max_backtracks must be >= 1");
  if (!(armijo > 0.0 && armijo < 0.5)) {
    return Fail(why, "gradient_descent.armijo must be in (0, 0.5)");
  }
  if (!(gradient_tolerance >= 0.0) || !(cost_tolerance_abs >= 0.0) ||
      !(cost_tolerance_rel >= 0.0)) {
    return Fail(why, "gradient_descent tolerances must be >= 0");
  }
  return true;
}

bool AlternatingMinimizerOptions::IsValid(std::string* why) const {
  if (!nelder_mead.IsValid(why)) return false;
  if (!gradient_descent.IsValid(why)) return false;
  if (max_rounds < 1) return Fail(why, "max_rounds must be >= 1");
  if (!(round_tolerance_abs >= 0.0) || !(round_tolerance_rel >= 0.0)) {
    return Fail(why, "round tolerances must be >= 0");
  }
  return true;
}

MinimizerResult NelderMead(const CostFunction& f, const Eigen::VectorXd& x0,
                           const NelderMeadOptions& options) {
  MinimizerResult result;
  result.x = x0;
  std::string why;
  if (!options.IsValid(&why)) {
    result.cost = result.initial_cost = kInf;
    result.termination = "invalid options: " + why;
    return result;
  }
  const int n = static_cast<int>(x0.size());
  auto eval = [&](const Eigen::VectorXd& x) {
    ++result.evaluations;
    return AllFinite(x) ? Sanitize(f(x)) : kInf;
  };
  result.initial_cost = result.cost = eval(x0);
  if (n == 0) {
    result.converged = true;
    result.termination = "empty parameter vector";
    return result;
  }

  std::vector<Eigen::VectorXd> vertex(n + 1, x0);
  std::vector<double> cost(n + 1, result.initial_cost);
  for (int i = 0; i < n; ++i) {
    vertex[i + 1][i] += options.initial_step;
    cost[i + 1] = eval(vertex[i + 1]);
  }
  std::vector<int> order(n + 1);

  result.termination = "iteration limit";
  for (int iter = 0; iter < options.max_iterations; ++iter) {
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](int a, int b) { return cost[a] < cost[b]; });
    const int best = order.front();
    const int worst = order.back();
    const int second_worst = order[n - 1];

    // Convergence test on the ordered simplex.
    double diameter = 0.0;
    for (int i = 0; i <= n; ++i) {
      diameter = std::max(diameter,
                          (vertex[i] - vertex[best]).lpNorm<Eigen::Infinity>());
    }
    const double spread = cost[worst] - cost[best];
    if (std::isfinite(cost[best]) &&
        spread <= options.cost_tolerance_abs +
                      options.cost_tolerance_rel * std::abs(cost[best]) &&
        diameter <= options.x_tolerance) {
      result.converged = true;
      result.termination = "simplex converged";
      break;
    }
    if (diameter == 0.0) {
      result.converged = std::isfinite(cost[best]);
      result.termination = "simplex collapsed";
      break;
    }
    result.iterations = iter + 1;

    Eigen::VectorXd centroid = Eigen::VectorXd::Zero(n);
    for (int i = 0; i < n; ++i) centroid += vertex[order[i]];
    centroid /= n;
    const Eigen::VectorXd direction = centroid - vertex[worst];

    const Eigen::VectorXd reflected = centroid + direction;
    const double f_reflected = eval(reflected);
    if (f_reflected < cost[best]) {
      const Eigen::VectorXd expanded = centroid + 2.0 * direction;
      const double f_expanded = eval(expanded);
      if (f_expanded < f_reflected) {
        vertex[worst] = expanded;
        cost[worst] = f_expanded;
      } else {
        vertex[worst] = reflected;
        cost[worst] = f_reflected;
      }
      continue;
    }
    if (f_reflected < cost[second_worst]) {
      vertex[worst] = reflected;
      cost[worst] = f_reflected;
      continue;
    }
    // Contraction: outside if the reflection beat the worst point, else inside.
    const bool outside = f_reflected < cost[worst];
    const Eigen::VectorXd contracted =
        outside ? Eigen::VectorXd(centroid + 0.5 * direction)
                : Eigen::VectorXd(centroid - 0.5 * direction);
    const double f_contracted = eval(contracted);
    if (f_contracted < (outside ? f_reflected : cost[worst])) {
      vertex[worst] = contracted;
      cost[worst] = f_contracted;
      continue;
    }
    // Shrink towards the best vertex.
    for (int i = 0; i <= n; ++i) {
      if (i == best) continue;
      vertex[i] = vertex[best] + 0.5 * (vertex[i] - vertex[best]);
      cost[i] = eval(vertex[i]);
    }
  }

  const int best = static_cast<int>(std::min_element(cost.begin(), cost.end()) -
                                    cost.begin());
  if (cost[best] < result.initial_cost) {
    result.x = vertex[best];
    result.cost = cost[best];
  } else {
    result.x = x0;
    result.cost = result.initial_cost;
  }
  return result;
}

MinimizerResult GradientDescent(const CostFunctionWithGradient& f,
                                const Eigen::VectorXd& x0,
                                const GradientDescentOptions& options) {
  MinimizerResult result;
  result.x = x0;
  std::string why;
  if (!options.IsValid(&why)) {
    result.cost = result.initial_cost = kInf;
    result.termination = "invalid options: " + why;
    return result;
  }
  Eigen::VectorXd x = x0;
  Eigen::VectorXd grad;
  ++result.evaluations;
  double fx = AllFinite(x) ? Sanitize(f(x, &grad)) : kInf;
  result.initial_cost = result.cost = fx;
  if (!std::isfinite(fx) || grad.size() != x.size() || !grad.allFinite()) {
    result.termination = "cost or gradient not finite at the start point";
    return result;
  }

  Eigen::VectorXd previous_x, previous_grad;
  result.termination = "iteration limit";
  for (int iter = 0; iter < options.max_iterations; ++iter) {
    const double grad_norm2 = grad.squaredNorm();
    if (std::sqrt(grad_norm2) <= options.gradient_tolerance) {
      result.converged = true;
      result.termination = "gradient below tolerance";
      break;
    }
    double step = options.initial_step / std::sqrt(grad_norm2);
    if (iter > 0) {
      const Eigen::VectorXd s = x - previous_x;
      const Eigen::VectorXd y = grad - previous_grad;
      const double sy = s.dot(y);
      if (sy > 0.0 && std::isfinite(sy))
        step = s.squaredNorm() / sy;  // Barzilai-Borwein.
    }

    bool accepted = false;
    Eigen::VectorXd trial, trial_grad;
    double f_trial = kInf;
    for (int k = 0; k < options.max_backtracks; ++k, step *= 0.5) {
      trial = x - step * grad;
      ++result.evaluations;
      f_trial = AllFinite(trial) ? Sanitize(f(trial, &trial_grad)) : kInf;
      if (f_trial <= fx - options.armijo * step * grad_norm2 &&
          trial_grad.size() == x.size() && trial_grad.allFinite()) {
        accepted = true;
        break;
      }
    }
    if (!accepted) {
      result.converged = true;
      result.termination = "line search found no decrease";
      break;
    }
    result.iterations = iter + 1;
    const double improvement = fx - f_trial;
    previous_x = x;
    previous_grad = grad;
    x = trial;
    grad = trial_grad;
    fx = f_trial;
    if (improvement <= options.cost_tolerance_abs +
                           options.cost_tolerance_rel * std::abs(fx)) {
      result.converged = true;
      result.termination = "cost improvement below tolerance";
      break;
    }
  }
  result.x = x;
  result.cost = fx;
  return result;
}

MinimizerResult MinimizeAlternating(
    const CostFunctionWithGradient& f, const Eigen::VectorXd& x0,
    const AlternatingMinimizerOptions& options) {
  MinimizerResult result;
  result.x = x0;
  std::string why;
  if (!options.IsValid(&why)) {
    result.cost = result.initial_cost = kInf;
    result.termination = "invalid options: " + why;
    return result;
  }
  const CostFunction cost_only = [&f](const Eigen::VectorXd& x) {
    return f(x, nullptr);
  };
  ++result.evaluations;
  result.initial_cost = result.cost =
      AllFinite(x0) ? Sanitize(f(x0, nullptr)) : kInf;

  result.termination = "round limit";
  for (int round = 0; round < options.max_rounds; ++round) {
    const double before = result.cost;
    const MinimizerResult nm =
        NelderMead(cost_only, result.x, options.nelder_mead);
    result.evaluations += nm.evaluations;
    Eigen::VectorXd x = result.x;
    double fx = result.cost;
    if (nm.cost < fx) {
      x = nm.x;
      fx = nm.cost;
    }
    const MinimizerResult gd = GradientDescent(f, x, options.gradient_descent);
    result.evaluations += gd.evaluations;
    if (gd.cost < fx) {
      x = gd.x;
      fx = gd.cost;
    }
    result.iterations = round + 1;
    result.x = x;
    result.cost = fx;
    if (!std::isfinite(fx)) {
      result.termination = "cost not finite";
      break;
    }
    const double improvement = before - fx;
    if (std::isfinite(before) &&
        improvement <= options.round_tolerance_abs +
                           options.round_tolerance_rel * std::abs(fx)) {
      result.converged = true;
      result.termination = "no improvement in a full round";
      break;
    }
  }
  return result;
}

}  // namespace xins::engine
