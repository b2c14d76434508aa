// `geneatlas fit --section auto` on the real coronal sections of DeepSlice's example brain
// (../shared/data/deepslice_glta, its README), against DeepSlice's own registration: per
// image the section chosen over the whole default set (both planes) and its plane index,
// DeepSlice's anterior-posterior estimate (QuickNII y of the section's centre, in the same
// 25 um voxels: this CCFv3 copy's second index grows anterior as QuickNII's y does) and the
// standard coronal section nearest to it; then the share of images whose chosen section
// is that one or its neighbour (goal >= 90%), and the time of the choice.
// Usage: deepslice_report [data_dir=../shared/data/deepslice_glta] [overlay_dir]
//        (overlay_dir: writes <image>_overlay.png, the fitted crease network on the image)
#include <chrono>
#include <cmath>
#include <ctime>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "geneatlas/atlas/embedded.h"
#include "geneatlas/fit/fitter.h"
#include "geneatlas/fit/from_image.h"
#include "geneatlas/fit/output.h"
#include "geneatlas/image/analysis.h"
#include "geneatlas/image/decode.h"

#include "statistics.h"

namespace {

using namespace geneatlas;
namespace fs = std::filesystem;

struct Slice {
  std::string file;
  double ap_index = 0;        // DeepSlice's anterior-posterior position, 25 um voxels
  double pixel_size_um = 0;   // from the width vector |u| over the image width
};

std::vector<Slice> read_alignment(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error("cannot open " + file.string());
  const nlohmann::json json = nlohmann::json::parse(in);
  std::vector<Slice> out;
  for (const auto& s : json.at("slices")) {
    const auto a = s.at("anchoring").get<std::vector<double>>();
    const double width = s.at("width").get<double>();
    Slice slice;
    slice.file = s.at("filename").get<std::string>();
    slice.ap_index = a[1] + (a[4] + a[7]) / 2;  // o_y + (u_y + v_y) / 2, the README's formula
    slice.pixel_size_um = std::hypot(a[3], a[4], a[5]) * 25.0 / width;
    out.push_back(slice);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path data = argc > 1 ? argv[1] : "../shared/data/deepslice_glta";
  const fs::path overlays = argc > 2 ? argv[2] : "";
  if (!fs::exists(data / "deepslice_alignment.json")) {
    std::printf("no DeepSlice data at %s (deepslice_alignment.json): nothing to report\n", data.string().c_str());
    return 0;
  }
  if (!overlays.empty()) fs::create_directories(overlays);
  cv::setNumThreads(1);
  const std::vector<atlas::Atlas>& set = atlas::default_atlas_set();
  std::vector<fit::Fitter> fitters;
  std::vector<const atlas::Atlas*> coronal;
  for (const atlas::Atlas& a : set) {
    fitters.emplace_back(a);
    if (a.plane == atlas::Plane::coronal && a.plane_index) coronal.push_back(&a);
  }
  if (coronal.empty()) {
    std::printf("the default set has no coronal section\n");
    return 1;
  }
  // The standard coronal section nearest to a plane index, and the position of a section
  // in the coronal series.
  auto nearest = [&](double index) {
    std::size_t best = 0;
    for (std::size_t i = 1; i < coronal.size(); ++i)
      if (std::abs(*coronal[i]->plane_index - index) < std::abs(*coronal[best]->plane_index - index)) best = i;
    return best;
  };
  auto series_position = [&](int section) -> int {
    for (std::size_t i = 0; i < coronal.size(); ++i)
      if (coronal[i]->section == section) return static_cast<int>(i);
    return -1000;
  };

  std::printf("%-30s %8s %8s | %7s %8s %6s | %6s %6s %7s %7s %s\n", "image", "DS_y", "nearest", "chosen", "plane", "index",
              "steps", "error", "auto_s", "cpu_s", "flags");
  std::vector<double> seconds, cpu_seconds, fit_seconds, errors;
  int within_one = 0, exact = 0, coronal_chosen = 0, flagged = 0;
  for (const Slice& s : read_alignment(data / "deepslice_alignment.json")) {
    const cv::Mat picture = image::load_image((data / s.file).string());
    image::AnalysisOptions options;
    options.pixel_size_um = s.pixel_size_um;
    const image::ImageAnalysis analysis = image::analyze_image(picture, options);
    fit::FitImage input = fit::fit_image(analysis, fit::FitOptions{});
    const auto start = std::chrono::steady_clock::now();
    const std::clock_t cpu_start = std::clock();  // one thread: the process's CPU time is the choice's
    const fit::SectionChoice choice = fit::fit_best_section(fitters, input);
    cpu_seconds.push_back(static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC);
    seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    fit::FitResult result = choice.best;
    fit_seconds.push_back(result.timings.total_ms / 1000);
    for (const image::QualityIssue& issue : analysis.segmentation.quality.issues) {
      result.flagged = true;
      result.reasons.push_back("image: " + issue.reason);
    }
    const std::size_t expected = nearest(s.ap_index);
    const int steps = series_position(result.section) - static_cast<int>(expected);
    within_one += std::abs(steps) <= 1;
    exact += steps == 0;
    coronal_chosen += result.plane == atlas::Plane::coronal;
    flagged += result.flagged;
    errors.push_back(result.error);
    std::printf("%-30s %8.1f %8d | %7d %8s %6s | %6s %5.1f%% %7.2f %7.2f %s\n", s.file.c_str(), s.ap_index,
                coronal[expected]->section, result.section, std::string(atlas::plane_name(result.plane)).c_str(),
                result.plane_index ? std::to_string(*result.plane_index).c_str() : "-",
                result.plane == atlas::Plane::coronal ? std::to_string(steps).c_str() : "-", 100 * result.error,
                seconds.back(), cpu_seconds.back(), result.reasons.empty() ? "" : result.reasons.front().c_str());
    if (!overlays.empty()) {
      cv::Mat eight = picture;
      if (picture.depth() == CV_16U) picture.convertTo(eight, CV_8U, 1.0 / 257);
      const fs::path out = overlays / (fs::path(s.file).stem().string() + "_overlay.png");
      cv::imwrite(out.string(), fit::draw_overlay(fitters[choice.best_index], result, eight));
    }
  }
  const int n = static_cast<int>(seconds.size());
  std::printf("%d images: coronal section chosen for %d; the section nearest to DeepSlice's estimate for %d, "
              "it or its neighbour for %d (%.0f%%, goal >= 90%%); flagged %d\n",
              n, coronal_chosen, exact, within_one, 100.0 * within_one / n, flagged);
  std::printf("error after the fit: median %.2f%%; --section auto over %zu sections: wall median %.2f s, max %.2f s, "
              "CPU median %.2f s, max %.2f s (goal < 5 s); the chosen section's fit: wall median %.2f s (goal <= 1 s)\n",
              100 * bench::percentile(errors, 0.5), fitters.size(), bench::percentile(seconds, 0.5),
              bench::percentile(seconds, 1.0), bench::percentile(cpu_seconds, 0.5), bench::percentile(cpu_seconds, 1.0),
              bench::percentile(fit_seconds, 0.5));
  return 0;
}
