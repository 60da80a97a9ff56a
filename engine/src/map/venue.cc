#include "xins/engine/map/venue.h"

#include <cctype>

namespace xins::engine {

namespace {

// Parses 1-3 decimal digits (no sign) covering the whole string.
bool ParseSmallInt(const std::string& s, int* n) {
  if (s.empty() || s.size() > 3) return false;
  int v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + (c - '0');
  }
  *n = v;
  return true;
}

}  // namespace

bool FloorOrdinalFromName(const std::string& name, int* ordinal) {
  std::string s;
  for (char c : name) {
    if (std::isspace(static_cast<unsigned char>(c))) continue;
    s.push_back(static_cast<char>(std::toupper(static_cast<unsigned char>(c))));
  }
  if (s.empty()) return false;
  if (s == "G" || s == "GF" || s == "G0") {
    *ordinal = 0;
    return true;
  }
  int n = 0;
  auto above = [&](int level) {
    if (level < 1 || level > 200) return false;
    *ordinal = level - 1;
    return true;
  };
  auto below = [&](int level) {
    if (level < 1 || level > 200) return false;
    *ordinal = -level;
    return true;
  };
  const char first = s.front();
  const char last = s.back();
  if (first == 'B') {
    std::string rest = s.substr(1);
    if (!rest.empty() && rest.front() == '-') rest = rest.substr(1);
    return ParseSmallInt(rest, &n) && below(n);
  }
  if (first == 'F' || first == 'L') {
    return ParseSmallInt(s.substr(1), &n) && above(n);
  }
  if (last == 'F' || last == 'L') {
    return ParseSmallInt(s.substr(0, s.size() - 1), &n) && above(n);
  }
  if (last == 'B') {
    return ParseSmallInt(s.substr(0, s.size() - 1), &n) && below(n);
  }
  if (first == '-') return ParseSmallInt(s.substr(1), &n) && below(n);
  return ParseSmallInt(s, &n) && above(n);
}

const Floor* Venue::FindFloorByName(const std::string& name) const {
  for (const Floor& f : floors_) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

const Floor* Venue::FindFloorByOrdinal(int ordinal) const {
  for (const Floor& f : floors_) {
    if (f.ordinal == ordinal) return &f;
  }
  return nullptr;
}

}  // namespace xins::engine
