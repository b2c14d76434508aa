#include "geneatlas/image/decode.h"

#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "geneatlas/core/error.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas_test_config.h"
#include "synthetic_section.h"
#include "truth.h"

namespace geneatlas::image {
namespace {

std::vector<std::uint8_t> encode(const cv::Mat& image, const std::string& extension,
                                 std::vector<int> params = {}) {
  std::vector<std::uint8_t> bytes;
  EXPECT_TRUE(cv::imencode(extension, image, bytes, params));
  return bytes;
}

cv::Mat small_colour() {
  cv::Mat m(37, 53, CV_8UC3);
  cv::randu(m, 0, 255);
  return m;
}

void expect_error(const std::vector<std::uint8_t>& bytes, const std::string& fragment) {
  try {
    decode_image(bytes, "test-image");
    FAIL() << "no error; expected one mentioning '" << fragment << "'";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("test-image"), std::string::npos) << message;
    EXPECT_NE(message.find(fragment), std::string::npos) << message;
  }
}

TEST(Decode, HeadersGiveTheSizeOfEveryFormat) {
  const cv::Mat colour = small_colour();
  cv::Mat grey16(41, 29, CV_16U, cv::Scalar(40000));
  for (const auto& [bytes, format] : {std::pair{encode(colour, ".png"), ImageFormat::png},
                                      std::pair{encode(colour, ".jpg"), ImageFormat::jpeg},
                                      std::pair{encode(colour, ".tif"), ImageFormat::tiff}}) {
    const ImageHeader h = read_image_header(bytes, "x");
    EXPECT_EQ(h.format, format);
    EXPECT_EQ(h.width, 53);
    EXPECT_EQ(h.height, 37);
  }
  const ImageHeader h = read_image_header(encode(grey16, ".tif"), "x");
  EXPECT_EQ(h.width, 29);
  EXPECT_EQ(h.height, 41);
  // Big-endian TIFF, written by hand: header, one directory with width 300 and length 200.
  const std::vector<std::uint8_t> motorola{'M', 'M', 0, 42, 0, 0, 0,  8,   0, 2, 1, 0, 0,
                                           3,   0,   0, 0,  1, 1, 44, 0,   0, 1, 1, 0, 4,
                                           0,   0,   0, 1,  0, 0, 0,  200, 0, 0, 0, 0};
  const ImageHeader m = read_image_header(motorola, "x");
  EXPECT_EQ(m.width, 300);
  EXPECT_EQ(m.height, 200);
}

TEST(Decode, RoundTripsKeepDepthAndChannels) {
  const cv::Mat colour = small_colour();
  const cv::Mat png = decode_image(encode(colour, ".png"), "x");
  EXPECT_EQ(png.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(png, colour, cv::NORM_INF), 0);
  cv::Mat grey16(41, 29, CV_16U);
  cv::randu(grey16, 0, 65535);
  const cv::Mat tiff = decode_image(encode(grey16, ".tif"), "x");
  EXPECT_EQ(tiff.type(), CV_16UC1);
  EXPECT_EQ(cv::norm(tiff, grey16, cv::NORM_INF), 0);
  cv::Mat bgra(10, 12, CV_8UC4, cv::Scalar(10, 20, 30, 128));
  EXPECT_EQ(decode_image(encode(bgra, ".png"), "x").type(), CV_8UC3) << "alpha is dropped";
}

// Sizes are patched into the headers of tiny files: decoding them would need gigabytes,
// so only a refusal before decoding lets these tests pass quickly.
TEST(Decode, AbsurdSizesAreRefusedBeforeDecoding) {
  auto png = encode(small_colour(), ".png");
  png[16] = 0, png[17] = 0, png[18] = 0xEA, png[19] = 0x60;  // width 60000
  expect_error(png, "exceeds the limit of 50000");
  auto jpeg = encode(small_colour(), ".jpg");
  for (std::size_t i = 2; i + 9 < jpeg.size(); ++i)
    if (jpeg[i] == 0xFF && jpeg[i + 1] == 0xC0) {  // SOF0: height at +5, width at +7
      jpeg[i + 5] = 0xEA, jpeg[i + 6] = 0x60;
      break;
    }
  expect_error(jpeg, "exceeds the limit");
  const std::vector<std::uint8_t> tiff{
      'I', 'I', 42, 0, 8, 0, 0, 0, 2, 0, 0,  1, 4, 0, 1, 0, 0, 0, 0x50, 0xC3,
      0,   0,   1,  1, 4, 0, 1, 0, 0, 0, 10, 0, 0, 0, 0, 0, 0, 0};  // 50000 x 10: allowed by size
  EXPECT_EQ(read_image_header(tiff, "x").width, 50000);
  auto wide = tiff;
  wide[18] = 0x51;  // 50001
  expect_error(wide, "exceeds the limit");
  EXPECT_THROW(decode_image(encode(small_colour(), ".png"), "x", 40), Error)
      << "a caller's own limit";
}

TEST(Decode, TruncatedAndCorruptFilesAreErrors) {
  const cv::Mat colour = small_colour();
  for (const std::string ext : {".png", ".jpg", ".tif"}) {
    auto bytes = encode(colour, ext);
    bytes.resize(bytes.size() / 2);
    EXPECT_THROW(decode_image(bytes, "test-image"), Error) << ext << " cut in half";
    auto tail_cut = encode(colour, ext);
    tail_cut.resize(tail_cut.size() - 4);
    if (ext != ".tif") {
      EXPECT_THROW(decode_image(tail_cut, "test-image"), Error) << ext << " missing its end";
    }
  }
  std::vector<std::uint8_t> noise(4096);
  std::mt19937 rng(3);
  for (auto& b : noise) b = static_cast<std::uint8_t>(rng());
  expect_error(noise, "not a PNG, JPEG or TIFF");
  expect_error({}, "empty");
  auto garbled = encode(colour, ".png");
  for (std::size_t i = 60; i < garbled.size() - 20; ++i)
    garbled[i] ^= 0x5A;  // compressed data garbled
  expect_error(garbled, "PNG");
  expect_error({0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A, 0, 0}, "IHDR");
  EXPECT_THROW(load_image(std::string(geneatlas::test::kBinaryDir) + "/no-such-image.png"), Error);
}

TEST(Decode, SixteenBitTiffAnalysesLikeEightBit) {
  auto spec = test::typical_section(700, 450, 50);
  spec.sixteen_bit = true;
  const auto section = test::draw_section(spec);
  const cv::Mat decoded = decode_image(encode(section.image, ".tif"), "x");
  ASSERT_EQ(decoded.type(), CV_16UC3);
  const ImageAnalysis a = analyze_image(decoded);
  EXPECT_TRUE(a.segmentation.quality.ok());
  EXPECT_GE(test::dice(a.segmentation.mask, section.outline_mask), 0.99);
  const auto cells = test::score_cells(a.cells.cells, section.cells, 2.0);
  EXPECT_GE(cells.f1(), 0.9);
  EXPECT_GE(cells.level_accuracy(), 0.9);
}

TEST(Decode, GreyJpegAnalyses) {
  auto spec = test::typical_section(700, 450, 51);
  spec.grey = true;
  const auto section = test::draw_section(spec);
  const cv::Mat decoded =
      decode_image(encode(section.image, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90}), "x");
  ASSERT_EQ(decoded.type(), CV_8UC1);
  const ImageAnalysis a = analyze_image(decoded);
  EXPECT_TRUE(a.segmentation.quality.ok());
  const double dice = test::dice(a.segmentation.mask, section.outline_mask);
  const auto cells = test::score_cells(a.cells.cells, section.cells, 2.0);
  std::printf("grey JPEG: Dice %.4f, cells F1 %.3f, level accuracy %.3f\n", dice, cells.f1(),
              cells.level_accuracy());
  EXPECT_GE(dice, 0.99);
  EXPECT_GE(cells.f1(), 0.9);
  EXPECT_GE(cells.level_accuracy(), 0.9);
}

}  // namespace
}  // namespace geneatlas::image
