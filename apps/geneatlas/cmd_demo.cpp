// `demo`: the README's first command. Generates a phantom gene library at several
// sections, ingests it, runs the paper's two example queries (a hot spot painted in the
// thalamus, fig. 12; genes like one gene over the cortex, fig. 13) and writes an HTML
// report with pictures.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <thread>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "geneatlas/atlas/embedded.h"
#include "geneatlas/atlas/json_input.h"
#include "geneatlas/core/error.h"
#include "geneatlas/core/large_buffers.h"
#include "geneatlas/fit/output.h"
#include "geneatlas/phantom/phantom.h"
#include "geneatlas/query/query.h"
#include "geneatlas/query/store_source.h"
#include "geneatlas/pipeline/ingest.h"
#include "geneatlas/pipeline/processor.h"
#include "geneatlas/pipeline/progress.h"
#include "geneatlas/subdiv/curves.h"
#include "geneatlas/viz/raster.h"

namespace geneatlas::cli {

namespace {

namespace fs = std::filesystem;

struct DemoArgs {
  int genes = 110;
  int extra_genes = 10;  // genes imaged at each of the other sections
  std::string out = "geneatlas-demo";
  std::string atlas;
  int top = 5;
};

constexpr int kThreads = 2;
constexpr double kMapPixelUm = 25;  // expression map resolution

bool has_region(const atlas::Atlas& a, const char* name) { return a.find_region(name) != nullptr; }

// The section for the queries (thalamus and isocortex both present, the middle of those
// that have them), and up to two neighbours for the other images.
std::vector<atlas::Atlas> pick_sections(const std::vector<atlas::Atlas>& set) {
  std::vector<atlas::Atlas> both;
  // The paper's sagittal sections: the demo's figures and gene programmes are theirs.
  for (const auto& a : set)
    if (a.plane != atlas::Plane::coronal && has_region(a, "TH") && has_region(a, "Isocortex")) both.push_back(a);
  if (both.empty()) throw Error("demo: no atlas section has both a thalamus (TH) and an isocortex");
  const std::size_t main = both.size() / 2;
  std::vector<atlas::Atlas> out{both[main]};
  if (main + 1 < both.size()) out.push_back(both[main + 1]);
  if (main > 0) out.push_back(both[main - 1]);
  return out;
}

struct Planned {
  int section_index;
  std::uint64_t gene_seed;  // the gene is named gene<seed>
};

std::string gene_name(std::uint64_t seed) { return fmt::format("gene{:04d}", seed); }

// The library's gene seeds: the paper's examples first, found by drawing genes: up to two
// with a hot spot in the lower-left (antero-ventral) part of the thalamus (fig. 12) and up
// to four laminar cortical genes (fig. 13, the first is the query's reference); then seeds
// 1, 2, ... up to `genes`.
struct LibraryGenes {
  std::vector<std::uint64_t> seeds;
  std::vector<std::string> cortex_references;  // the laminar genes in the library, in order
};
LibraryGenes library_genes(const phantom::PhantomGenerator& generator, int genes) {
  const phantom::AnatomyFacts& facts = generator.facts();
  const auto th = std::find(facts.region_acronyms.begin(), facts.region_acronyms.end(), "TH") - facts.region_acronyms.begin();
  std::vector<std::uint64_t> hot, laminar;
  for (std::uint64_t seed = 1; seed < 20000 && (hot.size() < 2 || laminar.size() < 4); ++seed) {
    for (const phantom::Programme& p : phantom::make_gene(seed, facts).programmes) {
      const bool in_th = std::find(p.region_indices.begin(), p.region_indices.end(), th) != p.region_indices.end();
      if (p.kind == phantom::ProgrammeKind::kHotspot && in_th && hot.size() < 2) {
        const Vec2 lo = facts.region_min[th], hi = facts.region_max[th];
        if (p.centre.x() < lo.x() + 0.5 * (hi.x() - lo.x()) && p.centre.y() < lo.y() + 0.5 * (hi.y() - lo.y())) {
          hot.push_back(seed);
          break;
        }
      }
      if (p.kind == phantom::ProgrammeKind::kLaminar && laminar.size() < 4) {
        laminar.push_back(seed);
        break;
      }
    }
  }
  LibraryGenes out;
  for (auto seed : hot) out.seeds.push_back(seed);
  for (auto seed : laminar) out.seeds.push_back(seed);
  out.seeds.resize(std::min<std::size_t>(out.seeds.size(), genes));
  for (std::uint64_t seed = 1; static_cast<int>(out.seeds.size()) < genes; ++seed)
    if (std::find(out.seeds.begin(), out.seeds.end(), seed) == out.seeds.end()) out.seeds.push_back(seed);
  for (auto seed : laminar)
    if (std::find(out.seeds.begin(), out.seeds.end(), seed) != out.seeds.end()) out.cortex_references.push_back(gene_name(seed));
  return out;
}

// Writes the phantom images, truths and one manifest; two threads.
fs::path generate_library(const std::vector<atlas::Atlas>& sections, const DemoArgs& args, const fs::path& dir,
                          LibraryGenes& genes) {
  fs::create_directories(dir);
  std::vector<std::unique_ptr<phantom::PhantomGenerator>> generators;
  for (const auto& a : sections) generators.push_back(std::make_unique<phantom::PhantomGenerator>(a));
  genes = library_genes(*generators.front(), args.genes);
  std::vector<Planned> plan;
  for (auto seed : genes.seeds) plan.push_back({0, seed});
  for (std::size_t s = 1; s < sections.size(); ++s)
    for (int g = 0; g < std::min(args.genes, args.extra_genes); ++g) plan.push_back({static_cast<int>(s), genes.seeds[g]});

  const fs::path manifest = dir / "manifest.csv";
  std::vector<std::string> rows(plan.size());
  pipeline::Progress progress(stderr, static_cast<int>(plan.size()), "phantoms");
  std::mutex mutex;
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  auto work = [&] {
    try {
      for (std::size_t i = next++; i < plan.size(); i = next++) {
        const atlas::Atlas& a = sections[plan[i].section_index];
        phantom::PhantomOptions options;
        options.gene_seed = plan[i].gene_seed;
        options.seed = 100000 * static_cast<std::uint64_t>(a.section) + plan[i].gene_seed;
        options.artefacts = phantom::Artefacts::random(options.seed);
        const phantom::Phantom p = generators[plan[i].section_index]->generate(options);
        const std::string gene = gene_name(plan[i].gene_seed);
        const std::string image = fmt::format("s{:02d}_{}.png", a.section, gene);
        if (!cv::imwrite((dir / image).string(), p.image, {cv::IMWRITE_PNG_COMPRESSION, 1}))
          throw Error(fmt::format("demo: cannot write {}", (dir / image).string()));
        std::ofstream((dir / (image + ".truth.json"))) << phantom::truth_to_json(p, image).dump() << '\n';
        std::lock_guard lock(mutex);
        rows[i] = fmt::format("{},{},{}", image, gene, a.section);
        progress.advance(image);
      }
    } catch (...) {
      std::lock_guard lock(mutex);
      if (!failure) failure = std::current_exception();
      next = plan.size();
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) threads.emplace_back(work);
  for (auto& t : threads) t.join();
  progress.finish();
  if (failure) std::rethrow_exception(failure);
  std::ofstream out(manifest);
  out << "file,gene,section\n";
  for (const auto& row : rows) out << row << '\n';
  return manifest;
}

// Colour of an average expression level 0 (none) .. 3 (high), BGR.
cv::Vec3b level_colour(double level) {
  static const std::array<cv::Vec3d, 4> stops = {cv::Vec3d(225, 225, 225), cv::Vec3d(120, 220, 250),
                                                 cv::Vec3d(30, 130, 240), cv::Vec3d(30, 20, 160)};
  const double t = std::clamp(level, 0.0, 3.0);
  const int i = std::min(2, static_cast<int>(t));
  const cv::Vec3d c = stops[i] + (t - i) * (stops[i + 1] - stops[i]);
  return cv::Vec3b(static_cast<uchar>(c[0]), static_cast<uchar>(c[1]), static_cast<uchar>(c[2]));
}

// A section drawn at level 5 with every quad coloured by `value_of_quad` (average level,
// or < 0 for white), crease curves in black.
cv::Mat draw_map(const atlas::Atlas& a, const std::function<double(int)>& value_of_quad) {
  const subdiv::Hierarchy h(a.mesh, store::kFineLevel);
  const Positions fine = h.positions(a.mesh.vertices, store::kFineLevel);
  const Vec2 lo = fine.colwise().minCoeff().transpose(), hi = fine.colwise().maxCoeff().transpose();
  const viz::PixelMap map = viz::PixelMap::uniform(kMapPixelUm, Vec2(lo.x() - 100, hi.y() + 100));
  const cv::Size size(static_cast<int>((hi.x() - lo.x() + 200) / kMapPixelUm),
                      static_cast<int>((hi.y() - lo.y() + 200) / kMapPixelUm));
  // Labels are 16 bits, fewer than the level-5 quads: draw the quantised value instead.
  constexpr double kSteps = 80;
  const cv::Mat values = viz::rasterize_quads(
      h.level(store::kFineLevel), viz::to_pixels(fine, map),
      [&](int q) {
        const double v = value_of_quad(q);
        return v < 0 ? 0 : 1 + static_cast<int>(std::lround(v * kSteps));
      },
      size);
  cv::Mat picture(size, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x)
      if (const int v = values.at<std::uint16_t>(y, x); v > 0) picture.at<cv::Vec3b>(y, x) = level_colour((v - 1) / kSteps);
  const auto curves = subdiv::extract_crease_curves(h);
  for (const auto& line : subdiv::crease_polylines(h, curves, viz::to_pixels(fine, map), store::kFineLevel)) {
    std::vector<cv::Point> points;
    for (Eigen::Index i = 0; i < line.points.rows(); ++i) points.emplace_back(cvRound(line.points(i, 0)), cvRound(line.points(i, 1)));
    cv::polylines(picture, points, line.closed, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  return picture;
}

// "hotspot in TH, laminar in Isocortex" from a phantom's truth file.
std::string describe_truth(const fs::path& truth_file) {
  nlohmann::json j;
  try {
    j = read_json_file(truth_file);
  } catch (const Error&) {
    return "?";
  }
  if (!j.is_object() || !j.contains("gene")) return "?";
  std::string out;
  for (const auto& p : j["gene"].value("programmes", nlohmann::json::array())) {
    std::string where;
    for (const auto& r : p.value("regions", nlohmann::json::array())) where += (where.empty() ? "" : "+") + r.get<std::string>();
    out += (out.empty() ? "" : ", ") + p.value("kind", std::string("?")) + (where.empty() ? "" : " in " + where);
  }
  return out;
}

// Level-3 quads of the thalamus in its lower-left (antero-ventral) part: the fig. 12 paint.
query::QuadSet hot_spot_paint(const atlas::Atlas& a) {
  constexpr int kLevel = 3;
  const atlas::Region* thalamus = a.find_region("TH");
  const subdiv::Hierarchy h(a.mesh, kLevel);
  const Positions p = h.positions(a.mesh.vertices, kLevel);
  std::vector<std::pair<int, Vec2>> quads;
  Vec2 lo(1e300, 1e300), hi(-1e300, -1e300);
  for (int q = 0; q < h.level(kLevel).num_quads(); ++q) {
    if (h.level(kLevel).quad_regions[q] != thalamus->id) continue;
    const auto c = h.quad_corners(p, kLevel, q);
    const Vec2 centre = (c[0] + c[1] + c[2] + c[3]) / 4;
    quads.emplace_back(q, centre);
    lo = lo.cwiseMin(centre);
    hi = hi.cwiseMax(centre);
  }
  query::QuadSet paint{kLevel, {}};
  for (const auto& [q, centre] : quads)
    if (centre.x() <= lo.x() + 0.4 * (hi.x() - lo.x()) && centre.y() <= lo.y() + 0.4 * (hi.y() - lo.y()))
      paint.quads.push_back(q);
  if (paint.quads.empty() && !quads.empty()) paint.quads.push_back(quads.front().first);
  return paint;
}

// The gene with the highest mean expression level over the isocortex: the fig. 13
// reference when the library has no laminar gene.
std::string cortex_reference_gene(const store::Database& db, const atlas::Atlas& a) {
  const atlas::Region* cortex = a.find_region("Isocortex");
  std::string best;
  double best_level = -1;
  for (const auto& ref : db.expressions(a.section)) {
    const store::CountGrid level0 = db.image_counts(ref.image_id, 0);
    store::CellCounts sum{};
    for (int q = 0; q < level0.num_quads(); ++q)
      if (a.mesh.quad_regions[q] == cortex->id)
        for (int l = 0; l < store::kNumLevels; ++l) sum[l] += level0.quads[q][l];
    const double level = store::average_level(sum);
    if (level > best_level) best_level = level, best = ref.gene_name;
  }
  if (best.empty()) throw Error("demo: no gene was counted at the query section");
  return best;
}

struct Ranked {
  std::string title;
  std::string reference;  // for a gene target
  query::QueryResult result;
  double seconds = 0;
};

void print_ranked(const Ranked& r, const fs::path& images, int section) {
  std::cout << "\n" << r.title << fmt::format("  ({:.1f} ms)\n", 1e3 * r.seconds);
  std::cout << fmt::format("  {:>4}  {:<10} {:>10}  {}\n", "rank", "gene", "error", "phantom truth");
  for (std::size_t i = 0; i < r.result.matches.size(); ++i) {
    const auto& m = r.result.matches[i];
    std::cout << fmt::format("  {:>4}  {:<10} {:>10.2f}  {}\n", i + 1, m.gene, m.error,
                             describe_truth(images / fmt::format("s{:02d}_{}.png.truth.json", section, m.gene)));
  }
}

// Expression map of one gene's chosen image: the average level of each level-3 quad (a
// level-5 quad holds one or two cells, too few for a readable picture).
cv::Mat gene_map(const store::Database& db, const atlas::Atlas& a, const std::string& gene) {
  constexpr int kMapLevel = 3;
  const store::CountGrid g = db.gene_counts(gene, a.section, kMapLevel);
  return draw_map(a, [&](int q) {
    const store::CellCounts& c = g.quads[q >> (2 * (store::kFineLevel - kMapLevel))];
    return store::total(c) == 0 ? -1.0 : store::average_level(c);
  });
}

// The image of a gene at a section with its fitted atlas drawn on it, scaled down.
cv::Mat fitted_overlay(const store::Database& db, const atlas::Atlas& a, const fit::Fitter& fitter, const std::string& gene) {
  const auto info = db.find_gene(gene);
  const auto choice = db.chosen_image(info->id, a.section, store::ImagePolicy::allow_flagged);
  const store::ImageRecord r = db.image(choice->image_id);
  const cv::Mat image = cv::imread(r.path, cv::IMREAD_COLOR);
  fit::FitResult result;
  result.level = r.fit.at("level").get<int>();
  result.image_size = cv::Size(r.width, r.height);
  const auto& vertices = r.fit.at("vertices");
  result.vertices.resize(static_cast<Eigen::Index>(vertices.size()), 2);
  for (std::size_t v = 0; v < vertices.size(); ++v)
    result.vertices.row(static_cast<Eigen::Index>(v)) << vertices[v][0].get<double>(), vertices[v][1].get<double>();
  cv::Mat overlay = fit::draw_overlay(fitter, result, image), small;
  cv::resize(overlay, small, cv::Size(), 0.25, 0.25, cv::INTER_AREA);
  return small;
}

void write_png(const fs::path& file, const cv::Mat& picture) {
  if (!cv::imwrite(file.string(), picture)) throw Error(fmt::format("demo: cannot write {}", file.string()));
}

void run_demo(const DemoArgs& args) {
  const auto start = std::chrono::steady_clock::now();
  const fs::path out = fs::absolute(args.out);
  const fs::path images = out / "images";
  const fs::path pictures = out / "report";
  fs::create_directories(pictures);
  const std::vector<atlas::Atlas> sections = pick_sections(atlas::atlas_set_or_default(args.atlas));
  const atlas::Atlas& main_section = sections.front();
  std::cerr << fmt::format("demo: {} genes at section {} ({}), {} at {} more; output in {}\n", args.genes,
                           main_section.section, main_section.name, std::min(args.genes, args.extra_genes),
                           sections.size() - 1, out.string());

  const auto generate_start = std::chrono::steady_clock::now();
  LibraryGenes genes;
  const fs::path manifest = generate_library(sections, args, images, genes);
  const double generate_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - generate_start).count();

  const fs::path db_file = out / "demo.db";
  pipeline::IngestSummary summary;
  {
    store::Database db = store::Database::open(db_file, store::OpenMode::read_write);
    for (const auto& a : sections) db.add_section(a);
    // With the query's summaries, so that every later query opens without reading level 5.
    pipeline::ProcessorOptions processing;
    processing.summarize = query::ingest_summaries;
    summary = pipeline::ingest(db, pipeline::read_manifest(manifest), pipeline::make_image_processor(sections, processing),
                               {kThreads, stderr});
    std::cout << pipeline::format_summary(summary, db.status_counts());
  }
  const store::Database db = store::Database::open(db_file, store::OpenMode::read_only);
  const query::DatabaseStore engine_store(db_file);

  std::vector<Ranked> answers;
  {
    query::Query q;
    q.section = main_section.section;
    q.regions = {"TH"};
    q.target = query::PaintedTarget{{{hot_spot_paint(main_section), query::Level::high}}, query::Level::none};
    q.top_k = args.top;
    const auto t = std::chrono::steady_clock::now();
    answers.push_back({"Query 1 (fig. 12): thalamus, high in its lower-left corner and none elsewhere, L1", "",
                       query::run_query(engine_store, q), 0});
    answers.back().seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  }
  {
    // The first planted laminar gene whose image is not flagged (flagged images are not
    // used); without one, the gene most expressed over the isocortex.
    std::string reference;
    for (const std::string& gene : genes.cortex_references) {
      const auto planted = db.find_gene(gene);
      if (planted && db.chosen_image(planted->id, main_section.section)) {
        reference = gene;
        break;
      }
    }
    if (reference.empty()) reference = cortex_reference_gene(db, main_section);
    query::Query q;
    q.section = main_section.section;
    q.regions = {"Isocortex"};
    q.target = query::GeneTarget{reference};
    q.top_k = args.top;
    const auto t = std::chrono::steady_clock::now();
    answers.push_back({fmt::format("Query 2 (fig. 13): isocortex, genes like {}, L1", reference), reference,
                       query::run_query(engine_store, q), 0});
    answers.back().seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    // A level-5 quad holds under one cell, so the level-5 L1 is dominated by where single
    // cells fall; level-3 quads hold ~16 times as many and compare the patterns.
    q.level = 3;
    const auto t3 = std::chrono::steady_clock::now();
    answers.push_back({fmt::format("Query 2 compared at level 3 (16 level-5 quads each): isocortex, genes like {}, L1",
                                   reference),
                       reference, query::run_query(engine_store, q), 0});
    answers.back().seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t3).count();
  }
  for (const auto& r : answers) print_ranked(r, images, main_section.section);

  // The report: pictures of the painted target, the reference gene and the top answers.
  const fit::Fitter fitter(main_section);
  const query::QuadSet paint = hot_spot_paint(main_section);
  write_png(pictures / "query1_target.png", draw_map(main_section, [&](int q) {
              const int region = main_section.mesh.quad_regions[q >> (2 * store::kFineLevel)];
              if (region != main_section.find_region("TH")->id) return -1.0;
              const std::int64_t q3 = q >> (2 * (store::kFineLevel - paint.level));
              return std::find(paint.quads.begin(), paint.quads.end(), q3) != paint.quads.end() ? 3.0 : 0.0;
            }));
  std::string html = fmt::format(
      "<!doctype html><html><head><meta charset=\"utf-8\"><title>geneatlas demo</title><style>"
      "body{{font-family:sans-serif;max-width:1100px;margin:2em auto}} img{{max-width:100%}} "
      "td,th{{padding:2px 8px;text-align:left}} .row{{display:flex;gap:12px;flex-wrap:wrap}} "
      ".row figure{{margin:0;width:340px}}</style></head><body><h1>geneatlas demo</h1>"
      "<p>{} phantom images ({} ok, {} flagged, {} failed) of {} genes at sections {}; ingested at {:.1f} images/min "
      "on {} cores; database {} ({:.0f} KB per image). Colours: average expression level per level-5 quad, "
      "none (grey) to high (dark red); white: no cells.</p>",
      summary.jobs, summary.stored[store::ImageStatus::ok], summary.stored[store::ImageStatus::flagged],
      summary.stored[store::ImageStatus::failed], args.genes, [&] {
        std::string s;
        for (const auto& a : sections) s += (s.empty() ? "" : ", ") + std::to_string(a.section);
        return s;
      }(), summary.images_per_minute(), kThreads, db_file.string(),
      fs::file_size(db_file) / 1024.0 / std::max(1, summary.processed()));
  for (std::size_t k = 0; k < answers.size(); ++k) {
    const Ranked& r = answers[k];
    html += fmt::format("<h2>{}</h2><div class=\"row\">", r.title);
    if (r.reference.empty()) {
      html += "<figure><img src=\"report/query1_target.png\"><figcaption>painted target</figcaption></figure>";
    } else {
      write_png(pictures / fmt::format("query{}_reference.png", k + 1), gene_map(db, main_section, r.reference));
      html += fmt::format("<figure><img src=\"report/query{}_reference.png\"><figcaption>{} (reference)</figcaption></figure>",
                          k + 1, r.reference);
    }
    html += "</div><table><tr><th>rank</th><th>gene</th><th>error</th><th>phantom truth</th></tr>";
    for (std::size_t i = 0; i < r.result.matches.size(); ++i) {
      const auto& m = r.result.matches[i];
      html += fmt::format("<tr><td>{}</td><td>{}</td><td>{:.2f}</td><td>{}</td></tr>", i + 1, m.gene, m.error,
                          describe_truth(images / fmt::format("s{:02d}_{}.png.truth.json", main_section.section, m.gene)));
    }
    html += "</table><div class=\"row\">";
    for (std::size_t i = 0; i < std::min<std::size_t>(3, r.result.matches.size()); ++i) {
      const std::string& gene = r.result.matches[i].gene;
      const std::string map_file = fmt::format("query{}_{}_map.png", k + 1, gene);
      const std::string overlay_file = fmt::format("query{}_{}_fit.png", k + 1, gene);
      write_png(pictures / map_file, gene_map(db, main_section, gene));
      write_png(pictures / overlay_file, fitted_overlay(db, main_section, fitter, gene));
      html += fmt::format("<figure><img src=\"report/{}\"><img src=\"report/{}\"><figcaption>{}: expression map and "
                          "image with the fitted atlas</figcaption></figure>",
                          map_file, overlay_file, gene);
    }
    html += "</div>";
  }
  html += "</body></html>\n";
  std::ofstream(out / "report.html") << html;

  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << fmt::format(
      "\ndemo: done in {} (phantoms {}, ingest {} at {:.1f} images/min).\n"
      "  report:   {}\n"
      "  web page: geneatlas serve --db {}   then open http://127.0.0.1:8080\n",
      pipeline::Progress::format_duration(total), pipeline::Progress::format_duration(generate_seconds),
      pipeline::Progress::format_duration(summary.seconds), summary.images_per_minute(), (out / "report.html").string(),
      db_file.string());
}

void add_demo_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("demo", "Build a phantom gene database, run the paper's two example queries, write a report");
  static DemoArgs args;
  cmd->add_option("--genes", args.genes, "Genes imaged at the query section")->check(CLI::Range(2, 10000));
  cmd->add_option("--extra-genes", args.extra_genes, "Genes imaged at each of two more sections")->check(CLI::Range(0, 10000));
  cmd->add_option("--out", args.out, "Output folder (images, demo.db, report.html)");
  cmd->add_option("--atlas", args.atlas, "Atlas sections (default: the built-in set)");
  cmd->add_option("--top", args.top, "Genes listed per query")->check(CLI::Range(1, 100));
  cmd->callback([] {
    keep_large_buffers_in_the_heap();
    run_demo(args);
  });
}

const CommandRegistrar demo_registrar{5, add_demo_command};

}  // namespace
}  // namespace geneatlas::cli
