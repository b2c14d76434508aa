#include "geneatlas/phantom/structures.h"

#include <cmath>
#include <map>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::phantom {

namespace {

constexpr std::int64_t kFibreTractsId = 1009, kVentriclesId = 73, kIsocortexId = 315;

// Isocortex layer 1 structures are named "..., layer 1" (e.g. "Primary motor area, Layer 1").
bool is_layer_1(const builder::Structure& s) {
  const std::string& n = s.name;
  return n.size() >= 7 && (n.compare(n.size() - 7, 7, "layer 1") == 0 || n.compare(n.size() - 7, 7, "Layer 1") == 0);
}

}  // namespace

StructureSlice::Sample StructureSlice::at(const Vec2& atlas_um) const {
  const int c = static_cast<int>(std::floor(atlas_um.x() / pixel_um));
  const int r = kind.rows - 1 - static_cast<int>(std::floor(atlas_um.y() / pixel_um));
  if (c < 0 || r < 0 || c >= kind.cols || r >= kind.rows) return {};
  return {static_cast<StructureKind>(kind.at<std::uint8_t>(r, c)), region.at<std::int16_t>(r, c),
          structure.at<std::int32_t>(r, c)};
}

StructureSource::StructureSource(const std::filesystem::path& directory)
    : volume_(builder::read_nrrd(directory / "annotation_25.nrrd")),
      ontology_(builder::Ontology::load(directory / "structures.json")) {}

std::optional<StructureSlice> StructureSource::slice_for(const atlas::Atlas& atlas) const {
  const nlohmann::json& m = atlas.metadata;
  if (!m.contains("source") || !m["source"].contains("x_index") || !m.contains("build") ||
      !m["build"].contains("pixel_um"))
    return std::nullopt;
  const int x = m["source"]["x_index"].get<int>();
  const double pixel_um = m["build"]["pixel_um"].get<double>();
  if (std::abs(pixel_um - volume_.spacing_um[1]) > 1e-6)
    throw Error(fmt::format("atlas '{}' was built at {} µm, the annotation volume has {} µm voxels", atlas.name,
                            pixel_um, volume_.spacing_um[1]));
  StructureSlice out;
  out.pixel_um = pixel_um;
  out.structure = builder::sagittal_slice(volume_, x);
  out.kind = cv::Mat(out.structure.size(), CV_8U, cv::Scalar(0));
  out.region = cv::Mat(out.structure.size(), CV_16S, cv::Scalar(-1));
  std::map<std::int32_t, StructureSlice::Sample> looks;
  for (int r = 0; r < out.structure.rows; ++r)
    for (int c = 0; c < out.structure.cols; ++c) {
      const std::int32_t id = out.structure.at<std::int32_t>(r, c);
      if (id == 0) continue;
      auto [it, fresh] = looks.try_emplace(id);
      if (fresh) {
        StructureSlice::Sample& s = it->second;
        const builder::Structure* structure = ontology_.find(id);
        if (!structure) throw Error(fmt::format("annotation id {} is not in the ontology", id));
        if (ontology_.is_within(id, kFibreTractsId)) s.kind = StructureKind::kFibreTract;
        else if (ontology_.is_within(id, kVentriclesId)) s.kind = StructureKind::kVentricle;
        else if (ontology_.is_within(id, kIsocortexId) && is_layer_1(*structure)) s.kind = StructureKind::kCorticalLayer1;
        else s.kind = StructureKind::kGrey;
        for (std::size_t i = 0; i < atlas.regions.size(); ++i) {
          const auto& group = atlas.regions[i].ontology_id;
          if (group && ontology_.is_within(id, *group)) s.region = static_cast<int>(i);
        }
      }
      out.kind.at<std::uint8_t>(r, c) = static_cast<std::uint8_t>(it->second.kind);
      out.region.at<std::int16_t>(r, c) = static_cast<std::int16_t>(it->second.region);
    }
  return out;
}

}  // namespace geneatlas::phantom
