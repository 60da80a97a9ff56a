// Small derivative-free and first-order minimisers used by the accelerometer
// calibration (XINS "Accelerometer Calibration": "The cost function f(S, b) is
// minimized using a combination of Nelder-Mead method [14] and gradient descent
// [17] ... We used the result of the Nelder-Mead method as the initial start
// value to the gradient descent method, and used the result of the gradient
// descent to seed the next round of Nelder-Mead.").
//
// All three are deterministic (no randomness at all) and allocate only Eigen
// vectors.
#ifndef XINS_ENGINE_INS_MINIMIZER_H_
#define XINS_ENGINE_INS_MINIMIZER_H_

#include <functional>
#include <string>

#include "Eigen/Core"

namespace xins::engine {

// f(x). Must return a finite value for finite x to be useful; a non-finite
// value is treated as +infinity (the point is rejected).
using CostFunction = std::function<double(const Eigen::VectorXd& x)>;

// f(x) and, when gradient != nullptr, its gradient (the callee resizes it to
// x.size()).
using CostFunctionWithGradient =
    std::function<double(const Eigen::VectorXd& x, Eigen::VectorXd* gradient)>;

struct MinimizerResult {
  Eigen::VectorXd x;          // Best point found.
  double cost = 0.0;          // f(x).
  double initial_cost = 0.0;  // f(x0).
  // Nelder-Mead iterations / descent steps / alternation rounds.
  int iterations = 0;
  // Calls of the cost function (with or without gradient).
  int evaluations = 0;
  // A tolerance was met (rather than an iteration limit).
  bool converged = false;
  std::string termination;  // Human-readable reason the method stopped.
};

// Nelder-Mead downhill simplex (Nelder & Mead 1965) with the standard
// coefficients: reflection 1, expansion 2, contraction 1/2 (inside and
// outside), shrink 1/2. The initial simplex is x0 and the n points
//   x0 + initial_step * e_i.
// Each iteration orders the simplex by cost f_1 <= ... <= f_{n+1}, forms the
// centroid c of the n best points and tries the reflection
//   x_r = c + (c - x_{n+1});
// it accepts x_r, the expansion c + 2 (c - x_{n+1}), a contraction
//   c +- (c - x_{n+1}) / 2,
// or else shrinks every vertex halfway towards x_1. Converged when
//   f_{n+1} - f_1 <= cost_tolerance_abs + cost_tolerance_rel * |f_1|
// and the largest vertex distance from x_1 (max norm) is <= x_tolerance.
struct NelderMeadOptions {
  double initial_step = 0.1;  // Initial simplex edge, in units of x.
  int max_iterations = 5000;
  double cost_tolerance_abs = 1e-14;
  double cost_tolerance_rel = 1e-12;
  double x_tolerance = 1e-8;
  bool IsValid(std::string* why) const;
};
MinimizerResult NelderMead(const CostFunction& f, const Eigen::VectorXd& x0,
                           const NelderMeadOptions& options);

// Steepest (gradient) descent x_{k+1} = x_k - t_k grad f(x_k). The trial step
// t_k is the Barzilai-Borwein step s^T s / s^T y of the last move
//   s = x_k - x_{k-1},  y = grad_k - grad_{k-1};
// the first trial is initial_step / |grad|.
// A backtracking line search halves t_k until the Armijo condition
//   f(x_k - t grad) <= f(x_k) - armijo * t |grad|^2
// holds, so the cost never increases.
// Converged when |grad| <= gradient_tolerance, or when a step improves f by no
// more than cost_tolerance_abs + cost_tolerance_rel * |f|, or when the line
// search cannot find any decrease (the point is a minimum to machine
// precision).
struct GradientDescentOptions {
  double initial_step = 0.1;  // Length of the first trial step, in units of x.
  int max_iterations = 20000;
  int max_backtracks = 60;
  double armijo = 1e-4;
  double gradient_tolerance = 1e-10;
  double cost_tolerance_abs = 1e-16;
  double cost_tolerance_rel = 1e-14;
  bool IsValid(std::string* why) const;
};
MinimizerResult GradientDescent(const CostFunctionWithGradient& f,
                                const Eigen::VectorXd& x0,
                                const GradientDescentOptions& options);

// The XINS alternation: each round runs Nelder-Mead from the current best
// point (with a fresh simplex), then gradient descent from the Nelder-Mead
// result. It stops ("until neither improves") when a whole round improves the
// cost by no more than
//   round_tolerance_abs + round_tolerance_rel * |f|,
// or after max_rounds. The result's iterations are rounds; evaluations sum
// both methods; converged is true when it stopped for lack of improvement.
// By construction the final cost is <= the cost Nelder-Mead alone reaches from
// x0 with the same options, and no method returns a point worse than its
// start.
struct AlternatingMinimizerOptions {
  NelderMeadOptions nelder_mead;
  GradientDescentOptions gradient_descent;
  int max_rounds = 20;
  double round_tolerance_abs = 1e-14;
  double round_tolerance_rel = 1e-10;
  bool IsValid(std::string* why) const;
};
MinimizerResult MinimizeAlternating(const CostFunctionWithGradient& f,
                                    const Eigen::VectorXd& x0,
                                    const AlternatingMinimizerOptions& options);

}  // namespace xins::engine

#endif  // XINS_ENGINE_INS_MINIMIZER_H_
