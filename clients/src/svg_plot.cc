#include "xins/client/svg_plot.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace xins::client {
namespace {

using engine::Box2;
using engine::Vec2;

bool Finite(const Vec2& p) { return std::isfinite(p.x()) && std::isfinite(p.y()); }

// Length of the valid UTF-8 sequence starting at s[i], or 0 when it is not one.
size_t Utf8Length(const std::string& s, size_t i) {
  const auto b = [&](size_t k) { return static_cast<unsigned char>(s[k]); };
  const unsigned char c = b(i);
  size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xe ? 3 : (c >> 3) == 0x1e ? 4 : 0;
  if (n == 0 || i + n > s.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((b(i + k) >> 6) != 0x2) return 0;
  }
  if (n == 2 && c < 0xc2) return 0;                                  // overlong
  if (n == 3 && c == 0xe0 && b(i + 1) < 0xa0) return 0;              // overlong
  if (n == 3 && c == 0xed && b(i + 1) >= 0xa0) return 0;             // surrogates
  if (n == 4 && (c > 0xf4 || (c == 0xf0 && b(i + 1) < 0x90) ||       // overlong
                 (c == 0xf4 && b(i + 1) >= 0x90))) return 0;         // > U+10FFFF
  return n;
}

// A nice scale-bar length: 1, 2 or 5 x 10^k metres, at most `max_m`.
double NiceLength(double max_m) {
  if (!(max_m > 0)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(max_m)));
  for (double m : {5.0, 2.0, 1.0}) {
    if (m * p <= max_m) return m * p;
  }
  return p;
}

std::string MetresLabel(double m) {
  return m >= 1.0 ? absl::StrFormat("%g m", m) : absl::StrFormat("%g cm", m * 100.0);
}

// One legend entry: a distinct series name and how its swatch is drawn.
struct LegendEntry {
  std::string name, colour;
  bool line;
  bool dashed;
};

// The plan's mapping from floor metres to SVG pixels (north up), and the options it came from.
struct PlotFrame {
  const Box2& b;
  const SvgPlotOptions& options;
  double s, m, y0;  // Pixels per metre, margin, top of the plan area.

  double X(double x) const { return m + (x - b.min.x()) * s; }
  double Y(double y) const { return y0 + (b.max.y() - y) * s; }  // north up
  std::string Pt(const Vec2& p) const { return absl::StrFormat("%.2f %.2f", X(p.x()), Y(p.y())); }
  // A path's d attribute for the ring; non-finite vertices lift the pen.
  std::string RingD(const PlotPolyline& ring, bool close) const {
    std::string d;
    bool pen_down = false;
    for (const Vec2& p : ring) {
      if (!Finite(p)) {
        pen_down = false;
        continue;
      }
      absl::StrAppend(&d, pen_down ? "L" : "M", Pt(p));
      pen_down = true;
    }
    if (close && !d.empty()) d += "Z";
    return d;
  }
};

// Appends the XML declaration, the <svg> element's start, the white background and the title.
void AppendDocumentStart(double width, double height, double m, const std::string& title_text,
                         const std::vector<PlotFloor>& floors, std::string* out) {
  std::string& o = *out;
  absl::StrAppend(&o, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n",
                  absl::StrFormat("<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" "
                                  "width=\"%.0f\" height=\"%.0f\" viewBox=\"0 0 %.2f %.2f\" "
                                  "font-family=\"sans-serif\" font-size=\"12\">\n",
                                  std::ceil(width), std::ceil(height), width, height));
  absl::StrAppend(&o, absl::StrFormat("<rect x=\"0\" y=\"0\" width=\"%.2f\" height=\"%.2f\" "
                                      "fill=\"#ffffff\"/>\n",
                                      width, height));
  std::string title = title_text;
  if (!title.empty()) {
    for (const PlotFloor& f : floors) {
      if (!f.name.empty()) absl::StrAppend(&title, ", floor ", f.name);
    }
    absl::StrAppend(&o, absl::StrFormat("<text class=\"title\" x=\"%.2f\" y=\"%.2f\" "
                                        "font-size=\"14\">",
                                        m, 15.0),
                    XmlEscape(title), "</text>\n");
  }
}

