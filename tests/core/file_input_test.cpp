// Input files: what is not a regular file is refused before it is read.
#include "geneatlas/core/file_input.h"

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geneatlas/core/error.h"

namespace geneatlas {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

class FileInput : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / fmt::format("geneatlas_file_input_{}", ::getpid());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(FileInput, ReadsARegularFileWhole) {
  std::ofstream(dir_ / "a.bin", std::ios::binary) << std::string("ab\0cd", 5);
  EXPECT_EQ(read_file_bytes(dir_ / "a.bin"), (std::vector<std::uint8_t>{'a', 'b', 0, 'c', 'd'}));
  EXPECT_EQ(read_text_file(dir_ / "a.bin"), std::string("ab\0cd", 5));
  std::ofstream(dir_ / "empty.txt");
  EXPECT_TRUE(read_text_file(dir_ / "empty.txt").empty());
}

TEST_F(FileInput, RefusesFoldersDevicesFifosAndLargeFiles) {
  EXPECT_THAT([&] { read_file_bytes(dir_); }, ThrowsMessage<Error>(HasSubstr("is a folder, not a file")));
  // /dev/zero never ends: reading it grew without bound.
  EXPECT_THAT([] { read_file_bytes("/dev/zero"); }, ThrowsMessage<Error>(HasSubstr("/dev/zero: is not a regular file")));
  // A FIFO without a writer: opening it for reading blocked forever. The test would hang
  // (CTest's timeout) rather than pass if it still did.
  ASSERT_EQ(::mkfifo((dir_ / "fifo").c_str(), 0600), 0);
  const auto start = std::chrono::steady_clock::now();
  EXPECT_THAT([&] { read_text_file(dir_ / "fifo"); }, ThrowsMessage<Error>(HasSubstr("is not a regular file")));
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
  std::ofstream(dir_ / "big.bin") << std::string(1000, 'x');
  EXPECT_THAT([&] { read_file_bytes(dir_ / "big.bin", 999); },
              ThrowsMessage<Error>(HasSubstr("1000 bytes is over the limit of 999 bytes")));
  EXPECT_EQ(read_file_bytes(dir_ / "big.bin", 1000).size(), 1000u);
  EXPECT_THAT([&] { read_file_bytes(dir_ / "absent"); }, ThrowsMessage<Error>(HasSubstr("absent: cannot open")));
}

}  // namespace
}  // namespace geneatlas
