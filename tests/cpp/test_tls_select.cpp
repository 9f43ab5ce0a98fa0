// ess::selectTlsCandidates against a direct evaluation of its contract on random points.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include "ess/tls_select.hpp"

namespace {

using PointsF = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct Cloud {
  PointsF points;
  Eigen::Matrix<int32_t, Eigen::Dynamic, 1> voxel;
};

// n points in a 40 m box around the origin, each in one of n_voxels voxels (or -1).
Cloud randomCloud(int n, int n_voxels, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-20.0f, 20.0f);
  std::uniform_int_distribution<int> v(-1, n_voxels - 1);
  Cloud c{PointsF(n, 3), Eigen::Matrix<int32_t, Eigen::Dynamic, 1>(n)};
  for (int i = 0; i < n; ++i) {
    c.points.row(i) << u(rng), u(rng), u(rng);
    c.voxel[i] = v(rng);
  }
  return c;
}

ess::TlsWindow window() {
  ess::TlsWindow w;
  w.min_range = 1.0;
  w.max_range = 15.0;
  w.v_min_deg = -60.0;
  w.v_max_deg = 45.0;
  return w;
}

TEST(TlsSelect, IsTheContractEvaluatedPointByPoint) {
  std::mt19937 rng(3);
  const int n_voxels = 500;
  const Cloud c = randomCloud(300000, n_voxels, rng);  // several blocks of work
  std::vector<int64_t> vis;
  for (int v = 0; v < n_voxels; v += 3) vis.push_back(v);
  const Eigen::Map<const Eigen::Matrix<int64_t, Eigen::Dynamic, 1>> visible(vis.data(), vis.size());
  const Eigen::Vector3d o(0.5, -1.25, 1.5);
  const ess::TlsWindow w = window();
  const ess::TlsCandidates got =
      ess::selectTlsCandidates<float>(c.points, c.voxel, visible, n_voxels, o, w, 2);

  std::vector<int64_t> want;
  std::vector<double> want_r;
  for (int i = 0; i < c.points.rows(); ++i) {
    if (c.voxel[i] < 0 || c.voxel[i] % 3 != 0) continue;
    const Eigen::Vector3d d = c.points.row(i).cast<double>().transpose() - o;
    const double r = std::sqrt(d.x() * d.x() + d.y() * d.y() + d.z() * d.z());
    const double el = std::asin(d.z() / r) * 180.0 / M_PI;
    if (r >= w.min_range && r <= w.max_range && el >= w.v_min_deg && el <= w.v_max_deg) {
      want.push_back(i);
      want_r.push_back(r);
    }
  }
  ASSERT_GT(want.size(), 1000u);
  EXPECT_EQ(got.index, want);  // the same points, in their order
  ASSERT_EQ(got.range.size(), want_r.size());
  for (size_t k = 0; k < want_r.size(); ++k) EXPECT_EQ(got.range[k], want_r[k]) << k;
  EXPECT_TRUE(got.borderline.empty());  // random points are never within 1e-9° of an edge
  // The thread count does not change the result.
  const ess::TlsCandidates one =
      ess::selectTlsCandidates<float>(c.points, c.voxel, visible, n_voxels, o, w, 1);
  EXPECT_EQ(one.index, got.index);
}

TEST(TlsSelect, PointsOnAnElevationEdgeAreBorderline) {
  // Points at exactly -60° and 45° from the origin, 5 m out, and one just inside each edge.
  const double to_rad = M_PI / 180.0;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> p(4, 3);
  p << 5 * std::cos(-60 * to_rad), 0, 5 * std::sin(-60 * to_rad),  //
      5 * std::cos(45 * to_rad), 0, 5 * std::sin(45 * to_rad),     //
      5 * std::cos(-59 * to_rad), 0, 5 * std::sin(-59 * to_rad),   //
      5 * std::cos(44 * to_rad), 0, 5 * std::sin(44 * to_rad);
  const Eigen::Matrix<int32_t, Eigen::Dynamic, 1> voxel = Eigen::Matrix<int32_t, 4, 1>::Zero();
  const Eigen::Matrix<int64_t, Eigen::Dynamic, 1> visible = Eigen::Matrix<int64_t, 1, 1>::Zero();
  const ess::TlsCandidates c =
      ess::selectTlsCandidates<double>(p, voxel, visible, 1, Eigen::Vector3d::Zero(), window(), 1);
  EXPECT_EQ(c.index, (std::vector<int64_t>{0, 1, 2, 3}));
  EXPECT_EQ(c.borderline, (std::vector<int64_t>{0, 1}));
}

TEST(TlsSelect, ReadsStridedColumnsInPlace) {
  // Rows of (x, y, z, id) as a PLY body: the points and voxel ids are strided views of it.
  std::vector<float> body = {3, 0, 0, 0, 0, 4, 0, 0, 0.5f, 0, 0, 0, 30, 0, 0, 0};
  std::vector<int32_t> vox = {0, 0, 0, 0, 0, 0, 0, 0};  // every other entry is used
  vox[2] = -1;
  using Stride = Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>;
  const Eigen::Map<const PointsF, 0, Stride> pts(body.data(), 4, 3, Stride(4, 1));
  const Eigen::Map<const Eigen::Matrix<int32_t, Eigen::Dynamic, 1>, 0,
                   Eigen::InnerStride<Eigen::Dynamic>>
      v(vox.data(), 4, Eigen::InnerStride<Eigen::Dynamic>(2));
  const Eigen::Matrix<int64_t, Eigen::Dynamic, 1> visible = Eigen::Matrix<int64_t, 1, 1>::Zero();
  const ess::TlsCandidates c =
      ess::selectTlsCandidates<float>(pts, v, visible, 1, Eigen::Vector3d::Zero(), window(), 1);
  // 0: 3 m along x; 1: 4 m along y, but its voxel is -1; 2: too near; 3: too far.
  EXPECT_EQ(c.index, (std::vector<int64_t>{0}));
  EXPECT_EQ(c.range, (std::vector<double>{3.0}));
}

