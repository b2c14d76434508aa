#include "geneatlas/server/connection_gate.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <mutex>
#include <thread>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

namespace geneatlas::server {
namespace {

using Clock = std::chrono::steady_clock;

Clock::time_point after(double seconds) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
         });
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

const char* reason_phrase(int status) {
  switch (status) {
    case 400: return "Bad Request";
    case 408: return "Request Timeout";
    case 411: return "Length Required";
    case 413: return "Payload Too Large";
    case 414: return "URI Too Long";
    case 431: return "Request Header Fields Too Large";
    case 503: return "Service Unavailable";
    default: return "Error";
  }
}

struct Connection {
  int fd = -1;
  std::string address;  // the client's IP address
  int port = 0;
  std::string local_address;
  int local_port = 0;
  std::string received;  // bytes not yet answered
  Clock::time_point deadline;
  int requests = 0;          // answered so far
  bool peer_done = false;    // the client shut its side: no more bytes will come
  bool closing = false;      // refused: waiting for the client to take the answer before closing
  bool continued = false;    // "100 Continue" sent for the request in progress
};

// The request bytes already received, then the socket for the answer.
class BufferedStream final : public httplib::Stream {
 public:
  BufferedStream(const Connection& connection, std::size_t length, double write_timeout_s)
      : c_(connection), length_(length), write_timeout_s_(write_timeout_s) {}

  bool is_readable() const override { return read_ < length_; }
  bool is_writable() const override {
    pollfd p{c_.fd, POLLOUT, 0};
    return ::poll(&p, 1, static_cast<int>(write_timeout_s_ * 1000)) > 0 && (p.revents & (POLLERR | POLLHUP)) == 0;
  }
  ssize_t read(char* ptr, size_t size) override {
    const std::size_t n = std::min(size, length_ - read_);
    std::memcpy(ptr, c_.received.data() + read_, n);
    read_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    const auto deadline = after(write_timeout_s_);
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::send(c_.fd, ptr + done, size - done, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        done += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) return -1;
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
      pollfd p{c_.fd, POLLOUT, 0};
      if (left <= 0 || ::poll(&p, 1, static_cast<int>(left)) <= 0) return -1;  // the client does not read
    }
    return static_cast<ssize_t>(done);
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.address;
    port = c_.port;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.local_address;
    port = c_.local_port;
  }
  socket_t socket() const override { return c_.fd; }

 private:
  const Connection& c_;
  std::size_t length_, read_ = 0;
  double write_timeout_s_;
};

void address_of(const sockaddr_storage& a, std::string& ip, int& port) {
  char text[INET6_ADDRSTRLEN] = "?";
  if (a.ss_family == AF_INET) {
    const auto& v4 = reinterpret_cast<const sockaddr_in&>(a);
    ::inet_ntop(AF_INET, &v4.sin_addr, text, sizeof text);
    port = ntohs(v4.sin_port);
  } else if (a.ss_family == AF_INET6) {
    const auto& v6 = reinterpret_cast<const sockaddr_in6&>(a);
    ::inet_ntop(AF_INET6, &v6.sin6_addr, text, sizeof text);
    port = ntohs(v6.sin6_port);
  }
  ip = text;
}

}  // namespace

RequestCheck check_request(std::string_view received, std::size_t max_body_bytes) {
  RequestCheck out;
  const auto refuse = [&out](int status, std::string reason) {
    out.verdict = RequestCheck::Verdict::refused;
    out.status = status;
    out.reason = std::move(reason);
    return out;
  };
  const auto too_long = [&](bool request_line) {
    return request_line ? refuse(414, fmt::format("the request line is longer than {} bytes", kMaxRequestLineBytes))
                        : refuse(431, fmt::format("the request head is longer than {} bytes", kMaxRequestHeadBytes));
  };
  // Lines end with CRLF or LF (cpp-httplib reads both); the head ends at the first empty one.
  std::size_t at = 0, content_length = 0;
  bool has_length = false;
  for (int line_number = 0;; ++line_number) {
    const std::size_t end = received.find('\n', at);
    if (end == std::string_view::npos) {
      if (line_number == 0 && received.size() > kMaxRequestLineBytes) return too_long(true);
      if (received.size() > kMaxRequestHeadBytes) return too_long(false);
      return out;  // incomplete
    }
    std::string_view line = received.substr(at, end - at);
    if (line.ends_with('\r')) line.remove_suffix(1);
    at = end + 1;
    if (line_number == 0) {
      if (line.size() > kMaxRequestLineBytes) return too_long(true);
      if (line.empty()) return refuse(400, "the request line is empty");
      continue;
    }
    if (at > kMaxRequestHeadBytes) return too_long(false);
    if (line.empty()) break;
    const std::size_t colon = line.find(':');
    if (colon == std::string_view::npos) return refuse(400, "a header line has no ':'");
    const std::string_view name = trim(line.substr(0, colon)), value = trim(line.substr(colon + 1));
    if (iequals(name, "Content-Length")) {
      // Digits only: strtoull, as cpp-httplib reads it, turns "-5" into 2^64 - 5.
      const bool digits = !value.empty() && value.size() <= 18 &&
                          std::all_of(value.begin(), value.end(), [](char c) { return c >= '0' && c <= '9'; });
      if (!digits)
        return refuse(400, fmt::format("Content-Length \"{}\" is not a number of bytes", std::string(value.substr(0, 40))));
      const std::size_t length = std::stoull(std::string(value));
      if (has_length && length != content_length) return refuse(400, "two different Content-Length headers");
      content_length = length;
      has_length = true;
    } else if (iequals(name, "Transfer-Encoding")) {
      return refuse(411, "request bodies in chunks are not accepted: send Content-Length");
    } else if (iequals(name, "Connection") && lower(value).find("close") != std::string::npos) {
      out.close = true;
    } else if (iequals(name, "Expect") && iequals(value, "100-continue")) {
      out.expects_continue = true;
    }
  }
  if (content_length > max_body_bytes)
    return refuse(413, fmt::format("request body of {} bytes is too large: the limit is {} bytes", content_length,
                                   max_body_bytes));
  out.head_complete = true;
  out.length = at + content_length;
  if (received.size() >= out.length) out.verdict = RequestCheck::Verdict::complete;
  return out;
}

