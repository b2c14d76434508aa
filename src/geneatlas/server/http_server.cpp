#include "geneatlas/server/http_server.h"

#include <netinet/in.h>
#include <sys/socket.h>

#include <atomic>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>

#include <fmt/format.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "geneatlas/atlas/json_input.h"
#include "geneatlas/server/connection_gate.h"
#include "geneatlas/server/http_error.h"
#include "geneatlas/server/overlay.h"
#include "geneatlas/server/query_request.h"
#include "geneatlas/server/section_views.h"
#include "geneatlas/server/web_assets.h"

namespace geneatlas::server {
namespace {

using nlohmann::json;

constexpr int kMaxBodyJsonDepth = 32;  // the API's bodies nest 5 deep
constexpr int kMaxGeneResults = 200;

json parse_body(const httplib::Request& req) {
  if (req.body.empty()) throw bad_request("request body is empty: send a JSON object");
  try {
    return parse_json(req.body, "request body", kMaxBodyJsonDepth);
  } catch (const Error& e) {
    throw bad_request(e.what());
  }
}

int int_param(const httplib::Request& req, const char* name, int fallback, int min, int max) {
  if (!req.has_param(name)) return fallback;
  const std::string text = req.get_param_value(name);
  int value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (text.empty() || ec != std::errc() || ptr != end)
    throw bad_request(fmt::format("parameter {}=\"{}\" is not an integer", name, text.substr(0, 40)));
  if (value < min || value > max) throw bad_request(fmt::format("parameter {}={} is outside [{}, {}]", name, value, min, max));
  return value;
}

std::int64_t image_id(const std::string& text) {
  std::int64_t id = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, id);
  if (text.empty() || ec != std::errc() || ptr != end || id < 0)
    throw bad_request(fmt::format("image id \"{}\" is not a non-negative integer", text.substr(0, 40)));
  return id;
}

// Text that is not UTF-8 (a file name, a value stored by an older build) is sent with
// U+FFFD in place of the bad bytes rather than failing the whole answer.
void send_json(httplib::Response& res, const json& body, int status = 200) {
  res.status = status;
  res.set_content(body.dump(-1, ' ', false, json::error_handler_t::replace), "application/json");
}

json image_json(const ImageSummary& image) {
  return {{"id", image.id},         {"gene", image.gene},     {"section", image.section},
          {"file", image.file},     {"status", image.status}, {"flags", image.flags},
          {"fit_error", image.fit_error ? json(*image.fit_error) : json()},
          {"used", image.used},     {"width", image.width},   {"height", image.height},
          {"pixel_size_um", image.pixel_size_um},
          {"cells", image.cells},   {"corrected", image.corrected}};
}

void send_error(httplib::Response& res, int status, const std::string& message) {
  send_json(res, {{"error", message}}, status);
}

// Runs a handler, turning every exception into a JSON error response.
template <class Handler>
httplib::Server::Handler guarded(Handler handler) {
  return [handler](const httplib::Request& req, httplib::Response& res) {
    try {
      handler(req, res);
    } catch (const HttpError& e) {
      send_error(res, e.status(), e.what());
    } catch (const Error& e) {
      send_error(res, 400, e.what());
    } catch (const std::exception& e) {
      send_error(res, 500, fmt::format("internal error: {}", e.what()));
    }
  };
}

std::string default_message(int status) {
  switch (status) {
    case 400: return "bad request";
    case 404: return "no such resource";
    case 405: return "method not allowed";
    case 413: return "request body is too large";
    case 414: return "request URI is too long";
    default: return fmt::format("HTTP status {}", status);
  }
}

// Runs each task at once: the accept loop's "task" only hands the socket to the gate.
class InlineQueue final : public httplib::TaskQueue {
 public:
  void enqueue(std::function<void()> fn) override { fn(); }
  void shutdown() override {}
};

// cpp-httplib's server, its connections handled by a ConnectionGate (connection_gate.h):
// cpp-httplib accepts, routes and writes answers; the gate decides when a request is
// whole and which thread answers it.
class GatedHttpServer final : public httplib::Server {
 public:
  explicit GatedHttpServer(const ConnectionLimits& limits)
      : gate_(limits, [this](httplib::Stream& stream, bool last, bool& closed) {
          return process_request(stream, last, closed, nullptr);
        }) {
    new_task_queue = [] { return new InlineQueue; };
  }
  void stop_gate() { gate_.stop(); }

