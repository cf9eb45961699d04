#pragma once
// Binary state streams for checkpoints. Every stateful object writes its fields in a fixed order;
// doubles are stored bit for bit so a resumed run continues exactly.
//
// A checkpointed type lists its fields once, in one template that both directions walk:
//   template <class Self, class V> static void state_fields(Self& s, V& v) { v(s.a_, s.b_, s.c_); }
//   void save_state(StateWriter& w) const { w.section("name", kVersion); state_fields(*this, w); }
//   void load_state(StateReader& r) { r.section("name", kVersion); state_fields(*this, r); }
// (Self is the type or its const, so the one list serves save and load.) Each field is written as
// follows: a std::vector of bytewise elements as its size and raw bytes, an object with
// save_state / load_state through those, anything else bytewise as its raw bytes. Bytewise structs
// must have no implicit padding (its bytes would be whatever memory held, so a resumed run's
// checkpoint would differ from the uninterrupted run's): pad explicitly and static_assert the size.
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "vec.h"

namespace tw {

// Types stored as raw bytes: trivially copyable ones, and plain aggregates of Eigen fixed-size
// vectors (Eigen declares copy constructors, so they are not formally trivially copyable, but
// their representation is their packed doubles).
template <class T>
inline constexpr bool is_bytewise_v = std::is_trivially_copyable_v<T> || std::is_standard_layout_v<T>;

class StateWriter;
class StateReader;

namespace state_io_detail {
template <class T>
struct is_vector : std::false_type {};
template <class T, class A>
struct is_vector<std::vector<T, A>> : std::true_type {};
template <class T>
concept saves_itself = requires(const T& x, StateWriter& w) { x.save_state(w); };
template <class T>
concept loads_itself = requires(T& x, StateReader& r) { x.load_state(r); };
}  // namespace state_io_detail

class StateWriter {
 public:
  void bytes(const void* p, size_t n) {
    auto* c = static_cast<const char*>(p);
    buf_.insert(buf_.end(), c, c + n);
  }
  template <class T>
  void put(const T& v) {
    static_assert(is_bytewise_v<T>);
    bytes(&v, sizeof(T));
  }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    static_assert(is_bytewise_v<T>);
    put<uint64_t>(v.size());
    if (!v.empty()) bytes(v.data(), v.size() * sizeof(T));
  }
  void put_string(const std::string& s) {
    put<uint64_t>(s.size());
    bytes(s.data(), s.size());
  }
  // A tag guards against reading a checkpoint written by a different scene layout.
  void tag(const char* name) { put_string(name); }
  // A tag and the version of the field list that follows it.
  void section(const char* name, uint32_t version) {
    tag(name);
    put(version);
  }
  // Writes each field in turn (see the top of this file for how each kind is written).
  template <class... T>
  void operator()(const T&... fields) {
    (field(fields), ...);
  }
  template <class T>
  void field(const T& x) {
    if constexpr (state_io_detail::is_vector<T>::value) put_vector(x);
    else if constexpr (state_io_detail::saves_itself<T>) x.save_state(*this);
    else put(x);
  }
  const std::vector<char>& data() const { return buf_; }

 private:
  std::vector<char> buf_;
};

class StateReader {
 public:
  StateReader(const char* p, size_t n) : p_(p), n_(n) {}
  void bytes(void* out, size_t n) {
    if (pos_ + n > n_) throw std::runtime_error("checkpoint is truncated");
    std::memcpy(out, p_ + pos_, n);
    pos_ += n;
  }
  template <class T>
  T get() {
    T v;
    bytes(&v, sizeof(T));
    return v;
  }
  template <class T>
  void get_vector(std::vector<T>& v) {
    auto n = get<uint64_t>();
    if (n > (n_ - pos_) / (sizeof(T) ? sizeof(T) : 1)) throw std::runtime_error("checkpoint is corrupt");
    v.resize(n);
    if (n) bytes(v.data(), n * sizeof(T));
  }
  std::string get_string() {
    auto n = get<uint64_t>();
    if (n > n_ - pos_) throw std::runtime_error("checkpoint is corrupt");
    std::string s(p_ + pos_, n);
    pos_ += n;
    return s;
  }
  void expect_tag(const char* name) {
    auto s = get_string();
    if (s != name)
      throw std::runtime_error("checkpoint does not match the scene: expected section '" +
                               std::string(name) + "', found '" + s + "'");
  }
  // Reads a section written by StateWriter::section; returns its version, which must lie in
  // [oldest, newest] (the versions this build can read).
  uint32_t section(const char* name, uint32_t newest, uint32_t oldest = 1) {
    expect_tag(name);
    const auto v = get<uint32_t>();
    if (v < oldest || v > newest)
      throw std::runtime_error("checkpoint section '" + std::string(name) + "' has version " + std::to_string(v) +
                               "; this build reads versions " + std::to_string(oldest) + " to " +
                               std::to_string(newest) + ": resume it with the build that wrote it");
    return v;
  }
  // Reads each field in turn, as StateWriter::operator() wrote it.
  template <class... T>
  void operator()(T&... fields) {
    (field(fields), ...);
  }
  template <class T>
  void field(T& x) {
    if constexpr (state_io_detail::is_vector<T>::value) get_vector(x);
    else if constexpr (state_io_detail::loads_itself<T>) x.load_state(*this);
    else x = get<T>();
  }
  bool at_end() const { return pos_ == n_; }

 private:
  const char* p_;
  size_t n_;
  size_t pos_ = 0;
};

}  // namespace tw
