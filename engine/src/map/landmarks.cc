#include "xins/engine/map/landmarks.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_set>
#include <utility>

#include "xins/engine/angles.h"

namespace xins::engine {

namespace {


// An angle in [0, 2 pi).
double WrapTwoPi(double a) {
  a = std::fmod(a, 2.0 * kPi);
  return a < 0.0 ? a + 2.0 * kPi : a;
}

std::string Lower(const std::string& s) {
  std::string out = s;
  for (char& c : out)
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

}  // namespace

const char* LandmarkKindName(LandmarkKind kind) {
  switch (kind) {
    case LandmarkKind::kUnspecified:
      return "unspecified";
    case LandmarkKind::kAisleJunction:
      return "aisle_junction";
    case LandmarkKind::kDoor:
      return "door";
    case LandmarkKind::kStairs:
      return "stairs";
    case LandmarkKind::kElevator:
      return "elevator";
    case LandmarkKind::kEscalator:
      return "escalator";
    case LandmarkKind::kOther:
      return "other";
  }
  return "unspecified";
}

bool LandmarkKindFromName(const std::string& name, LandmarkKind* kind) {
  const std::string n = Lower(name);
  if (n == "aisle_junction" || n == "junction" || n == "aisle-junction") {
    *kind = LandmarkKind::kAisleJunction;
  } else if (n == "door" || n == "entrance") {
    *kind = LandmarkKind::kDoor;
  } else if (n == "stairs" || n == "stair" || n == "staircase") {
    *kind = LandmarkKind::kStairs;
  } else if (n == "elevator" || n == "lift") {
    *kind = LandmarkKind::kElevator;
  } else if (n == "escalator") {
    *kind = LandmarkKind::kEscalator;
  } else if (n == "other") {
    *kind = LandmarkKind::kOther;
  } else if (n == "unspecified") {
    *kind = LandmarkKind::kUnspecified;
  } else {
    return false;
  }
  return true;
}

bool LandmarkKindChangesFloor(LandmarkKind kind) {
  return kind == LandmarkKind::kStairs || kind == LandmarkKind::kElevator ||
         kind == LandmarkKind::kEscalator;
}

bool LandmarkIndexOptions::IsValid(std::string* why) const {
  if (!std::isfinite(cell_size_m) || cell_size_m < 0.1 || cell_size_m > 1000) {
    if (why) *why = "cell_size_m must be in [0.1, 1000]";
    return false;
  }
  return true;
}

bool LandmarkIndex::Build(std::vector<Landmark> landmarks,
                          const LandmarkIndexOptions& options,
                          LandmarkIndex* out, std::string* why) {
  std::string reason;
  if (!options.IsValid(&reason)) {
    if (why) *why = "options: " + reason;
    return false;
  }
  LandmarkIndex index;
  std::unordered_set<std::string> ids;
  Box2 all;
  for (size_t i = 0; i < landmarks.size(); ++i) {
    const Landmark& l = landmarks[i];
    const std::string where =
        "landmark " + std::to_string(i) + " (\"" + l.id + "\")";
    if (l.id.empty()) {
      if (why) *why = where + ": empty id";
      return false;
    }
    if (!ids.insert(l.id).second) {
      if (why) *why = where + ": duplicate id";
      return false;
    }
    if (!IsUsableRing(l.area.outer, &reason)) {
      if (why) *why = where + ", outer ring: " + reason;
      return false;
    }
    for (size_t h = 0; h < l.area.holes.size(); ++h) {
      if (!IsUsableRing(l.area.holes[h], &reason)) {
        if (why) *why = where + ", hole " + std::to_string(h) + ": " + reason;
        return false;
      }
    }
    index.areas_.push_back(PolygonArea(l.area));
    index.boxes_.push_back(RingBounds(l.area.outer));
    all.Extend(index.boxes_.back());
  }
  index.landmarks_ = std::move(landmarks);
  if (!index.landmarks_.empty()) {
    // Cap the grid at ~1M cells.
    double cell = options.cell_size_m;
    while ((all.Width() / cell + 1) * (all.Height() / cell + 1) > 1e6)
      cell *= 2;
    index.origin_ = all.min;
    index.inv_cell_ = 1.0 / cell;
    index.nx_ = static_cast<int>(all.Width() / cell) + 1;
    index.ny_ = static_cast<int>(all.Height() / cell) + 1;
    std::vector<std::pair<uint32_t, uint32_t>> pairs;
    for (uint32_t i = 0; i < index.landmarks_.size(); ++i) {
      const Box2& b = index.boxes_[i];
      const int x0 = std::clamp(
          static_cast<int>((b.min.x() - all.min.x()) / cell), 0, index.nx_ - 1);
      const int x1 = std::clamp(
          static_cast<int>((b.max.x() - all.min.x()) / cell), 0, index.nx_ - 1);
      const int y0 = std::clamp(
          static_cast<int>((b.min.y() - all.min.y()) / cell), 0, index.ny_ - 1);
      const int y1 = std::clamp(
          static_cast<int>((b.max.y() - all.min.y()) / cell), 0, index.ny_ - 1);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x)
          pairs.emplace_back(static_cast<uint32_t>(y * index.nx_ + x), i);
    }
    std::sort(
        pairs.begin(), pairs.end(), [&index](const auto& l, const auto& r) {
          if (l.first != r.first) return l.first < r.first;
          const double al = index.areas_[l.second], ar = index.areas_[r.second];
          if (al != ar) return al < ar;
          return l.second < r.second;
        });
    const size_t num_cells = static_cast<size_t>(index.nx_) * index.ny_;
    index.cell_begin_.assign(num_cells + 1, 0);
    index.cell_items_.resize(pairs.size());
    for (size_t k = 0; k < pairs.size(); ++k) {
      index.cell_begin_[pairs[k].first + 1]++;
      index.cell_items_[k] = pairs[k].second;
    }
    for (size_t c = 0; c < num_cells; ++c)
      index.cell_begin_[c + 1] += index.cell_begin_[c];
  }
  *out = std::move(index);
  return true;
}

int LandmarkIndex::FindAt(const Vec2& p) const {
  if (nx_ == 0 || !std::isfinite(p.x()) || !std::isfinite(p.y())) return -1;
  const double fx = (p.x() - origin_.x()) * inv_cell_;
  const double fy = (p.y() - origin_.y()) * inv_cell_;
  // The last row/column also holds the grid's max edge.
  if (!(fx >= 0.0 && fy >= 0.0 && fx <= nx_ && fy <= ny_)) return -1;
  const int cx = std::min(static_cast<int>(fx), nx_ - 1);
  const int cy = std::min(static_cast<int>(fy), ny_ - 1);
  const int c = cy * nx_ + cx;
  for (uint32_t k = cell_begin_[c]; k < cell_begin_[c + 1]; ++k) {
    const uint32_t i = cell_items_[k];
    if (boxes_[i].Contains(p) && PointInPolygon(p, landmarks_[i].area))
      return static_cast<int>(i);
  }
  return -1;
}

std::vector<int> LandmarkIndex::FindAllAt(const Vec2& p) const {
  std::vector<int> out;
  for (size_t i = 0; i < landmarks_.size(); ++i) {
    if (boxes_[i].Contains(p) && PointInPolygon(p, landmarks_[i].area))
      out.push_back(static_cast<int>(i));
  }
  return out;
}

int LandmarkIndex::FindById(const std::string& id) const {
  for (size_t i = 0; i < landmarks_.size(); ++i) {
    if (landmarks_[i].id == id) return static_cast<int>(i);
  }
  return -1;
}

bool GetLandmarkOptions::IsValid(std::string* why) const {
  if (!std::isfinite(wifi_threshold) || wifi_threshold < 0.0 ||
      wifi_threshold > 1.0) {
    if (why) *why = "wifi_threshold must be in [0, 1]";
    return false;
  }
  if (!std::isfinite(support_radius_m) || support_radius_m < 0.0) {
    if (why) *why = "support_radius_m must be finite and >= 0";
    return false;
  }
  return true;
}

LandmarkSupport ComputeLandmarkSupport(
    const std::vector<WifiLocationCandidate>& candidates,
    const LandmarkIndex& landmarks, const GetLandmarkOptions& options) {
  LandmarkSupport support;
  support.supported.assign(landmarks.size(), 0);
  support.have_wifi = !candidates.empty();
  for (const WifiLocationCandidate& c : candidates) {
    // Algorithm 1 line 6: only candidates with pr >= threshold.
    if (!(c.possibility >= options.wifi_threshold)) continue;
    if (!std::isfinite(c.position.x()) || !std::isfinite(c.position.y()))
      continue;
    for (size_t i = 0; i < landmarks.size(); ++i) {
      if (support.supported[i]) continue;
      const Box2& b = landmarks.bounds(static_cast<int>(i));
      const double r = options.support_radius_m;
      if (c.position.x() < b.min.x() - r || c.position.x() > b.max.x() + r ||
          c.position.y() < b.min.y() - r || c.position.y() > b.max.y() + r)
        continue;
      if (DistanceToPolygon(c.position, landmarks.landmarks()[i].area) <= r)
        support.supported[i] = 1;
    }
  }
  return support;
}

int GetLandmark(const Vec2& p, const LandmarkSupport& support,
                const InsHint& ins, const LandmarkIndex& landmarks,
                const GetLandmarkOptions& options) {
  // Line 7: "P is at some special place on a map".
  const int i = landmarks.FindAt(p);
  if (i < 0) return -1;
  // Lines 5-6: some WiFi candidate above the threshold supports it.
  if (support.have_wifi) {
    if (static_cast<size_t>(i) >= support.supported.size() ||
        !support.supported[i])
      return -1;
  } else if (options.require_wifi) {
    return -1;
  }
  // Line 7: "... && INS reading doesn't contradict the fact".
  if (ins.floor_change_in_progress &&
      !LandmarkKindChangesFloor(landmarks.landmarks()[i].kind))
    return -1;
  return i;
}

bool JunctionDerivationOptions::IsValid(std::string* why) const {
  auto fail = [why](const char* m) {
    if (why) *why = m;
    return false;
  };
  if (!std::isfinite(lattice_step_m) || lattice_step_m < 0.1)
    return fail("lattice_step_m must be >= 0.1");
  if (!std::isfinite(probe_radius_m) || probe_radius_m <= 0.0)
    return fail("probe_radius_m must be > 0");
  if (num_rays < 8 || num_rays > 360)
    return fail("num_rays must be in [8, 360]");
  if (min_branch_rays < 1 || min_branch_rays > num_rays / 3)
    return fail("min_branch_rays must be in [1, num_rays / 3]");
  if (!(min_closed_fraction >= 0.0 && min_closed_fraction <= 1.0))
    return fail("min_closed_fraction must be in [0, 1]");
  if (!std::isfinite(junction_half_size_m) || junction_half_size_m <= 0.0)
    return fail("junction_half_size_m must be > 0");
  if (max_probes < 1) return fail("max_probes must be >= 1");
  if (min_cluster_points < 1) return fail("min_cluster_points must be >= 1");
  return true;
}

namespace {

// Branches of open rays of length `radius` (see the header); *num_open_out
// receives the open count and `bearings` (optional) the compass bearing of
// each branch's middle ray.
int BranchesAt(const FloorPlan& plan, const Vec2& p, double radius,
               const JunctionDerivationOptions& options, int* num_open_out,
               std::vector<double>* bearings = nullptr) {
  const int n = options.num_rays;
  uint8_t open[360];
  int num_open = 0;
  for (int i = 0; i < n; ++i) {
    const double angle = 2.0 * kPi * i / n;
    const Vec2 end = p + radius * Vec2(std::cos(angle), std::sin(angle));
    open[i] = plan.GetCrossPossibility(p, end) == 1.0 && plan.IsWalkable(end);
    num_open += open[i];
  }
  *num_open_out = num_open;
  if (num_open == 0) return 0;
  if (num_open == n) return 1;
  // Start just after a closed ray, count circular runs of open rays.
  int start = 0;
  while (open[start]) ++start;
  int branches = 0;
  int run = 0;
  for (int k = 1; k <= n; ++k) {
    const int i = (start + k) % n;
    if (open[i]) {
      ++run;
    } else {
      if (run >= options.min_branch_rays) {
        ++branches;
        if (bearings) {
          // Rays k - run .. k - 1 after `start`; math angle to compass bearing.
          const double middle = 2.0 * kPi * (start + k - 0.5 * (run + 1)) / n;
          bearings->push_back(WrapTwoPi(0.5 * kPi - middle));
        }
      }
      run = 0;
    }
  }
  return branches;
}

}  // namespace

int CountBranches(const FloorPlan& plan, const Vec2& p,
                  const JunctionDerivationOptions& options,
                  double* closed_fraction) {
  if (!plan.IsWalkable(p) || !options.IsValid(nullptr)) {
    if (closed_fraction) *closed_fraction = 1.0;
    return 0;
  }
  int num_open = 0;
  const int outer =
      BranchesAt(plan, p, options.probe_radius_m, options, &num_open);
  if (closed_fraction)
    *closed_fraction = 1.0 - static_cast<double>(num_open) / options.num_rays;
  int inner_open = 0;
  const int inner =
      BranchesAt(plan, p, 0.5 * options.probe_radius_m, options, &inner_open);
  if (inner_open == options.num_rays) return outer;  // A wide junction.
  return std::min(outer, inner);
}

std::vector<double> CorridorAxes(const FloorPlan& plan, const Vec2& p,
                                 const JunctionDerivationOptions& options) {
  std::vector<double> axes;
  if (!plan.IsWalkable(p) || !options.IsValid(nullptr)) return axes;
  int num_open = 0;
  BranchesAt(plan, p, 0.5 * options.probe_radius_m, options, &num_open, &axes);
  if (num_open == options.num_rays) {  // A wide junction: look further out.
    axes.clear();
    BranchesAt(plan, p, options.probe_radius_m, options, &num_open, &axes);
  }
  // Onto the walls: a middle ray is off the corridor's axis when p is off its
  // centreline. Each bearing becomes the length-weighted axial mean of the
  // walls within the probe radius that run within 30 deg of it.
  const double radius = options.probe_radius_m;
  for (double& bearing : axes) {
    double c2 = 0.0, s2 = 0.0;
    for (const WallSegment& w : plan.walls()) {
      const Vec2 d = w.b - w.a;
      const double len = d.norm();
      if (!(len > 1e-6)) continue;
      const double t = std::clamp((p - w.a).dot(d) / (len * len), 0.0, 1.0);
      if ((w.a + t * d - p).norm() > radius) continue;
      const double direction = std::atan2(d.x(), d.y());
      double off = std::remainder(direction - bearing, kPi);  // axial difference
      if (std::abs(off) > kPi / 6) continue;
      c2 += len * std::cos(2.0 * off);
      s2 += len * std::sin(2.0 * off);
    }
    if (c2 <= 0.0) continue;
    bearing = WrapTwoPi(bearing + 0.5 * std::atan2(s2, c2));
  }
  std::sort(axes.begin(), axes.end());
  return axes;
}

void FillCorridorAxes(const FloorPlan& plan, const JunctionDerivationOptions& options,
                      std::vector<Landmark>* landmarks) {
  for (Landmark& l : *landmarks) {
    if (l.kind != LandmarkKind::kAisleJunction || l.area.outer.empty()) continue;
    Box2 box;
    for (const Vec2& v : l.area.outer) box.Extend(v);
    l.axes_rad = CorridorAxes(plan, 0.5 * (box.min + box.max), options);
  }
}

std::vector<Landmark> DeriveCorridorJunctions(
    const FloorPlan& plan, const JunctionDerivationOptions& options,
    const std::string& id_prefix) {
  std::vector<Landmark> out;
  if (!options.IsValid(nullptr) || plan.empty()) return out;
  const Box2& b = plan.bounds();
  double step = options.lattice_step_m;
  while ((b.Width() / step + 1) * (b.Height() / step + 1) >
         static_cast<double>(options.max_probes))
    step *= 1.5;
  const int nx = static_cast<int>(b.Width() / step) + 1;
  const int ny = static_cast<int>(b.Height() / step) + 1;
  std::vector<uint8_t> junction(static_cast<size_t>(nx) * ny, 0);
  auto point = [&](int x, int y) {
    return Vec2(b.min.x() + (x + 0.5) * step, b.min.y() + (y + 0.5) * step);
  };
  for (int y = 0; y < ny; ++y) {
    for (int x = 0; x < nx; ++x) {
      double closed = 0.0;
      const int branches = CountBranches(plan, point(x, y), options, &closed);
      if (branches >= 3 && closed >= options.min_closed_fraction)
        junction[static_cast<size_t>(y) * nx + x] = 1;
    }
  }
  // 8-connected clusters, in lattice order.
  std::vector<int> stack;
  for (int y0 = 0; y0 < ny; ++y0) {
    for (int x0 = 0; x0 < nx; ++x0) {
      const size_t c0 = static_cast<size_t>(y0) * nx + x0;
      if (junction[c0] != 1) continue;
      junction[c0] = 2;
      stack.assign(1, static_cast<int>(c0));
      Vec2 sum = Vec2::Zero();
      Box2 box;
      int count = 0;
      while (!stack.empty()) {
        const int c = stack.back();
        stack.pop_back();
        const int cx = c % nx, cy = c / nx;
        const Vec2 q = point(cx, cy);
        sum += q;
        box.Extend(q);
        ++count;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int x = cx + dx, y = cy + dy;
            if (x < 0 || y < 0 || x >= nx || y >= ny) continue;
            const size_t k = static_cast<size_t>(y) * nx + x;
            if (junction[k] == 1) {
              junction[k] = 2;
              stack.push_back(static_cast<int>(k));
            }
          }
      }
      if (count < options.min_cluster_points) continue;
      const Vec2 centroid = sum / count;
      const double h = options.junction_half_size_m;
      Box2 area = box;
      area.min -= Vec2(step / 2, step / 2);
      area.max += Vec2(step / 2, step / 2);
      area.Extend(centroid - Vec2(h, h));
      area.Extend(centroid + Vec2(h, h));
      Landmark l;
      l.id = id_prefix + "junction-" + std::to_string(out.size());
      l.kind = LandmarkKind::kAisleJunction;
      l.name = "derived corridor junction";
      l.derived = true;
      l.area.outer = {area.min, Vec2(area.max.x(), area.min.y()), area.max,
                      Vec2(area.min.x(), area.max.y())};
      out.push_back(std::move(l));
    }
  }
  return out;
}

}  // namespace xins::engine