// Appends the floor plans: outline fill, then obstacles, landmarks, outline rings and walls.
void AppendFloors(const PlotFrame& frame, const std::vector<PlotFloor>& floors,
                  std::string* out) {
  std::string& o = *out;
  absl::StrAppend(&o, "<g class=\"floor\" stroke-linejoin=\"round\">\n");
  for (const PlotFloor& f : floors) {
    if (!f.outline.empty()) {
      // All outline rings in one even-odd fill (holes stay white), then each ring stroked.
      std::string d;
      for (const PlotPolyline& r : f.outline) d += frame.RingD(r, true);
      if (!d.empty()) {
        absl::StrAppend(&o, "<path class=\"floor-fill\" fill=\"#f4f1ea\" fill-rule=\"evenodd\" "
                            "stroke=\"none\" d=\"", d, "\"/>\n");
      }
    }
    auto rings = [&](const std::vector<PlotPolyline>& group, const char* cls, const char* fill,
                     const char* stroke, double width_px, bool close) {
      for (const PlotPolyline& r : group) {
        const std::string d = frame.RingD(r, close);
        if (d.empty()) continue;
        absl::StrAppend(&o, "<path class=\"", cls, "\" fill=\"", fill, "\" stroke=\"", stroke,
                        absl::StrFormat("\" stroke-width=\"%.2f\" d=\"", width_px), d, "\"/>\n");
      }
    };
    rings(f.obstacles, "floor-obstacle", "#d9d4c7", "#8a8577", 0.8, true);
    rings(f.landmarks, "floor-landmark", "#dbe9f6", "#9bb8d3", 0.6, true);
    rings(f.outline, "floor-outline", "none", "#4a4740", 1.2, true);
    rings(f.walls, "floor-wall", "none", "#4a4740", 1.0, false);
  }
  absl::StrAppend(&o, "</g>\n");
}

// Appends one point set's <g>: per finite point an uncertainty circle (radius > 0) and a marker.
void AppendPointSet(const PlotFrame& frame, const std::string& name,
                    const std::string& set_colour, const std::vector<PlotMarker>& points,
                    std::string* out) {
  std::string& o = *out;
  const double s = frame.s;
  const std::string colour = XmlEscape(set_colour);
  absl::StrAppend(&o, "<g class=\"points\" data-name=\"", XmlEscape(name), "\">\n");
  for (const PlotMarker& mk : points) {
    if (!Finite(mk.p)) continue;
    if (std::isfinite(mk.radius_m) && mk.radius_m > 0) {
      absl::StrAppend(&o, absl::StrFormat("<circle class=\"uncertainty\" cx=\"%.2f\" "
                                          "cy=\"%.2f\" r=\"%.2f\" fill=\"",
                                          frame.X(mk.p.x()), frame.Y(mk.p.y()), mk.radius_m * s),
                      colour, "\" fill-opacity=\"0.08\" stroke=\"", colour,
                      "\" stroke-opacity=\"0.5\" stroke-width=\"0.6\"/>\n");
    }
    absl::StrAppend(&o, absl::StrFormat("<circle class=\"marker\" cx=\"%.2f\" cy=\"%.2f\" "
                                        "r=\"%.2f\" fill=\"",
                                        frame.X(mk.p.x()), frame.Y(mk.p.y()),
                                        frame.options.marker_radius_px),
                    colour, "\"/>\n");
  }
  absl::StrAppend(&o, "</g>\n");
}

// Appends one series' <path>, dropping vertices closer than min_vertex_spacing_px to the last
// kept one (except each unbroken run's last).
void AppendSeries(const PlotFrame& frame, const std::string& name, const std::string& colour,
                  const PathStyle& style, const PlotPolyline& points, std::string* out) {
  std::string& o = *out;
  const double min_sq =
      frame.options.min_vertex_spacing_px * frame.options.min_vertex_spacing_px;
  std::string d;
  bool pen_down = false;
  double lx = 0, ly = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Vec2& v = points[i];
    if (!Finite(v)) {
      pen_down = false;
      continue;
    }
    const double x = frame.X(v.x()), y = frame.Y(v.y());
    const bool last = i + 1 == points.size() || !Finite(points[i + 1]);
    if (pen_down && !last && (x - lx) * (x - lx) + (y - ly) * (y - ly) < min_sq) continue;
    absl::StrAppend(&d, pen_down ? "L" : "M", absl::StrFormat("%.2f %.2f", x, y));
    pen_down = true;
    lx = x;
    ly = y;
  }
  absl::StrAppend(&o, "<path class=\"series-path\" data-name=\"", XmlEscape(name),
                  "\" fill=\"none\" stroke=\"", XmlEscape(colour),
                  absl::StrFormat("\" stroke-width=\"%.2f\" stroke-opacity=\"%.2f\" "
                                  "stroke-linejoin=\"round\" stroke-linecap=\"round\"",
                                  style.width_px, style.opacity),
                  style.dashed ? " stroke-dasharray=\"6 4\"" : "", " d=\"", d, "\"/>\n");
}

