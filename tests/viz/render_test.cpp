// Pictures of an atlas: region colours where the level-k quads are, black crease curves and
// crease vertices, white outside; SVG output that is a well-formed document.
#include "geneatlas/viz/render.h"

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <regex>
#include <string>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>

#include "geneatlas/core/error.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/subdiv/hierarchy.h"
#include "support/shapes.h"

namespace geneatlas::viz {
namespace {

using ::testing::HasSubstr;

atlas::Atlas test_atlas() { return test::as_atlas(test::jittered(test::t_junction(4), 0.1, 41)); }

cv::Vec3b bgr(const std::string& hex) {
  const cv::Scalar s = parse_color(hex);
  return {static_cast<uchar>(s[0]), static_cast<uchar>(s[1]), static_cast<uchar>(s[2])};
}

cv::Vec3b pixel_at(const cv::Mat& picture, const cv::Point2d& p) {
  return picture.at<cv::Vec3b>(cvRound(p.y), cvRound(p.x));
}

bool is_dark(const cv::Vec3b& c) { return c[0] < 80 && c[1] < 80 && c[2] < 80; }

TEST(ParseColor, ReadsRrGgBbAsBgr) {
  EXPECT_EQ(parse_color("#ff8000"), cv::Scalar(0, 128, 255));
  EXPECT_THROW(parse_color("ff8000"), Error);
  EXPECT_THROW(parse_color("#ff80"), Error);
}

TEST(PictureFrame, MapsTheAtlasBoxIntoTheMarginsWithYDown) {
  Positions p(2, 2);
  p << 10, 5, 110, 55;  // 100 x 50 um
  const PictureFrame f = frame_for(p, 240);
  EXPECT_DOUBLE_EQ(f.scale, 2.0);
  EXPECT_EQ(f.height, 140);
  EXPECT_EQ(f.to_pixel(10, 55), cv::Point2d(20, 20));     // top left (dorsal anterior)
  EXPECT_EQ(f.to_pixel(110, 5), cv::Point2d(220, 120));   // bottom right
}

TEST(RenderPng, FillsEveryLevelKQuadWithItsRegionColour) {
  const atlas::Atlas a = test_atlas();
  for (int k : {0, 2}) {
    RenderOptions options;
    options.level = k;
    options.width_px = 800;
    options.draw_quads = options.draw_creases = options.draw_crease_vertices = false;
    const cv::Mat picture = render_png(a, options);
    const subdiv::Hierarchy h(a.mesh, k);
    const Positions p = h.positions(a.mesh.vertices, k);
    const PictureFrame f = frame_for(p, options.width_px);
    ASSERT_EQ(picture.cols, 800);
    ASSERT_EQ(picture.rows, f.height);
    for (int q = 0; q < h.level(k).num_quads(); ++q) {
      const auto c = h.quad_corners(p, k, q);
      const Vec2 centroid = (c[0] + c[1] + c[2] + c[3]) / 4;
      const int region = h.level(k).quad_regions[q];
      EXPECT_EQ(pixel_at(picture, f.to_pixel(centroid.x(), centroid.y())), bgr(a.regions[a.region_index(region)].color))
          << "level " << k << " quad " << q;
    }
    EXPECT_EQ(picture.at<cv::Vec3b>(2, 2), cv::Vec3b(255, 255, 255));  // the margin stays white
  }
}

TEST(RenderPng, DrawsCreaseCurvesAndCreaseVerticesInBlack) {
  const atlas::Atlas a = test_atlas();
  RenderOptions options;
  options.level = 3;
  options.width_px = 800;
  options.draw_quads = false;
  const cv::Mat picture = render_png(a, options);
  const subdiv::Hierarchy h(a.mesh, 3);
  const Positions p = h.positions(a.mesh.vertices, 3);
  const PictureFrame f = frame_for(p, options.width_px);
  for (const auto& line : subdiv::crease_polylines(h, subdiv::extract_crease_curves(h), p, 3))
    for (Eigen::Index i = 0; i + 1 < line.points.rows(); ++i) {
      const Eigen::RowVector2d mid = (line.points.row(i) + line.points.row(i + 1)) / 2;
      EXPECT_TRUE(is_dark(pixel_at(picture, f.to_pixel(mid.x(), mid.y())))) << "crease segment " << i;
    }
  for (int v : a.mesh.crease_vertices)
    EXPECT_EQ(pixel_at(picture, f.to_pixel(p(v, 0), p(v, 1))), cv::Vec3b(0, 0, 0)) << "crease vertex " << v;
  // Without creases, the middle of a crease segment has a region colour.
  options.draw_creases = options.draw_crease_vertices = false;
  const cv::Mat plain = render_png(a, options);
  const Eigen::RowVector2d on_crease = (p.row(a.mesh.crease_vertices.back()) + p.row(test::grid_vertex(4, 3, 2))) / 2;
  EXPECT_FALSE(is_dark(pixel_at(plain, f.to_pixel(on_crease.x(), on_crease.y()))));
}

TEST(RenderPng, RejectsOutOfRangeOptions) {
  RenderOptions options;
  options.level = 9;
  EXPECT_THROW(render_png(test_atlas(), options), Error);
  options.level = 1;
  options.width_px = 4;
  EXPECT_THROW(render_png(test_atlas(), options), Error);
}

// Tags balance: every opening tag is self-closed or closed in order, quotes pair up.
void expect_well_formed(const std::string& xml) {
  std::vector<std::string> open;
  const std::regex tag(R"(<(/?)([a-zA-Z]+)([^<>]*?)(/?)>)");
  std::size_t consumed = 0;
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), tag); it != std::sregex_iterator(); ++it) {
    const std::smatch& m = *it;
    const std::string between = xml.substr(consumed, m.position() - consumed);
    EXPECT_EQ(between.find_first_of("<>"), std::string::npos) << "stray bracket before " << m.str();
    consumed = m.position() + m.length();
    const std::string whole = m.str();
    EXPECT_EQ(std::count(whole.begin(), whole.end(), '"') % 2, 0) << whole;
    if (m[1] == "/") {
      ASSERT_FALSE(open.empty()) << "closing " << m[2] << " with nothing open";
      EXPECT_EQ(open.back(), m[2]);
      open.pop_back();
    } else if (m[4] != "/") {
      open.push_back(m[2]);
    }
  }
  EXPECT_TRUE(open.empty()) << open.size() << " tags left open";
}

