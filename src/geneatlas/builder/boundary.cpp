#include "geneatlas/builder/boundary.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <fmt/format.h>

#include "geneatlas/core/error.h"

namespace geneatlas::builder {

double BoundaryChain::length() const {
  double total = 0;
  for (std::size_t i = 1; i < points.size(); ++i) total += (points[i] - points[i - 1]).norm();
  if (closed && points.size() > 1) total += (points.front() - points.back()).norm();
  return total;
}

namespace {

// Pixel-edge grid around lattice points (i, j), 0 <= i <= cols, 0 <= j <= rows.
class EdgeGrid {
 public:
  explicit EdgeGrid(const cv::Mat& labels) : labels_(labels), rows_(labels.rows), cols_(labels.cols) {
    horizontal_used_.assign(static_cast<std::size_t>(rows_ + 1) * cols_, 0);
    vertical_used_.assign(static_cast<std::size_t>(rows_) * (cols_ + 1), 0);
  }
  int label(int r, int c) const {
    return (r < 0 || c < 0 || r >= rows_ || c >= cols_) ? 0 : labels_.at<int>(r, c);
  }
  // Directions from lattice point (i, j): 0 = +i, 1 = +j (down), 2 = -i, 3 = -j (up).
  // Labels to the left and right of travel, in image coordinates (y down): travelling +i,
  // the pixel row j-1 is on the left when y is drawn up... we record (above/below) and
  // convert later; here: pixel on the "first" side and the "second" side.
  std::pair<int, int> sides(int i, int j, int dir) const {
    switch (dir) {
      case 0: return {label(j - 1, i), label(j, i)};          // above, below
      case 2: return {label(j, i - 1), label(j - 1, i - 1)};  // below, above
      case 1: return {label(j, i), label(j, i - 1)};          // right, left
      default: return {label(j - 1, i - 1), label(j - 1, i)}; // left, right
    }
  }
  bool is_boundary(int i, int j, int dir) const {
    if (!valid(i, j, dir)) return false;
    auto [a, b] = sides(i, j, dir);
    return a != b;
  }
  bool valid(int i, int j, int dir) const {
    switch (dir) {
      case 0: return i < cols_;
      case 2: return i > 0;
      case 1: return j < rows_;
      default: return j > 0;
    }
  }
  std::uint8_t& used(int i, int j, int dir) {
    switch (dir) {
      case 0: return horizontal_used_[static_cast<std::size_t>(j) * cols_ + i];
      case 2: return horizontal_used_[static_cast<std::size_t>(j) * cols_ + i - 1];
      case 1: return vertical_used_[static_cast<std::size_t>(j) * (cols_ + 1) + i];
      default: return vertical_used_[static_cast<std::size_t>(j - 1) * (cols_ + 1) + i];
    }
  }
  int degree(int i, int j) const {
    int n = 0;
    for (int d = 0; d < 4; ++d) n += is_boundary(i, j, d);
    return n;
  }
  int rows() const { return rows_; }
  int cols() const { return cols_; }

