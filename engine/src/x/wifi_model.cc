#include "xins/engine/x/wifi_model.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <cstdint>
#include <cstring>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

namespace xins::engine {
namespace {

constexpr uint32_t kFormatVersion = 1;
constexpr char kMagic[4] = {'X', 'W', 'F', 'M'};
constexpr uint32_t kMaxFloors = 1024;
constexpr uint32_t kMaxNameBytes = 255;

bool Fail(std::string* why, const std::string& message) {
  if (why != nullptr) *why = message;
  return false;
}

bool Finite(double v) { return std::isfinite(v); }
bool Positive(double v) { return std::isfinite(v) && v > 0.0; }

// ---- quantisation ----------------------------------------------------------
uint32_t QuantMean(double m) {
  const double q = std::round((m + 128.0) * 2.0);
  return static_cast<uint32_t>(std::clamp(q, 0.0, 255.0));
}
uint32_t QuantSigma(double s) {
  const double q = std::round(s * 4.0);
  return static_cast<uint32_t>(std::clamp(q, 1.0, 255.0));
}
uint32_t QuantP(double p) {
  const double q = std::round(p * 65535.0);
  return static_cast<uint32_t>(std::clamp(q, 1.0, 65534.0));
}
uint32_t Pack(double mean, double sigma, double p) {
  return QuantMean(mean) | (QuantSigma(sigma) << 8) | (QuantP(p) << 16);
}
bool PackedValid(uint32_t v) {
  const uint32_t s = (v >> 8) & 0xff;
  const uint32_t p = v >> 16;
  return s >= 1 && p >= 1 && p <= 65534;
}
uint16_t QuantCoverage(double w) {
  return static_cast<uint16_t>(std::clamp(std::round(w * 256.0), 0.0, 65535.0));
}

// ---- little-endian writer / reader ----------------------------------------
class Writer {
 public:
  void U8(uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void U16(uint16_t v) {
    for (int k = 0; k < 2; ++k) U8(static_cast<uint8_t>(v >> (8 * k)));
  }
  void U32(uint32_t v) {
    for (int k = 0; k < 4; ++k) U8(static_cast<uint8_t>(v >> (8 * k)));
  }
  void U64(uint64_t v) {
    for (int k = 0; k < 8; ++k) U8(static_cast<uint8_t>(v >> (8 * k)));
  }
  void I32(int32_t v) { U32(static_cast<uint32_t>(v)); }
  void I64(int64_t v) { U64(static_cast<uint64_t>(v)); }
  void F64(double v) {
    uint64_t bits;
    std::memcpy(&bits, &v, sizeof(bits));
    U64(bits);
  }
  void Bytes(const std::string& s) { out_ += s; }
  std::string& str() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(const char* data, size_t size) : p_(data), left_(size) {}
  size_t left() const { return left_; }
  bool U8(uint8_t* v) {
    if (left_ < 1) return false;
    *v = static_cast<uint8_t>(*p_);
    ++p_;
    --left_;
    return true;
  }
  bool U16(uint16_t* v) {
    uint64_t x;
    if (!Le(2, &x)) return false;
    *v = static_cast<uint16_t>(x);
    return true;
  }
  bool U32(uint32_t* v) {
    uint64_t x;
    if (!Le(4, &x)) return false;
    *v = static_cast<uint32_t>(x);
    return true;
  }
  bool U64(uint64_t* v) { return Le(8, v); }
  bool I32(int32_t* v) {
    uint32_t x;
    if (!U32(&x)) return false;
    *v = static_cast<int32_t>(x);
    return true;
  }
  bool I64(int64_t* v) {
    uint64_t x;
    if (!U64(&x)) return false;
    *v = static_cast<int64_t>(x);
    return true;
  }
  bool F64(double* v) {
    uint64_t bits;
    if (!U64(&bits)) return false;
    std::memcpy(v, &bits, sizeof(bits));
    return true;
  }
  bool Bytes(size_t n, std::string* s) {
    if (left_ < n) return false;
    s->assign(p_, n);
    p_ += n;
    left_ -= n;
    return true;
  }

 private:
  bool Le(int n, uint64_t* v) {
    if (left_ < static_cast<size_t>(n)) return false;
    uint64_t x = 0;
    for (int k = 0; k < n; ++k) {
      x |= static_cast<uint64_t>(static_cast<uint8_t>(p_[k])) << (8 * k);
    }
    p_ += n;
    left_ -= n;
    *v = x;
    return true;
  }
  const char* p_;
  size_t left_;
};

uint64_t Fnv1a(const char* data, size_t n) {
  uint64_t h = 1469598103934665603ull;
  for (size_t k = 0; k < n; ++k) {
    h = (h ^ static_cast<uint8_t>(data[k])) * 1099511628211ull;
  }
  return h;
}

int32_t CellsFor(double extent_m, double cell_m) {
  const double n = std::ceil(extent_m / cell_m - 1e-9);
  return static_cast<int32_t>(std::max(1.0, n));
}

bool FloorSpecValid(const WifiFloorSpec& f, std::string* why) {
  if (!Positive(f.width_m) || !Positive(f.height_m)) {
    return Fail(why, "floor '" + f.name + "' needs a positive finite extent");
  }
  if (f.width_m > 1e5 || f.height_m > 1e5) {
    return Fail(why, "floor '" + f.name + "' extent is absurd (> 100 km)");
  }
  if (f.name.size() > kMaxNameBytes) {
    return Fail(why, "floor name longer than 255 bytes");
  }
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------
bool WifiModelOptions::IsValid(std::string* why) const {
  if (!Positive(cell_size_m) || cell_size_m > 1.0) {
    return Fail(why, "cell_size_m must be in (0, 1]");
  }
  if (!Positive(bandwidth_m) || bandwidth_m > 50.0) {
    return Fail(why, "bandwidth_m must be in (0, 50]");
  }
  if (!Positive(cutoff_sigmas) || cutoff_sigmas > 6.0) {
    return Fail(why, "cutoff_sigmas must be in (0, 6]");
  }
  if (!Finite(support_margin_m) || support_margin_m > 200.0) {
    return Fail(why, "support_margin_m must be finite and <= 200");
  }
  if (min_fingerprints_per_ap < 1) {
    return Fail(why, "min_fingerprints_per_ap must be >= 1");
  }
  if (fresh_age_ms < 0 || max_age_ms <= fresh_age_ms) {
    return Fail(why, "need 0 <= fresh_age_ms < max_age_ms");
  }
  if (!(prior_p_heard > 0.0 && prior_p_heard < 1.0)) {
    return Fail(why, "prior_p_heard must be in (0, 1)");
  }
  if (!Positive(prior_p_weight) || !Positive(prior_mean_weight) ||
      !Positive(prior_sigma_weight)) {
    return Fail(why, "prior weights must be positive and finite");
  }
  if (!Finite(prior_mean_dbm) || prior_mean_dbm < -128.0 ||
      prior_mean_dbm > 0.0) {
    return Fail(why, "prior_mean_dbm must be in [-128, 0]");
  }
  if (!Positive(min_sigma_db) || !Positive(prior_sigma_db) ||
      prior_sigma_db > 60.0 || min_sigma_db > 60.0) {
    return Fail(why, "sigmas must be in (0, 60] dB");
  }
  if (max_cells_per_floor < 1 || max_cells_per_floor > (int64_t{1} << 28)) {
    return Fail(why, "max_cells_per_floor must be in [1, 2^28]");
  }
  return true;
}

// ---------------------------------------------------------------------------
namespace {

// Build's input checks: the floors' specs and ordinals, the fingerprints' floors, positions
// and RSSI values.
bool CheckBuildInputs(const std::vector<WifiFloorSpec>& floors,
                      const std::vector<Fingerprint>& fingerprints, std::string* why) {
  if (floors.empty()) return Fail(why, "no floors");
  if (floors.size() > kMaxFloors) return Fail(why, "too many floors");
  for (const WifiFloorSpec& f : floors) {
    if (!FloorSpecValid(f, why)) return false;
  }
  for (size_t a = 0; a < floors.size(); ++a) {
    for (size_t b = a + 1; b < floors.size(); ++b) {
      if (floors[a].ordinal == floors[b].ordinal) {
        return Fail(why, "two floors share ordinal " +
                             std::to_string(floors[a].ordinal));
      }
    }
  }
  for (size_t k = 0; k < fingerprints.size(); ++k) {
    const Fingerprint& fp = fingerprints[k];
    const std::string where = "fingerprint " + std::to_string(k) + ": ";
    if (fp.floor_index < 0 ||
        fp.floor_index >= static_cast<int>(floors.size())) {
      return Fail(why, where + "floor index out of range");
    }
    const WifiFloorSpec& f = floors[fp.floor_index];
    if (!Finite(fp.x_m) || !Finite(fp.y_m) || !Finite(fp.position_sigma_m) ||
        fp.position_sigma_m < 0.0) {
      return Fail(why, where + "non-finite position or sigma");
    }
    if (fp.x_m < -1.0 || fp.y_m < -1.0 || fp.x_m > f.width_m + 1.0 ||
        fp.y_m > f.height_m + 1.0) {
      return Fail(why, where + "position off floor '" + f.name + "'");
    }
    for (const WifiEntry& e : fp.scan.entries) {
      if (!Finite(e.rssi_dbm) || e.rssi_dbm < -150.0f || e.rssi_dbm > 30.0f) {
        return Fail(why, where + "RSSI not finite or out of [-150, 30] dBm");
      }
    }
  }
  return true;
}

// Splats fingerprint fp's kernel weight (bandwidth h widened by its position sigma, cut at
// cutoff_sigmas) into the cells of the box (bi0, bj0, bnx, bny) of a grid of cell size c;
// fn(index in the box, weight).
template <typename Fn>
void Splat(const Fingerprint& fp, double h, double cutoff_sigmas, double c, int bi0, int bj0,
           int bnx, int bny, Fn&& fn) {
  const double hk2 = h * h + fp.position_sigma_m * fp.position_sigma_m;
  const double radius = cutoff_sigmas * std::sqrt(hk2);
  const int ia =
      std::max(bi0, static_cast<int>(std::floor((fp.x_m - radius) / c)));
  const int ib = std::min(
      bi0 + bnx - 1, static_cast<int>(std::floor((fp.x_m + radius) / c)));
  const int ja =
      std::max(bj0, static_cast<int>(std::floor((fp.y_m - radius) / c)));
  const int jb = std::min(
      bj0 + bny - 1, static_cast<int>(std::floor((fp.y_m + radius) / c)));
  const double inv = -0.5 / hk2;
  const double r2max = radius * radius;
  for (int j = ja; j <= jb; ++j) {
    const double dy = (j + 0.5) * c - fp.y_m;
    for (int i = ia; i <= ib; ++i) {
      const double dx = (i + 0.5) * c - fp.x_m;
      const double d2 = dx * dx + dy * dy;
      if (d2 > r2max) continue;
      fn((j - bj0) * bnx + (i - bi0), std::exp(d2 * inv));
    }
  }
}

// One fingerprint's entry of an AP: (fingerprint, RSSI, staleness weight).
struct ApObservation {
  int fp;
  double rssi;
  double s;
};

}  // namespace

// Per AP and cell of one floor: P(heard), mean and sigma of the RSSI, kernel-weighted over the
// floor's fingerprints and shrunk towards the prior where they are few (XINS Algorithm 2's
// survey heat maps); and the floor's survey coverage.
struct WifiModel::Builder {
  static bool BuildFloor(const WifiFloorSpec& spec, int fi,
                         const std::vector<Fingerprint>& fingerprints,
                         const WifiModelOptions& options, Floor* out, std::string* why);
  static bool BuildAp(ApId id, const std::vector<ApObservation>& obs,
                      const std::vector<Fingerprint>& fingerprints,
                      const std::vector<double>& w_all, int nx, int ny,
                      const WifiModelOptions& options, ApGrid* ap);
  static void FillTiles(const std::vector<double>& wh, const std::vector<double>& sr,
                        const std::vector<double>& srr, const std::vector<double>& w_all,
                        int nx, const WifiModelOptions& options, ApGrid* ap);
};

bool WifiModel::Builder::BuildFloor(const WifiFloorSpec& spec, int fi,
                                    const std::vector<Fingerprint>& fingerprints,
                                    const WifiModelOptions& options, Floor* out,
                                    std::string* why) {
  Floor& floor = *out;
  const double c = options.cell_size_m;
  const double h = options.bandwidth_m;
  floor.spec = spec;
  floor.cell = c;
  floor.nx = CellsFor(floor.spec.width_m, c);
  floor.ny = CellsFor(floor.spec.height_m, c);
  const int64_t n_cells = int64_t{floor.nx} * floor.ny;
  if (n_cells > options.max_cells_per_floor) {
    return Fail(why, "floor '" + floor.spec.name + "' has " +
                         std::to_string(n_cells) +
                         " cells, more than max_cells_per_floor");
  }
  // Fingerprints of this floor.
  std::vector<int> fps;
  for (size_t k = 0; k < fingerprints.size(); ++k) {
    if (fingerprints[k].floor_index == fi) {
      fps.push_back(static_cast<int>(k));
    }
  }
  const int nx = floor.nx, ny = floor.ny;
  std::vector<double> w_all(static_cast<size_t>(n_cells), 0.0);
  for (int k : fps) {
    Splat(fingerprints[k], h, options.cutoff_sigmas, c, 0, 0, nx, ny,
          [&](int idx, double w) { w_all[idx] += w; });
  }
  floor.coverage.resize(w_all.size());
  for (size_t q = 0; q < w_all.size(); ++q) {
    floor.coverage[q] = QuantCoverage(w_all[q]);
  }

  // Entries per AP: (fingerprint, rssi, stale weight). One entry per AP
  // and fingerprint (the freshest if repeated).
  std::unordered_map<ApId, std::vector<ApObservation>> by_ap;
  for (int k : fps) {
    const WifiScan& scan = fingerprints[k].scan;
    std::unordered_map<ApId, size_t> seen;
    for (const WifiEntry& e : scan.entries) {
      const double s = StalenessWeight(e.age_ms, options.fresh_age_ms, options.max_age_ms);
      std::vector<ApObservation>& v = by_ap[e.id];
      auto it = seen.find(e.id);
      if (it != seen.end()) {
        if (s > v[it->second].s) v[it->second] = {k, e.rssi_dbm, s};
        continue;
      }
      seen[e.id] = v.size();
      v.push_back({k, e.rssi_dbm, s});
    }
  }
  std::vector<ApId> ids;
  ids.reserve(by_ap.size());
  for (const auto& kv : by_ap) ids.push_back(kv.first);
  std::sort(ids.begin(), ids.end());
  for (ApId id : ids) {
    ApGrid ap;
    if (BuildAp(id, by_ap[id], fingerprints, w_all, nx, ny, options, &ap)) {
      floor.aps.push_back(std::move(ap));
    }
  }
  return true;
}

// AP id's grid over the box of its fingerprints (plus the support margin): false when fewer
// than min_fingerprints_per_ap fingerprints heard it.
bool WifiModel::Builder::BuildAp(ApId id, const std::vector<ApObservation>& obs,
                                 const std::vector<Fingerprint>& fingerprints,
                                 const std::vector<double>& w_all, int nx, int ny,
                                 const WifiModelOptions& options, ApGrid* ap) {
  const double c = options.cell_size_m;
  const double margin = options.support_margin_m >= 0.0 ? options.support_margin_m
                                                        : options.cutoff_sigmas *
                                                              options.bandwidth_m;
  int heard = 0;
  double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
  for (const ApObservation& o : obs) {
    if (o.s <= 0.0) continue;
    ++heard;
    const Fingerprint& fp = fingerprints[o.fp];
    xmin = std::min(xmin, fp.x_m);
    xmax = std::max(xmax, fp.x_m);
    ymin = std::min(ymin, fp.y_m);
    ymax = std::max(ymax, fp.y_m);
  }
  if (heard < options.min_fingerprints_per_ap) return false;
  ap->id = id;
  ap->n_fingerprints = heard;
  ap->i0 = std::clamp(static_cast<int>(std::floor((xmin - margin) / c)), 0,
                     nx - 1);
  ap->j0 = std::clamp(static_cast<int>(std::floor((ymin - margin) / c)), 0,
                     ny - 1);
  const int i1 = std::clamp(
      static_cast<int>(std::floor((xmax + margin) / c)), 0, nx - 1);
  const int j1 = std::clamp(
      static_cast<int>(std::floor((ymax + margin) / c)), 0, ny - 1);
  ap->nx = i1 - ap->i0 + 1;
  ap->ny = j1 - ap->j0 + 1;
  const size_t n = static_cast<size_t>(ap->nx) * ap->ny;
  std::vector<double> wh(n, 0.0), sr(n, 0.0), srr(n, 0.0);
  for (const ApObservation& o : obs) {
    if (o.s <= 0.0) continue;
    const double r = o.rssi;
    Splat(fingerprints[o.fp], options.bandwidth_m, options.cutoff_sigmas, c, ap->i0,
          ap->j0, ap->nx, ap->ny,
          [&](int idx, double w) {
            const double ws = w * o.s;
            wh[idx] += ws;
            sr[idx] += ws * r;
            srr[idx] += ws * r * r;
          });
  }
  FillTiles(wh, sr, srr, w_all, nx, options, ap);
  ap->cells.shrink_to_fit();
  return true;
}

// The AP's tiles (kTileCells square) that hold a cell with kernel weight, with each cell's
// P(heard), mean and sigma from the weighted sums and the priors, packed.
void WifiModel::Builder::FillTiles(const std::vector<double>& wh, const std::vector<double>& sr,
                                   const std::vector<double>& srr,
                                   const std::vector<double>& w_all, int nx,
                                   const WifiModelOptions& options, ApGrid* ap) {
  const double alpha = options.prior_p_weight, p0 = options.prior_p_heard;
  const double beta = options.prior_mean_weight,
               m0 = options.prior_mean_dbm;
  const double gamma = options.prior_sigma_weight,
               s0 = options.prior_sigma_db;
  constexpr int T = kTileCells;
  ap->t0 = ap->i0 / T;
  ap->u0 = ap->j0 / T;
  ap->tnx = (ap->i0 + ap->nx - 1) / T - ap->t0 + 1;
  ap->tny = (ap->j0 + ap->ny - 1) / T - ap->u0 + 1;
  ap->tile_offset.assign(static_cast<size_t>(ap->tnx) * ap->tny, -1);
  const uint32_t padding = Pack(m0, s0, p0);
  for (int u = 0; u < ap->tny; ++u) {
    for (int t = 0; t < ap->tnx; ++t) {
      // Cells of this tile inside the box, relative to the box.
      const int ia = std::max(0, (ap->t0 + t) * T - ap->i0);
      const int ib = std::min(ap->nx, (ap->t0 + t + 1) * T - ap->i0);
      const int ja = std::max(0, (ap->u0 + u) * T - ap->j0);
      const int jb = std::min(ap->ny, (ap->u0 + u + 1) * T - ap->j0);
      bool any = false;
      for (int j = ja; j < jb && !any; ++j) {
        for (int i = ia; i < ib; ++i) {
          if (wh[static_cast<size_t>(j) * ap->nx + i] > 0.0) {
            any = true;
            break;
          }
        }
      }
      if (!any) continue;
      const size_t base = ap->cells.size();
      ap->tile_offset[static_cast<size_t>(u) * ap->tnx + t] =
          static_cast<int32_t>(base);
      ap->cells.resize(base + T * T, padding);
      for (int j = ja; j < jb; ++j) {
        for (int i = ia; i < ib; ++i) {
          const size_t idx = static_cast<size_t>(j) * ap->nx + i;
          const double wall =
              w_all[static_cast<size_t>(ap->j0 + j) * nx + (ap->i0 + i)];
          const double wa = std::max(wh[idx], wall);
          const double p =
              std::clamp((wh[idx] + alpha * p0) / (wa + alpha), 0.0, 1.0);
          const double mean = (sr[idx] + beta * m0) / (wh[idx] + beta);
          // sum s K (r - mean)^2 = srr - 2 mean sr + mean^2 wh.
          const double ss = std::max(
              0.0, srr[idx] - 2.0 * mean * sr[idx] + mean * mean * wh[idx]);
          const double var = (ss + gamma * s0 * s0) / (wh[idx] + gamma);
          const double sigma =
              std::max(options.min_sigma_db, std::sqrt(var));
          const int li = (ap->i0 + i) - (ap->t0 + t) * T;
          const int lj = (ap->j0 + j) - (ap->u0 + u) * T;
          ap->cells[base + lj * T + li] = Pack(mean, sigma, p);
        }
      }
    }
  }
}

bool WifiModel::Build(const std::vector<WifiFloorSpec>& floors,
                      const std::vector<Fingerprint>& fingerprints,
                      const WifiModelOptions& options, WifiModel* model,
                      std::string* why) {
  if (model == nullptr) return Fail(why, "null model");
  if (!options.IsValid(why)) return false;
  if (!CheckBuildInputs(floors, fingerprints, why)) return false;
  WifiModel m;
  m.options_ = options;
  m.floors_.resize(floors.size());
  for (size_t fi = 0; fi < floors.size(); ++fi) {
    if (!Builder::BuildFloor(floors[fi], static_cast<int>(fi), fingerprints, options,
                             &m.floors_[fi], why)) {
      return false;
    }
  }
  m.BuildIndexes();
  *model = std::move(m);
  return true;
}

// ---------------------------------------------------------------------------
void WifiModel::BuildIndexes() {
  all_ids_.clear();
  constexpr int T = kTileCells;
  std::vector<double> missed;
  for (Floor& f : floors_) {
    missed.assign(static_cast<size_t>(f.nx) * f.ny, 0.0);
    for (const ApGrid& ap : f.aps) {
      all_ids_.push_back(ap.id);
      for (int u = 0; u < ap.tny; ++u) {
        for (int t = 0; t < ap.tnx; ++t) {
          const int32_t off = ap.tile_offset[static_cast<size_t>(u) * ap.tnx + t];
          if (off < 0) continue;
          const int ia = std::max(ap.i0, (ap.t0 + t) * T);
          const int ib = std::min(ap.i0 + ap.nx, (ap.t0 + t + 1) * T);
          const int ja = std::max(ap.j0, (ap.u0 + u) * T);
          const int jb = std::min(ap.j0 + ap.ny, (ap.u0 + u + 1) * T);
          for (int j = ja; j < jb; ++j) {
            for (int i = ia; i < ib; ++i) {
              missed[static_cast<size_t>(j) * f.nx + i] +=
                  MissLog(Decode(ap.cells[off + (j % T) * T + (i % T)]), true);
            }
          }
        }
      }
    }
    f.missed_log.assign(missed.begin(), missed.end());
  }
  std::sort(all_ids_.begin(), all_ids_.end());
  all_ids_.erase(std::unique(all_ids_.begin(), all_ids_.end()), all_ids_.end());
}

int WifiModel::FloorIndexOfOrdinal(int32_t ordinal) const {
  for (size_t f = 0; f < floors_.size(); ++f) {
    if (floors_[f].spec.ordinal == ordinal) return static_cast<int>(f);
  }
  return -1;
}

int WifiModel::FloorIndexOfName(const std::string& name) const {
  for (size_t f = 0; f < floors_.size(); ++f) {
    if (floors_[f].spec.name == name) return static_cast<int>(f);
  }
  return -1;
}

int WifiModel::FindAp(int floor, ApId id) const {
  const std::vector<ApGrid>& aps = floors_[floor].aps;
  auto it = std::lower_bound(aps.begin(), aps.end(), id,
                             [](const ApGrid& g, ApId v) { return g.id < v; });
  if (it == aps.end() || it->id != id) return -1;
  return static_cast<int>(it - aps.begin());
}

bool WifiModel::IsKnownAp(ApId id) const {
  return std::binary_search(all_ids_.begin(), all_ids_.end(), id);
}

double WifiModel::CoverageAt(int floor, double x, double y) const {
  const Floor& f = floors_[floor];
  const double inv = 1.0 / f.cell;  // The same cell arithmetic as Lookup.
  const double fx = x * inv, fy = y * inv;
  if (!(fx >= 0.0 && fy >= 0.0 && fx < f.nx && fy < f.ny)) return 0.0;
  const int i = static_cast<int>(fx), j = static_cast<int>(fy);
  return f.coverage[static_cast<size_t>(j) * f.nx + i] * (1.0 / 256.0);
}

double WifiModel::OutsideSupportPHeard(int floor, double x, double y) const {
  const double a = options_.prior_p_weight;
  return a * options_.prior_p_heard / (CoverageAt(floor, x, y) + a);
}

bool WifiModel::Lookup(int floor, int ap_index, double x, double y,
                       bool bilinear, Cell* cell) const {
  const Floor& f = floors_[floor];
  const ApGrid& ap = f.aps[ap_index];
  const double inv = 1.0 / f.cell;
  Cell outside;
  outside.mean_dbm = static_cast<float>(options_.prior_mean_dbm);
  outside.sigma_db = static_cast<float>(options_.prior_sigma_db);
  outside.p_heard = -1.0f;  // Computed on demand.
  auto outside_value = [&]() {
    if (outside.p_heard < 0.0f) {
      outside.p_heard = static_cast<float>(OutsideSupportPHeard(floor, x, y));
    }
    return outside;
  };
  if (!bilinear) {
    uint32_t v;
    if (LookupPacked(floor, ap_index, x, y, &v)) {
      *cell = Decode(v);
      return true;
    }
    *cell = outside_value();
    return false;
  }
  const double u = x * inv - 0.5 - ap.i0, v = y * inv - 0.5 - ap.j0;
  if (!(u >= -0.5 && v >= -0.5 && u <= ap.nx - 0.5 && v <= ap.ny - 0.5)) {
    *cell = outside_value();
    return false;
  }
  const double uc = std::clamp(u, 0.0, ap.nx - 1.0);
  const double vc = std::clamp(v, 0.0, ap.ny - 1.0);
  const int i = std::min(static_cast<int>(uc), ap.nx - 1);
  const int j = std::min(static_cast<int>(vc), ap.ny - 1);
  const int i1 = std::min(i + 1, ap.nx - 1), j1 = std::min(j + 1, ap.ny - 1);
  const float a = static_cast<float>(uc - i), b = static_cast<float>(vc - j);
  bool any = false;
  auto at = [&](int ci, int cj) {
    uint32_t packed;
    if (Packed(ap, ap.i0 + ci, ap.j0 + cj, &packed)) {
      any = true;
      return Decode(packed);
    }
    return outside_value();
  };
  const Cell c00 = at(i, j), c10 = at(i1, j), c01 = at(i, j1), c11 = at(i1, j1);
  auto mix = [&](float v00, float v10, float v01, float v11) {
    return (1 - b) * ((1 - a) * v00 + a * v10) + b * ((1 - a) * v01 + a * v11);
  };
  cell->mean_dbm = mix(c00.mean_dbm, c10.mean_dbm, c01.mean_dbm, c11.mean_dbm);
  cell->sigma_db = mix(c00.sigma_db, c10.sigma_db, c01.sigma_db, c11.sigma_db);
  cell->p_heard = mix(c00.p_heard, c10.p_heard, c01.p_heard, c11.p_heard);
  return any;
}

double WifiModel::MissedLogAt(int floor, double x, double y) const {
  const Floor& f = floors_[floor];
  const double inv = 1.0 / f.cell;  // The same cell arithmetic as Lookup.
  const double fx = x * inv, fy = y * inv;
  if (!(fx >= 0.0 && fy >= 0.0 && fx < f.nx && fy < f.ny)) return 0.0;
  return f.missed_log[static_cast<size_t>(static_cast<int>(fy)) * f.nx + static_cast<int>(fx)];
}

size_t WifiModel::MemoryBytes() const {
  size_t bytes = sizeof(*this) + all_ids_.capacity() * sizeof(ApId);
  for (const Floor& f : floors_) {
    bytes += sizeof(Floor) + f.spec.name.capacity() +
             f.coverage.capacity() * sizeof(uint16_t) +
             f.aps.capacity() * sizeof(ApGrid) + f.missed_log.capacity() * sizeof(float);
    for (const ApGrid& ap : f.aps) {
      bytes += ap.cells.capacity() * sizeof(uint32_t) +
               ap.tile_offset.capacity() * sizeof(int32_t);
    }
  }
  std::lock_guard<std::mutex> lock(lattices_->mu);
  for (const auto& l : lattices_->built) {  // the lattices built so far
    for (const auto& floor : l->floors) {
      for (const Lattice::Ap& a : floor) bytes += sizeof(a) + a.cells.capacity() * sizeof(uint32_t);
    }
  }
  return bytes;
}

size_t WifiModel::NumStoredCells() const {
  size_t n = 0;
  for (const Floor& f : floors_) {
    for (const ApGrid& ap : f.aps) n += ap.cells.size();
  }
  return n;
}

const WifiModel::Lattice* WifiModel::LatticeOf(double step_m) const {
  if (!(step_m > 0.0) || !std::isfinite(step_m)) return nullptr;
  std::lock_guard<std::mutex> lock(lattices_->mu);
  for (const auto& l : lattices_->built) {
    if (l->step_m == step_m) return l.get();
  }
  if (static_cast<int>(lattices_->built.size()) >= kMaxLattices) return nullptr;
  auto lat = std::make_unique<Lattice>();
  lat->step_m = step_m;
  lat->floors.resize(floors_.size());
  for (size_t fi = 0; fi < floors_.size(); ++fi) {
    const Floor& f = floors_[fi];
    const double inv = 1.0 / f.cell;
    // Lattice point i's cell, as LookupPacked computes it from x = (i + 1/2) s.
    auto cell_of = [&](int i) { return static_cast<int>(((i + 0.5) * step_m) * inv); };
    const int lnx = static_cast<int>(std::ceil(f.nx * f.cell / step_m)) + 1;
    const int lny = static_cast<int>(std::ceil(f.ny * f.cell / step_m)) + 1;
    // The lattice indices in [0, n) whose cells lie in [lo, lo + count): a range, as
    // cell_of never decreases.
    auto range = [&](int n, int lo, int count, int32_t* first, int32_t* size) {
      int begin = n, end = 0;
      for (int i = 0; i < n; ++i) {
        const int c = cell_of(i);
        if (c >= lo && c < lo + count) {
          begin = std::min(begin, i);
          end = i + 1;
        }
      }
      *first = begin;
      *size = std::max(0, end - begin);
    };
    for (const ApGrid& g : f.aps) {
      Lattice::Ap a;
      range(lnx, g.i0, g.nx, &a.i0, &a.nx);
      range(lny, g.j0, g.ny, &a.j0, &a.ny);
      a.cells.assign(static_cast<size_t>(a.nx) * a.ny, 0);
      for (int j = 0; j < a.ny; ++j) {
        for (int i = 0; i < a.nx; ++i) {
          uint32_t v;
          if (Packed(g, cell_of(a.i0 + i), cell_of(a.j0 + j), &v)) {
            a.cells[static_cast<size_t>(j) * a.nx + i] = v;
          }
        }
      }
      lat->floors[fi].push_back(std::move(a));
    }
  }
  lattices_->built.push_back(std::move(lat));
  return lattices_->built.back().get();
}

bool WifiModel::operator==(const WifiModel& o) const {
  // Compares the serialised content (options, floors, grids).
  return Serialize() == o.Serialize();
}

// ---------------------------------------------------------------------------
std::string WifiModel::Serialize() const {
  Writer w;
  w.Bytes(std::string(kMagic, 4));
  w.U32(kFormatVersion);
  const WifiModelOptions& o = options_;
  w.F64(o.cell_size_m);
  w.F64(o.bandwidth_m);
  w.F64(o.cutoff_sigmas);
  w.F64(o.support_margin_m);
  w.I32(o.min_fingerprints_per_ap);
  w.I32(o.fresh_age_ms);
  w.I32(o.max_age_ms);
  w.F64(o.prior_p_heard);
  w.F64(o.prior_p_weight);
  w.F64(o.prior_mean_dbm);
  w.F64(o.prior_mean_weight);
  w.F64(o.prior_sigma_db);
  w.F64(o.prior_sigma_weight);
  w.F64(o.min_sigma_db);
  w.I64(o.max_cells_per_floor);
  w.U32(static_cast<uint32_t>(floors_.size()));
  for (const Floor& f : floors_) {
    w.I32(f.spec.ordinal);
    w.U32(static_cast<uint32_t>(f.spec.name.size()));
    w.Bytes(f.spec.name);
    w.F64(f.spec.width_m);
    w.F64(f.spec.height_m);
    w.F64(f.cell);
    w.U32(static_cast<uint32_t>(f.nx));
    w.U32(static_cast<uint32_t>(f.ny));
    for (uint16_t v : f.coverage) w.U16(v);
    w.U32(static_cast<uint32_t>(f.aps.size()));
    for (const ApGrid& ap : f.aps) {
      w.U64(ap.id);
      w.U32(static_cast<uint32_t>(ap.i0));
      w.U32(static_cast<uint32_t>(ap.j0));
      w.U32(static_cast<uint32_t>(ap.nx));
      w.U32(static_cast<uint32_t>(ap.ny));
      w.U32(static_cast<uint32_t>(ap.n_fingerprints));
      // Stored-tile bitmap over the tile box, then the stored tiles' cells.
      uint8_t byte = 0;
      for (size_t t = 0; t < ap.tile_offset.size(); ++t) {
        if (ap.tile_offset[t] >= 0) byte |= static_cast<uint8_t>(1u << (t % 8));
        if (t % 8 == 7 || t + 1 == ap.tile_offset.size()) {
          w.U8(byte);
          byte = 0;
        }
      }
      for (size_t t = 0; t < ap.tile_offset.size(); ++t) {
        if (ap.tile_offset[t] < 0) continue;
        for (int q = 0; q < kTileCells * kTileCells; ++q) {
          w.U32(ap.cells[ap.tile_offset[t] + q]);
        }
      }
    }
  }
  const uint64_t sum = Fnv1a(w.str().data(), w.str().size());
  w.U64(sum);
  return std::move(w.str());
}

// Deserialize's parts: one floor (its extent, coverage and APs) and one AP's grid, each
// checked against what came before it.
struct WifiModel::BlobReader {
  // Floor fi of *floors (whose floors before fi are read).
  static bool ReadFloor(Reader& r, const WifiModelOptions& o, uint32_t fi,
                        std::vector<Floor>* floors, std::string* why);
  static bool ReadAp(Reader& r, uint32_t nx, uint32_t ny, const ApGrid* prev, ApGrid* ap,
                     std::string* why);
};

bool WifiModel::BlobReader::ReadFloor(Reader& r, const WifiModelOptions& o, uint32_t fi,
                                      std::vector<Floor>* floors, std::string* why) {
  const std::string trunc = "wifi model blob truncated";
  std::string opt_why;
  Floor& f = (*floors)[fi];
  uint32_t name_len = 0;
  if (!r.I32(&f.spec.ordinal) || !r.U32(&name_len)) return Fail(why, trunc);
  if (name_len > kMaxNameBytes) return Fail(why, "wifi model blob: bad name");
  if (!r.Bytes(name_len, &f.spec.name) || !r.F64(&f.spec.width_m) ||
      !r.F64(&f.spec.height_m) || !r.F64(&f.cell)) {
    return Fail(why, trunc);
  }
  if (!FloorSpecValid(f.spec, &opt_why)) {
    return Fail(why, "wifi model blob: " + opt_why);
  }
  for (uint32_t g = 0; g < fi; ++g) {
    if ((*floors)[g].spec.ordinal == f.spec.ordinal) {
      return Fail(why, "wifi model blob: duplicate floor ordinal");
    }
  }
  if (f.cell != o.cell_size_m) {
    return Fail(why, "wifi model blob: floor cell size mismatch");
  }
  uint32_t nx = 0, ny = 0;
  if (!r.U32(&nx) || !r.U32(&ny)) return Fail(why, trunc);
  if (static_cast<int64_t>(nx) != CellsFor(f.spec.width_m, f.cell) ||
      static_cast<int64_t>(ny) != CellsFor(f.spec.height_m, f.cell)) {
    return Fail(why, "wifi model blob: grid size does not match extent");
  }
  const uint64_t n_cells = uint64_t{nx} * ny;
  if (n_cells > static_cast<uint64_t>(o.max_cells_per_floor)) {
    return Fail(why, "wifi model blob: floor grid too large");
  }
  if (r.left() < n_cells * 2) return Fail(why, trunc);
  f.nx = static_cast<int32_t>(nx);
  f.ny = static_cast<int32_t>(ny);
  f.coverage.resize(n_cells);
  for (uint64_t q = 0; q < n_cells; ++q) r.U16(&f.coverage[q]);
  uint32_t n_aps = 0;
  if (!r.U32(&n_aps)) return Fail(why, trunc);
  // Each AP needs at least 28 bytes of header and 4 per cell.
  if (uint64_t{n_aps} * 32 > r.left()) return Fail(why, trunc);
  f.aps.resize(n_aps);
  for (uint32_t a = 0; a < n_aps; ++a) {
    if (!ReadAp(r, nx, ny, a > 0 ? &f.aps[a - 1] : nullptr, &f.aps[a], why)) return false;
  }
  return true;
}

bool WifiModel::BlobReader::ReadAp(Reader& r, uint32_t nx, uint32_t ny, const ApGrid* prev,
                                   ApGrid* ap, std::string* why) {
  const std::string trunc = "wifi model blob truncated";
  uint32_t i0, j0, anx, any, nfp;
  if (!r.U64(&ap->id) || !r.U32(&i0) || !r.U32(&j0) || !r.U32(&anx) ||
      !r.U32(&any) || !r.U32(&nfp)) {
    return Fail(why, trunc);
  }
  if (prev != nullptr && ap->id <= prev->id) {
    return Fail(why, "wifi model blob: AP ids not sorted and unique");
  }
  if (anx == 0 || any == 0 || i0 >= nx || j0 >= ny || anx > nx - i0 ||
      any > ny - j0) {
    return Fail(why, "wifi model blob: AP box outside the grid");
  }
  if (nfp == 0 || nfp > (1u << 30)) {
    return Fail(why, "wifi model blob: bad AP fingerprint count");
  }
  ap->i0 = static_cast<int32_t>(i0);
  ap->j0 = static_cast<int32_t>(j0);
  ap->nx = static_cast<int32_t>(anx);
  ap->ny = static_cast<int32_t>(any);
  ap->n_fingerprints = static_cast<int32_t>(nfp);
  constexpr int T = kTileCells;
  ap->t0 = ap->i0 / T;
  ap->u0 = ap->j0 / T;
  ap->tnx = (ap->i0 + ap->nx - 1) / T - ap->t0 + 1;
  ap->tny = (ap->j0 + ap->ny - 1) / T - ap->u0 + 1;
  const size_t n_tiles = static_cast<size_t>(ap->tnx) * ap->tny;
  const size_t bitmap_bytes = (n_tiles + 7) / 8;
  if (r.left() < bitmap_bytes) return Fail(why, trunc);
  ap->tile_offset.assign(n_tiles, -1);
  size_t stored = 0;
  for (size_t b = 0; b < bitmap_bytes; ++b) {
    uint8_t byte = 0;
    r.U8(&byte);
    for (int k = 0; k < 8; ++k) {
      const size_t t = b * 8 + k;
      if (!(byte & (1u << k))) continue;
      if (t >= n_tiles) {
        return Fail(why, "wifi model blob: tile bitmap padding set");
      }
      ap->tile_offset[t] = static_cast<int32_t>(stored * T * T);
      ++stored;
    }
  }
  if (stored == 0) return Fail(why, "wifi model blob: AP without tiles");
  const uint64_t n = uint64_t{stored} * T * T;
  if (r.left() < n * 4) return Fail(why, trunc);
  ap->cells.resize(n);
  for (uint64_t q = 0; q < n; ++q) {
    r.U32(&ap->cells[q]);
    if (!PackedValid(ap->cells[q])) {
      return Fail(why, "wifi model blob: cell value out of range");
    }
  }
  return true;
}

bool WifiModel::Deserialize(const std::string& blob, WifiModel* model,
                            std::string* why) {
  if (model == nullptr) return Fail(why, "null model");
  if (blob.size() < 4 + 4 + 8) return Fail(why, "wifi model blob too short");
  if (std::memcmp(blob.data(), kMagic, 4) != 0) {
    return Fail(why, "not a wifi model blob (bad magic)");
  }
  const size_t body = blob.size() - 8;
  {
    Reader tail(blob.data() + body, 8);
    uint64_t sum = 0;
    tail.U64(&sum);
    if (sum != Fnv1a(blob.data(), body)) {
      return Fail(why, "wifi model blob checksum mismatch (corrupted)");
    }
  }
  Reader r(blob.data() + 4, body - 4);
  const std::string trunc = "wifi model blob truncated";
  uint32_t version = 0;
  if (!r.U32(&version)) return Fail(why, trunc);
  if (version != kFormatVersion) {
    return Fail(why, "unsupported wifi model format version " +
                         std::to_string(version));
  }
  WifiModel m;
  WifiModelOptions& o = m.options_;
  if (!r.F64(&o.cell_size_m) || !r.F64(&o.bandwidth_m) ||
      !r.F64(&o.cutoff_sigmas) || !r.F64(&o.support_margin_m) ||
      !r.I32(&o.min_fingerprints_per_ap) || !r.I32(&o.fresh_age_ms) ||
      !r.I32(&o.max_age_ms) || !r.F64(&o.prior_p_heard) ||
      !r.F64(&o.prior_p_weight) || !r.F64(&o.prior_mean_dbm) ||
      !r.F64(&o.prior_mean_weight) || !r.F64(&o.prior_sigma_db) ||
      !r.F64(&o.prior_sigma_weight) || !r.F64(&o.min_sigma_db) ||
      !r.I64(&o.max_cells_per_floor)) {
    return Fail(why, trunc);
  }
  std::string opt_why;
  if (!o.IsValid(&opt_why)) return Fail(why, "wifi model blob: " + opt_why);
  uint32_t n_floors = 0;
  if (!r.U32(&n_floors)) return Fail(why, trunc);
  if (n_floors == 0 || n_floors > kMaxFloors) {
    return Fail(why, "wifi model blob: bad floor count");
  }
  m.floors_.resize(n_floors);
  for (uint32_t fi = 0; fi < n_floors; ++fi) {
    if (!BlobReader::ReadFloor(r, o, fi, &m.floors_, why)) return false;
  }
  if (r.left() != 0) return Fail(why, "wifi model blob has trailing bytes");
  m.BuildIndexes();
  *model = std::move(m);
  return true;
}

}  // namespace xins::engine
