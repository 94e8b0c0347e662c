find_package(benchmark 1.7 REQUIRED)
add_executable(bench_core bench_core.cpp)
target_link_libraries(bench_core PRIVATE lsm_core benchmark::benchmark lsm_warnings)
