// A tiny binary writer and reader for the engine's resumable state (SessionEngine::SaveState,
// fusion/session.h): plain values appended little-endian, whatever the host's byte order.
//
//   - Integers are written in their fixed width (u8, u32, i32, u64, i64), bool as one byte
//     (0 or 1), doubles as the 8 bytes of their IEEE-754 bits (exact: NaN payloads, -0.0).
//   - An array is written without its length when the reader knows it (one count for several
//     parallel arrays), a vector with its length first (u32).
//   - A section starts with a 4-character tag, so that a stream read out of step fails at the
//     next section with a message naming it instead of reading garbage.
//
// The reader fails cleanly: a read past the end, a count larger than the bytes left could hold,
// a bool that is neither 0 nor 1 or a wrong tag makes it fail. It then never reads again
// (every later call returns false and leaves its output alone), and error() says what and where
// (the section and the byte offset). It never allocates more than the remaining bytes allow.
// Components' LoadState may call Fail for values that do not fit (a floor index out of range).
#ifndef XINS_ENGINE_STATE_IO_H_
#define XINS_ENGINE_STATE_IO_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace xins::engine {

class StateWriter {
 public:
  void U8(uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void Bool(bool v) { U8(v ? 1 : 0); }
  void U32(uint32_t v);
  void I32(int32_t v) { U32(static_cast<uint32_t>(v)); }
  void U64(uint64_t v);
  void I64(int64_t v) { U64(static_cast<uint64_t>(v)); }
  void F64(double v);
  // A section's tag: exactly 4 characters.
  void Tag(const char (&tag)[5]);
  // n values, without their count.
  void F64Array(const double* v, size_t n);
  void I32Array(const int32_t* v, size_t n);
  // A count (u32) and the values.
  void F64Vector(const std::vector<double>& v);

  const std::string& bytes() const { return out_; }
  std::string Release() { return std::move(out_); }

 private:
  std::string out_;
};

class StateReader {
 public:
  explicit StateReader(std::string_view bytes) : bytes_(bytes) {}

  bool U8(uint8_t* v);
  bool Bool(bool* v);
  bool U32(uint32_t* v);
  bool I32(int32_t* v);
  bool U64(uint64_t* v);
  bool I64(int64_t* v);
  bool F64(double* v);
  // Reads a tag and fails unless it is `tag`; from then on errors name `section`.
  bool Tag(const char (&tag)[5], const char* section);
  // n values into *v (resized to n, after checking that the bytes are there).
  bool F64Array(size_t n, std::vector<double>* v);
  bool I32Array(size_t n, std::vector<int32_t>* v);
  // A count and the values (F64Vector's format).
  bool F64Vector(std::vector<double>* v);
  // A count (u32) of elements of elem_bytes each, at most max_count; fails if the bytes left
  // cannot hold that many.
  bool Count(size_t elem_bytes, size_t max_count, size_t* n);

  // Records why the state does not fit (the first reason is kept) and returns false.
  bool Fail(const std::string& why);
  bool ok() const { return !failed_; }
  const std::string& error() const { return error_; }
  size_t offset() const { return pos_; }
  size_t remaining() const { return bytes_.size() - pos_; }
  bool AtEnd() const { return pos_ == bytes_.size(); }

 private:
  // The next n bytes, or nullptr (and the reader failed) when fewer are left.
  const unsigned char* Take(size_t n);
  bool Truncated(size_t n, size_t elem_bytes);

  std::string_view bytes_;
  size_t pos_ = 0;
  bool failed_ = false;
  std::string error_;
  const char* section_ = "header";
};

}  // namespace xins::engine

#endif  // XINS_ENGINE_STATE_IO_H_
