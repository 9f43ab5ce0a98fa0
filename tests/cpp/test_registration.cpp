// ess::alignObjects: a known shift and yaw recovered, neighbours in the crop, too few points,
// empty sources, thinning, crop counts and malformed input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "ess/registration.hpp"

namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;

// Uniform random points on the four sides and the top of the box [lo, hi] (a cabinet on the
// floor: its bottom is never seen), `per_m2` per square metre; two seeds give two independent
// samplings of the same surface, as a scan and a reference would be.
std::vector<Vec3> boxSurface(const Vec3& lo, const Vec3& hi, double per_m2, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Vec3> out;
  const Vec3 d = hi - lo;
  // Each face: a corner and two edge vectors.
  const Vec3 faces[5][3] = {{lo, Vec3(d.x(), 0, 0), Vec3(0, 0, d.z())},
                            {lo + Vec3(0, d.y(), 0), Vec3(d.x(), 0, 0), Vec3(0, 0, d.z())},
                            {lo, Vec3(0, d.y(), 0), Vec3(0, 0, d.z())},
                            {lo + Vec3(d.x(), 0, 0), Vec3(0, d.y(), 0), Vec3(0, 0, d.z())},
                            {lo + Vec3(0, 0, d.z()), Vec3(d.x(), 0, 0), Vec3(0, d.y(), 0)}};
  for (const auto& f : faces) {
    const int n = int(per_m2 * f[1].norm() * f[2].norm());
    for (int i = 0; i < n; ++i) out.push_back(f[0] + u(rng) * f[1] + u(rng) * f[2]);
  }
  return out;
}

std::vector<Vec3> floorPatch(const Vec3& lo, const Vec3& hi, double step) {
  std::vector<Vec3> out;
  for (double x = lo.x(); x <= hi.x(); x += step)
    for (double y = lo.y(); y <= hi.y(); y += step) out.emplace_back(x, y, 0.0);
  return out;
}

ess::PointsF toCloud(const std::vector<Vec3>& pts) {
  ess::PointsF c(pts.size(), 3);
  for (size_t i = 0; i < pts.size(); ++i) c.row(i) = pts[i].cast<float>().transpose();
  return c;
}

// p -> R (p - o) + o + t with R = Rz(yaw).
std::vector<Vec3> moved(const std::vector<Vec3>& pts, const Vec3& o, const Vec3& t, double yaw) {
  const Eigen::Matrix3d r = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix();
  std::vector<Vec3> out;
  for (const Vec3& p : pts) out.push_back(r * (p - o) + o + t);
  return out;
}

void append(std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  a.insert(a.end(), b.begin(), b.end());
}

double yawOf(const Eigen::Matrix4d& m) { return std::atan2(m(1, 0), m(0, 0)); }

void expectPose(const ess::AlignResult& r, size_t k, const Vec3& t, double yaw) {
  ASSERT_TRUE(r.converged[k]) << "object " << k;
  const Eigen::Matrix4d& m = r.transforms[k];
  EXPECT_LT((m.block<3, 1>(0, 3) - t).norm(), 0.002) << "object " << k << "\n" << m;
  // The whole rotation error, not only its yaw: within 0.1°.
  const Eigen::Matrix3d want = Eigen::AngleAxisd(yaw, Vec3::UnitZ()).toRotationMatrix();
  const double angle = Eigen::AngleAxisd(want.transpose() * m.block<3, 3>(0, 0)).angle();
  EXPECT_LT(angle * 180 / kPi, 0.1) << "object " << k << "\n" << m;
  EXPECT_LT(r.fitness[k], 0.01 * 0.01) << "object " << k;
}

// A 1.2 x 0.6 x 0.8 m cabinet standing on the floor, pivot at its bottom centre.
const Vec3 kLo(2.4, 1.7, 0.0), kHi(3.6, 2.3, 0.8), kPivot(3.0, 2.0, 0.0);