 private:
  const cv::Mat& labels_;
  int rows_, cols_;
  std::vector<std::uint8_t> horizontal_used_, vertical_used_;
};

constexpr int kDi[4] = {1, 0, -1, 0}, kDj[4] = {0, 1, 0, -1};

}  // namespace

BoundaryNetwork trace_boundaries(const cv::Mat& labels, double pixel_um) {
  GENEATLAS_ASSERT(labels.type() == CV_32S, "labels must be CV_32S");
  EdgeGrid grid(labels);
  BoundaryNetwork network;
  network.pixel_um = pixel_um;
  network.rows = labels.rows;
  network.cols = labels.cols;
  auto to_atlas = [&](int i, int j) { return Vec2(i * pixel_um, (labels.rows - j) * pixel_um); };
  std::vector<int> node_at(static_cast<std::size_t>(labels.rows + 1) * (labels.cols + 1), -1);
  auto lattice = [&](int i, int j) { return static_cast<std::size_t>(j) * (labels.cols + 1) + i; };
  for (int j = 0; j <= labels.rows; ++j)
    for (int i = 0; i <= labels.cols; ++i)
      if (grid.degree(i, j) >= 3) {
        node_at[lattice(i, j)] = static_cast<int>(network.nodes.size());
        network.nodes.push_back(to_atlas(i, j));
      }

  auto walk = [&](int i, int j, int dir) {
    BoundaryChain chain;
    chain.first_node = node_at[lattice(i, j)];
    // Image y is down, atlas y up: the pixel "above" in the image is the one on the left
    // of travel +i in the atlas frame. sides() returns (image-first, image-second); for
    // direction 0 that is (above, below) = (left, right) in the atlas frame, and likewise
    // for the others by rotation.
    auto [left, right] = grid.sides(i, j, dir);
    chain.left_label = left;
    chain.right_label = right;
    const int start_i = i, start_j = j;
    chain.points.push_back(to_atlas(i, j));
    while (true) {
      grid.used(i, j, dir) = 1;
      i += kDi[dir];
      j += kDj[dir];
      if (node_at[lattice(i, j)] >= 0) {
        chain.points.push_back(to_atlas(i, j));
        chain.last_node = node_at[lattice(i, j)];
        break;
      }
      if (i == start_i && j == start_j) {
        chain.closed = true;
        break;
      }
      chain.points.push_back(to_atlas(i, j));
      int next = -1;
      for (int d = 0; d < 4; ++d)
        if (d != (dir + 2) % 4 && grid.is_boundary(i, j, d)) next = d;
      GENEATLAS_ASSERT(next >= 0, "boundary chain ends at a lattice point of degree 1");
      dir = next;
    }
    network.chains.push_back(std::move(chain));
  };

  for (int j = 0; j <= labels.rows; ++j)
    for (int i = 0; i <= labels.cols; ++i)
      if (node_at[lattice(i, j)] >= 0)
        for (int d = 0; d < 4; ++d)
          if (grid.is_boundary(i, j, d) && !grid.used(i, j, d)) walk(i, j, d);
  for (int j = 0; j <= labels.rows; ++j)
    for (int i = 0; i <= labels.cols; ++i)
      for (int d : {0, 1})
        if (grid.is_boundary(i, j, d) && !grid.used(i, j, d)) walk(i, j, d);
  if (network.chains.empty()) throw Error("label image has no region boundary (it is empty or one flat label)");
  return network;
}

std::vector<Vec2> smoothed_points(const BoundaryChain& chain, double sigma_um) {
  const int n = static_cast<int>(chain.points.size());
  if (n < 3 || sigma_um <= 0) return chain.points;
  // Chain points are one pixel apart, so a sigma in µm is a sigma in points.
  const double pixel = (chain.points[1] - chain.points[0]).norm();
  const double sigma = sigma_um / std::max(pixel, 1e-12);
  const int half = static_cast<int>(std::ceil(3 * sigma));
  std::vector<Vec2> out(n);
  for (int i = 0; i < n; ++i) {
    int reach = half;
    if (!chain.closed) reach = std::min({half, i, n - 1 - i});  // symmetric window keeps ends fixed
    Vec2 sum = Vec2::Zero();
    double weight = 0;
    for (int k = -reach; k <= reach; ++k) {
      const int index = chain.closed ? ((i + k) % n + n) % n : i + k;
      const double w = std::exp(-0.5 * k * k / (sigma * sigma));
      sum += w * chain.points[index];
      weight += w;
    }
    out[i] = sum / weight;
  }
  return out;
}

double distance_to_polyline(const Vec2& p, const std::vector<Vec2>& polyline, bool closed) {
  double best = std::numeric_limits<double>::infinity();
  const std::size_t n = polyline.size();
  if (n == 1) return (p - polyline[0]).norm();
  const std::size_t segments = closed ? n : n - 1;
  for (std::size_t s = 0; s < segments; ++s) {
    const Vec2& a = polyline[s];
    const Vec2& b = polyline[(s + 1) % n];
    const Vec2 ab = b - a;
    const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-300), 0.0, 1.0);
    best = std::min(best, (a + t * ab - p).norm());
  }
  return best;
}

