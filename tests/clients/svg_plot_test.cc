#include "xins/client/svg_plot.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "xins/engine/map/geometry.h"

namespace xins::client {
namespace {

using engine::Vec2;

// A strict little XML reader, enough for the writer's output: a declaration, elements with
// quoted attributes, text, entity references. It fails on unbalanced or crossed tags, on a
// raw '<' or '&' in text or attribute values, on unknown entities and on duplicate attributes.
struct Element {
  std::string name;
  std::map<std::string, std::string> attrs;
  std::string text;  // Direct text, entities decoded.
  std::vector<Element> children;
};

class XmlReader {
 public:
  explicit XmlReader(const std::string& s) : s_(s) {}

  bool Parse(Element* root, std::string* why) {
    Skip();
    if (s_.compare(i_, 5, "<?xml") == 0) {
      const size_t end = s_.find("?>", i_);
      if (end == std::string::npos) return Fail("unterminated declaration", why);
      i_ = end + 2;
    }
    Skip();
    if (!ParseElement(root, why)) return false;
    Skip();
    if (i_ != s_.size()) return Fail("content after the root element", why);
    return true;
  }

 private:
  bool Fail(const std::string& what, std::string* why) {
    *why = what + " at byte " + std::to_string(i_);
    return false;
  }
  void Skip() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
  }
  std::string Name() {
    const size_t start = i_;
    while (i_ < s_.size() && (std::isalnum(static_cast<unsigned char>(s_[i_])) ||
                              s_[i_] == '-' || s_[i_] == '_' || s_[i_] == ':')) {
      ++i_;
    }
    return s_.substr(start, i_ - start);
  }
  bool Decode(const std::string& raw, std::string* out, std::string* why) {
    for (size_t k = 0; k < raw.size(); ++k) {
      if (raw[k] == '<') return Fail("raw '<' in text or attribute", why);
      if (raw[k] != '&') {
        *out += raw[k];
        continue;
      }
      const size_t semi = raw.find(';', k);
      if (semi == std::string::npos) return Fail("'&' without ';'", why);
      const std::string ent = raw.substr(k + 1, semi - k - 1);
      static const std::map<std::string, char> kEntities = {
          {"amp", '&'}, {"lt", '<'}, {"gt", '>'}, {"quot", '"'}, {"apos", '\''}};
      auto it = kEntities.find(ent);
      if (it == kEntities.end()) return Fail("unknown entity &" + ent + ";", why);
      *out += it->second;
      k = semi;
    }
    return true;
  }
  bool ParseElement(Element* e, std::string* why) {
    if (i_ >= s_.size() || s_[i_] != '<') return Fail("expected '<'", why);
    ++i_;
    e->name = Name();
    if (e->name.empty()) return Fail("empty tag name", why);
    while (true) {
      Skip();
      if (i_ >= s_.size()) return Fail("unterminated tag", why);
      if (s_.compare(i_, 2, "/>") == 0) {
        i_ += 2;
        return true;
      }
      if (s_[i_] == '>') {
        ++i_;
        break;
      }
      const std::string attr = Name();
      if (attr.empty()) return Fail("bad attribute", why);
      Skip();
      if (i_ >= s_.size() || s_[i_] != '=') return Fail("attribute without '='", why);
      ++i_;
      Skip();
      if (i_ >= s_.size() || s_[i_] != '"') return Fail("unquoted attribute", why);
      const size_t end = s_.find('"', i_ + 1);
      if (end == std::string::npos) return Fail("unterminated attribute", why);
      std::string value;
      if (!Decode(s_.substr(i_ + 1, end - i_ - 1), &value, why)) return false;
      if (!e->attrs.emplace(attr, value).second) return Fail("duplicate attribute " + attr, why);
      i_ = end + 1;
    }
    while (true) {
      const size_t lt = s_.find('<', i_);
      if (lt == std::string::npos) return Fail("unterminated element " + e->name, why);
      if (!Decode(s_.substr(i_, lt - i_), &e->text, why)) return false;
      i_ = lt;
      if (s_.compare(i_, 2, "</") == 0) {
        i_ += 2;
        const std::string close = Name();
        if (close != e->name) return Fail("</" + close + "> closes <" + e->name + ">", why);
        Skip();
        if (i_ >= s_.size() || s_[i_] != '>') return Fail("bad closing tag", why);
        ++i_;
        return true;
      }
      e->children.emplace_back();
      if (!ParseElement(&e->children.back(), why)) return false;
    }
  }