TEST(AlignObjects, RecoversAShiftAndAYaw) {
  const std::vector<Vec3> ref = boxSurface(kLo, kHi, 1e4, 1);
  const Vec3 t(0.15, -0.1, 0.0);
  const double yaw = 2.0 * kPi / 180;
  std::vector<Vec3> seen = moved(boxSurface(kLo, kHi, 1e4, 2), kPivot, t, yaw);
  append(seen, floorPatch(Vec3(0, 0, 0), Vec3(6, 4, 0), 0.02));
  ess::Points origins(1, 3);
  origins.row(0) = kPivot.transpose();
  const ess::AlignResult r = ess::alignObjects(toCloud(ref), {0, int64_t(ref.size())}, origins,
                                               toCloud(seen), ess::AlignParams());
  expectPose(r, 0, t, yaw);
  EXPECT_GT(r.target_points[0], int64_t(ref.size()));  // the object and the floor around it
}

TEST(AlignObjects, NeighboursInTheCropDoNotDragAnObject) {
  // Object 0 moved; object 1, 0.4 m beside it (inside object 0's crop), where it belongs.
  const Vec3 beside(1.6, 0, 0);
  const Vec3 lo1 = kLo + beside, hi1 = kHi + beside, pivot1 = kPivot + beside;
  std::vector<Vec3> ref = boxSurface(kLo, kHi, 1e4, 1);
  const int64_t n0 = int64_t(ref.size());
  append(ref, boxSurface(lo1, hi1, 1e4, 3));
  const Vec3 t(0.15, -0.1, 0.0);
  const double yaw = 2.0 * kPi / 180;
  std::vector<Vec3> seen = moved(boxSurface(kLo, kHi, 1e4, 2), kPivot, t, yaw);
  append(seen, boxSurface(lo1, hi1, 1e4, 4));
  append(seen, floorPatch(Vec3(0, 0, 0), Vec3(8, 4, 0), 0.02));
  ess::Points origins(2, 3);
  origins << kPivot.transpose(), pivot1.transpose();
  ess::AlignParams p;
  p.threads = 2;
  const ess::AlignResult r =
      ess::alignObjects(toCloud(ref), {0, n0, int64_t(ref.size())}, origins, toCloud(seen), p);
  expectPose(r, 0, t, yaw);
  expectPose(r, 1, Vec3::Zero(), 0.0);
}

TEST(AlignObjects, InliersCountTheObjectPointsSeenWhereICPPutThem) {
  // The cabinet seen only on its top: its sides' points mostly have no gathered point near.
  const std::vector<Vec3> ref = boxSurface(kLo, kHi, 2500, 1);
  std::vector<Vec3> seen;
  for (const Vec3& q : boxSurface(kLo, kHi, 2500, 2))
    if (q.z() > kHi.z() - 1e-9) seen.push_back(q);
  append(seen, floorPatch(Vec3(0, 0, 0), Vec3(6, 4, 0), 0.05));
  ess::Points origins(1, 3);
  origins.row(0) = kPivot.transpose();
  ess::AlignParams p;
  p.correspondence_schedule_m = {0.03};
  const ess::AlignResult r =
      ess::alignObjects(toCloud(ref), {0, int64_t(ref.size())}, origins, toCloud(seen), p);
  // Brute force: the reference moved by the result, each point's nearest gathered point.
  const Eigen::Matrix4d& m = r.transforms[0];
  int64_t want = 0;
  for (const Vec3& q : ref) {
    const Vec3 a = m.block<3, 3>(0, 0) * (q - kPivot) + kPivot + m.block<3, 1>(0, 3);
    double best = 1e9;
    for (const Vec3& g : seen) best = std::min(best, (a - g).squaredNorm());
    want += best <= 0.02 * 0.02;
  }
  EXPECT_NEAR(double(r.inliers[0]), double(want), 3.0);  // float rounding at the 2 cm edge
  EXPECT_GT(r.inliers[0], int64_t(ref.size()) / 10);     // the top is seen ...
  EXPECT_LT(r.inliers[0], int64_t(ref.size()) / 2);      // ... the sides are not
  p.inlier_m = 1.0;  // every point is within a metre of the crop
  EXPECT_EQ(ess::alignObjects(toCloud(ref), {0, int64_t(ref.size())}, origins, toCloud(seen), p)
                .inliers[0],
            int64_t(ref.size()));
}

