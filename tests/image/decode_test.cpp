#include "geneatlas/image/decode.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <zlib.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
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
  // Alpha 128 of 255 over white: 10 * 128/255 + 255 * 127/255 = 132.0, and so on.
  cv::Mat bgra(10, 12, CV_8UC4, cv::Scalar(10, 20, 30, 128));
  const cv::Mat composited = decode_image(encode(bgra, ".png"), "x");
  ASSERT_EQ(composited.type(), CV_8UC3);
  EXPECT_EQ(composited.at<cv::Vec3b>(4, 5), cv::Vec3b(132, 137, 142));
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
  EXPECT_THROW(decode_image(encode(small_colour(), ".png"), "x", {.max_side = 40}), Error)
      << "a caller's own limit";
}

// A 1.1 MB PNG of 20,000 x 20,000 took 58 s and 6.2 GB: the pixel count is checked from
// the header too (the size here is patched into a tiny file's header).
TEST(Decode, PixelCountIsLimitedBeforeDecoding) {
  auto png = encode(small_colour(), ".png");
  png[16] = 0, png[17] = 0, png[18] = 0x4E, png[19] = 0x20;  // width 20000
  png[20] = 0, png[21] = 0, png[22] = 0x4E, png[23] = 0x20;  // height 20000
  expect_error(png, "20000 x 20000 px (400000000 pixels) exceeds the limit of 150000000 pixels");
}

TEST(Decode, ACallersPixelLimit) {
  EXPECT_EQ(decode_image(encode(small_colour(), ".png"), "x", {.max_pixels = 53 * 37}).cols, 53);
  try {
    decode_image(encode(small_colour(), ".tif"), "x", {.max_pixels = 53 * 37 - 1});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("exceeds the limit of 1960 pixels"), std::string::npos) << e.what();
  }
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

// A grey + alpha PNG (colour type 4), written by hand: OpenCV writes no such files.
std::vector<std::uint8_t> grey_alpha_png(const cv::Mat& grey, std::uint8_t alpha) {
  std::vector<std::uint8_t> png{0x89, 'P', 'N', 'G', 0x0D, 0x0A, 0x1A, 0x0A};
  const auto chunk = [&png](const char* type, const std::vector<std::uint8_t>& data) {
    const auto be32 = [&png](std::uint32_t v) {
      for (int shift = 24; shift >= 0; shift -= 8) png.push_back(static_cast<std::uint8_t>(v >> shift));
    };
    be32(static_cast<std::uint32_t>(data.size()));
    std::vector<std::uint8_t> typed(type, type + 4);
    typed.insert(typed.end(), data.begin(), data.end());
    png.insert(png.end(), typed.begin(), typed.end());
    be32(static_cast<std::uint32_t>(crc32(0, typed.data(), static_cast<uInt>(typed.size()))));
  };
  const auto w = static_cast<std::uint32_t>(grey.cols), h = static_cast<std::uint32_t>(grey.rows);
  chunk("IHDR", {static_cast<std::uint8_t>(w >> 24), static_cast<std::uint8_t>(w >> 16), static_cast<std::uint8_t>(w >> 8),
                 static_cast<std::uint8_t>(w), static_cast<std::uint8_t>(h >> 24), static_cast<std::uint8_t>(h >> 16),
                 static_cast<std::uint8_t>(h >> 8), static_cast<std::uint8_t>(h), 8, 4, 0, 0, 0});
  std::vector<std::uint8_t> raw;
  for (int r = 0; r < grey.rows; ++r) {
    raw.push_back(0);  // filter: none
    for (int c = 0; c < grey.cols; ++c) raw.insert(raw.end(), {grey.at<std::uint8_t>(r, c), alpha});
  }
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::vector<std::uint8_t> packed(size);
  EXPECT_EQ(compress(packed.data(), &size, raw.data(), static_cast<uLong>(raw.size())), Z_OK);
  packed.resize(size);
  chunk("IDAT", packed);
  chunk("IEND", {});
  return png;
}

