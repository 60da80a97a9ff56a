// WiFi / iBeacon heat-map model (XINS "X Signals and Landmark Detection":
// "We employ a slightly revised signal heat map approach").
//
// Built once per published map version from survey fingerprints; immutable
// afterwards and safe to share between sessions (all methods const).
//
// Grid. Per floor, a regular grid of square cells of side c
// (options.cell_size_m, default 1 m) covering [0, W] x [0, H]; cell (i, j)
// has its centre at ((i + 1/2) c, (j + 1/2) c), nx = ceil(W / c),
// ny = ceil(H / c).
//
// Kernel. Each fingerprint k at p_k with position sigma s_k spreads over the
// grid with a Gaussian kernel
//   K_k(q) = exp(-|q - p_k|^2 / (2 h_k^2)),  h_k^2 = h^2 + s_k^2,
// h = options.bandwidth_m (default 3 m: about the spacing of scans on a walk
// at ~1 m/s and a scan every ~2 s, and the 2-4 m scale of indoor shadowing),
// truncated at options.cutoff_sigmas * h_k.
//
// Staleness. An entry of age a (scan time - last seen) gets the weight
//   s(a) = 1 for a <= fresh_age_ms, falling linearly to 0 at max_age_ms,
// and 0 beyond. A fingerprint with weight s for AP a counts s towards "heard
// a" and (1 - s) towards "not heard": Android returns an AP that the last
// scan did not see with its old last-seen time, so a stale entry mostly
// means "not heard here" (and its RSSI was measured elsewhere on the walk).
//
// Per floor and AP a, at cell q (Nadaraya-Watson kernel regression):
//   W(q)   = sum_k K_k(q)                      all fingerprints of the floor
//   Wh(q)  = sum_k s_ka K_k(q)                 those that heard a
//   p_heard(q) = (Wh + alpha p0) / (W + alpha)          (prior p0, weight
//   alpha) mean(q)    = (sum_k s K r_k + beta m0) / (Wh + beta) (prior m0,
//   weight beta) var(q)     = (sum_k s K (r_k - mean)^2 + gamma s0^2) / (Wh +
//   gamma) sigma(q)   = max(min_sigma_db, sqrt(var))
// (the weighted residual variance shrunk towards the prior spread s0 with
// gamma pseudo-observations, so that a cell backed by one scan is not given
// a spread of 0).
//
// Support and memory. An AP is kept on a floor only if at least
// min_fingerprints_per_ap fingerprints of that floor heard it (s > 0). Its
// grid is stored only over its support: the bounding box of those
// fingerprints grown by support_margin_m (default: the kernel cutoff radius)
// and clipped to the floor. Within the box, only the 8 x 8-cell tiles
// (aligned to the floor's tile grid) where Wh > 0 somewhere are stored. Where
// Wh = 0 the formulas above reduce to
//   p_heard(q) = alpha p0 / (W(q) + alpha),  mean = m0,  sigma = s0,
// which is what Lookup returns outside the stored tiles (no loss).
// A cell is packed into 32 bits: mean in 0.5 dB steps over [-128, -0.5] dBm
// (8 bits), sigma in 0.25 dB steps (8 bits), p_heard in 1/65535 steps
// (16 bits). The per-floor coverage W(q) is stored as uint16 in 1/256 steps.
// MemoryBytes() reports the total.
//
// Serialisation. Serialize() writes a little-endian blob: magic "XWFM",
// format version, the build options, the floors and their AP grids, and a
// trailing FNV-1a 64 checksum. Deserialize() validates everything (magic,
// version, checksum, every size against the bytes left, every quantised
// value against its range, ids sorted and unique, boxes inside the grid) and
// refuses a bad blob with a reason; it never crashes or over-allocates.
#ifndef XINS_ENGINE_X_WIFI_MODEL_H_
#define XINS_ENGINE_X_WIFI_MODEL_H_

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "xins/engine/x/wifi_types.h"