TEST(AlignObjects, TooFewTargetPointsIsNotAligned) {
  const std::vector<Vec3> ref = boxSurface(kLo, kHi, 400, 1);
  std::vector<Vec3> seen(10, kPivot + Vec3(0, 0, 0.5));
  append(seen, std::vector<Vec3>(100, Vec3(20, 20, 0)));  // far outside the crop
  ess::Points origins(1, 3);
  origins.row(0) = kPivot.transpose();
  const ess::AlignResult r = ess::alignObjects(toCloud(ref), {0, int64_t(ref.size())}, origins,
                                               toCloud(seen), ess::AlignParams());
  EXPECT_FALSE(r.converged[0]);
  EXPECT_EQ(r.target_points[0], 10);
  EXPECT_TRUE(r.transforms[0].isIdentity());
  EXPECT_TRUE(std::isnan(r.fitness[0]));
  EXPECT_EQ(r.inliers[0], 0);
}

TEST(AlignObjects, EmptySourceIsNotAligned) {
  const std::vector<Vec3> ref = boxSurface(kLo, kHi, 2500, 1);
  ess::Points origins(3, 3);
  origins << kPivot.transpose(), kPivot.transpose(), kPivot.transpose();
  const int64_t n = int64_t(ref.size());
  // Objects 0 and 2 have no points; object 1 has all of them and aligns to itself.
  const ess::AlignResult r =
      ess::alignObjects(toCloud(ref), {0, 0, n, n}, origins, toCloud(ref), ess::AlignParams());
  ASSERT_EQ(r.converged.size(), 3u);
  EXPECT_FALSE(r.converged[0]);
  EXPECT_FALSE(r.converged[2]);
  EXPECT_EQ(r.target_points[0], 0);
  EXPECT_TRUE(std::isnan(r.fitness[2]));
  expectPose(r, 1, Vec3::Zero(), 0.0);
  // No objects at all, and an empty target.
  EXPECT_TRUE(ess::alignObjects(ess::PointsF(0, 3), {0}, ess::Points(0, 3), toCloud(ref),
                                ess::AlignParams())
                  .transforms.empty());
  const ess::AlignResult e = ess::alignObjects(toCloud(ref), {0, 0, n, n}, origins,
                                               ess::PointsF(0, 3), ess::AlignParams());
  EXPECT_FALSE(e.converged[1]);
  EXPECT_EQ(e.target_points[1], 0);
}

TEST(AlignObjects, CropCountsTheFiniteTargetPointsInTheGrownBox) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-3.0f, 9.0f);
  ess::PointsF target(200000, 3);
  for (int i = 0; i < target.rows(); ++i) target.row(i) << u(rng), u(rng), u(rng) / 3;
  target.row(17) << std::numeric_limits<float>::quiet_NaN(), 3.0f, 0.5f;
  target.row(18) << 3.0f, 2.0f, std::numeric_limits<float>::infinity();
  const std::vector<Vec3> ref = boxSurface(kLo, kHi, 400, 1);
  ess::Points origins(1, 3);
  origins.row(0) = kPivot.transpose();
  ess::AlignParams p;
  p.crop_margin_m = 0.7;
  p.correspondence_schedule_m = {0.05};
  p.max_iterations = 1;
  const ess::AlignResult r =
      ess::alignObjects(toCloud(ref), {0, int64_t(ref.size())}, origins, target, p);
  const ess::PointsF src = toCloud(ref);
  const Vec3 lo = src.colwise().minCoeff().cast<double>().transpose() - Vec3::Constant(0.7);
  const Vec3 hi = src.colwise().maxCoeff().cast<double>().transpose() + Vec3::Constant(0.7);
  int64_t want = 0;
  for (int i = 0; i < target.rows(); ++i) {
    const Vec3 q = target.row(i).cast<double>().transpose();
    want += (q.array() >= lo.array()).all() && (q.array() <= hi.array()).all();
  }
  EXPECT_EQ(r.target_points[0], want);
}

