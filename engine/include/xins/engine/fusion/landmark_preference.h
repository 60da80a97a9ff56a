// Landmark preference in the WiFi correction (XINS Algorithm 2,
// GetWiFiTransitPossibility: "p_A <- 100% ... if L_A == null then p_A <-
// GetWiFiProbabilityAt(A, WiFi_A)"; "we give particles located at or near
// landmarks preferential treatment").
//
// Wraps a cloud's X-signal likelihood. With l_i the wrapped log-likelihoods
// of the cloud and l* = max_j l_j, the WiFi candidates of Algorithm 1 are the
// cloud's own positions with possibility exp(l_i - l*) (their probability
// under this signature, relative to the best): S = {<P_i, exp(l_i - l*)>}.
// GetLandmark(P_i, S, Map) (map/landmarks.h: a landmark containing P_i that
// some candidate above the threshold lies near) then decides, and a particle
// it places in a landmark gets p = 100%, i.e. the cloud's best value:
//   l'_i = l*      if GetLandmark(P_i) != null
//   l'_i = l_i     otherwise.
// (A likelihood of 1 is the best any particle can have; in log space
// relative to the cloud that is l*.) The single-point LogLikelihood is the
// wrapped one: without a cloud there is no S.
#ifndef XINS_ENGINE_FUSION_LANDMARK_PREFERENCE_H_
#define XINS_ENGINE_FUSION_LANDMARK_PREFERENCE_H_

#include <vector>

#include "xins/engine/map/venue.h"
#include "xins/engine/x/x_signal.h"

namespace xins::engine {

class LandmarkPreference : public XSignalLikelihood {
 public:
  // Both must outlive this object.
  LandmarkPreference(const XSignalLikelihood* inner, const Venue* venue,
                     const GetLandmarkOptions& options = GetLandmarkOptions())
      : inner_(inner), venue_(venue), options_(options) {}

  double LogLikelihood(int floor, double x, double y) const override {
    return inner_->LogLikelihood(floor, x, y);
  }
  void LogLikelihoods(const std::vector<int>& floor, const std::vector<double>& x,
                      const std::vector<double>& y, std::vector<double>* out) const override;
  bool CorrelatedAlongWalk() const override { return inner_->CorrelatedAlongWalk(); }

 private:
  const XSignalLikelihood* inner_;
  const Venue* venue_;
  GetLandmarkOptions options_;
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_FUSION_LANDMARK_PREFERENCE_H_