namespace xins::engine {

struct WifiFloorSpec {
  int32_t ordinal = 0;  // B1 = -1, F1 = 0, ...
  std::string name;     // "F1"; at most 255 bytes.
  double width_m = 0.0;
  double height_m = 0.0;
};

struct WifiModelOptions {
  double cell_size_m = 1.0;    // c, in (0, 1] ("1 m or finer").
  double bandwidth_m = 3.0;    // h.
  double cutoff_sigmas = 3.0;  // Kernel truncation, in units of h_k.
  // Support box margin; < 0 means cutoff_sigmas * bandwidth_m.
  double support_margin_m = -1.0;
  int32_t min_fingerprints_per_ap = 3;
  int32_t fresh_age_ms = 2000;
  int32_t max_age_ms = 5000;
  double prior_p_heard = 0.05;      // p0.
  double prior_p_weight = 0.5;      // alpha (kernel-weight units).
  double prior_mean_dbm = -95.0;    // m0.
  double prior_mean_weight = 0.05;  // beta.
  double prior_sigma_db = 8.0;      // s0.
  double prior_sigma_weight = 1.0;  // gamma.
  double min_sigma_db = 3.0;
  // Refuse floors bigger than this many cells (memory guard).
  int64_t max_cells_per_floor = int64_t{16} << 20;

  bool IsValid(std::string* why) const;
};

class WifiModel {
 public:
  // Decoded values of one cell.
  struct Cell {
    float mean_dbm = 0.0f;
    float sigma_db = 0.0f;
    float p_heard = 0.0f;
  };

  WifiModel() = default;

  // Builds the model. Fingerprints refer to floors by index into `floors`.
  // Refuses (false + why) invalid options or floors, fingerprints with a
  // floor index out of range, non-finite values, or positions more than
  // 1 m outside their floor's [0, W] x [0, H].
  static bool Build(const std::vector<WifiFloorSpec>& floors,
                    const std::vector<Fingerprint>& fingerprints,
                    const WifiModelOptions& options, WifiModel* model,
                    std::string* why);

  std::string Serialize() const;
  static bool Deserialize(const std::string& blob, WifiModel* model,
                          std::string* why);

  const WifiModelOptions& options() const { return options_; }
  int num_floors() const { return static_cast<int>(floors_.size()); }
  const WifiFloorSpec& floor_spec(int floor) const {
    return floors_[floor].spec;
  }
  // Index of the floor with that ordinal / name, or -1.
  int FloorIndexOfOrdinal(int32_t ordinal) const;
  int FloorIndexOfName(const std::string& name) const;

  int grid_nx(int floor) const { return floors_[floor].nx; }
  int grid_ny(int floor) const { return floors_[floor].ny; }
  double cell_size(int floor) const { return floors_[floor].cell; }

  int num_aps(int floor) const {
    return static_cast<int>(floors_[floor].aps.size());
  }
  // Index of AP `id` on `floor`, or -1.
  int FindAp(int floor, ApId id) const;
  // Whether any floor models `id`.
  bool IsKnownAp(ApId id) const;
  int num_known_aps() const { return static_cast<int>(all_ids_.size()); }

