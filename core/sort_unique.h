#pragma once
// Sorted, repeat-free id lists, as both wearable walls gather them every update (the vertices or
// tets around a patch of moved nodes, the triangles at them).
#include <algorithm>
#include <bit>
#include <cstdint>
#include <vector>

namespace tw {

// One bit per possible id, all clear between uses: a set of ids that answers "new?" in one load
// and lists its members in ascending order by reading 64 ids per word.
class IdMarks {
 public:
  // Room for ids in [0, n); keeps the marks already set.
  void reserve_ids(size_t n) {
    if (words_.size() * 64 < n) words_.resize((n + 63) / 64, 0);
  }
  // Sets the mark; true when it was clear (the id is new).
  bool insert(int id) {
    uint64_t& w = words_[word(id)];
    const uint64_t bit = uint64_t{1} << (id & 63);
    const bool fresh = !(w & bit);
    w |= bit;
    return fresh;
  }
  void erase(int id) { words_[word(id)] &= ~(uint64_t{1} << (id & 63)); }
  // Appends the marked ids of the words holding [lo, hi] to `out`, ascending, and clears them.
  void drain(int lo, int hi, std::vector<int>& out) {
    for (size_t k = word(lo), last = word(hi); k <= last; ++k) {
      uint64_t w = words_[k];
      if (!w) continue;
      words_[k] = 0;
      for (; w; w &= w - 1) out.push_back(static_cast<int>(64 * k + static_cast<size_t>(std::countr_zero(w))));
    }
  }
  bool all_clear() const {
    return std::all_of(words_.begin(), words_.end(), [](uint64_t w) { return w == 0; });
  }

 private:
  static size_t word(int id) { return static_cast<size_t>(id) >> 6; }
  std::vector<uint64_t> words_;
};

// Sorts `ids` ascending and drops repeats, as std::sort + std::unique would. Where the ids are dense
// in their range (a few hundred contact patches on one wall are, and so are the tets and triangles
// around a patch of moved nodes), it marks them in `marks` (room for every id; all clear on return,
// and on entry except, possibly, for ids in the list) and reads the range in order instead: one
// word per 64 ids of the range rather than about log2(k) compares per id, and the same result.
inline void sort_unique(std::vector<int>& ids, IdMarks& marks) {
  if (ids.empty()) return;
  const auto [lo, hi] = std::minmax_element(ids.begin(), ids.end());
  const int first = *lo, last = *hi;
  const size_t words = (static_cast<size_t>(last) >> 6) - (static_cast<size_t>(first) >> 6) + 1;
  size_t log2k = 1;
  while ((size_t{1} << log2k) < ids.size()) ++log2k;
  if (words > 4 * log2k * ids.size()) {  // sparse: sorting is cheaper than reading the range
    for (int v : ids) marks.erase(v);
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    return;
  }
  for (int v : ids) marks.insert(v);  // repeats mark once
  ids.clear();
  marks.drain(first, last, ids);
}

}  // namespace tw
