#include "server/test_atlas.h"

#include "support/shapes.h"

namespace geneatlas::test {
namespace {

atlas::Atlas scaled(mesh::QuadMesh mesh, int section, std::vector<std::pair<std::string, std::string>> names) {
  mesh.vertices *= kTestCellUm;
  atlas::Atlas a = as_atlas(std::move(mesh), "server test section");
  a.section = section;
  for (std::size_t i = 0; i < a.regions.size(); ++i) {
    a.regions[i].name = names[i].first;
    a.regions[i].acronym = names[i].second;
  }
  return a;
}

}  // namespace

std::vector<atlas::Atlas> server_test_atlases() {
  atlas::Atlas six = scaled(t_junction(8), 6, {{"Hypothalamus", "HY"}, {"Thalamus", "TH"}, {"Isocortex", "CTX"}});
  six.regions[1].covers.push_back({549, "TH", "Thalamus"});
  six.regions[1].covers.push_back({1, "VPM", "Ventral posteromedial nucleus of the thalamus"});
  return {six, scaled(single_crease(6, 4, 3), 11, {{"Striatum", "STR"}, {"Isocortex", "CTX"}})};
}

}  // namespace geneatlas::test