 private:
  // cpp-httplib's accept loop calls this (through new_task_queue) for every connection.
  bool process_and_close_socket(socket_t sock) override {
    gate_.admit(sock);
    return true;
  }

  ConnectionGate gate_;
};

ConnectionLimits connection_limits(const ServerOptions& options) {
  ConnectionLimits limits;
  limits.request_timeout_s = options.request_timeout_s;
  limits.keep_alive_timeout_s = options.keep_alive_timeout_s;
  limits.max_connections_per_address = options.max_connections_per_address;
  limits.max_connections = options.max_connections;
  limits.max_body_bytes = options.max_body_bytes;
  limits.worker_threads = std::max(1, options.threads);
  return limits;
}

}  // namespace

bool secrets_equal(std::string_view a, std::string_view b) {
  // Every byte of the longer one is compared, whether or not the lengths match.
  const std::size_t n = std::max(a.size(), b.size());
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= x ^ y;
  }
  return diff == 0;
}

struct Server::Impl {
  ServerOptions options;
  SectionViews sections;
  GatedHttpServer http;
  std::shared_ptr<ExpressionBackend> backend;
  std::atomic<int> queries_in_flight{0};
  int bound_port = -1;

  Impl(std::vector<atlas::Atlas> atlases, ServerOptions opts, std::shared_ptr<ExpressionBackend> data)
      : options(std::move(opts)),
        sections(std::move(atlases), options.max_level, options.max_mesh_quads),
        http(connection_limits(options)),
        backend(std::move(data)) {
    if (sections.all().empty()) throw Error("serve: no atlas sections to serve");
    for (const auto& view : sections.all()) atlas::validate(view->atlas());
    routes();
  }

  ExpressionBackend& data() const {
    if (!backend) throw HttpError(503, "this server has no expression database: gene, image and query endpoints need --db");
    return *backend;
  }

  void require_write_token(const httplib::Request& req) const {
    if (options.token.empty()) throw HttpError(403, "this server is read-only: start it with --token to allow saving");
    const std::string header = req.get_header_value("Authorization");
    constexpr std::string_view kBearer = "Bearer ";
    if (header.empty()) throw HttpError(401, "saving needs the header \"Authorization: Bearer TOKEN\"");
    if (!header.starts_with(kBearer) || !secrets_equal(std::string_view(header).substr(kBearer.size()), options.token))
      throw HttpError(403, "wrong token");
  }

  // Holds one of the max_concurrent_queries slots for the lifetime of the object.
  class QuerySlot {
   public:
    explicit QuerySlot(Impl& impl) : impl_(impl) {
      if (impl_.queries_in_flight.fetch_add(1) >= impl_.options.max_concurrent_queries) {
        impl_.queries_in_flight.fetch_sub(1);
        throw HttpError(503, fmt::format("the server is already answering {} queries: retry shortly",
                                         impl_.options.max_concurrent_queries));
      }
    }
    ~QuerySlot() { impl_.queries_in_flight.fetch_sub(1); }
    QuerySlot(const QuerySlot&) = delete;
    QuerySlot& operator=(const QuerySlot&) = delete;

   private:
    Impl& impl_;
  };

  void routes() {
    const int max_level = options.max_level;
    http.set_payload_max_length(options.max_body_bytes);
    http.set_keep_alive_max_count(static_cast<std::size_t>(connection_limits(options).max_requests_per_connection));
    http.set_keep_alive_timeout(static_cast<time_t>(std::ceil(options.keep_alive_timeout_s)));
    // SO_REUSEADDR (a restart may bind while old connections linger) but not cpp-httplib's
    // default SO_REUSEPORT, which let a second server bind the same port and take half
    // the requests.
    http.set_socket_options([](socket_t socket) {
      const int yes = 1;
      ::setsockopt(socket, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    });
    http.set_default_headers({{"X-Content-Type-Options", "nosniff"},
                              {"Content-Security-Policy", "default-src 'self'; img-src 'self' data: blob:"},
                              {"Cache-Control", "no-store"}});
    http.set_error_handler([](const httplib::Request&, httplib::Response& res) {
      if (res.body.empty()) send_error(res, res.status, default_message(res.status));
    });
    http.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
      send_error(res, 500, "internal error");
    });

