// WiFi-only floor classification and position (the WiFi-only mode; used to
// initialise and recover the particle filter, and by the Locate RPC).
//
// Floor. For each floor f, the scan is prepared against f and the tempered
// log-likelihood log L_t(P) (wifi_likelihood.h) evaluated on a coarse grid
// (coarse_step_m) over the surveyed cells (survey kernel weight W(P) >=
// min_coverage). Every floor sees the same heard-AP terms (APs modelled on f
// or known elsewhere only), so the scores are comparable. The floor score
// is
//   kMax:        S_f = max_P log L_t(P)
//   kLogMeanExp: S_f = log mean_P exp(log L_t(P))   (uniform prior over P)
// and P(f | scan) = softmax_f(S_f / temperature). Floors without surveyed
// cells get probability 0 (all floors 0 and valid = false when nothing is
// known).
//
// Position (coarse to fine). On the chosen floor: the top_k_coarse coarse
// cells (the coarse grid near the prescreen's best points only, see
// focus_radius_m); around each, a fine grid (fine_step_m) within refine_radius_m;
// the estimate is the likelihood-weighted mean of the top_k_fine fine
// points, w_i = exp(log L_t(P_i) - max), and
//   sigma = sqrt(min_sigma_m^2 + sum_i w_i |P_i - mean|^2 / sum_i w_i).
#ifndef XINS_ENGINE_X_WIFI_LOCATE_H_
#define XINS_ENGINE_X_WIFI_LOCATE_H_

#include <string>
#include <vector>

#include "xins/engine/x/wifi_likelihood.h"
#include "xins/engine/x/wifi_types.h"

namespace xins::engine {

struct WifiLocateOptions {
  enum class FloorScore { kMax, kLogMeanExp };
  FloorScore floor_score = FloorScore::kMax;
  double floor_temperature = 1.0;  // Of the softmax over floor scores; > 0.
  double coarse_step_m = 3.0;      // Meters.
  double min_coverage = 0.2;       // Kernel-weight units (~ scans within h).
  int top_k_coarse = 6;            // Coarse cells refined on the fine grid.
  double fine_step_m = 1.0;        // Meters.
  double refine_radius_m = 4.0;    // Meters around each refined coarse cell.
  // The fix is the weighted mean of this many fine points: a posterior mean over more of the
  // likelihood's mass errs less on average than one near its peak. >= 1; default 60 (the
  // filter's hypotheses keep 8: SessionOptions::hypothesis_search; docs/tuning.md).
  int top_k_fine = 60;
  double min_sigma_m = 1.0;  // Meters, >= 0: the fix's sigma is at least this.
  // Floors are first scored on a grid this many times coarser; those far behind the best are
  // not searched at coarse_step_m (<= 1 disables the prescreen). Default 3 (docs/tuning.md).
  double prescreen_step_factor = 3.0;
  // With the prescreen: a floor's coarse search covers only the points within focus_radius_m
  // of its focus_top_k best prescreen points (0: the whole floor). A narrow peak of the fine
  // grid far from every good prescreen point is more often a sparse-survey artefact than the
  // user. Meters, >= 0; default 8 m around the best 4 (docs/tuning.md).
  double focus_radius_m = 8.0;
  int focus_top_k = 4;

  bool IsValid(std::string* why) const;
};

struct WifiFix {
  bool valid = false;
  int floor = -1;  // Index in the model.
  double x_m = 0.0;
  double y_m = 0.0;
  double sigma_m = 0.0;
  double log_likelihood = 0.0;              // Tempered, at the best fine point.
  int n_terms = 0;                          // Heard APs used.
  std::vector<double> floor_probabilities;  // Per floor index.
};

// P(floor | scan) per floor index (sums to 1, or all 0 if uninformative).
std::vector<double> ClassifyFloor(const WifiLikelihood& likelihood,
                                  const WifiScan& scan, double offset_db,
                                  const WifiLocateOptions& options = {});

// Position on a given floor.
WifiFix LocateOnFloor(const WifiLikelihood& likelihood, const WifiScan& scan,
                      int floor, double offset_db,
                      const WifiLocateOptions& options = {});

// ClassifyFloor and LocateOnFloor on every floor whose probability is at
// least min_probability, sharing the coarse search: the fixes, each with
// floor_probabilities set, in floor order. The same results as the separate
// calls, at about the cost of ClassifyFloor.
std::vector<WifiFix> LocateEachFloor(const WifiLikelihood& likelihood,
                                     const WifiScan& scan, double offset_db,
                                     double min_probability,
                                     const WifiLocateOptions& options = {});

// Floor (most probable) and position.
WifiFix Locate(const WifiLikelihood& likelihood, const WifiScan& scan,
               double offset_db, const WifiLocateOptions& options = {});

// Builds the lattices of `model` (WifiModel::LatticeOf) that searches with `options` read: the
// coarse grid's and the prescreen's. A venue's loader calls it, so that the first search does
// not build them under the model's lock while every other session's search waits (site2: its
// nine floors' two lattices, a few hundred ms, in the middle of the first sessions' starts).
void PrepareSearch(const WifiModel& model, const WifiLocateOptions& options = {});

}  // namespace xins::engine

#endif  // XINS_ENGINE_X_WIFI_LOCATE_H_
