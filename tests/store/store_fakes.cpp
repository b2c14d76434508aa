#include "store_fakes.h"

#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <unistd.h>

#include "geneatlas/core/error.h"
#include "support/shapes.h"

namespace geneatlas::test {

atlas::Atlas test_section(int number) {
  atlas::Atlas a = number == 1 ? as_atlas(grid(2, 2), "test section 1") : as_atlas(single_crease(3, 2, 1), "test section 2");
  a.section = number;
  return a;
}

store::CountGrid fake_counts(int num_level0_quads, unsigned seed, int level) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> none(0, 12);
  std::uniform_int_distribution<int> expressed(0, 9);
  std::bernoulli_distribution hot(0.2);
  store::CountGrid grid{level, std::vector<store::CellCounts>(static_cast<std::size_t>(num_level0_quads) << (2 * level))};
  for (auto& c : grid.quads) {
    c[3] = none(rng);
    if (hot(rng)) c[rng() % 3] = expressed(rng);
  }
  return grid;
}

std::filesystem::path fresh_temp_dir(const std::string& tag) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const auto dir = std::filesystem::temp_directory_path() /
                   ("geneatlas_store_" + tag + "_" + std::to_string(::getpid()) + "_" + (info ? info->name() : "main"));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

void write_text_file(const std::filesystem::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
  if (!out) throw Error(file.string() + ": cannot write");
}

}  // namespace geneatlas::test
