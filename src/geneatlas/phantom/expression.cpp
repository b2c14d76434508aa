#include "geneatlas/phantom/expression.h"

#include <algorithm>
#include <cmath>

#include "geneatlas/core/error.h"
#include "geneatlas/phantom/random.h"

namespace geneatlas::phantom {
namespace {

constexpr double kPi = 3.141592653589793;
constexpr std::uint64_t kGeneStream = 0x67656e65;  // "gene"
// Layer markers are drawn on their own stream, so the other programmes of a gene seed are
// those it had before dense layers existed.
constexpr std::uint64_t kLayerGeneStream = 0x6c617972;  // "layr"
constexpr double kLayerMarkerChance = 0.25;
constexpr double kLaminarEdgeUm = 40;              // soft edge of a cortical band
constexpr double kCellSpread = 0.3;                // sd of log expression between cells
// Cortical bands (µm below the pia), roughly layers 2/3, 4, 5 and 6 of mouse isocortex.
constexpr double kLayerBands[4][2] = {{90, 300}, {300, 420}, {420, 650}, {650, 950}};

double smoothstep(double e0, double e1, double x) {
  const double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

bool covers(const Programme& p, int region) {
  return p.region_indices.empty() ||
         std::find(p.region_indices.begin(), p.region_indices.end(), region) != p.region_indices.end();
}

std::vector<int> tissue_regions(const AnatomyFacts& facts) {
  std::vector<int> out;
  for (int r = 0; r < facts.num_regions; ++r)
    if (!facts.region_is_hole[r] && !facts.region_samples[r].empty()) out.push_back(r);
  return out;
}

// A region chosen by name rather than by index: the one whose acronym hashes lowest with
// a fresh draw, so one gene seed picks the same regions in every section that has them.
std::uint64_t name_hash(const std::string& acronym) {
  std::uint64_t h = 1469598103934665603ULL;  // FNV-1a
  for (unsigned char c : acronym) h = (h ^ c) * 1099511628211ULL;
  return h;
}

int pick(Rng& rng, const std::vector<int>& regions, const AnatomyFacts& facts) {
  const std::uint64_t draw = rng.bits();
  int best = regions.front();
  std::uint64_t best_score = ~0ULL;
  for (int r : regions) {
    const std::uint64_t score = mix64(draw ^ name_hash(facts.region_acronyms[r]));
    if (score < best_score) {
      best_score = score;
      best = r;
    }
  }
  return best;
}

Programme draw_programme(Rng& rng, ProgrammeKind kind, const AnatomyFacts& facts,
                         const std::vector<int>& regions) {
  const double length = (facts.bbox_max - facts.bbox_min).maxCoeff();
  Programme p;
  p.kind = kind;
  switch (kind) {
    case ProgrammeKind::kRegion: {
      const int count = 1 + rng.below(std::min<int>(3, static_cast<int>(regions.size())));
      while (static_cast<int>(p.region_indices.size()) < count) {
        const int r = pick(rng, regions, facts);
        if (std::find(p.region_indices.begin(), p.region_indices.end(), r) == p.region_indices.end()) {
          p.region_indices.push_back(r);
          p.region_factors.push_back(rng.uniform(0.3, 1.0));
        }
      }
      p.amplitude = 1.0;
      break;
    }
    case ProgrammeKind::kGradient: {
      Vec2 lo = facts.bbox_min, hi = facts.bbox_max;
      if (rng.chance(0.5)) {
        const int r = pick(rng, regions, facts);
        p.region_indices.push_back(r);
        lo = facts.region_min[r];
        hi = facts.region_max[r];
      }
      const double angle = rng.uniform(0, 2 * kPi);
      p.direction = Vec2(std::cos(angle), std::sin(angle));
      double pmin = 1e300, pmax = -1e300;
      for (const Vec2& c : {lo, hi, Vec2(lo.x(), hi.y()), Vec2(hi.x(), lo.y())}) {
        pmin = std::min(pmin, p.direction.dot(c));
        pmax = std::max(pmax, p.direction.dot(c));
      }
      const double range = pmax - pmin;
      p.ramp_start = pmin + rng.uniform(0.0, 0.3) * range;
      p.ramp_end = pmax - rng.uniform(0.0, 0.3) * range;
      p.amplitude = rng.uniform(0.7, 1.0);
      break;
    }
    case ProgrammeKind::kLaminar: {
      p.region_indices.push_back(facts.cortex_region);
      const int first = rng.below(4);
      const int last = std::min(3, first + (rng.chance(0.3) ? 1 : 0));
      p.depth_min_um = kLayerBands[first][0];
      p.depth_max_um = kLayerBands[last][1];
      p.amplitude = rng.uniform(0.6, 1.0);
      break;
    }
    case ProgrammeKind::kSparse:
      if (rng.chance(0.4)) p.region_indices.push_back(pick(rng, regions, facts));
      p.fraction = rng.uniform(0.01, 0.06);
      p.amplitude = rng.uniform(0.6, 1.0);
      break;
    case ProgrammeKind::kHotspot: {
      const int r = pick(rng, regions, facts);
      p.region_indices.push_back(r);
      const auto& samples = facts.region_samples[r];
      p.centre = samples[rng.below(static_cast<int>(samples.size()))];
      p.radius_um = rng.uniform(0.015, 0.04) * length;
      p.amplitude = rng.uniform(0.7, 1.0);
      break;
    }
    case ProgrammeKind::kUbiquitous: {
      p.amplitude = rng.uniform(0.25, 0.7);
      // Per-region factors keyed by name, like the picks.
      const std::uint64_t draw = rng.bits();
      for (int r = 0; r < facts.num_regions; ++r)
        p.region_factors.push_back(0.8 + 0.4 * unit_double(mix64(draw ^ name_hash(facts.region_acronyms[r]))));
      break;
    }
    case ProgrammeKind::kLayer:
    case ProgrammeKind::kAbsent:
      break;
  }
  return p;
}

}  // namespace

const char* level_name(ExpressionLevel level) {
  switch (level) {
    case ExpressionLevel::kNone: return "none";
    case ExpressionLevel::kLow: return "low";
    case ExpressionLevel::kMedium: return "medium";
    case ExpressionLevel::kHigh: return "high";
  }
  return "?";
}

const char* layer_name(DenseLayer layer) {
  switch (layer) {
    case DenseLayer::kNone: return "none";
    case DenseLayer::kDentateGranule: return "dentate granule";
    case DenseLayer::kPurkinje: return "Purkinje";
    case DenseLayer::kCerebellarGranule: return "cerebellar granule";
  }
  return "?";
}

const char* programme_name(ProgrammeKind kind) {
  switch (kind) {
    case ProgrammeKind::kRegion: return "region";
    case ProgrammeKind::kGradient: return "gradient";
    case ProgrammeKind::kLaminar: return "laminar";
    case ProgrammeKind::kSparse: return "sparse";
    case ProgrammeKind::kHotspot: return "hotspot";
    case ProgrammeKind::kUbiquitous: return "ubiquitous";
    case ProgrammeKind::kLayer: return "layer";
    case ProgrammeKind::kAbsent: return "absent";
  }
  return "?";
}

Gene make_gene(std::uint64_t gene_seed, const AnatomyFacts& facts) {
  Rng rng(stream_seed(gene_seed, kGeneStream));
  Gene gene;
  gene.seed = gene_seed;
  const std::vector<int> regions = tissue_regions(facts);
  if (regions.empty()) throw Error("the atlas has no tissue region to express a gene in");
  if (rng.chance(0.07)) {
    gene.programmes.push_back({});  // absent
    return gene;
  }
  const double r = rng.uniform();
  const int count = r < 0.5 ? 1 : r < 0.85 ? 2 : 3;
  // Weights of region, gradient, laminar, sparse, hotspot, ubiquitous.
  static constexpr ProgrammeKind kKinds[] = {ProgrammeKind::kRegion, ProgrammeKind::kGradient,
                                             ProgrammeKind::kLaminar, ProgrammeKind::kSparse,
                                             ProgrammeKind::kHotspot, ProgrammeKind::kUbiquitous};
  static constexpr double kWeights[] = {0.30, 0.15, 0.16, 0.14, 0.15, 0.10};
  for (int i = 0; i < count; ++i) {
    double u = rng.uniform();
    int k = 0;
    while (k < 5 && u >= kWeights[k]) u -= kWeights[k++];
    ProgrammeKind kind = kKinds[k];
    if (kind == ProgrammeKind::kLaminar && facts.cortex_region < 0) kind = ProgrammeKind::kRegion;
    gene.programmes.push_back(draw_programme(rng, kind, facts, regions));
  }
  gene.responsive_fraction = rng.uniform(0.6, 0.95);
  std::vector<DenseLayer> layers;
  for (int l = 0; l < kDenseLayers; ++l)
    if (facts.layer_present[l]) layers.push_back(static_cast<DenseLayer>(l));
  Rng layer_rng(stream_seed(gene_seed, kLayerGeneStream));
  if (!layers.empty() && layer_rng.chance(kLayerMarkerChance)) {
    Programme p;
    p.kind = ProgrammeKind::kLayer;
    p.layer = layers[layer_rng.below(static_cast<int>(layers.size()))];
    p.amplitude = layer_rng.uniform(0.3, 1.0);
    gene.programmes.push_back(p);
  }
  return gene;
}

bool marks_layer(const Gene& gene, DenseLayer layer) {
  if (layer == DenseLayer::kNone) return false;
  return std::any_of(gene.programmes.begin(), gene.programmes.end(),
                     [&](const Programme& p) { return p.kind == ProgrammeKind::kLayer && p.layer == layer; });
}

double propensity(const Gene& gene, const AnatomicalPoint& point, std::uint64_t cell_key) {
  double off = 1;  // prod (1 - p_i)
  for (std::size_t i = 0; i < gene.programmes.size(); ++i) {
    const Programme& p = gene.programmes[i];
    if (!covers(p, point.region_index)) continue;
    double value = 0;
    switch (p.kind) {
      case ProgrammeKind::kRegion: {
        const auto it = std::find(p.region_indices.begin(), p.region_indices.end(), point.region_index);
        value = p.amplitude * p.region_factors[it - p.region_indices.begin()];
        break;
      }
      case ProgrammeKind::kGradient:
        value = p.amplitude *
                std::clamp((p.direction.dot(point.atlas_um) - p.ramp_start) / (p.ramp_end - p.ramp_start), 0.0, 1.0);
        break;
      case ProgrammeKind::kLaminar: {
        const double d = point.cortical_depth_um;
        value = p.amplitude * smoothstep(p.depth_min_um - kLaminarEdgeUm, p.depth_min_um + kLaminarEdgeUm, d) *
                (1 - smoothstep(p.depth_max_um - kLaminarEdgeUm, p.depth_max_um + kLaminarEdgeUm, d));
        break;
      }
      case ProgrammeKind::kSparse: {
        // Each sparse programme draws its own cells.
        const double u = unit_double(mix64(cell_key + i));
        value = u < p.fraction ? p.amplitude : 0;
        break;
      }
      case ProgrammeKind::kHotspot:
        value = p.amplitude * std::exp(-(point.atlas_um - p.centre).squaredNorm() / (2 * p.radius_um * p.radius_um));
        break;
      case ProgrammeKind::kUbiquitous:
        value = std::min(1.0, p.amplitude * p.region_factors[point.region_index]);
        break;
      case ProgrammeKind::kLayer:
        value = point.layer == p.layer ? p.amplitude : 0;
        break;
      case ProgrammeKind::kAbsent:
        break;
    }
    off *= 1 - std::clamp(value, 0.0, 1.0);
  }
  return 1 - off;
}

ExpressionLevel expression_level(const Gene& gene, double p, double cell_normal, double responsive_uniform) {
  if (p <= 0 || responsive_uniform >= gene.responsive_fraction) return ExpressionLevel::kNone;
  const double z = p * std::exp(kCellSpread * cell_normal);
  if (z >= 0.62) return ExpressionLevel::kHigh;
  if (z >= 0.38) return ExpressionLevel::kMedium;
  if (z >= 0.16) return ExpressionLevel::kLow;
  return ExpressionLevel::kNone;
}

nlohmann::json to_json(const Gene& gene, const std::vector<std::string>& region_acronyms) {
  nlohmann::json programmes = nlohmann::json::array();
  for (const Programme& p : gene.programmes) {
    nlohmann::json j = {{"kind", programme_name(p.kind)}, {"amplitude", p.amplitude}};
    nlohmann::json regions = nlohmann::json::array();
    for (int r : p.region_indices) regions.push_back(region_acronyms.at(r));
    j["regions"] = regions;
    switch (p.kind) {
      case ProgrammeKind::kRegion: j["region_factors"] = p.region_factors; break;
      case ProgrammeKind::kGradient:
        j["direction"] = {p.direction.x(), p.direction.y()};
        j["ramp_um"] = {p.ramp_start, p.ramp_end};
        break;
      case ProgrammeKind::kLaminar: j["depth_um"] = {p.depth_min_um, p.depth_max_um}; break;
      case ProgrammeKind::kSparse: j["fraction"] = p.fraction; break;
      case ProgrammeKind::kHotspot:
        j["centre_um"] = {p.centre.x(), p.centre.y()};
        j["sigma_um"] = p.radius_um;
        break;
      case ProgrammeKind::kUbiquitous: {
        nlohmann::json factors = nlohmann::json::object();
        for (std::size_t r = 0; r < p.region_factors.size(); ++r) factors[region_acronyms.at(r)] = p.region_factors[r];
        j["region_factors"] = factors;
        break;
      }
      case ProgrammeKind::kLayer: j["layer"] = layer_name(p.layer); break;
      case ProgrammeKind::kAbsent: break;
    }
    programmes.push_back(j);
  }
  return {{"seed", gene.seed}, {"responsive_fraction", gene.responsive_fraction}, {"programmes", programmes}};
}

}  // namespace geneatlas::phantom