  // Value of AP `ap` of `floor` at (x, y) (nearest cell, or bilinear between
  // the four nearest cell centres). Returns whether (x, y) lies in the AP's
  // support; outside it *cell holds the outside-support values above.
  bool Lookup(int floor, int ap, double x, double y, bool bilinear,
              Cell* cell) const;
  // Lookup's nearest-cell case without decoding: the packed cell if stored
  // (the likelihood's hot path turns its fields into logs by table).
  // Inline: it is the innermost call of every likelihood.
  bool LookupPacked(int floor, int ap, double x, double y, uint32_t* packed) const {
    return LookupPackedAtCell(floor, ap, CellIndex(floor, x), CellIndex(floor, y), packed);
  }
  // LookupPacked in two steps, so that a batch finds each point's cell once for all APs:
  // CellIndex is the floor's cell index of coordinate x (or y), x / cell rounded down, -1 when
  // negative, not finite or beyond 2^30 cells; LookupPackedAtCell the AP's packed cell there if
  // its support box holds it and it is stored.
  int CellIndex(int floor, double x) const {
    const double v = x * (1.0 / floors_[floor].cell);
    return v >= 0.0 && v < 1073741824.0 ? static_cast<int>(v) : -1;
  }
  bool LookupPackedAtCell(int floor, int ap, int i, int j, uint32_t* packed) const {
    const ApGrid& g = floors_[floor].aps[ap];
    return InSupportBox(g, i, j) && Packed(g, i, j, packed);
  }
  // LookupPackedAtCell at n cells (i[k], j[k]) of one AP, the grid found once: out[k] the packed
  // cell, 0 where none is stored.
  void LookupPackedAtCells(int floor, int ap, size_t n, const int* __restrict i,
                           const int* __restrict j, uint32_t* __restrict out) const {
    const ApGrid& g = floors_[floor].aps[ap];
    for (size_t k = 0; k < n; ++k) {
      uint32_t v;
      out[k] = InSupportBox(g, i[k], j[k]) && Packed(g, i[k], j[k], &v) ? v : 0u;
    }
  }
  // A packed cell's fields: mean in 0.5 dB steps from -128 dBm (bits 0-7),
  // sigma in 0.25 dB steps (bits 8-15), p_heard in 1/65535 steps (bits 16-31).
  static Cell Decode(uint32_t v) {
    Cell c;
    c.mean_dbm = static_cast<float>(v & 0xff) * 0.5f - 128.0f;
    c.sigma_db = static_cast<float>((v >> 8) & 0xff) * 0.25f;
    c.p_heard = static_cast<float>(v >> 16) * (1.0f / 65535.0f);
    return c;
  }
  // Survey kernel weight W(q) at (x, y) (nearest cell; 0 off the grid).
  double CoverageAt(int floor, double x, double y) const;
  // p_heard outside any support, alpha p0 / (W + alpha), at (x, y).
  double OutsideSupportPHeard(int floor, double x, double y) const;

  // Missed-AP penalties (wifi_likelihood.h, the "not heard" terms). AP a is
  // expected at cell q when its cell there is stored with p_heard >=
  // kExpectedPHeard and mean >= kExpectedMeanDbm; a scan that does not hear
  // it there pays MissLog = log max(1 - p_heard, kMissedMinProb).
  // MissedLogAt(x, y) is the sum of MissLog over every AP expected at the
  // cell holding (x, y) (0 off the grid), precomputed per cell, so that a
  // likelihood adds MissedLogAt minus the MissLog of the APs the scan heard:
  // O(heard APs) per point instead of a lookup per expected AP.
  double MissedLogAt(int floor, double x, double y) const;
  // The penalty of one looked-up cell (0 unless stored and expected).
  static double MissLog(const Cell& cell, bool stored) {
    return stored && IsExpected(cell) ? MissPenalty(cell.p_heard) : 0.0;
  }
  // Whether a stored cell expects its AP to be heard.
  static bool IsExpected(const Cell& cell) {
    return cell.p_heard >= kExpectedPHeard && cell.mean_dbm >= kExpectedMeanDbm;
  }
  // log max(1 - p_heard, kMissedMinProb): MissLog of an expected AP.
  static double MissPenalty(float p_heard) {
    const double q = 1.0 - static_cast<double>(p_heard);
    return q > kMissedMinProb ? std::log(q) : std::log(kMissedMinProb);
  }
  static constexpr int kTileCells = 8;
  static constexpr float kExpectedPHeard = 0.5f;
  static constexpr float kExpectedMeanDbm = -80.0f;
  static constexpr double kMissedMinProb = 0.05;

