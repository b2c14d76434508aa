// Writes the server tests' atlas set to a file, for the browser test and for trying the
// page by hand: write_test_atlas OUT.json
#include <fstream>
#include <iostream>

#include "server/test_atlas.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: write_test_atlas OUT.json\n";
    return 2;
  }
  nlohmann::json set = {{"sections", nlohmann::json::array()}};
  for (const auto& a : geneatlas::test::server_test_atlases()) set["sections"].push_back(geneatlas::atlas::to_json(a));
  std::ofstream(argv[1]) << set.dump();
  return 0;
}