struct ConnectionGate::Impl {
  ConnectionLimits limits;
  Serve serve;
  int epoll_fd = -1, wake_fd = -1;
  std::mutex mutex;
  std::unordered_map<int, std::shared_ptr<Connection>> waiting;  // in the epoll set
  std::unordered_map<std::string, int> per_address;
  int open = 0;
  bool stopping = false;
  httplib::ThreadPool workers;
  std::thread poller;

  Impl(ConnectionLimits l, Serve s)
      : limits(l), serve(std::move(s)), workers(static_cast<std::size_t>(std::max(1, l.worker_threads))) {
    epoll_fd = ::epoll_create1(EPOLL_CLOEXEC);
    wake_fd = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    epoll_event e{};
    e.events = EPOLLIN;
    e.data.fd = wake_fd;
    ::epoll_ctl(epoll_fd, EPOLL_CTL_ADD, wake_fd, &e);
    poller = std::thread([this] { poll_loop(); });
  }

  // With the mutex held.
  void close_connection(const std::shared_ptr<Connection>& c) {
    ::close(c->fd);
    if (--per_address[c->address] <= 0) per_address.erase(c->address);
    --open;
  }

  // With the mutex held: watch `c` (again) for bytes and its deadline.
  void wait_for_bytes(std::shared_ptr<Connection> c) {
    epoll_event e{};
    e.events = EPOLLIN | EPOLLRDHUP;
    e.data.fd = c->fd;
    ::epoll_ctl(epoll_fd, EPOLL_CTL_ADD, c->fd, &e);
    waiting[c->fd] = std::move(c);
  }

  // With the mutex held: answers `status` and closes once the client has taken the answer
  // (or after a second): closing at once, with its unread bytes, would reset the
  // connection and could lose the answer.
  void refuse(Connection& c, int status, const std::string& reason) {
    const std::string body = nlohmann::json({{"error", reason}}).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    const std::string answer = fmt::format(
        "HTTP/1.1 {} {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n"
        "X-Content-Type-Options: nosniff\r\nCache-Control: no-store\r\n\r\n{}",
        status, reason_phrase(status), body.size(), body);
    [[maybe_unused]] const ssize_t sent = ::send(c.fd, answer.data(), answer.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    ::shutdown(c.fd, SHUT_WR);
    c.closing = true;
    c.received.clear();
    c.deadline = after(1.0);
  }

  void admit(int fd) {
    sockaddr_storage peer{}, local{};
    socklen_t peer_size = sizeof peer, local_size = sizeof local;
    auto c = std::make_shared<Connection>();
    c->fd = fd;
    if (::getpeername(fd, reinterpret_cast<sockaddr*>(&peer), &peer_size) == 0) address_of(peer, c->address, c->port);
    if (::getsockname(fd, reinterpret_cast<sockaddr*>(&local), &local_size) == 0)
      address_of(local, c->local_address, c->local_port);
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
    const int yes = 1;  // headers and body go out as two writes: no Nagle delay between them
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
    std::lock_guard lock(mutex);
    if (stopping) {
      ::close(fd);
      return;
    }
    ++open;
    ++per_address[c->address];
    c->deadline = after(limits.request_timeout_s);
    if (open > limits.max_connections)
      refuse(*c, 503, fmt::format("the server has {} connections open: retry shortly", limits.max_connections));
    else if (per_address[c->address] > limits.max_connections_per_address)
      refuse(*c, 503, fmt::format("{} has {} connections open, the most one address may: retry shortly", c->address,
                                  limits.max_connections_per_address));
    wait_for_bytes(std::move(c));
  }

  // With the mutex held: reads what `c` has sent, then answers, dispatches or waits on.
  void on_readable(int fd) {
    const auto it = waiting.find(fd);
    if (it == waiting.end()) return;
    Connection& c = *it->second;
    char chunk[16384];
    // Reading stops a little beyond the largest acceptable request: check_request refuses it.
    const std::size_t cap = kMaxRequestHeadBytes + limits.max_body_bytes + 1;
    while (true) {
      const ssize_t n = ::recv(fd, chunk, sizeof chunk, MSG_DONTWAIT);
      if (n > 0) {
        if (!c.closing) c.received.append(chunk, static_cast<std::size_t>(n));
        if (c.received.size() >= cap) break;
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n == 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) c.peer_done = true;
      break;
    }
    if (c.closing) {
      if (c.peer_done) drop(fd);
      return;
    }
    decide(fd);
  }

  void drop(int fd) {
    const auto it = waiting.find(fd);
    ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, fd, nullptr);
    const std::shared_ptr<Connection> c = std::move(it->second);
    waiting.erase(it);
    close_connection(c);
  }

