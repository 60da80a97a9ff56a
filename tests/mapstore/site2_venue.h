// ILC site2's 9 floors as an engine::Venue, imported by the store's own GeoJSON importer, for
// the routing test and benchmark. site2's data has no stairs, escalators or elevators (its
// features are shops and outlines), so this declares them as an admin would upload them: for
// each pair of floors one ordinal apart, a stairs, an escalator and an elevator, 2 x 2 m, at
// points walkable with 1 m to spare on both floors: the point of a 5 m grid nearest the
// floors' common middle, then each time the one farthest from those chosen. Test-only.
#ifndef XINS_TESTS_MAPSTORE_SITE2_VENUE_H_
#define XINS_TESTS_MAPSTORE_SITE2_VENUE_H_

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "xins/engine/map/venue.h"
#include "xins/mapstore/geojson.h"

namespace xins::mapstore::testing {

inline std::string Site2Dir() { return std::string(XINS_SHARED_DIR) + "/data/ilc20/site2"; }

inline std::string Site2ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Empty (and *why set) when the data is missing or does not import.
inline std::vector<engine::Floor> Site2Floors(std::string* why) {
  std::vector<std::string> names;
  if (!std::filesystem::is_directory(Site2Dir())) {
    *why = "no ILC site2 data at " + Site2Dir();
    return {};
  }
  for (const auto& e : std::filesystem::directory_iterator(Site2Dir())) {
    if (e.is_directory() && std::filesystem::exists(e.path() / "geojson_map.json")) {
      names.push_back(e.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  std::vector<engine::Floor> floors;
  for (const std::string& name : names) {
    const std::string dir = Site2Dir() + "/" + name;
    absl::StatusOr<Extent> extent = ParseFloorInfoJson(Site2ReadFile(dir + "/floor_info.json"));
    if (!extent.ok()) {
      *why = name + ": " + std::string(extent.status().message());
      return {};
    }
    absl::StatusOr<ImportedFloor> f =
        ImportFloorGeoJson(Site2ReadFile(dir + "/geojson_map.json"), *extent);
    if (!f.ok()) {
      *why = name + ": " + std::string(f.status().message());
      return {};
    }
    engine::Floor floor;
    floor.name = name;
    engine::FloorOrdinalFromName(name, &floor.ordinal);
    floor.width_m = extent->width_m;
    floor.height_m = extent->height_m;
    floor.plan = std::move(f->plan);
    floors.push_back(std::move(floor));
  }
  return floors;
}

// The connectors described at the top, added to each floor's landmarks.
inline bool AddSite2Connectors(std::vector<engine::Floor>* floors, std::string* why) {
  using engine::Landmark;
  using engine::LandmarkKind;
  using engine::Vec2;
  std::vector<std::vector<Landmark>> lms(floors->size());
  const LandmarkKind kinds[3] = {LandmarkKind::kStairs, LandmarkKind::kEscalator,
                                 LandmarkKind::kElevator};
  for (size_t a = 0; a < floors->size(); ++a) {
    for (size_t b = 0; b < floors->size(); ++b) {
      const engine::Floor &fa = (*floors)[a], &fb = (*floors)[b];
      if (fb.ordinal != fa.ordinal + 1) continue;
      const double w = std::min(fa.width_m, fb.width_m), h = std::min(fa.height_m, fb.height_m);
      std::vector<Vec2> candidates;
      for (double y = 2.5; y < h; y += 5.0) {
        for (double x = 2.5; x < w; x += 5.0) {
          const Vec2 p(x, y);
          if (fa.plan.IsWalkable(p) && fb.plan.IsWalkable(p) && fa.plan.ClearanceAt(p) >= 1.0 &&
              fb.plan.ClearanceAt(p) >= 1.0) {
            candidates.push_back(p);
          }
        }
      }
      if (candidates.size() < 3) {
        *why = "fewer than 3 points walkable on both " + fa.name + " and " + fb.name;
        return false;
      }
      std::vector<Vec2> chosen;
      const Vec2 middle(0.5 * w, 0.5 * h);
      auto far_from = [&](const Vec2& p) {
        double d = std::numeric_limits<double>::infinity();
        for (const Vec2& c : chosen) d = std::min(d, (c - p).norm());
        return chosen.empty() ? -(p - middle).norm() : d;
      };
      for (int k = 0; k < 3; ++k) {
        chosen.push_back(*std::max_element(
            candidates.begin(), candidates.end(),
            [&](const Vec2& p, const Vec2& q) { return far_from(p) < far_from(q); }));
      }
      for (int k = 0; k < 3; ++k) {
        for (const auto& [self, other] : {std::pair{a, b}, std::pair{b, a}}) {
          Landmark l;
          l.id = (*floors)[self].name + "-" + engine::LandmarkKindName(kinds[k]) + "-to-" +
                 (*floors)[other].name;
          l.kind = kinds[k];
          const Vec2 c = chosen[k];
          l.area.outer = {c + Vec2(-1, -1), c + Vec2(1, -1), c + Vec2(1, 1), c + Vec2(-1, 1)};
          l.connects_floors = {(*floors)[other].name};
          lms[self].push_back(std::move(l));
        }
      }
    }
  }
  for (size_t f = 0; f < floors->size(); ++f) {
    if (!engine::LandmarkIndex::Build(std::move(lms[f]), engine::LandmarkIndexOptions(),
                                      &(*floors)[f].landmarks, why)) {
      return false;
    }
  }
  return true;
}

// site2's floors with those connectors, as venue "site2" version 1; a venue without floors (and
// *why set) when the data is missing or does not import.
inline engine::Venue Site2Venue(std::string* why) {
  std::vector<engine::Floor> floors = Site2Floors(why);
  if (floors.empty() || !AddSite2Connectors(&floors, why)) return engine::Venue();
  return engine::Venue("site2", 1, std::move(floors));
}

}  // namespace xins::mapstore::testing

#endif  // XINS_TESTS_MAPSTORE_SITE2_VENUE_H_
