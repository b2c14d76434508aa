#include "geneatlas/store/hash.h"

#include <fmt/format.h>
#include <openssl/evp.h>

#include "geneatlas/core/error.h"

namespace geneatlas::store {

std::string sha256_hex(std::span<const std::uint8_t> bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int size = 0;
  const int ok = EVP_Digest(bytes.data(), bytes.size(), digest, &size, EVP_sha256(), nullptr);
  GENEATLAS_ASSERT(ok == 1 && size == 32, "OpenSSL SHA-256 failed");
  std::string hex;
  hex.reserve(64);
  for (unsigned int i = 0; i < size; ++i) hex += fmt::format("{:02x}", digest[i]);
  return hex;
}

}  // namespace geneatlas::store
