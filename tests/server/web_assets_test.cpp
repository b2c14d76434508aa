#include "geneatlas/server/web_assets.h"

#include <gtest/gtest.h>

#include "geneatlas/server/http_error.h"

namespace geneatlas::server {
namespace {

int status_of(std::string_view path) {
  try {
    find_web_asset(path);
  } catch (const HttpError& e) {
    return e.status();
  }
  return 200;
}

TEST(WebAssets, EveryEmbeddedFileIsFoundByItsPath) {
  const auto files = embedded_web_files();
  ASSERT_FALSE(files.empty());
  for (const EmbeddedFile& f : files) {
    const WebAsset asset = find_web_asset(std::string("/").append(f.name));
    EXPECT_EQ(asset.bytes, f.bytes);
    EXPECT_FALSE(f.name.starts_with("/")) << f.name;
  }
  EXPECT_EQ(find_web_asset("/").name, "index.html");
  EXPECT_EQ(find_web_asset("/index.html").content_type, "text/html; charset=utf-8");
}

TEST(WebAssets, TraversalAndOddBytesAre400UnknownNames404) {
  for (std::string_view path : {"/..", "/../etc/passwd", "/a/../index.html", "/./index.html", "/a\\b",
                                "/%2e%2e/x", "/index.html/."})
    EXPECT_EQ(status_of(path), 400) << path;
  EXPECT_EQ(status_of(std::string_view("/index.html\0", 12)), 400);
  EXPECT_EQ(status_of("/etc/passwd"), 404);
  EXPECT_EQ(status_of("/index.htm"), 404);
  EXPECT_EQ(status_of("/...."), 404);  // a name of dots, not a traversal
  // "%c0%ae" decodes to an overlong '.': not UTF-8, and its message was a 500 (issue 19).
  EXPECT_EQ(status_of("/\xC0\xAE\xC0\xAE/\xC0\xAE\xC0\xAE/etc/passwd"), 400);
  EXPECT_EQ(status_of("/\xFF\xFE.js"), 400);
}

}  // namespace
}  // namespace geneatlas::server
