#pragma once
// SHA-256 content hashes of image files (OpenSSL's libcrypto, Debian libssl-dev), by
// which an ingest recognises an image it has already stored.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace geneatlas::store {

// Lower-case hex digest (64 characters).
std::string sha256_hex(std::span<const std::uint8_t> bytes);

// The whole file; throws geneatlas::Error naming the file when it cannot be read.
std::vector<std::uint8_t> read_file_bytes(const std::filesystem::path& file);

}  // namespace geneatlas::store