int count(const std::string& text, const std::string& what) {
  int n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(RenderSvg, IsAWellFormedDocumentWithOneElementPerQuadCurveAndCreaseVertex) {
  const atlas::Atlas a = test_atlas();
  RenderOptions options;
  options.level = 2;
  const std::string svg = render_svg(a, options);
  EXPECT_EQ(svg.rfind("<svg xmlns=\"http://www.w3.org/2000/svg\"", 0), 0u);
  EXPECT_THAT(svg, ::testing::EndsWith("</svg>\n"));
  expect_well_formed(svg);
  const subdiv::Hierarchy h(a.mesh, 2);
  int closed = 0, open = 0;
  for (const auto& curve : subdiv::extract_crease_curves(h)) (curve.closed ? closed : open)++;
  EXPECT_EQ(count(svg, "<polygon"), h.level(2).num_quads() + closed);
  EXPECT_EQ(count(svg, "<polyline"), open);
  EXPECT_EQ(count(svg, "<circle"), static_cast<int>(a.mesh.crease_vertices.size()));
  for (const auto& region : a.regions) EXPECT_THAT(svg, HasSubstr("fill=\"" + region.color + "\""));
}

TEST(RenderToFile, WritesPngOrSvgByExtension) {
  const auto folder = std::filesystem::temp_directory_path() / fmt::format("geneatlas_render_{}", ::getpid());
  std::filesystem::create_directories(folder);
  RenderOptions options;
  options.level = 1;
  options.width_px = 300;
  render_to_file(test_atlas(), options, folder / "atlas.png");
  const cv::Mat read = cv::imread((folder / "atlas.png").string());
  EXPECT_EQ(read.cols, 300);
  render_to_file(test_atlas(), options, folder / "atlas.svg");
  EXPECT_GT(std::filesystem::file_size(folder / "atlas.svg"), 100u);
  try {
    render_to_file(test_atlas(), options, folder / "atlas.gif");
    ADD_FAILURE() << "a .gif was accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("must end in .png or .svg"));
  }
  std::filesystem::remove_all(folder);
}

}  // namespace
}  // namespace geneatlas::viz
