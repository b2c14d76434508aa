#pragma once
// Whole input files, refusing before anything is read what is not a regular file: a
// folder, a FIFO (reading would block until a writer comes) or a device such as /dev/zero
// (reading would never end), and files above a size limit.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace geneatlas {

// Default size limit of one input file (an image, an atlas, a manifest, a volume).
inline constexpr std::uint64_t kMaxInputFileBytes = std::uint64_t{4} << 30;  // 4 GiB

// The file's bytes. Throws geneatlas::Error naming the file when it cannot be opened, is
// not a regular file, is larger than `max_bytes` or cannot be read.
std::vector<std::uint8_t> read_file_bytes(const std::filesystem::path& file,
                                          std::uint64_t max_bytes = kMaxInputFileBytes);

// The same as text.
std::string read_text_file(const std::filesystem::path& file, std::uint64_t max_bytes = kMaxInputFileBytes);

}  // namespace geneatlas
