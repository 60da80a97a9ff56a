#include "xins/engine/x/wifi_types.h"

#include <cstdint>
#include <string>
#include <string_view>

namespace xins::engine {
namespace {

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

constexpr uint64_t kFnvOffset = 1469598103934665603ull;
constexpr uint64_t kFnvPrime = 1099511628211ull;

uint64_t FnvByte(uint64_t h, uint8_t b) { return (h ^ b) * kFnvPrime; }

}  // namespace

bool ParseMac(std::string_view mac, ApId* id) {
  if (mac.size() != 17) return false;
  uint64_t value = 0;
  for (int k = 0; k < 6; ++k) {
    const int hi = HexValue(mac[3 * k]);
    const int lo = HexValue(mac[3 * k + 1]);
    if (hi < 0 || lo < 0) return false;
    if (k < 5 && mac[3 * k + 2] != ':' && mac[3 * k + 2] != '-') return false;
    value = (value << 8) | static_cast<uint64_t>(hi * 16 + lo);
  }
  if (id != nullptr) *id = value;
  return true;
}

std::string FormatMac(ApId id) {
  static const char kHex[] = "0123456789abcdef";
  std::string out;
  if (IsBeaconId(id)) {
    out = "beacon:";
    for (int shift = 60; shift >= 0; shift -= 4)
      out += kHex[(id >> shift) & 15];
    return out;
  }
  for (int k = 5; k >= 0; --k) {
    const int byte = static_cast<int>((id >> (8 * k)) & 0xff);
    out += kHex[byte >> 4];
    out += kHex[byte & 15];
    if (k > 0) out += ':';
  }
  return out;
}

ApId BeaconId(std::string_view uuid, uint32_t major, uint32_t minor, std::string_view mac) {
  uint64_t h = kFnvOffset;
  for (char c : uuid) {
    const int v = HexValue(c);
    if (v < 0) continue;  // Drop '-', braces, spaces.
    h = FnvByte(h, static_cast<uint8_t>("0123456789abcdef"[v]));
  }
  h = FnvByte(h, '/');
  for (int k = 0; k < 4; ++k) h = FnvByte(h, (major >> (8 * k)) & 0xff);
  for (int k = 0; k < 4; ++k) h = FnvByte(h, (minor >> (8 * k)) & 0xff);
  ApId advertiser = 0;
  if (ParseMac(mac, &advertiser)) {
    h = FnvByte(h, '@');
    for (int k = 0; k < 6; ++k) h = FnvByte(h, (advertiser >> (8 * k)) & 0xff);
  }
  return kBeaconIdBit | (h & ~kBeaconIdBit);
}

}  // namespace xins::engine
