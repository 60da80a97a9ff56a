#include "xins/engine/map/places.h"

#include <algorithm>
#include <cctype>
#include <cmath>

namespace xins::engine {
namespace {

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// A feature's largest polygon (by area), the one a place outlines.
const Polygon* LargestPolygon(const MapFeature& f) {
  const Polygon* best = nullptr;
  double best_area = -1.0;
  for (const Polygon& p : f.polygons) {
    const double a = PolygonArea(p);
    if (a > best_area) best_area = a, best = &p;
  }
  return best;
}

}  // namespace

bool NormalizeCategory(std::string_view in, std::string* out) {
  while (!in.empty() && std::isspace(static_cast<unsigned char>(in.front()))) in.remove_prefix(1);
  while (!in.empty() && std::isspace(static_cast<unsigned char>(in.back()))) in.remove_suffix(1);
  if (in.empty() || in.size() > 64) return false;
  for (char c : in) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (!(std::isalnum(u) && u < 0x80) && c != '_' && c != '-') return false;
  }
  *out = Lower(in);
  return true;
}

PlaceIndex PlaceIndex::Build(const Venue& venue, const RoutingGraph& graph) {
  PlaceIndex index;
  const auto& floors = venue.floors();
  for (size_t f = 0; f < floors.size(); ++f) {
    const Floor& floor = floors[f];
    const auto& lms = floor.landmarks.landmarks();
    const auto& features = floor.plan.spec().features;
    for (size_t k = 0; k < features.size(); ++k) {
      const MapFeature& mf = features[k];
      const Polygon* area = LargestPolygon(mf);
      if (area == nullptr) continue;
      Place p;
      p.id = !mf.id.empty() ? mf.id : floor.name + "-feature-" + std::to_string(k);
      p.name = mf.name;
      p.category = mf.category;
      p.floor = static_cast<int>(f);
      p.area = *area;
      p.center = PolygonCentroid(p.area);
      // Its door: the door landmark nearest to its outline, when one touches it.
      const Vec2* door = nullptr;
      Vec2 door_at;
      double door_d = kDoorReachM;
      for (const Landmark& l : lms) {
        if (l.kind != LandmarkKind::kDoor) continue;
        const Vec2 c = PolygonCentroid(l.area);
        const double d = DistanceToPolygon(c, p.area);
        if (d <= door_d) door_d = d, door_at = c, door = &door_at;
      }
      p.has_entrance = graph.EntranceOf(p.floor, p.area, door, &p.entrance);
      index.places_.push_back(std::move(p));
    }
    for (size_t l = 0; l < lms.size(); ++l) {
      if (lms[l].derived) continue;
      Place p;
      p.id = lms[l].id;
      p.name = lms[l].name;
      p.category = lms[l].category.empty() ? LandmarkKindName(lms[l].kind) : lms[l].category;
      p.floor = static_cast<int>(f);
      p.landmark = static_cast<int>(l);
      p.kind = lms[l].kind;
      p.area = lms[l].area;
      p.center = PolygonCentroid(p.area);
      p.has_entrance = graph.EntranceOf(p.floor, p.area, &p.center, &p.entrance);
      index.places_.push_back(std::move(p));
    }
  }
  // Unique ids: a later duplicate is qualified by its floor. Categories as NormalizeCategory
  // keeps them (what the importer gives; anything else is dropped).
  for (size_t i = 0; i < index.places_.size(); ++i) {
    Place& p = index.places_[i];
    if (std::string c; NormalizeCategory(p.category, &c)) {
      p.category = std::move(c);
    } else {
      p.category.clear();
    }
    if (index.by_id_.count(p.id)) {
      const std::string base = floors[p.floor].name + "/" + p.id;
      std::string id = base;
      for (int n = 2; index.by_id_.count(id); ++n) id = base + "#" + std::to_string(n);
      p.id = id;
    }
    index.by_id_.emplace(p.id, static_cast<int>(i));
    if (!p.category.empty()) index.by_category_[p.category].push_back(static_cast<int>(i));
    // The name and every word start in it, for the prefix search.
    const std::string name = Lower(p.name);
    for (size_t k = 0; k < name.size(); ++k) {
      const bool word_start =
          !std::isspace(static_cast<unsigned char>(name[k])) &&
          (k == 0 || std::isspace(static_cast<unsigned char>(name[k - 1])) || name[k - 1] == '-');
      if (word_start) index.by_word_.emplace_back(name.substr(k), static_cast<int>(i));
    }
  }
  std::sort(index.by_word_.begin(), index.by_word_.end());
  return index;
}

int PlaceIndex::FindById(std::string_view id) const {
  auto it = by_id_.find(std::string(id));
  return it == by_id_.end() ? -1 : it->second;
}

std::vector<int> PlaceIndex::FindByNamePrefix(std::string_view prefix, size_t limit) const {
  std::vector<int> out;
  const std::string p = Lower(prefix);
  if (p.empty()) return out;
  auto it = std::lower_bound(by_word_.begin(), by_word_.end(), std::make_pair(p, -1));
  for (; it != by_word_.end() && it->first.compare(0, p.size(), p) == 0; ++it) {
    if (std::find(out.begin(), out.end(), it->second) == out.end()) out.push_back(it->second);
  }
  std::sort(out.begin(), out.end(), [this](int a, int b) {
    return std::make_pair(places_[a].name, a) < std::make_pair(places_[b].name, b);
  });
  if (out.size() > limit) out.resize(limit);
  return out;
}

std::vector<int> PlaceIndex::OfCategory(std::string_view category) const {
  auto it = by_category_.find(std::string(category));
  return it == by_category_.end() ? std::vector<int>() : it->second;
}

std::vector<std::pair<std::string, int>> PlaceIndex::Categories() const {
  std::vector<std::pair<std::string, int>> out;
  for (const auto& [c, v] : by_category_) out.emplace_back(c, static_cast<int>(v.size()));
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::pair<int, double>> NearestOfCategory(const PlaceIndex& places,
                                                      const RoutingGraph& graph,
                                                      const RouteEnd& from,
                                                      std::string_view category,
                                                      bool accessible, size_t limit) {
  std::vector<int> candidates;
  std::vector<RouteEnd> goals;
  for (int i : places.OfCategory(category)) {
    const Place& p = places.places()[i];
    if (!p.has_entrance) continue;
    candidates.push_back(i);
    goals.push_back({p.floor, p.entrance});
  }
  const std::vector<double> costs = graph.CostsTo(from, goals, accessible);
  std::vector<std::pair<int, double>> out;
  for (size_t k = 0; k < candidates.size(); ++k) {
    if (std::isfinite(costs[k])) out.emplace_back(candidates[k], costs[k]);
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return std::make_pair(a.second, a.first) < std::make_pair(b.second, b.first);
  });
  if (out.size() > limit) out.resize(limit);
  return out;
}

}  // namespace xins::engine