  // The packed cells of every AP at the points ((i + 1/2) s, (j + 1/2) s) of
  // a regular lattice of step s over a floor (the WiFi search's coarse grids,
  // wifi_locate.h), dense per AP over the lattice points inside its support
  // box: cells[(j - j0) * nx + (i - i0)], 0 where that cell is not stored (a
  // stored cell's sigma code is >= 1, checked on load, so it is never 0). The same
  // values LookupPacked gives at those points, read from a few contiguous
  // bytes per AP instead of a tile each (the search's cache misses).
  struct Lattice {
    struct Ap {
      int32_t i0 = 0, j0 = 0, nx = 0, ny = 0;
      std::vector<uint32_t> cells;
    };
    double step_m = 0.0;
    std::vector<std::vector<Ap>> floors;  // [floor][ap]
    // The packed cell of `ap` at lattice point (i, j), 0 if none.
    uint32_t At(int floor, int ap, int i, int j) const { return At(floors[floor][ap], i, j); }
    // At for n points (i[k], j[k]) of one AP, the AP found once.
    void AtMany(int floor, int ap, size_t n, const int* __restrict i, const int* __restrict j,
                uint32_t* __restrict out) const {
      const Ap& a = floors[floor][ap];
      for (size_t k = 0; k < n; ++k) out[k] = At(a, i[k], j[k]);
    }
    static uint32_t At(const Ap& a, int i, int j) {
      const unsigned di = static_cast<unsigned>(i - a.i0), dj = static_cast<unsigned>(j - a.j0);
      if (di >= static_cast<unsigned>(a.nx) || dj >= static_cast<unsigned>(a.ny)) return 0;
      return a.cells[static_cast<size_t>(dj) * a.nx + di];
    }
  };
  // The lattice of step s (> 0), built on first use and kept with the model
  // (thread-safe; a few steps at most: nullptr after kMaxLattices distinct
  // ones, and callers fall back to LookupPacked).
  const Lattice* LatticeOf(double step_m) const;
  static constexpr int kMaxLattices = 4;

  // Bytes held (grids, coverage, indexes, the lattices built so far).
  size_t MemoryBytes() const;
  size_t NumStoredCells() const;

  bool operator==(const WifiModel& other) const;
  bool operator!=(const WifiModel& other) const { return !(*this == other); }

 private:
  struct ApGrid {
    ApId id = 0;
    int32_t i0 = 0, j0 = 0, nx = 0, ny = 0;  // Support box, in cells.
    int32_t n_fingerprints = 0;
    // Tile box covering the cell box, in tiles of the floor's tile grid.
    int32_t t0 = 0, u0 = 0, tnx = 0, tny = 0;
    // Per tile of the tile box: offset of its 64 cells in `cells`, or -1.
    std::vector<int32_t> tile_offset;
    // Stored tiles, kTileCells^2 packed cells each, row-major in the tile.
    std::vector<uint32_t> cells;
  };
  struct Floor {
    WifiFloorSpec spec;
    double cell = 1.0;
    int32_t nx = 0, ny = 0;
    std::vector<uint16_t> coverage;  // W in 1/256 steps.
    std::vector<ApGrid> aps;         // Sorted by id, unique.
    // Derived (not serialised): MissedLogAt per cell, row-major.
    std::vector<float> missed_log;
  };

  struct Builder;     // Build's stages (wifi_model.cc).
  struct BlobReader;  // Deserialize's (wifi_model.cc).
  void BuildIndexes();
  // Whether absolute cell (i, j) is in the AP's support box.
  static bool InSupportBox(const ApGrid& g, int i, int j) {
    return i >= 0 && j >= 0 && static_cast<unsigned>(i - g.i0) < static_cast<unsigned>(g.nx) &&
           static_cast<unsigned>(j - g.j0) < static_cast<unsigned>(g.ny);
  }
  // Packed value of absolute cell (i, j) of `ap` if stored (caller checks
  // that (i, j) is in the AP's cell box).
  static bool Packed(const ApGrid& ap, int i, int j, uint32_t* value) {
    // i, j >= 0 here: as unsigned, / and % by the power of 2 are a shift and a mask.
    constexpr unsigned T = kTileCells;
    const unsigned ui = static_cast<unsigned>(i), uj = static_cast<unsigned>(j);
    const int32_t off =
        ap.tile_offset[static_cast<size_t>(static_cast<int>(uj / T) - ap.u0) * ap.tnx +
                       (static_cast<int>(ui / T) - ap.t0)];
    if (off < 0) return false;
    *value = ap.cells[off + (uj % T) * T + (ui % T)];
    return true;
  }

  WifiModelOptions options_;
  std::vector<Floor> floors_;
  std::vector<ApId> all_ids_;  // Sorted union over floors (derived).
  // LatticeOf's lattices (derived, not serialised); shared by copies of the
  // model, whose content is the same.
  struct Lattices {
    std::mutex mu;
    std::vector<std::unique_ptr<Lattice>> built;
  };
  std::shared_ptr<Lattices> lattices_ = std::make_shared<Lattices>();
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_X_WIFI_MODEL_H_
