// Minimal JSON text helpers for the simulator's outputs (GeoJSON, truth
// files, xins-calib reports). xins_sim links the engine only, so it writes
// JSON by hand; these keep the escaping and number formatting in one place.
#ifndef XINS_SIM_JSON_TEXT_H_
#define XINS_SIM_JSON_TEXT_H_

#include <string>

#include "Eigen/Core"

namespace xins::sim {

// "..." with ", \, control characters escaped (UTF-8 passes through).
std::string JsonString(const std::string& s);
// Shortest round-trip decimal; non-finite values become null.
std::string JsonNumber(double v);
// [x, y, z].
std::string JsonArray(const Eigen::Vector3d& v);

}  // namespace xins::sim

#endif  // XINS_SIM_JSON_TEXT_H_