    http.Get("/api/health", guarded([this](const httplib::Request&, httplib::Response& res) {
      send_json(res, {{"status", "ok"},
                      {"database", backend != nullptr},
                      {"writable", !options.token.empty()},
                      {"max_level", options.max_level},
                      {"max_top", options.max_top},
                      {"num_sections", sections.all().size()}});
    }));
    http.Get("/api/sections", guarded([this](const httplib::Request&, httplib::Response& res) {
      send_json(res, sections.list_json());
    }));
    http.Get(R"(/api/sections/([^/]+))", guarded([this](const httplib::Request& req, httplib::Response& res) {
      send_json(res, sections.at(req.matches[1].str()).summary_json());
    }));
    http.Get(R"(/api/sections/([^/]+)/regions)", guarded([this](const httplib::Request& req, httplib::Response& res) {
      send_json(res, sections.at(req.matches[1].str()).regions_json());
    }));
    http.Get(R"(/api/sections/([^/]+)/regions/([^/]+))", guarded([this](const httplib::Request& req, httplib::Response& res) {
      const SectionView& view = sections.at(req.matches[1].str());
      const std::string name = req.matches[2].str();
      const atlas::Region* region = view.atlas().find_region(name);
      if (!region) throw not_found(fmt::format("section {} has no region \"{}\"", view.atlas().section, name.substr(0, 80)));
      for (const json& r : view.regions_json())
        if (r["id"] == region->id) return send_json(res, r);
    }));
    http.Get(R"(/api/sections/([^/]+)/mesh)", guarded([this, max_level](const httplib::Request& req, httplib::Response& res) {
      const SectionView& view = sections.at(req.matches[1].str());
      res.set_content(*view.mesh_json(int_param(req, "level", 0, 0, max_level)), "application/json");
    }));
    http.Get(R"(/api/sections/([^/]+)/curve_stencils)", guarded([this, max_level](const httplib::Request& req, httplib::Response& res) {
      const SectionView& view = sections.at(req.matches[1].str());
      const int level = int_param(req, "level", std::min(4, view.max_mesh_level()), 0, max_level);
      res.set_content(*view.curve_stencils_json(level), "application/json");
    }));

    http.Get("/api/genes", guarded([this](const httplib::Request& req, httplib::Response& res) {
      const std::string prefix = req.get_param_value("prefix");
      if (prefix.size() > 200) throw bad_request("parameter prefix is longer than 200 characters");
      const int limit = int_param(req, "limit", 20, 1, kMaxGeneResults);
      json out = json::array();
      for (const GeneSummary& g : data().genes_with_prefix(prefix, limit))
        out.push_back({{"name", g.name}, {"aliases", g.aliases}, {"sections", g.sections}});
      send_json(res, out);
    }));
    http.Get(R"(/api/genes/([^/]+)/expression)", guarded([this, max_level](const httplib::Request& req, httplib::Response& res) {
      if (!req.has_param("section")) throw bad_request("parameter section is required");
      const SectionView& view = sections.at(req.get_param_value("section"));
      const int level = int_param(req, "level", max_level, 0, max_level);
      const std::string gene = req.matches[1].str();
      const ExpressionMap map = data().expression(gene, view.atlas().section, level);
      GENEATLAS_ASSERT(map.average.size() == static_cast<std::size_t>(view.num_quads(level)) &&
                           map.cells.size() == map.average.size(),
                       "expression map size differs from the section's quads");
      json average = json::array();
      for (const auto& a : map.average) average.push_back(a ? json(*a) : json());
      send_json(res, {{"gene", gene}, {"section", view.atlas().section}, {"level", level}, {"image", map.image},
                      {"average", average}, {"cells", map.cells}});
    }));
    http.Get("/api/images", guarded([this](const httplib::Request& req, httplib::Response& res) {
      std::optional<int> section;
      if (req.has_param("section")) section = sections.at(req.get_param_value("section")).atlas().section;
      std::optional<std::string> gene;
      if (req.has_param("gene")) gene = req.get_param_value("gene");
      json out = json::array();
      for (const ImageSummary& image : data().images(gene, section)) out.push_back(image_json(image));
      send_json(res, out);
    }));
    http.Get(R"(/api/images/([^/]+))", guarded([this](const httplib::Request& req, httplib::Response& res) {
      send_json(res, image_json(data().image(image_id(req.matches[1].str()))));
    }));
    http.Get(R"(/api/images/([^/]+)/fit)", guarded([this](const httplib::Request& req, httplib::Response& res) {
      const std::int64_t id = image_id(req.matches[1].str());
      const ImageSummary image = data().image(id);
      const Positions points = data().fitted_control_points(id);
      json flat = json::array();
      for (Eigen::Index i = 0; i < points.rows(); ++i) flat.push_back(points(i, 0)), flat.push_back(points(i, 1));
      send_json(res, {{"image", id}, {"section", image.section}, {"width", image.width}, {"height", image.height},
                      {"control_points", flat}});
    }));
    http.Get(R"(/api/images/([^/]+)/overlay\.png)", guarded([this](const httplib::Request& req, httplib::Response& res) {
      const std::int64_t id = image_id(req.matches[1].str());
      const ImageSummary image = data().image(id);
      const std::string png = overlay_png(sections.at(image.section), data().image_pixels(id), data().fitted_control_points(id));
      res.set_content(png, "image/png");
    }));
    http.Put(R"(/api/images/([^/]+)/fit)", guarded([this](const httplib::Request& req, httplib::Response& res) {
      require_write_token(req);
      const std::int64_t id = image_id(req.matches[1].str());
      const json body = parse_body(req);
      const ImageSummary image = data().image(id);
      const Positions points = parse_corrected_fit(body, sections.at(image.section), image.width, image.height,
                                                   data().fitted_control_points(id));
      send_json(res, image_json(data().save_fit(id, points)));
    }));
    http.Post("/api/query", guarded([this](const httplib::Request& req, httplib::Response& res) {
      const QueryRequest query = parse_query_request(parse_body(req), sections, {options.max_top});
      ExpressionBackend& backend = data();
      const QuerySlot slot(*this);
      const auto start = std::chrono::steady_clock::now();
      const QueryAnswer answer = backend.query(query);
      const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
      json results = json::array();
      for (const RankedGene& r : answer.results) results.push_back({{"gene", r.gene}, {"error", r.error}});
      send_json(res, {{"results", results}, {"milliseconds", ms}, {"engine", answer.engine}});
    }));