namespace {

// Joins the end nodes of chains shorter than min_chain_um (union-find over nodes).
void collapse_short_chains(BoundaryNetwork& network, double min_chain_um) {
  const int num_nodes = static_cast<int>(network.nodes.size());
  std::vector<int> parent(num_nodes);
  std::iota(parent.begin(), parent.end(), 0);
  auto root = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  std::vector<std::uint8_t> dropped(network.chains.size(), 0);
  for (std::size_t c = 0; c < network.chains.size(); ++c) {
    const BoundaryChain& chain = network.chains[c];
    if (chain.closed || chain.length() >= min_chain_um) continue;
    const int a = root(chain.first_node), b = root(chain.last_node);
    if (a == b) continue;  // a short loop through one node is left alone
    parent[b] = a;
    dropped[c] = 1;
  }
  std::vector<Vec2> sum(num_nodes, Vec2::Zero());
  std::vector<int> count(num_nodes, 0);
  for (int v = 0; v < num_nodes; ++v) {
    sum[root(v)] += network.nodes[v];
    ++count[root(v)];
  }
  std::vector<int> new_index(num_nodes, -1);
  std::vector<Vec2> nodes;
  for (int v = 0; v < num_nodes; ++v)
    if (root(v) == v) {
      new_index[v] = static_cast<int>(nodes.size());
      nodes.push_back(sum[v] / count[v]);
    }
  std::vector<BoundaryChain> chains;
  for (std::size_t c = 0; c < network.chains.size(); ++c) {
    if (dropped[c]) continue;
    BoundaryChain chain = std::move(network.chains[c]);
    if (!chain.closed) {
      chain.first_node = new_index[root(chain.first_node)];
      chain.last_node = new_index[root(chain.last_node)];
      chain.points.front() = nodes[chain.first_node];
      chain.points.back() = nodes[chain.last_node];
    }
    chains.push_back(std::move(chain));
  }

  network.nodes = std::move(nodes);
  network.chains = std::move(chains);
}

// Splits chains at sharp corners.
void split_at_corners(BoundaryNetwork& network, double corner_window_um, double corner_angle_deg) {
  std::vector<Vec2> nodes = std::move(network.nodes);
  std::vector<BoundaryChain> chains = std::move(network.chains);
  const double cos_limit = std::cos(corner_angle_deg * M_PI / 180.0);
  std::vector<BoundaryChain> split;
  for (BoundaryChain& chain : chains) {
    const std::vector<Vec2> smooth = smoothed_points(chain, corner_window_um / 4);
    const int n = static_cast<int>(smooth.size());
    const double pixel = network.pixel_um;
    const int w = std::max(2, static_cast<int>(std::round(corner_window_um / pixel)));
    std::vector<double> turn(n, 1.0);  // cosine of the turning angle
    for (int i = 0; i < n; ++i) {
      if (!chain.closed && (i < w || i >= n - w)) continue;
      if (chain.closed && n < 4 * w) continue;
      const Vec2 before = smooth[i] - smooth[((i - w) % n + n) % n];
      const Vec2 after = smooth[(i + w) % n] - smooth[i];
      if (before.norm() < 1e-9 || after.norm() < 1e-9) continue;
      turn[i] = before.dot(after) / (before.norm() * after.norm());
    }
    std::vector<int> corners;
    for (int i = 0; i < n; ++i) {
      if (turn[i] > cos_limit) continue;
      bool is_min = true;
      for (int k = -w; k <= w && is_min; ++k) {
        const int j = chain.closed ? ((i + k) % n + n) % n : std::clamp(i + k, 0, n - 1);
        if (turn[j] < turn[i] || (turn[j] == turn[i] && j < i)) is_min = j == i;
      }
      if (is_min) corners.push_back(i);
    }
    if (corners.empty()) {
      split.push_back(std::move(chain));
      continue;
    }
    std::vector<int> corner_nodes;
    for (int i : corners) {
      corner_nodes.push_back(static_cast<int>(nodes.size()));
      nodes.push_back(chain.points[i]);
    }
    auto piece = [&](int from, int to, int from_node, int to_node) {  // indices along the chain, to > from
      BoundaryChain part;
      part.left_label = chain.left_label;
      part.right_label = chain.right_label;
      part.first_node = from_node;
      part.last_node = to_node;
      for (int k = from; k <= to; ++k) part.points.push_back(chain.points[k % n]);
      split.push_back(std::move(part));
    };
    if (chain.closed) {
      for (std::size_t k = 0; k < corners.size(); ++k) {
        const int from = corners[k];
        const int to = k + 1 < corners.size() ? corners[k + 1] : corners[0] + n;
        piece(from, to, corner_nodes[k], corner_nodes[(k + 1) % corners.size()]);
      }
    } else {
      int from = 0, from_node = chain.first_node;
      for (std::size_t k = 0; k < corners.size(); ++k) {
        piece(from, corners[k], from_node, corner_nodes[k]);
        from = corners[k];
        from_node = corner_nodes[k];
      }
      piece(from, n - 1, from_node, chain.last_node);
    }
  }
  network.nodes = std::move(nodes);
  network.chains = std::move(split);
}

}  // namespace

void simplify_network(BoundaryNetwork& network, double min_chain_um, double corner_window_um,
                      double corner_angle_deg) {
  split_at_corners(network, corner_window_um, corner_angle_deg);
  collapse_short_chains(network, min_chain_um);
}

}  // namespace geneatlas::builder
