// Turn-by-turn guidance along a route (issue 33, "Guided sessions"): where the walker's estimate
// is on the route, what comes next, and whether they have left it.
//
// Progress. Each estimate is projected onto the route's segments on its floor; of the
// projections no more than back_window_m behind the progress so far (a walker does not jump
// back along a route) and no farther ahead than off_route_m plus max_speed_mps times the time
// since the progress last moved (nor forward: a route that doubles back near itself), the
// nearest is taken, ties to the farther along. Progress is that projection's distance along
// the route, except that it does not go back by less than hold_back_m (the estimate's noise
// near a corner swings its projection between the arms).
//
// Instructions fire in order, once each: an instruction fires when the progress comes within
// fire_ahead_m of where it applies (its at_m), and so does every instruction before it; the
// next instruction is the first not fired. Arrival fires with the last instruction, or when the
// estimate is within arrive_m of the goal with the progress within arrive_m + off_route_m of
// the route's end (not beside the goal through a wall).
//
// Off route. The estimate's distance to the route: to the nearest of its segments on the
// estimate's floor (infinite on a floor the route does not cross). It is off route when that
// distance is over off_route_m and over sure_factor times the estimate's uncertainty (its
// calibrated 68% radius: a vague estimate a few meters off may well be on the route); only an
// estimate within off_route_m moves the progress. Off route for off_route_s of sensor time,
// with no estimate back within off_route_m meanwhile, the guide asks for a reroute: the caller
// plans a new route from the estimate and starts a new guide on it. The clock is the newest
// estimate time seen: a session's estimates may come a little out of time order.
#ifndef XINS_ENGINE_MAP_GUIDANCE_H_
#define XINS_ENGINE_MAP_GUIDANCE_H_

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "xins/engine/map/geometry.h"
#include "xins/engine/map/routing.h"

namespace xins::engine {

struct GuidanceOptions {
  double off_route_m = 5.0;
  double sure_factor = 1.0;
  double off_route_s = 0.5;
  double fire_ahead_m = 3.0;
  double arrive_m = 3.0;
  double back_window_m = 10.0;
  double hold_back_m = 5.0;
  double max_speed_mps = 3.0;
  bool IsValid(std::string* why) const;
};

struct GuideState {
  double along_m = 0.0;           // progress along the route
  double distance_left_m = 0.0;   // the route's length past the progress
  int next_instruction = -1;      // index into the instructions, -1 once all have fired
  double distance_to_next_m = 0.0;
  double off_route_m = 0.0;       // the estimate's distance to the route (+inf off its floors)
  bool off_route = false;
  bool reroute = false;           // off route long enough: plan a new route
  bool arrived = false;
};

class RouteGuide {
 public:
  RouteGuide(Route route, std::vector<RouteInstruction> instructions,
             const GuidanceOptions& options = GuidanceOptions());

  // One estimate: sensor time, floor index, position and its 68% radius (m).
  GuideState Update(int64_t t_us, int floor, const Vec2& p, double uncertainty_m);

  const Route& route() const { return route_; }
  const std::vector<RouteInstruction>& instructions() const { return instructions_; }

 private:
  struct Segment {
    int floor;
    Vec2 a, b;
    double at_m;  // the route's length before a
  };
  Route route_;
  std::vector<RouteInstruction> instructions_;
  GuidanceOptions options_;
  std::vector<Segment> segments_;
  double length_m_ = 0.0;
  double along_m_ = 0.0;
  int fired_ = 0;  // instructions fired so far
  bool arrived_ = false;
  static constexpr int64_t kNever = std::numeric_limits<int64_t>::min();
  int64_t off_since_us_ = kNever;  // when the walker left the route (kNever: on it)
  int64_t now_us_ = kNever;        // the newest time seen
  int64_t progress_us_ = kNever;   // when an estimate near the route last moved the progress
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_MAP_GUIDANCE_H_