// Issue 19: a grey + alpha PNG and a grey picture saved as RGB gave 0 expressing cells
// where the same pixels as grey gave 2,625 high. Both decode to the grey image now.
TEST(Decode, GreyWithAlphaAndGreySavedAsColourDecodeAsGrey) {
  auto spec = test::typical_section(700, 450, 52);
  spec.grey = true;
  const cv::Mat grey = test::draw_section(spec).image;
  ASSERT_EQ(grey.type(), CV_8UC1);
  const cv::Mat from_alpha = decode_image(grey_alpha_png(grey, 255), "x");
  ASSERT_EQ(from_alpha.type(), CV_8UC1);
  EXPECT_EQ(cv::norm(from_alpha, grey, cv::NORM_INF), 0);
  cv::Mat as_colour;
  cv::cvtColor(grey, as_colour, cv::COLOR_GRAY2BGR);
  for (const std::string ext : {".png", ".tif", ".jpg"}) {
    const cv::Mat decoded = decode_image(encode(as_colour, ext), "x");
    ASSERT_EQ(decoded.type(), CV_8UC1) << ext;
    if (ext != ".jpg") {
      EXPECT_EQ(cv::norm(decoded, grey, cv::NORM_INF), 0) << ext;
    }
  }
  // Transparent means bare slide: white.
  EXPECT_EQ(cv::countNonZero(decode_image(grey_alpha_png(grey, 0), "x") != 255), 0);
  // A colour picture stays colour: one pixel with a tint is enough.
  as_colour.at<cv::Vec3b>(10, 10) = cv::Vec3b(200, 180, 190);
  EXPECT_EQ(decode_image(encode(as_colour, ".png"), "x").type(), CV_8UC3);

  const ImageAnalysis from_grey = analyze_image(grey), from_png = analyze_image(from_alpha);
  EXPECT_GT(from_grey.cells.cells.size(), 100u);
  EXPECT_EQ(from_png.counts, from_grey.counts);
}

// libjpeg decodes a stream damaged in the middle into wrong pixels and only warns; the
// image was analysed and stored as flagged. Now its warning is an error. (JPEG has no
// checksum: damage that happens to form valid codes to the end cannot be told; random
// bytes did so once in ten places of this image, and are left out.)
TEST(Decode, JpegCorruptedMidStreamIsRefused) {
  auto spec = test::typical_section(700, 450, 53);
  const std::vector<std::uint8_t> good = encode(test::draw_section(spec).image, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 90});
  ASSERT_EQ(decode_image(good, "x").type(), CV_8UC3);
  const auto expect_refused = [](const std::vector<std::uint8_t>& bad, const std::string& what) {
    try {
      decode_image(bad, "damaged.jpg");
      ADD_FAILURE() << what << ": decoded";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("damaged.jpg: JPEG data is corrupt"), std::string::npos) << what << ": " << e.what();
    }
  };
  std::mt19937 rng(7);
  for (int trial = 0; trial < 5; ++trial) {
    const std::size_t at = good.size() / 3 + trial * good.size() / 10;
    auto garbage = good, zeros = good, lost = good, marker = good;
    for (std::size_t i = at; i < at + 64; ++i) garbage[i] = static_cast<std::uint8_t>(rng());
    std::fill(zeros.begin() + at, zeros.begin() + at + 512, 0);
    lost.erase(lost.begin() + at, lost.begin() + at + 1000);  // a chunk lost in transfer
    marker[at] = 0xFF, marker[at + 1] = 0xD0;  // a stray restart marker
    expect_refused(garbage, fmt::format("64 random bytes at {}", at));
    expect_refused(zeros, fmt::format("512 zero bytes at {}", at));
    expect_refused(lost, fmt::format("1000 bytes lost at {}", at));
    expect_refused(marker, fmt::format("a marker at {}", at));
  }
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
