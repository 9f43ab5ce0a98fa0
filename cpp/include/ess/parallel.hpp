#pragma once
// OpenMP thread counts that also compile without OpenMP.
#ifdef _OPENMP
#include <omp.h>
#endif

namespace ess {

// `threads` > 0: that many; otherwise all the machine has.
inline int threadCount(int threads) {
#ifdef _OPENMP
  return threads > 0 ? threads : omp_get_max_threads();
#else
  return 1;
#endif
}

inline int threadId() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

}  // namespace ess