  const std::string& s_;
  size_t i_ = 0;
};

void Collect(const Element& e, std::vector<const Element*>* out) {
  out->push_back(&e);
  for (const Element& c : e.children) Collect(c, out);
}

std::vector<const Element*> WithClass(const Element& root, const std::string& tag,
                                      const std::string& cls) {
  std::vector<const Element*> all, out;
  Collect(root, &all);
  for (const Element* e : all) {
    auto it = e->attrs.find("class");
    if (e->name == tag && it != e->attrs.end() && it->second == cls) out.push_back(e);
  }
  return out;
}

// The (x, y) pairs of a path's d attribute ("M1 2L3 4Z").
std::vector<Vec2> PathVertices(const std::string& d) {
  std::vector<Vec2> out;
  std::string t = d;
  for (char& c : t) {
    if (c == 'M' || c == 'L' || c == 'Z') c = ' ';
  }
  std::istringstream in(t);
  double x, y;
  while (in >> x >> y) out.emplace_back(x, y);
  return out;
}

Element ParseOrDie(const std::string& svg) {
  Element root;
  std::string why;
  EXPECT_TRUE(XmlReader(svg).Parse(&root, &why)) << why << "\n" << svg.substr(0, 2000);
  return root;
}

PlotFloor Square(double side) {
  PlotFloor f;
  f.name = "F1";
  f.outline.push_back({Vec2(0, 0), Vec2(side, 0), Vec2(side, side), Vec2(0, side)});
  f.obstacles.push_back({Vec2(4, 4), Vec2(6, 4), Vec2(6, 6), Vec2(4, 6)});
  f.obstacles.push_back({Vec2(1, 1), Vec2(2, 1), Vec2(2, 2)});
  f.walls.push_back({Vec2(0, 5), Vec2(3, 5)});
  return f;
}

TEST(SvgPlotTest, WellFormedWithTheExpectedElements) {
  SvgPlot::Options o;
  o.title = "walk <1> & co";
  SvgPlot plot(o);
  plot.AddFloor(Square(10));
  plot.AddPath("truth", "#2a9d8f", {Vec2(1, 1), Vec2(9, 1), Vec2(9, 9)});
  plot.AddPath("filter", "#e63946", {Vec2(1, 2), Vec2(8, 2), Vec2(8, 8)},
               PathStyle{2.0, true, 1.0});
  plot.AddPoints("estimates", "#1d3557",
                 {{Vec2(1, 2), 1.5}, {Vec2(5, 2), 0.0}, {Vec2(8, 8), 2.0}});
  plot.AddPoints("waypoints", "black", {{Vec2(1, 1), 0}, {Vec2(9, 9), 0}});
  const Element root = ParseOrDie(plot.Render());
  EXPECT_EQ(root.name, "svg");
  EXPECT_EQ(root.attrs.at("xmlns"), "http://www.w3.org/2000/svg");
  EXPECT_EQ(WithClass(root, "path", "floor-outline").size(), 1u);
  EXPECT_EQ(WithClass(root, "path", "floor-obstacle").size(), 2u);
  EXPECT_EQ(WithClass(root, "path", "floor-wall").size(), 1u);
  EXPECT_EQ(WithClass(root, "path", "series-path").size(), 2u);
  EXPECT_EQ(WithClass(root, "circle", "marker").size(), 5u);
  EXPECT_EQ(WithClass(root, "circle", "uncertainty").size(), 2u);
  const auto legend = WithClass(root, "g", "legend");
  ASSERT_EQ(legend.size(), 1u);
  std::vector<std::string> names;
  for (const Element& c : legend[0]->children) {
    if (c.name == "text") names.push_back(c.text);
  }
  EXPECT_EQ(names, (std::vector<std::string>{"truth", "filter", "estimates", "waypoints"}));
  const auto title = WithClass(root, "text", "title");
  ASSERT_EQ(title.size(), 1u);
  EXPECT_EQ(title[0]->text, "walk <1> & co, floor F1");
  const auto scale = WithClass(root, "g", "scale-bar");
  ASSERT_EQ(scale.size(), 1u);
}

TEST(SvgPlotTest, YAxisPointsNorthAndScaleIsPixelsPerMetre) {
  SvgPlot::Options o;
  o.pixels_per_m = 10;
  o.margin_px = 20;
  engine::Box2 box;
  box.min = Vec2(0, 0);
  box.max = Vec2(10, 10);
  SvgPlot plot(box, o);
  plot.AddPath("p", "red", {Vec2(0, 0), Vec2(0, 10), Vec2(10, 10)});
  const Element root = ParseOrDie(plot.Render());
  const auto paths = WithClass(root, "path", "series-path");
  ASSERT_EQ(paths.size(), 1u);
  const std::vector<Vec2> v = PathVertices(paths[0]->attrs.at("d"));
  ASSERT_EQ(v.size(), 3u);
  // (0,0) is the south-west corner: bottom left of the plan, (0,10) straight above it.
  EXPECT_NEAR(v[0].x(), 20, 1e-6);
  EXPECT_NEAR(v[0].y(), 20 + 100, 1e-6);
  EXPECT_NEAR(v[1].x(), 20, 1e-6);
  EXPECT_NEAR(v[1].y(), 20, 1e-6);
  EXPECT_NEAR(v[2].x(), 120, 1e-6);
  EXPECT_NEAR(v[2].y(), 20, 1e-6);
  EXPECT_LT(v[1].y(), v[0].y()) << "north must be up";
}

TEST(SvgPlotTest, EscapesNamesColoursAndDropsInvalidBytes) {
  SvgPlot plot;
  const std::string name = "a<b & \"c\" 'd' >e\x01";
  plot.AddPath(name, "red\" onload=\"x", {Vec2(0, 0), Vec2(1, 1)});
  plot.AddPoints("bad \xff utf8 \xc3\xa9", "blue", {{Vec2(0.5, 0.5), 0.2}});
  const std::string svg = plot.Render();
  EXPECT_EQ(svg.find("a<b"), std::string::npos);
  EXPECT_NE(svg.find("a&lt;b &amp; &quot;c&quot; &apos;d&apos; &gt;e"), std::string::npos);
  const Element root = ParseOrDie(svg);
  const auto paths = WithClass(root, "path", "series-path");
  ASSERT_EQ(paths.size(), 1u);
  EXPECT_EQ(paths[0]->attrs.at("data-name"), "a<b & \"c\" 'd' >e");
  EXPECT_EQ(paths[0]->attrs.at("stroke"), "red\" onload=\"x");
  EXPECT_EQ(paths[0]->attrs.count("onload"), 0u);
  const auto legend = WithClass(root, "g", "legend");
  ASSERT_EQ(legend.size(), 1u);
  std::vector<std::string> names;
  for (const Element& c : legend[0]->children) {
    if (c.name == "text") names.push_back(c.text);
  }
  ASSERT_EQ(names.size(), 2u);
  EXPECT_EQ(names[0], "a<b & \"c\" 'd' >e");
  EXPECT_EQ(names[1], "bad \xef\xbf\xbd utf8 \xc3\xa9");  // U+FFFD for the stray byte
}

TEST(SvgPlotTest, SameNameSharesALegendEntryAndGapsSplitAPath) {
  SvgPlot plot;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  plot.AddPath("track", "red", {Vec2(0, 0), Vec2(1, 0), Vec2(nan, nan), Vec2(3, 0), Vec2(4, 0)});
  plot.AddPath("track", "red", {Vec2(0, 5), Vec2(4, 5)});
  const Element root = ParseOrDie(plot.Render());
  const auto paths = WithClass(root, "path", "series-path");
  ASSERT_EQ(paths.size(), 2u);
  const std::string d = paths[0]->attrs.at("d");
  EXPECT_EQ(std::count(d.begin(), d.end(), 'M'), 2) << d;
  EXPECT_EQ(PathVertices(d).size(), 4u);
  const auto legend = WithClass(root, "g", "legend");
  ASSERT_EQ(legend.size(), 1u);
  int texts = 0;
  for (const Element& c : legend[0]->children) texts += c.name == "text";
  EXPECT_EQ(texts, 1);
}

TEST(SvgPlotTest, DenseTracksAreDecimatedButKeepTheirEnds) {
  SvgPlot::Options o;
  o.pixels_per_m = 10;
  o.min_vertex_spacing_px = 1.0;
  SvgPlot plot(o);
  PlotPolyline line;
  for (int i = 0; i <= 1000; ++i) line.emplace_back(i * 0.01, 0.0);  // 1 mm apart = 0.1 px
  plot.AddPath("dense", "red", line);
  const Element root = ParseOrDie(plot.Render());
  const auto v = PathVertices(WithClass(root, "path", "series-path")[0]->attrs.at("d"));
  EXPECT_LE(v.size(), 102u);
  EXPECT_GE(v.size(), 85u);
  ASSERT_GE(v.size(), 2u);
  EXPECT_NEAR(v.back().x() - v.front().x(), 100.0, 1e-6);  // 10 m at 10 px/m
}

TEST(SvgPlotTest, ScaleBarIsARoundLengthInPixels) {
  SvgPlot::Options o;
  o.pixels_per_m = 5;
  engine::Box2 box;
  box.min = Vec2(0, 0);
  box.max = Vec2(100, 20);
  SvgPlot plot(box, o);
  const Element root = ParseOrDie(plot.Render());
  const auto scale = WithClass(root, "g", "scale-bar");
  ASSERT_EQ(scale.size(), 1u);
  std::string label, d;
  for (const Element& c : scale[0]->children) {
    if (c.name == "text") label = c.text;
    if (c.name == "path") d = c.attrs.at("d");
  }
  EXPECT_EQ(label, "20 m");  // the largest 1/2/5 x 10^k under 30% of 100 m
  // d = "M x0 y0 V y1 H x1 V y0": the bar runs from x0 to x1.
  std::string t = d;
  for (char& c : t) {
    if (std::isalpha(static_cast<unsigned char>(c))) c = ' ';
  }
  std::istringstream in(t);
  double x0, y0, y1, x1;
  ASSERT_TRUE(in >> x0 >> y0 >> y1 >> x1) << d;
  EXPECT_NEAR(x1 - x0, 20 * 5, 1e-6);
}

TEST(SvgPlotTest, EmptyPlotIsStillAValidDocument) {
  const Element root = ParseOrDie(SvgPlot().Render());
  EXPECT_EQ(root.name, "svg");
  EXPECT_TRUE(WithClass(root, "g", "legend").empty());
}

TEST(SvgPlotTest, WriteReportsAnUnwritablePath) {
  const absl::Status st = SvgPlot().Write("/nonexistent-dir/x/plot.svg");
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("/nonexistent-dir/x/plot.svg"), std::string::npos);
  const std::string ok = ::testing::TempDir() + "/svg_plot_test.svg";
  ASSERT_TRUE(SvgPlot().Write(ok).ok());
  std::ifstream in(ok);
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), SvgPlot().Render());
}

TEST(SvgPlotTest, FromSpecKeepsOutlineHolesFeaturesAndLines) {
  engine::FloorPlanSpec spec;
  engine::Polygon outline;
  outline.outer = {Vec2(0, 0), Vec2(10, 0), Vec2(10, 10), Vec2(0, 10)};
  outline.holes.push_back({Vec2(1, 1), Vec2(2, 1), Vec2(2, 2)});
  spec.outline.push_back(outline);
  engine::MapFeature shop;
  shop.polygons.push_back(engine::Polygon{{Vec2(4, 4), Vec2(6, 4), Vec2(6, 6)}, {}});
  spec.features.push_back(shop);
  spec.lines.push_back(engine::WallLine{{Vec2(0, 5), Vec2(3, 5)}, 0.0, 2});
  const PlotFloor f = PlotFloorFromSpec(spec, "F1");
  EXPECT_EQ(f.outline.size(), 2u);
  EXPECT_EQ(f.obstacles.size(), 1u);
  EXPECT_EQ(f.walls.size(), 1u);
  EXPECT_EQ(f.Bounds().max, Vec2(10, 10));
}

}  // namespace
}  // namespace xins::client
