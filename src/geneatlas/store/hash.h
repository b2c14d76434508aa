#pragma once
// SHA-256 content hashes of image files (OpenSSL's libcrypto, Debian libssl-dev), by
// which an ingest recognises an image it has already stored.
#include <cstdint>
#include <span>
#include <string>

namespace geneatlas::store {

// Lower-case hex digest (64 characters).
std::string sha256_hex(std::span<const std::uint8_t> bytes);

}  // namespace geneatlas::store