// Appends the scale bar under the plan (plan_h pixels high), left.
void AppendScaleBar(const PlotFrame& frame, double plan_h, std::string* out) {
  const double s = frame.s, m = frame.m;
  const double bar_m = NiceLength(0.3 * frame.b.Width());
  const double bar_y = frame.y0 + plan_h + m * 0.5 + 12.0;
  absl::StrAppend(
      out, "<g class=\"scale-bar\">\n",
      absl::StrFormat("<path fill=\"none\" stroke=\"#000000\" stroke-width=\"2\" "
                      "d=\"M%.2f %.2fV%.2fH%.2fV%.2f\"/>\n",
                      m, bar_y - 5, bar_y, m + bar_m * s, bar_y - 5),
      absl::StrFormat("<text x=\"%.2f\" y=\"%.2f\">", m + bar_m * s + 6, bar_y + 4),
      XmlEscape(MetresLabel(bar_m)), "</text>\n</g>\n");
}

// Appends the (non-empty) legend right of the plan (plan_w pixels wide).
void AppendLegend(const PlotFrame& frame, const std::vector<LegendEntry>& legend,
                  double plan_w, std::string* out) {
  std::string& o = *out;
  const double lx = frame.m + plan_w + 16.0;
  absl::StrAppend(&o, "<g class=\"legend\">\n");
  for (size_t i = 0; i < legend.size(); ++i) {
    const LegendEntry& e = legend[i];
    const double ly = frame.y0 + 8.0 + 18.0 * i;
    const std::string colour = XmlEscape(e.colour);
    if (e.line) {
      absl::StrAppend(&o, absl::StrFormat("<path fill=\"none\" stroke-width=\"2\" "
                                          "d=\"M%.2f %.2fH%.2f\" stroke=\"",
                                          lx, ly, lx + 22),
                      colour, e.dashed ? "\" stroke-dasharray=\"6 4" : "", "\"/>\n");
    } else {
      absl::StrAppend(&o, absl::StrFormat("<rect x=\"%.2f\" y=\"%.2f\" width=\"6\" "
                                          "height=\"6\" fill=\"",
                                          lx + 8, ly - 3),
                      colour, "\"/>\n");
    }
    absl::StrAppend(&o, absl::StrFormat("<text x=\"%.2f\" y=\"%.2f\">", lx + 28, ly + 4),
                    XmlEscape(e.name), "</text>\n");
  }
  absl::StrAppend(&o, "</g>\n");
}

}  // namespace

std::string XmlEscape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size();) {
    const char c = s[i];
    const size_t n = Utf8Length(s, i);
    if (n == 0) {  // not UTF-8: U+FFFD
      out += "\xef\xbf\xbd";
      ++i;
      continue;
    }
    if (n > 1) {
      out.append(s, i, n);
      i += n;
      continue;
    }
    ++i;
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default:
        if (static_cast<unsigned char>(c) >= 0x20 || c == '\t' || c == '\n' || c == '\r') {
          out += c;
        }
    }
  }
  return out;
}

Box2 PlotFloor::Bounds() const {
  Box2 box;
  for (const auto* group : {&outline, &obstacles, &landmarks, &walls}) {
    for (const PlotPolyline& line : *group) {
      for (const Vec2& p : line) {
        if (Finite(p)) box.Extend(p);
      }
    }
  }
  return box;
}

PlotFloor PlotFloorFromSpec(const engine::FloorPlanSpec& spec, const std::string& name) {
  PlotFloor f;
  f.name = name;
  for (const engine::Polygon& poly : spec.outline) {
    f.outline.push_back(poly.outer);
    f.outline.insert(f.outline.end(), poly.holes.begin(), poly.holes.end());
  }
  for (const engine::MapFeature& feature : spec.features) {
    for (const engine::Polygon& poly : feature.polygons) {
      f.obstacles.push_back(poly.outer);
      f.obstacles.insert(f.obstacles.end(), poly.holes.begin(), poly.holes.end());
    }
  }
  for (const engine::WallLine& line : spec.lines) f.walls.push_back(line.points);
  return f;
}

bool SvgPlotOptions::IsValid(std::string* why) const {
  std::string w;
  if (!(pixels_per_m > 0) || !std::isfinite(pixels_per_m)) w = "pixels_per_m must be > 0";
  else if (!(margin_px >= 0) || !std::isfinite(margin_px)) w = "margin_px must be >= 0";
  else if (!(min_vertex_spacing_px >= 0)) w = "min_vertex_spacing_px must be >= 0";
  else if (!(marker_radius_px > 0)) w = "marker_radius_px must be > 0";
  if (why) *why = w;
  return w.empty();
}

