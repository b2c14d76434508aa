// Bounded load on loopback (issue 19): while 64 slow clients trickle header lines and a
// burst of 2,000 queries arrives on 16 connections, /api/health keeps answering within
// 100 ms, and every query answer equals the one given without load.
// The project's headers first: httplib.h's <resolv.h> defines _res, which breaks Eigen's.
#include "server/fake_backend.h"
#include "server/running_server.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

namespace geneatlas::server {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

constexpr int kSlowClients = 64;
constexpr int kQueries = 2000;
constexpr int kQueryConnections = 16;

const std::vector<std::string>& query_bodies() {
  static const std::vector<std::string> bodies = {
      R"({"section": 6, "regions": ["Thalamus"], "target": "high", "top": 5})",
      R"({"section": 6, "regions": ["Isocortex"], "target": {"gene": "Neurod6"}, "top": 4})",
      R"({"section": 6, "regions": ["TH"], "target": "high", "norm": "chi2", "top": 3})",
      R"({"section": 6, "region_paint": {"level": 1, "quads": [16, 17]}, "target": "none", "top": 6})"};
  return bodies;
}

// The ranking of an answer, without its timing.
std::string results_of(const httplib::Result& r) {
  return r && r->status == 200 ? json::parse(r->body)["results"].dump() : "status " + std::to_string(r ? r->status : 0);
}

double milliseconds_since(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

TEST(Load, HealthAnswersWithin100MsWhileSlowClientsAndAQueryBurstHitTheServer) {
  const test::RunningServer server({}, std::make_shared<test::FakeBackend>());
  std::vector<std::string> expected;
  for (const std::string& body : query_bodies())
    expected.push_back(results_of(server.client().Post("/api/query", body, "application/json")));
  for (const std::string& e : expected) ASSERT_EQ(e.rfind("[{", 0), 0u) << e;

  // 64 slow clients from four addresses (16 each, below the per-address cap), each sending
  // a header line every 100 ms and never finishing its request.
  std::vector<std::unique_ptr<test::RawClient>> slow;
  for (int i = 0; i < kSlowClients; ++i) {
    slow.push_back(std::make_unique<test::RawClient>(server.port(), fmt::format("127.0.0.{}", 2 + i % 4).c_str()));
    slow.back()->send("POST /api/query HTTP/1.1\r\nHost: x\r\n");
  }
  std::atomic<bool> done{false};
  std::thread trickle([&] {
    while (!done) {
      for (const auto& c : slow) c->send("X-Slow: 1\r\n");
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });

  // The health prober: a new connection every 10 ms, as a monitor would.
  std::vector<double> health_ms;
  int health_failures = 0;
  std::thread prober([&] {
    while (!done) {
      httplib::Client c = server.client();
      c.set_read_timeout(2, 0);
      const auto start = Clock::now();
      const auto r = c.Get("/api/health");
      health_ms.push_back(milliseconds_since(start));
      if (!r || r->status != 200) ++health_failures;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });

  // The burst: 2,000 queries on 16 kept-alive connections; a 503 (all query slots busy)
  // is retried, as the page does.
  std::vector<std::string> answers(kQueries);
  std::atomic<int> next{0}, retries{0};
  const auto burst_start = Clock::now();
  std::vector<std::thread> senders;
  for (int t = 0; t < kQueryConnections; ++t)
    senders.emplace_back([&] {
      httplib::Client c = server.client();
      c.set_keep_alive(true);
      for (int i = next++; i < kQueries; i = next++) {
        const std::string& body = query_bodies()[i % query_bodies().size()];
        auto r = c.Post("/api/query", body, "application/json");
        while (r && r->status == 503) {
          ++retries;
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
          r = c.Post("/api/query", body, "application/json");
        }
        answers[i] = results_of(r);
      }
    });
  for (auto& s : senders) s.join();
  const double burst_ms = milliseconds_since(burst_start);
  done = true;
  prober.join();
  trickle.join();

  int different = 0;
  for (int i = 0; i < kQueries; ++i) different += answers[i] != expected[i % expected.size()];
  EXPECT_EQ(different, 0) << "query answers under load differ from those without";
  ASSERT_FALSE(health_ms.empty());
  std::vector<double> sorted = health_ms;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2], p99 = sorted[sorted.size() * 99 / 100], worst = sorted.back();
  std::printf("load: %d queries in %.0f ms (%.0f/s, %d retried after 503); %zu health checks: median %.1f ms, "
              "p99 %.1f ms, max %.1f ms; %d slow clients held\n",
              kQueries, burst_ms, kQueries / burst_ms * 1000, retries.load(), sorted.size(), median, p99, worst,
              kSlowClients);
  EXPECT_EQ(health_failures, 0);
  EXPECT_LT(worst, 100.0) << "a health check took " << worst << " ms";
  // The slow clients were never answered but, past the request time limit, with 408.
  for (const auto& c : slow) {
    const std::string answer = c->receive(0.001);
    EXPECT_TRUE(answer.empty() || test::status_of(answer) == 408) << answer.substr(0, 80);
  }
}

}  // namespace
}  // namespace geneatlas::server
