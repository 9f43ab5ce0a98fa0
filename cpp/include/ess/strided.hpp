#pragma once
// Views of numpy arrays with any strides, so that columns of a memory-mapped PLY (rows of
// x, y, z, object_id) are read in place: pybind11 maps such arrays without a copy.
#include <Eigen/Core>
#include <cstdint>

namespace ess {

template <typename Scalar>
using StridedPointsRef = Eigen::Ref<const Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>,
                                    0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>>;
using StridedIndexRef = Eigen::Ref<const Eigen::Matrix<int32_t, Eigen::Dynamic, 1>, 0,
                                   Eigen::InnerStride<Eigen::Dynamic>>;

}  // namespace ess