TEST(TlsSelect, RejectsBadInput) {
  std::mt19937 rng(1);
  const Cloud c = randomCloud(10, 4, rng);
  const Eigen::Matrix<int64_t, Eigen::Dynamic, 1> outside =
      Eigen::Matrix<int64_t, 1, 1>::Constant(4);
  EXPECT_THROW(ess::selectTlsCandidates<float>(c.points, c.voxel, outside, 4,
                                               Eigen::Vector3d::Zero(), window(), 1),
               std::invalid_argument);
  const Eigen::Matrix<int32_t, Eigen::Dynamic, 1> short_voxel = c.voxel.head(5);
  const Eigen::Matrix<int64_t, Eigen::Dynamic, 1> none(0);
  EXPECT_THROW(ess::selectTlsCandidates<float>(c.points, short_voxel, none, 4,
                                               Eigen::Vector3d::Zero(), window(), 1),
               std::invalid_argument);
}

}  // namespace

namespace {

TEST(TlsThin, KeepsADrawBelowTheDensityRatio) {
  // a_h = a_v = 0.01 rad: 10^4 / r² points/m² against a 100 points/m² reference: ratio 100 / r².
  std::vector<int64_t> idx = {4, 7, 9, 12};
  std::vector<double> r = {5.0, 10.0, 20.0, 10.0}, u = {0.5, 0.99, 0.3, 1.0};
  const Eigen::Map<const Eigen::Matrix<int64_t, Eigen::Dynamic, 1>> index(idx.data(), 4);
  const Eigen::Map<const Eigen::VectorXd> range(r.data(), 4), uniform(u.data(), 4);
  const ess::TlsCandidates kept = ess::thinTlsCandidates(index, range, uniform, 0.01, 0.01, 100);
  // ratios 4, 1, 0.25, 1: kept 4 (0.5 < 4), 7 (0.99 < 1); not 9 (0.3 >= 0.25), 12 (1 >= 1)
  EXPECT_EQ(kept.index, (std::vector<int64_t>{4, 7}));
  EXPECT_EQ(kept.range, (std::vector<double>{5.0, 10.0}));
  const Eigen::Map<const Eigen::VectorXd> short_uniform(u.data(), 3);
  EXPECT_THROW(ess::thinTlsCandidates(index, range, short_uniform, 0.01, 0.01, 100),
               std::invalid_argument);
}

TEST(TlsPoints, MovesPointsAlongTheirRayToTheMeasuredRange) {
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> p(3, 3);
  p << 3, 4, 1, 0, 5, 1, 1, 1, 1;  // seen from (0, 0, 1): ranges 5, 5, sqrt(2)
  const Eigen::Matrix<int32_t, Eigen::Dynamic, 1> ids = Eigen::Vector3i(7, 8, 9);
  std::vector<int64_t> idx = {0, 1, 2};
  std::vector<double> r = {5.0, 5.0, std::sqrt(2.0)}, m = {5.5, 70.0, 1.0};
  const Eigen::Map<const Eigen::Matrix<int64_t, Eigen::Dynamic, 1>> index(idx.data(), 3);
  const Eigen::Map<const Eigen::VectorXd> range(r.data(), 3), measured(m.data(), 3);
  const Eigen::Ref<const Eigen::VectorXd> measured_ref(measured);
  std::vector<double> out(9);
  std::vector<int32_t> got_ids(3);
  const Eigen::Vector3d o(0, 0, 1);
  // 70 m lies beyond max_range: that point is dropped.
  int64_t n = ess::tlsPoints<float>(p, ids, index, range, &measured_ref, o, 0.6, 60.0, out.data(),
                                    got_ids.data());
  ASSERT_EQ(n, 2);
  EXPECT_DOUBLE_EQ(out[0], 3.3);
  EXPECT_DOUBLE_EQ(out[1], 4.4);
  EXPECT_DOUBLE_EQ(out[2], 1.0);
  EXPECT_NEAR(out[3], 1.0 / std::sqrt(2.0), 1e-12);
  EXPECT_NEAR(out[5], 1.0, 1e-12);
  EXPECT_EQ(got_ids[0], 7);
  EXPECT_EQ(got_ids[1], 9);
  // Without measured ranges: the reference points themselves.
  n = ess::tlsPoints<float>(p, ids, index, range, nullptr, o, 0.6, 60.0, out.data(),
                            got_ids.data());
  ASSERT_EQ(n, 3);
  for (int i = 0; i < 3; ++i)
    for (int a = 0; a < 3; ++a) EXPECT_EQ(out[3 * i + a], double(p(i, a)));
  std::vector<int64_t> bad = {3};
  const Eigen::Map<const Eigen::Matrix<int64_t, Eigen::Dynamic, 1>> bad_index(bad.data(), 1);
  EXPECT_THROW(ess::tlsPoints<float>(p, ids, bad_index, range.head(1), nullptr, o, 0.6, 60.0,
                                     out.data(), got_ids.data()),
               std::invalid_argument);
}

}  // namespace
