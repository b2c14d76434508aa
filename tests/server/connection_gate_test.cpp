// The gate's reading of request heads (connection_gate.h), byte by byte.
#include "geneatlas/server/connection_gate.h"

#include <gtest/gtest.h>

namespace geneatlas::server {
namespace {

using Verdict = RequestCheck::Verdict;

TEST(CheckRequest, WaitsForTheWholeHeadAndBody) {
  const std::string get = "GET /api/health HTTP/1.1\r\nHost: x\r\n\r\n";
  for (std::size_t n = 0; n < get.size(); ++n) EXPECT_EQ(check_request(get.substr(0, n), 100).verdict, Verdict::incomplete) << n;
  const RequestCheck whole = check_request(get, 100);
  EXPECT_EQ(whole.verdict, Verdict::complete);
  EXPECT_EQ(whole.length, get.size());
  EXPECT_FALSE(whole.close);
  // A pipelined second request is not part of the first.
  EXPECT_EQ(check_request(get + "GET /x", 100).length, get.size());

  const std::string post = "POST /api/query HTTP/1.1\r\ncontent-length: 7\r\nConnection: close\r\n\r\n{\"a\":1}";
  const RequestCheck head_only = check_request(post.substr(0, post.size() - 1), 100);
  EXPECT_EQ(head_only.verdict, Verdict::incomplete);
  EXPECT_TRUE(head_only.head_complete);
  const RequestCheck body = check_request(post, 100);
  EXPECT_EQ(body.verdict, Verdict::complete);
  EXPECT_EQ(body.length, post.size());
  EXPECT_TRUE(body.close);
  EXPECT_EQ(check_request("GET / HTTP/1.0\n\n", 0).verdict, Verdict::complete);  // bare LF line ends
}

TEST(CheckRequest, RefusesWhatCppHttplibWouldMisreadOrWaitFor) {
  const auto refusal = [](const std::string& bytes, std::size_t max_body = 1000) {
    const RequestCheck c = check_request(bytes, max_body);
    EXPECT_EQ(c.verdict, Verdict::refused) << bytes.substr(0, 60);
    return std::to_string(c.status) + " " + c.reason;
  };
  // "Content-Length: -5" got no answer at all (strtoull made it 2^64 - 5).
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: -5\r\n\r\n"), "400 Content-Length \"-5\" is not a number of bytes");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 1e3\r\n\r\n").substr(0, 3), "400");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 99999999999999999999\r\n\r\n").substr(0, 3), "400");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 3\r\nContent-Length: 4\r\n\r\nabcd"),
            "400 two different Content-Length headers");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nContent-Length: 1001\r\n\r\n"),
            "413 request body of 1001 bytes is too large: the limit is 1000 bytes");
  EXPECT_EQ(refusal("POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n").substr(0, 3), "411");
  EXPECT_EQ(refusal("GET / HTTP/1.1\r\nno colon here\r\n\r\n"), "400 a header line has no ':'");
  EXPECT_EQ(refusal("\r\n"), "400 the request line is empty");
  // Too long: refused as soon as the limit is passed, not when the client stops sending.
  EXPECT_EQ(refusal("GET /" + std::string(kMaxRequestLineBytes, 'a')).substr(0, 3), "414");
  EXPECT_EQ(refusal("GET / HTTP/1.1\r\nX-Long: " + std::string(kMaxRequestHeadBytes, 'b')).substr(0, 3), "431");
  std::string many = "GET / HTTP/1.1\r\n";
  while (many.size() <= kMaxRequestHeadBytes) many += "X-Header: value\r\n";
  EXPECT_EQ(refusal(many + "\r\n").substr(0, 3), "431");
}

}  // namespace
}  // namespace geneatlas::server
