#include "geneatlas/core/file_input.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas {
namespace {

// Bytes: std::string or std::vector<std::uint8_t>.
template <class Bytes>
Bytes read_regular_file(const std::filesystem::path& file, std::uint64_t max_bytes) {
  // O_NONBLOCK: opening a FIFO must not wait for a writer before it can be refused.
  const int fd = ::open(file.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) throw Error(fmt::format("{}: cannot open for reading ({})", file.string(), std::strerror(errno)));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw Error(fmt::format("{}: cannot stat ({})", file.string(), std::strerror(errno)));
  if (S_ISDIR(st.st_mode)) throw Error(fmt::format("{}: is a folder, not a file", file.string()));
  if (!S_ISREG(st.st_mode))
    throw Error(fmt::format("{}: is not a regular file (a FIFO, socket or device); refused", file.string()));
  const auto size = static_cast<std::uint64_t>(st.st_size);
  if (size > max_bytes)
    throw Error(fmt::format("{}: {} bytes is over the limit of {} bytes", file.string(), size, max_bytes));
  Bytes bytes(size, 0);
  std::uint64_t done = 0;
  while (done < size) {
    const ssize_t n = ::read(fd, bytes.data() + done, size - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw Error(fmt::format("{}: read error ({})", file.string(), std::strerror(errno)));
    if (n == 0) break;  // shrank meanwhile
    done += static_cast<std::uint64_t>(n);
  }
  bytes.resize(done);
  return bytes;
}

}  // namespace

std::vector<std::uint8_t> read_file_bytes(const std::filesystem::path& file, std::uint64_t max_bytes) {
  return read_regular_file<std::vector<std::uint8_t>>(file, max_bytes);
}

std::string read_text_file(const std::filesystem::path& file, std::uint64_t max_bytes) {
  return read_regular_file<std::string>(file, max_bytes);
}

}  // namespace geneatlas