    http.Get(R"(/api/.*)", guarded([](const httplib::Request& req, httplib::Response&) {
      throw not_found(fmt::format("no API endpoint GET {}", req.path.substr(0, 80)));
    }));
    http.Get(R"(/.*)", guarded([](const httplib::Request& req, httplib::Response& res) {
      const WebAsset asset = find_web_asset(req.path);
      res.set_content(asset.bytes.data(), asset.bytes.size(), std::string(asset.content_type).c_str());
    }));
  }
};

Server::Server(std::vector<atlas::Atlas> sections, ServerOptions options, std::shared_ptr<ExpressionBackend> backend)
    : impl_(std::make_unique<Impl>(std::move(sections), std::move(options), std::move(backend))) {}

Server::~Server() { stop(); }

namespace {

// Debian's compiled cpp-httplib listens with a backlog of 5: in a burst of connections the
// kernel drops SYNs beyond it, and their clients retry a second later (a health check
// then takes 1 s). Listening again on the bound socket raises the backlog; the socket is
// found by its port, as httplib does not expose it.
void raise_listen_backlog(int port) {
  constexpr int kListenBacklog = 512;
  for (int fd = 0; fd < 4096; ++fd) {
    int listening = 0;
    socklen_t size = sizeof listening;
    if (getsockopt(fd, SOL_SOCKET, SO_ACCEPTCONN, &listening, &size) != 0 || !listening) continue;
    sockaddr_storage address{};
    socklen_t address_size = sizeof address;
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&address), &address_size) != 0) continue;
    int bound = -1;
    if (address.ss_family == AF_INET) bound = ntohs(reinterpret_cast<const sockaddr_in&>(address).sin_port);
    if (address.ss_family == AF_INET6) bound = ntohs(reinterpret_cast<const sockaddr_in6&>(address).sin6_port);
    if (bound == port) ::listen(fd, kListenBacklog);
  }
}

}  // namespace

int Server::bind() {
  auto& impl = *impl_;
  if (impl.options.port == 0) {
    impl.bound_port = impl.http.bind_to_any_port(impl.options.host);
  } else if (impl.http.bind_to_port(impl.options.host, impl.options.port)) {
    impl.bound_port = impl.options.port;
  }
  if (impl.bound_port < 0)
    throw Error(fmt::format("serve: cannot listen on {}:{} (in use, or not an address of this machine)",
                            impl.options.host, impl.options.port));
  raise_listen_backlog(impl.bound_port);
  return impl.bound_port;
}

void Server::run() {
  GENEATLAS_ASSERT(impl_->bound_port >= 0, "Server::run before bind");
  impl_->http.listen_after_bind();
}

void Server::stop() {
  impl_->http.stop();
  impl_->http.stop_gate();
}

int Server::port() const { return impl_->bound_port; }

}  // namespace geneatlas::server
