find_package(benchmark 1.7 REQUIRED)
add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE lsm_core benchmark::benchmark lsm_warnings)
# The second core's current cost (cache-line round trip, OpenMP fork-join and barrier), for
# bench/thread_scaling.py.
find_package(Threads REQUIRED)
add_executable(core_probe core_probe.cpp)
target_link_libraries(core_probe PRIVATE OpenMP::OpenMP_CXX Threads::Threads lsm_warnings)
# Per-thread time in each OpenMP region and the main thread's wait at its end (LD_PRELOAD;
# docs/PERFORMANCE.md, "Twelfth round").
add_library(region_balance MODULE region_balance.cpp)
target_link_libraries(region_balance PRIVATE OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS} lsm_warnings)
