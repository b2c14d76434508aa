#pragma once
// Strong integer ids, so that a region id cannot be passed where a gene id is expected.
#include <compare>
#include <cstdint>
#include <functional>

namespace geneatlas {

template <class Tag>
struct Id {
  std::int32_t value = -1;

  constexpr Id() = default;
  constexpr explicit Id(std::int32_t v) : value(v) {}
  constexpr bool valid() const { return value >= 0; }
  constexpr auto operator<=>(const Id&) const = default;
};

using VertexId = Id<struct VertexTag>;
using QuadId = Id<struct QuadTag>;
using RegionId = Id<struct RegionTag>;
using GeneId = Id<struct GeneTag>;
using SectionId = Id<struct SectionTag>;

}  // namespace geneatlas

template <class Tag>
struct std::hash<geneatlas::Id<Tag>> {
  std::size_t operator()(const geneatlas::Id<Tag>& id) const noexcept {
    return std::hash<std::int32_t>{}(id.value);
  }
};