TEST(AlignObjects, ThinnedCropsAndSourcesAreReproducibleAndStillFit) {
  const std::vector<Vec3> ref = boxSurface(kLo, kHi, 1e4, 1);
  const Vec3 t(0.1, 0.05, 0.0);
  std::vector<Vec3> seen = moved(boxSurface(kLo, kHi, 2e4, 2), kPivot, t, 0.0);
  append(seen, floorPatch(Vec3(0, 0, 0), Vec3(6, 4, 0), 0.02));
  ess::Points origins(2, 3);
  origins << kPivot.transpose(), kPivot.transpose();
  const int64_t n = int64_t(ref.size());
  ess::PointsF twice(2 * n, 3);
  twice << toCloud(ref), toCloud(ref);
  ess::AlignParams p;
  p.max_target_points = 8000;
  p.max_source_points = 3000;  // of ~18 000
  p.threads = 1;
  const ess::AlignResult one = ess::alignObjects(twice, {0, n, 2 * n}, origins, toCloud(seen), p);
  p.threads = 2;
  const ess::AlignResult two = ess::alignObjects(twice, {0, n, 2 * n}, origins, toCloud(seen), p);
  EXPECT_GT(one.target_points[0], 5 * p.max_target_points);  // reported before thinning
  for (size_t k = 0; k < 2; ++k) {
    EXPECT_TRUE(one.transforms[k] == two.transforms[k]) << "object " << k;
    EXPECT_EQ(one.fitness[k], two.fitness[k]);
    EXPECT_LT((one.transforms[k].block<3, 1>(0, 3) - t).norm(), 0.003);
  }
  // The two objects are the same but draw different samples (seeded by their index).
  EXPECT_FALSE(one.transforms[0] == one.transforms[1]);
}

TEST(AlignObjects, MalformedInputThrows) {
  const ess::PointsF src = toCloud(boxSurface(kLo, kHi, 100, 1));
  const int64_t n = src.rows();
  ess::Points origins(1, 3);
  origins.row(0) = kPivot.transpose();
  const ess::AlignParams ok;
  EXPECT_THROW(ess::alignObjects(src, {0, n, n}, origins, src, ok), std::invalid_argument);
  EXPECT_THROW(ess::alignObjects(src, {0, n - 1}, origins, src, ok), std::invalid_argument);
  EXPECT_THROW(ess::alignObjects(src, {1, n}, origins, src, ok), std::invalid_argument);
  ess::Points two(2, 3);
  two << kPivot.transpose(), kPivot.transpose();
  EXPECT_THROW(ess::alignObjects(src, {0, n, 3}, two, src, ok), std::invalid_argument);
  ess::AlignParams p = ok;
  p.correspondence_schedule_m = {};
  EXPECT_THROW(ess::alignObjects(src, {0, n}, origins, src, p), std::invalid_argument);
  p = ok;
  p.correspondence_schedule_m = {0.5, -0.1};
  EXPECT_THROW(ess::alignObjects(src, {0, n}, origins, src, p), std::invalid_argument);
  p = ok;
  p.max_source_points = 0;
  EXPECT_THROW(ess::alignObjects(src, {0, n}, origins, src, p), std::invalid_argument);
  p = ok;
  p.max_target_points = 10;
  EXPECT_THROW(ess::alignObjects(src, {0, n}, origins, src, p), std::invalid_argument);
  p = ok;
  p.inlier_m = 0;
  EXPECT_THROW(ess::alignObjects(src, {0, n}, origins, src, p), std::invalid_argument);
  ess::PointsF bad = src;
  bad(3, 1) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(ess::alignObjects(bad, {0, n}, origins, src, ok), std::invalid_argument);
  origins(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(ess::alignObjects(src, {0, n}, origins, src, ok), std::invalid_argument);
}

}  // namespace
