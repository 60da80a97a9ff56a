#include "xins/engine/state_io.h"

#include <cstring>

namespace xins::engine {

void StateWriter::U32(uint32_t v) {
  for (int i = 0; i < 4; ++i) out_.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

void StateWriter::U64(uint64_t v) {
  for (int i = 0; i < 8; ++i) out_.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

void StateWriter::F64(double v) {
  uint64_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  U64(bits);
}

void StateWriter::Tag(const char (&tag)[5]) { out_.append(tag, 4); }

void StateWriter::F64Array(const double* v, size_t n) {
  out_.reserve(out_.size() + 8 * n);
  for (size_t i = 0; i < n; ++i) F64(v[i]);
}

void StateWriter::I32Array(const int32_t* v, size_t n) {
  out_.reserve(out_.size() + 4 * n);
  for (size_t i = 0; i < n; ++i) I32(v[i]);
}

void StateWriter::F64Vector(const std::vector<double>& v) {
  U32(static_cast<uint32_t>(v.size()));
  F64Array(v.data(), v.size());
}

bool StateReader::Fail(const std::string& why) {
  if (!failed_) {
    failed_ = true;
    error_ = std::string(section_) + ": " + why + " (at byte " + std::to_string(pos_) + " of " +
             std::to_string(bytes_.size()) + ")";
  }
  return false;
}

const unsigned char* StateReader::Take(size_t n) {
  if (failed_) return nullptr;
  if (n > remaining()) {
    Fail("truncated: " + std::to_string(n) + " more bytes needed, " + std::to_string(remaining()) +
         " left");
    return nullptr;
  }
  const unsigned char* p = reinterpret_cast<const unsigned char*>(bytes_.data()) + pos_;
  pos_ += n;
  return p;
}

bool StateReader::Truncated(size_t n, size_t elem_bytes) {
  return Fail("truncated: " + std::to_string(n) + " values need " + std::to_string(n * elem_bytes) +
              " bytes, " + std::to_string(remaining()) + " left");
}

bool StateReader::U8(uint8_t* v) {
  const unsigned char* p = Take(1);
  if (p == nullptr) return false;
  *v = p[0];
  return true;
}

bool StateReader::Bool(bool* v) {
  uint8_t b;
  if (!U8(&b)) return false;
  if (b > 1) return Fail("a boolean is neither 0 nor 1");
  *v = b == 1;
  return true;
}

bool StateReader::U32(uint32_t* v) {
  const unsigned char* p = Take(4);
  if (p == nullptr) return false;
  uint32_t x = 0;
  for (int i = 0; i < 4; ++i) x |= static_cast<uint32_t>(p[i]) << (8 * i);
  *v = x;
  return true;
}

bool StateReader::I32(int32_t* v) {
  uint32_t x;
  if (!U32(&x)) return false;
  *v = static_cast<int32_t>(x);
  return true;
}

bool StateReader::U64(uint64_t* v) {
  const unsigned char* p = Take(8);
  if (p == nullptr) return false;
  uint64_t x = 0;
  for (int i = 0; i < 8; ++i) x |= static_cast<uint64_t>(p[i]) << (8 * i);
  *v = x;
  return true;
}

bool StateReader::I64(int64_t* v) {
  uint64_t x;
  if (!U64(&x)) return false;
  *v = static_cast<int64_t>(x);
  return true;
}

bool StateReader::F64(double* v) {
  uint64_t bits;
  if (!U64(&bits)) return false;
  std::memcpy(v, &bits, sizeof bits);
  return true;
}

bool StateReader::Tag(const char (&tag)[5], const char* section) {
  if (failed_) return false;
  const size_t at = pos_;
  const unsigned char* p = Take(4);
  if (p == nullptr) return false;
  if (std::memcmp(p, tag, 4) != 0) {
    pos_ = at;
    return Fail(std::string("the ") + section + " section does not start here");
  }
  section_ = section;
  return true;
}

bool StateReader::Count(size_t elem_bytes, size_t max_count, size_t* n) {
  uint32_t count;
  if (!U32(&count)) return false;
  if (count > max_count) {
    return Fail("a count of " + std::to_string(count) + " is over the limit of " +
                std::to_string(max_count));
  }
  if (elem_bytes > 0 && count > remaining() / elem_bytes) {
    return Fail("truncated: a count of " + std::to_string(count) + " needs " +
                std::to_string(count * elem_bytes) + " bytes, " + std::to_string(remaining()) +
                " left");
  }
  *n = count;
  return true;
}

bool StateReader::F64Array(size_t n, std::vector<double>* v) {
  if (failed_) return false;
  if (n > remaining() / 8) return Truncated(n, 8);
  v->resize(n);
  for (size_t i = 0; i < n; ++i) F64(&(*v)[i]);
  return true;
}

bool StateReader::I32Array(size_t n, std::vector<int32_t>* v) {
  if (failed_) return false;
  if (n > remaining() / 4) return Truncated(n, 4);
  v->resize(n);
  for (size_t i = 0; i < n; ++i) I32(&(*v)[i]);
  return true;
}

bool StateReader::F64Vector(std::vector<double>* v) {
  size_t n;
  return Count(8, UINT32_MAX, &n) && F64Array(n, v);
}

}  // namespace xins::engine
