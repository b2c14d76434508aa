#include "geneatlas/builder/ontology.h"

#include <algorithm>
#include <cctype>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"

namespace geneatlas::builder {
namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void collect(const nlohmann::json& node, std::int64_t parent, const std::string& source,
             std::vector<Structure>& out) {
  if (!node.is_object() || !node.contains("id") || !node["id"].is_number_integer())
    throw Error(fmt::format("{}: a structure has no integer \"id\"", source));
  Structure s;
  s.id = node["id"].get<std::int64_t>();
  s.acronym = node.value("acronym", "");
  s.name = node.value("name", "");
  const std::string hex = node.contains("color_hex_triplet") && node["color_hex_triplet"].is_string()
                              ? node["color_hex_triplet"].get<std::string>()
                              : "808080";
  s.color = "#" + lower(hex);
  if (s.color.size() != 7) throw Error(fmt::format("{}: structure {} has colour \"{}\"", source, s.id, hex));
  s.parent = parent;
  out.push_back(s);
  if (auto it = node.find("children"); it != node.end()) {
    if (!it->is_array()) throw Error(fmt::format("{}: structure {} has non-list \"children\"", source, s.id));
    for (const auto& child : *it) collect(child, s.id, source, out);
  }
}

}  // namespace

Ontology Ontology::load(const std::filesystem::path& file) {
  const std::string source = file.string();
  nlohmann::json json = read_json_file(file);
  const nlohmann::json* root = nullptr;
  if (json.is_object() && json.contains("msg") && json["msg"].is_array() && !json["msg"].empty())
    root = &json["msg"][0];
  else if (json.is_object() && json.contains("id"))
    root = &json;
  if (!root) throw Error(fmt::format("{}: expected the Allen API form {{\"msg\": [root structure]}}", source));
  std::vector<Structure> structures;
  collect(*root, -1, source, structures);
  return Ontology(std::move(structures));
}

Ontology::Ontology(std::vector<Structure> structures) : structures_(std::move(structures)) {
  for (int i = 0; i < static_cast<int>(structures_.size()); ++i) {
    if (!index_.emplace(structures_[i].id, i).second)
      throw Error(fmt::format("ontology: structure id {} appears twice", structures_[i].id));
  }
  for (int i = 0; i < static_cast<int>(structures_.size()); ++i)
    if (structures_[i].parent >= 0) children_[structures_[i].parent].push_back(i);
}

const Structure* Ontology::find(std::int64_t id) const {
  auto it = index_.find(id);
  return it == index_.end() ? nullptr : &structures_[it->second];
}

const Structure& Ontology::by_acronym(const std::string& acronym) const {
  const std::string wanted = lower(acronym);
  for (const Structure& s : structures_)
    if (lower(s.acronym) == wanted) return s;
  throw Error(fmt::format("ontology has no structure with acronym \"{}\"", acronym));
}

bool Ontology::is_within(std::int64_t id, std::int64_t ancestor) const {
  for (const Structure* s = find(id); s; s = s->parent >= 0 ? find(s->parent) : nullptr)
    if (s->id == ancestor) return true;
  return false;
}

std::vector<const Structure*> Ontology::subtree(std::int64_t id) const {
  std::vector<const Structure*> out;
  std::vector<std::int64_t> stack{id};
  while (!stack.empty()) {
    const std::int64_t current = stack.back();
    stack.pop_back();
    const Structure* s = find(current);
    if (!s) continue;
    out.push_back(s);
    if (auto it = children_.find(current); it != children_.end())
      for (auto c = it->second.rbegin(); c != it->second.rend(); ++c) stack.push_back(structures_[*c].id);
  }
  return out;
}

const std::vector<std::string>& default_groups() {
  static const std::vector<std::string> groups{"Isocortex", "OLF", "HPF", "CTXsp", "STR", "PAL",
                                               "TH",        "HY",  "MB",  "P",     "MY",  "CB"};
  return groups;
}

GroupMap::GroupMap(const Ontology& ontology, std::vector<std::int64_t> group_ids)
    : ontology_(&ontology), group_ids_(std::move(group_ids)) {
  for (std::size_t i = 0; i < group_ids_.size(); ++i)
    for (std::size_t j = 0; j < group_ids_.size(); ++j)
      if (i != j && ontology.is_within(group_ids_[i], group_ids_[j]))
        throw Error(fmt::format("atlas groups overlap: {} lies within {}", ontology.find(group_ids_[i])->acronym,
                                ontology.find(group_ids_[j])->acronym));
}

int GroupMap::group_of(std::int64_t structure_id) const {
  if (auto it = cache_.find(structure_id); it != cache_.end()) return it->second;
  int group = -1;
  for (const Structure* s = ontology_->find(structure_id); s && group < 0;
       s = s->parent >= 0 ? ontology_->find(s->parent) : nullptr) {
    const auto it = std::find(group_ids_.begin(), group_ids_.end(), s->id);
    if (it != group_ids_.end()) group = static_cast<int>(it - group_ids_.begin());
  }
  cache_[structure_id] = group;
  return group;
}

}  // namespace geneatlas::builder
