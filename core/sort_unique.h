#pragma once
// Sorted, repeat-free id lists, as both wearable walls gather them every update (the vertices or
// tets around a patch of moved nodes, the triangles at them).
#include <algorithm>
#include <bit>
#include <cstring>
#include <cstdint>
#include <vector>

namespace tw {

// Sorts `ids` ascending and drops repeats, as std::sort + std::unique would. Where the ids are dense
// in their range (a few hundred contact patches on one wall are, and so are the tets and triangles
// around a patch of moved nodes), it marks them in `mark` (one byte per possible id, all zero on
// entry and on return) and reads the range in order instead: O(k + range) rather than O(k log k),
// and the same result.
inline void sort_unique(std::vector<int>& ids, std::vector<uint8_t>& mark) {
  if (ids.empty()) return;
  const auto [lo, hi] = std::minmax_element(ids.begin(), ids.end());
  const size_t first = static_cast<size_t>(*lo), range = static_cast<size_t>(*hi) - first + 1;
  // Reading the range costs about an eighth of a compare per id in it (eight marks per word, most
  // words zero); sorting about log2(k) compares per id.
  size_t log2k = 1;
  while ((size_t{1} << log2k) < ids.size()) ++log2k;
  if (range > 32 * log2k * ids.size()) {
    for (int v : ids) mark[v] = 0;
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    return;
  }
  for (int v : ids) mark[v] = 1;   // repeats mark once
  ids.clear();
  uint8_t* m = mark.data() + first;
  size_t k = 0;
  static_assert(std::endian::native == std::endian::little, "the word scan reads marks in byte order");
  for (; k + 8 <= range; k += 8) {
    uint64_t w;
    std::memcpy(&w, m + k, 8);
    if (!w) continue;
    std::memset(m + k, 0, 8);
    for (; w; w &= w - 1)  // every mark is 0 or 1: one bit per set byte, lowest byte first
      ids.push_back(static_cast<int>(first + k + (static_cast<size_t>(__builtin_ctzll(w)) >> 3)));
  }
  for (; k < range; ++k)
    if (m[k]) {
      m[k] = 0;
      ids.push_back(static_cast<int>(first + k));
    }
}

}  // namespace tw
