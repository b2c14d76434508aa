#include "subdiv/osd_reference.h"

#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/sdc/crease.h>

namespace geneatlas::test {
namespace {

namespace Far = OpenSubdiv::Far;
namespace Sdc = OpenSubdiv::Sdc;

// PrimvarRefiner's vertex interface over one row of a Positions matrix.
struct PositionRef {
  double* xy;
  void Clear() { xy[0] = xy[1] = 0; }
  void AddWithWeight(const PositionRef& source, double weight) {
    xy[0] += weight * source.xy[0];
    xy[1] += weight * source.xy[1];
  }
};

std::vector<PositionRef> row_refs(Positions& positions) {
  std::vector<PositionRef> refs(positions.rows());
  for (Eigen::Index i = 0; i < positions.rows(); ++i) refs[i].xy = positions.row(i).data();
  return refs;
}

}  // namespace

std::unique_ptr<Far::TopologyRefiner> make_osd_refiner(const mesh::QuadMesh& mesh) {
  std::vector<int> verts_per_face(mesh.quads.size(), 4);
  std::vector<Far::Index> face_verts;
  face_verts.reserve(4 * mesh.quads.size());
  for (const auto& quad : mesh.quads) face_verts.insert(face_verts.end(), quad.begin(), quad.end());
  std::vector<Far::Index> crease_pairs;
  for (const auto& [a, b] : mesh.crease_edges) {
    crease_pairs.push_back(a);
    crease_pairs.push_back(b);
  }
  const std::vector<float> crease_weights(mesh.crease_edges.size(), Sdc::Crease::SHARPNESS_INFINITE);
  const std::vector<Far::Index> corners(mesh.crease_vertices.begin(), mesh.crease_vertices.end());
  const std::vector<float> corner_weights(corners.size(), Sdc::Crease::SHARPNESS_INFINITE);

  Far::TopologyDescriptor descriptor;
  descriptor.numVertices = mesh.num_vertices();
  descriptor.numFaces = mesh.num_quads();
  descriptor.numVertsPerFace = verts_per_face.data();
  descriptor.vertIndicesPerFace = face_verts.data();
  descriptor.numCreases = static_cast<int>(mesh.crease_edges.size());
  descriptor.creaseVertexIndexPairs = crease_pairs.data();
  descriptor.creaseWeights = crease_weights.data();
  descriptor.numCorners = static_cast<int>(corners.size());
  descriptor.cornerVertexIndices = corners.data();
  descriptor.cornerWeights = corner_weights.data();

  Sdc::Options options;
  options.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
  using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
  return std::unique_ptr<Far::TopologyRefiner>(
      Factory::Create(descriptor, Factory::Options(Sdc::SCHEME_CATMARK, options)));
}

std::unique_ptr<Far::TopologyRefiner> refined_osd_refiner(const mesh::QuadMesh& mesh, int level,
                                                          bool full_topology) {
  auto refiner = make_osd_refiner(mesh);
  Far::TopologyRefiner::UniformOptions options(level);
  options.fullTopologyInLastLevel = full_topology;
  refiner->RefineUniform(options);
  return refiner;
}

std::vector<Positions> osd_level_positions(const Far::TopologyRefiner& refiner,
                                           const Positions& level0) {
  std::vector<Positions> levels{level0};
  const Far::PrimvarRefinerReal<double> primvar(refiner);
  for (int k = 1; k <= refiner.GetMaxLevel(); ++k) {
    Positions next(refiner.GetLevel(k).GetNumVertices(), 2);
    const std::vector<PositionRef> source = row_refs(levels.back());
    std::vector<PositionRef> destination = row_refs(next);
    PositionRef* destination_begin = destination.data();
    primvar.Interpolate(k, source.data(), destination_begin);
    levels.push_back(std::move(next));
  }
  return levels;
}

}  // namespace geneatlas::test