SvgPlot::SvgPlot() : SvgPlot(Options()) {}
SvgPlot::SvgPlot(Options options) : options_(std::move(options)) {
  if (!options_.IsValid(nullptr)) options_ = Options{};
}
SvgPlot::SvgPlot(const Box2& bounds, Options options) : SvgPlot(std::move(options)) {
  bounds_ = bounds;
}

void SvgPlot::AddFloor(const PlotFloor& floor) { floors_.push_back(floor); }

void SvgPlot::AddPath(const std::string& name, const std::string& colour,
                      const PlotPolyline& points, const PathStyle& style) {
  paths_.push_back(Series{name, colour, style, points});
}

void SvgPlot::AddPoints(const std::string& name, const std::string& colour,
                        const std::vector<PlotMarker>& points) {
  point_sets_.push_back(PointSet{name, colour, points});
}

Box2 SvgPlot::ContentBounds() const {
  Box2 box;
  for (const PlotFloor& f : floors_) box.Extend(f.Bounds());
  for (const Series& s : paths_) {
    for (const Vec2& p : s.points) {
      if (Finite(p)) box.Extend(p);
    }
  }
  for (const PointSet& s : point_sets_) {
    for (const PlotMarker& m : s.points) {
      if (!Finite(m.p)) continue;
      const double r = std::isfinite(m.radius_m) ? std::max(0.0, m.radius_m) : 0.0;
      box.Extend(Vec2(m.p.x() - r, m.p.y() - r));
      box.Extend(Vec2(m.p.x() + r, m.p.y() + r));
    }
  }
  if (box.IsEmpty()) {
    box.min = Vec2(0, 0);
    box.max = Vec2(1, 1);
  }
  const double pad = 0.02 * std::max({box.Width(), box.Height(), 1.0});
  box.min -= Vec2(pad, pad);
  box.max += Vec2(pad, pad);
  return box;
}

std::string SvgPlot::Render() const {
  const Box2 b = (bounds_.IsEmpty() || !Finite(bounds_.min) || !Finite(bounds_.max))
                     ? ContentBounds()
                     : bounds_;
  const double s = options_.pixels_per_m, m = options_.margin_px;
  const double plan_w = std::max(b.Width(), 1e-6) * s, plan_h = std::max(b.Height(), 1e-6) * s;

  // Legend: one entry per distinct series name, paths first, then point sets.
  std::vector<LegendEntry> legend;
  auto add_entry = [&](const std::string& name, const std::string& colour, bool line,
                       bool dashed) {
    for (const LegendEntry& e : legend) {
      if (e.name == name) return;
    }
    legend.push_back(LegendEntry{name, colour, line, dashed});
  };
  for (const Series& p : paths_) add_entry(p.name, p.colour, true, p.style.dashed);
  for (const PointSet& p : point_sets_) add_entry(p.name, p.colour, false, false);
  size_t longest = 0;
  for (const LegendEntry& e : legend) longest = std::max(longest, e.name.size());
  const double legend_w = legend.empty() ? 0.0 : 40.0 + 7.0 * std::min<size_t>(longest, 60);
  const double title_h = options_.title.empty() ? 0.0 : 20.0;
  const double scale_h = 30.0;
  const double width = plan_w + 2 * m + legend_w;
  const double height = title_h + plan_h + 2 * m + scale_h;
  const double y0 = title_h + m;  // top of the plan area
  const PlotFrame frame{b, options_, s, m, y0};

  std::string o;
  AppendDocumentStart(width, height, m, options_.title, floors_, &o);
  // Floor plan.
  AppendFloors(frame, floors_, &o);
  // Point sets first (circles under the tracks), then paths.
  for (const PointSet& set : point_sets_) {
    AppendPointSet(frame, set.name, set.colour, set.points, &o);
  }
  for (const Series& p : paths_) AppendSeries(frame, p.name, p.colour, p.style, p.points, &o);
  // Scale bar under the plan, left.
  AppendScaleBar(frame, plan_h, &o);
  // Legend, right of the plan.
  if (!legend.empty()) AppendLegend(frame, legend, plan_w, &o);
  absl::StrAppend(&o, "</svg>\n");
  return o;
}

absl::Status SvgPlot::Write(const std::string& path) const {
  const std::string doc = Render();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) {
    return absl::UnavailableError(
        absl::StrCat("cannot write ", path, ": ", std::strerror(errno)));
  }
  out.write(doc.data(), static_cast<std::streamsize>(doc.size()));
  out.close();
  if (!out) {
    return absl::DataLossError(absl::StrCat("writing ", path, " failed: ", std::strerror(errno)));
  }
  return absl::OkStatus();
}

}  // namespace xins::client
