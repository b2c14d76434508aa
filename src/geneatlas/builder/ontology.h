#pragma once
// The Allen structure ontology (structures.json as returned by the Allen API: msg[0] is the
// root, each structure has id, acronym, name, color_hex_triplet and children) and the
// roll-up of structure ids to a chosen set of atlas groups.
#include <cstdint>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

namespace geneatlas::builder {

struct Structure {
  std::int64_t id = 0;
  std::string acronym;
  std::string name;
  std::string color = "#808080";  // "#rrggbb"
  std::int64_t parent = -1;       // -1 for the root
};

class Ontology {
 public:
  // Throws geneatlas::Error naming the file and what is malformed.
  static Ontology load(const std::filesystem::path& file);
  // From an in-memory list (parents before children not required).
  explicit Ontology(std::vector<Structure> structures);

  const Structure* find(std::int64_t id) const;
  // Case-insensitive acronym lookup; throws geneatlas::Error for an unknown acronym.
  const Structure& by_acronym(const std::string& acronym) const;
  // True when `id` is `ancestor` or lies below it.
  bool is_within(std::int64_t id, std::int64_t ancestor) const;
  // `id` and everything below it, in depth-first order.
  std::vector<const Structure*> subtree(std::int64_t id) const;

 private:
  std::vector<Structure> structures_;
  std::unordered_map<std::int64_t, int> index_;
  std::unordered_map<std::int64_t, std::vector<int>> children_;
};

// The major divisions of the CCFv3 grey matter, the default atlas regions.
const std::vector<std::string>& default_groups();

// Maps each structure id to the index of the group it lies in (its nearest ancestor among
// `group_ids`), or -1 when it lies in none.
class GroupMap {
 public:
  GroupMap(const Ontology& ontology, std::vector<std::int64_t> group_ids);
  int group_of(std::int64_t structure_id) const;
  const std::vector<std::int64_t>& group_ids() const { return group_ids_; }
  const Ontology& ontology() const { return *ontology_; }

 private:
  const Ontology* ontology_;
  std::vector<std::int64_t> group_ids_;
  mutable std::unordered_map<std::int64_t, int> cache_;
};

}  // namespace geneatlas::builder
