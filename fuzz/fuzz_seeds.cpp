// Writes the generated seed inputs of the fuzz targets into CORPUS/<target>/seed_*:
// small images of every format and kind, label volumes, a packed file, a fit body.
// Usage: fuzz_seeds CORPUS (the committed seeds in fuzz/corpus were made with it).
#include <zlib.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "fuzz_packed_atlas.h"
#include "fuzz_section.h"
#include "geneatlas/query/packed_file.h"

namespace {

namespace fs = std::filesystem;
using namespace geneatlas;

void write(const fs::path& file, const std::string& bytes) {
  fs::create_directories(file.parent_path());
  std::ofstream(file, std::ios::binary) << bytes;
}

void images(const fs::path& dir) {
  cv::Mat colour(12, 16, CV_8UC3), grey(12, 16, CV_8UC1), grey16(12, 16, CV_16UC1), bgra(12, 16, CV_8UC4);
  cv::randu(colour, 0, 255), cv::randu(grey, 0, 255), cv::randu(grey16, 0, 65535), cv::randu(bgra, 0, 255);
  const struct {
    const char* name;
    const cv::Mat& image;
    const char* ext;
    std::vector<int> params;
  } seeds[] = {{"colour.png", colour, ".png", {}},
               {"grey.png", grey, ".png", {}},
               {"grey16.png", grey16, ".png", {}},
               {"bgra.png", bgra, ".png", {}},
               {"colour.jpg", colour, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 80}},
               {"grey.jpg", grey, ".jpg", {}},
               {"progressive.jpg", colour, ".jpg", {cv::IMWRITE_JPEG_PROGRESSIVE, 1}},
               {"colour.tif", colour, ".tif", {}},
               {"grey16.tif", grey16, ".tif", {}}};
  for (const auto& s : seeds) {
    std::vector<unsigned char> bytes;
    cv::imencode(s.ext, s.image, bytes, s.params);
    write(dir / (std::string("seed_") + s.name), {bytes.begin(), bytes.end()});
  }
}

void volumes(const fs::path& dir) {
  const std::string head = "NRRD0004\n# seed\ndimension: 3\nsizes: 4 3 2\nendian: little\n";
  std::string raw16;
  for (int i = 0; i < 24; ++i) raw16 += {static_cast<char>(i % 5), 0};
  write(dir / "seed_raw_uint16.nrrd", head + "type: uint16\nencoding: raw\nspacings: 25 25 25\n\n" + raw16);
  std::string raw32;
  for (int i = 0; i < 24; ++i) raw32 += {static_cast<char>(i % 7), 0, 0, 0};
  uLongf size = compressBound(static_cast<uLong>(raw32.size()));
  std::string gz(size, '\0');
  // gzip wrapping (window bits 15 + 16), as the CCFv3 files.
  z_stream z{};
  deflateInit2(&z, 9, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);
  z.next_in = reinterpret_cast<Bytef*>(raw32.data());
  z.avail_in = static_cast<uInt>(raw32.size());
  z.next_out = reinterpret_cast<Bytef*>(gz.data());
  z.avail_out = static_cast<uInt>(gz.size());
  deflate(&z, Z_FINISH);
  gz.resize(z.total_out);
  deflateEnd(&z);
  write(dir / "seed_gzip_uint32.nrrd",
        head + "type: uint32\nencoding: gzip\nspace directions: (25,0,0) (0,25,0) (0,0,25)\n\n" + gz);
}

void packed(const fs::path& dir) {
  const atlas::Atlas atlas = fuzz::packed_test_atlas();
  fs::create_directories(dir);
  const fs::path file = dir / "seed_two_genes.gaqpack";
  query::PackedFileWriter writer(file, atlas, {"Gad1", "Npy"}, {0, 2}, true);
  for (int gene = 0; gene < 2; ++gene) {
    std::vector<query::QuadCounts> counts(2 * query::kFinestPerLevel0);
    for (std::size_t q = 0; q < counts.size(); ++q)
      if ((q + gene) % 3 == 0) counts[q] = {static_cast<std::uint16_t>(q % 4), 1, 0, 2};
    writer.write(gene, counts);
  }
  writer.finish();
}

void fit_body(const fs::path& dir) {
  const Positions p = fuzz::fitted_control_points();
  nlohmann::json flat = nlohmann::json::array();
  for (Eigen::Index i = 0; i < p.rows(); ++i) flat.push_back(p(i, 0)), flat.push_back(p(i, 1));
  write(dir / "seed_fitted.json", nlohmann::json({{"control_points", flat}}).dump());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds CORPUS_FOLDER\n");
    return 2;
  }
  const fs::path corpus = argv[1];
  images(corpus / "image_header");
  volumes(corpus / "nrrd");
  packed(corpus / "packed_file");
  fit_body(corpus / "fit_body");
  std::printf("wrote seeds under %s\n", corpus.c_str());
  return 0;
}
