// A small SVG writer for one floor: the floor plan, named coloured polylines (tracks such as
// "truth", "INS-only", "filter"), point sets (waypoints, estimates with optional uncertainty
// circles), a legend and a metre scale bar. Used by xins-replay --plot; generic enough for
// simulated walks (truth vs INS-only vs filter).
//
//   SvgPlot plot;                           // bounds from the content, or SvgPlot(box)
//   plot.AddFloor(PlotFloorFromSpec(spec, "F1"));
//   plot.AddPath("truth", "#2a9d8f", truth_xy);
//   plot.AddPath("filter", "#e63946", filter_xy);
//   plot.AddPoints("waypoints", "#000000", {{{2, 3}}, {{5, 8}}});
//   absl::Status st = plot.Write("walk.svg");
//
// Frame. Input is the floor frame in metres: x east, y north (docs/design.md, engine/map/geometry.h).
// SVG's y axis points down, so a point (x, y) is drawn at
//   X = margin + (x - bounds.min.x) * scale,   Y = margin + (bounds.max.y - y) * scale
// with scale = Options::pixels_per_m; north is up in the picture.
//
// Output. One standalone, well-formed SVG 1.1 document (UTF-8, no external resources). Every
// drawn element carries a class so that tools and tests can find it:
//   floor-outline, floor-obstacle, floor-landmark (closed <path>s, one per ring), floor-wall
//   (open <path>s);  series-path (one <path> per AddPath call, data-name = its name);
//   points (a <g> per AddPoints call, data-name = its name) holding marker (one <circle> per
//   point) and uncertainty (one <circle> per point with a radius) circles;
//   legend (a <g> with one entry per distinct series name, in the order first added);
//   scale-bar (a <g>: a bar of a round length, 1/2/5 x 10^k m, and its label).
// Names, titles and colours are XML-escaped (& < > " '), so any string is safe to pass.
#ifndef XINS_CLIENT_SVG_PLOT_H_
#define XINS_CLIENT_SVG_PLOT_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "xins/engine/map/floor_plan.h"
#include "xins/engine/map/geometry.h"

namespace xins::client {

using PlotPolyline = std::vector<engine::Vec2>;

// One floor's geometry as plain polylines in metres (floor frame). Closed rings do not repeat
// their first vertex (as engine::Ring); a repeated last vertex is harmless.
struct PlotFloor {
  std::string name;                     // e.g. "F2"; shown in the title when set.
  std::vector<PlotPolyline> outline;    // Closed: outer rings and holes of the walkable area.
  std::vector<PlotPolyline> obstacles;  // Closed: shops, pillars, tables (walls of features).
  std::vector<PlotPolyline> landmarks;  // Closed: stairs, doors, ... (drawn lightly, no walls).
  std::vector<PlotPolyline> walls;      // Open polylines.
  engine::Box2 Bounds() const;
};

// The plan the engine was built from: outline rings (outer and holes), features' rings as
// obstacles, WallLines as walls.
PlotFloor PlotFloorFromSpec(const engine::FloorPlanSpec& spec, const std::string& name = "");

// A point of a point set: drawn as a small dot, plus a circle of radius_m metres (an
// uncertainty circle) when radius_m > 0.
struct PlotMarker {
  engine::Vec2 p = engine::Vec2::Zero();
  double radius_m = 0.0;
};

struct PathStyle {
  double width_px = 1.5;
  bool dashed = false;
  double opacity = 0.9;
};

struct SvgPlotOptions {
  double pixels_per_m = 8.0;
  double margin_px = 24.0;
  // Vertices of a series closer than this (pixels) to the last kept one are dropped (the
  // last vertex of each unbroken run is always kept), which keeps long tracks small. 0 keeps
  // all.
  double min_vertex_spacing_px = 0.75;
  double marker_radius_px = 2.0;
  std::string title;  // Drawn above the plan when non-empty (with the floors' names).
  bool IsValid(std::string* why) const;
};

class SvgPlot {
 public:
  using Options = SvgPlotOptions;

  // Bounds from the content added (floors, paths, points and circles), padded by 2%. Invalid
  // options (see IsValid) are replaced by the defaults.
  SvgPlot();
  explicit SvgPlot(Options options);
  // Fixed bounds in metres (content outside is clipped by the picture's edge). An empty box
  // means "from the content", as above.
  explicit SvgPlot(const engine::Box2& bounds, Options options = Options());

  void AddFloor(const PlotFloor& floor);
  // One polyline. Non-finite vertices split it (a gap is drawn), so callers may insert
  // {NaN, NaN} where a track leaves the floor. Calls with the same name share one legend
  // entry (the first call's colour). `colour` is any SVG colour ("#e63946", "red").
  void AddPath(const std::string& name, const std::string& colour, const PlotPolyline& points,
               const PathStyle& style = PathStyle());
  void AddPoints(const std::string& name, const std::string& colour,
                 const std::vector<PlotMarker>& points);

  // The document. Never fails: with nothing added it is an empty 1 m x 1 m plan.
  std::string Render() const;
  // Render() written to `path` (truncated); an error names the path and errno's text.
  absl::Status Write(const std::string& path) const;

 private:
  struct Series {
    std::string name, colour;
    PathStyle style;
    PlotPolyline points;
  };
  struct PointSet {
    std::string name, colour;
    std::vector<PlotMarker> points;
  };
  engine::Box2 ContentBounds() const;

  Options options_;
  engine::Box2 bounds_;  // Empty: from the content.
  std::vector<PlotFloor> floors_;
  std::vector<Series> paths_;
  std::vector<PointSet> point_sets_;
};

// "&lt;" etc.: text and attribute values for XML. Bytes below 0x20 other than tab, newline and
// carriage return are not allowed in XML 1.0 and are dropped.
std::string XmlEscape(const std::string& s);

}  // namespace xins::client

#endif  // XINS_CLIENT_SVG_PLOT_H_