  // With the mutex held, for a connection in `waiting` that is not closing.
  void decide(int fd) {
    Connection& c = *waiting.at(fd);
    const RequestCheck check = check_request(c.received, limits.max_body_bytes);
    switch (check.verdict) {
      case RequestCheck::Verdict::refused:
        refuse(c, check.status, check.reason);
        return;
      case RequestCheck::Verdict::incomplete:
        if (c.peer_done) return drop(fd);  // it will never be whole
        if (check.head_complete && check.expects_continue && !c.continued) {
          constexpr std::string_view kContinue = "HTTP/1.1 100 Continue\r\n\r\n";
          [[maybe_unused]] const ssize_t sent = ::send(fd, kContinue.data(), kContinue.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
          c.continued = true;
        }
        return;
      case RequestCheck::Verdict::complete:
        break;
    }
    ::epoll_ctl(epoll_fd, EPOLL_CTL_DEL, fd, nullptr);
    std::shared_ptr<Connection> taken = std::move(waiting.at(fd));
    waiting.erase(fd);
    const bool last = check.close || c.peer_done || c.requests + 1 >= limits.max_requests_per_connection;
    workers.enqueue([this, taken, length = check.length, last] { answer(taken, length, last); });
  }

  void answer(const std::shared_ptr<Connection>& c, std::size_t length, bool last) {
    bool keep = false;
    try {
      BufferedStream stream(*c, length, limits.write_timeout_s);
      bool closed = false;
      keep = serve(stream, last, closed) && !closed && !last;
    } catch (...) {
      keep = false;  // cpp-httplib answers handler errors itself; anything else ends the connection
    }
    c->received.erase(0, length);
    if (c->received.empty()) std::string().swap(c->received);  // a large body's buffer is not kept
    ++c->requests;
    c->continued = false;
    std::lock_guard lock(mutex);
    if (!keep || stopping) return close_connection(c);
    c->deadline = after(c->received.empty() ? limits.keep_alive_timeout_s : limits.request_timeout_s);
    wait_for_bytes(c);
    if (!c->received.empty()) decide(c->fd);  // a pipelined request
  }

  // With the mutex held.
  void expire_deadlines() {
    const auto now = Clock::now();
    std::vector<int> late;
    for (const auto& [fd, c] : waiting)
      if (c->deadline <= now) late.push_back(fd);
    for (int fd : late) {
      Connection& c = *waiting.at(fd);
      if (c.closing || c.received.empty()) {
        drop(fd);  // refused and answered, or never used: nothing to say
      } else {
        refuse(c, 408, fmt::format("the request did not arrive whole within {} s", limits.request_timeout_s));
      }
    }
  }

  void poll_loop() {
    std::vector<epoll_event> events(64);
    while (true) {
      const int n = ::epoll_wait(epoll_fd, events.data(), static_cast<int>(events.size()), 100);
      std::lock_guard lock(mutex);
      if (stopping) return;
      for (int i = 0; i < n; ++i)
        if (events[i].data.fd != wake_fd) on_readable(events[i].data.fd);
      expire_deadlines();
    }
  }

  void stop() {
    {
      std::lock_guard lock(mutex);
      if (stopping) return;
      stopping = true;
      std::vector<int> fds;
      for (const auto& [fd, c] : waiting) fds.push_back(fd);
      for (int fd : fds) drop(fd);
    }
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t woken = ::write(wake_fd, &one, sizeof one);
    poller.join();
    workers.shutdown();  // lets the requests in progress finish; they close their connections
    ::close(wake_fd);
    ::close(epoll_fd);
  }
};

ConnectionGate::ConnectionGate(ConnectionLimits limits, Serve serve)
    : impl_(std::make_unique<Impl>(limits, std::move(serve))) {}

ConnectionGate::~ConnectionGate() { stop(); }

void ConnectionGate::admit(int socket) { impl_->admit(socket); }

void ConnectionGate::stop() { impl_->stop(); }

}  // namespace geneatlas::server
