sar_add_library(NAME core
  SRCS src/error.cc src/pose.cc src/yaml.cc src/paths.cc src/stats.cc src/hash.cc
  PUBLIC_LINK_LIBS Eigen3::Eigen yaml-cpp)

sar_add_test(NAME core/pose_test SRCS src/pose_test.cc LINK_LIBS sar::core)
sar_add_test(NAME core/options_test SRCS src/options_test.cc LINK_LIBS sar::core)
sar_add_test(NAME core/stats_test SRCS src/stats_test.cc LINK_LIBS sar::core)
sar_add_test(NAME core/yaml_test SRCS src/yaml_test.cc LINK_LIBS sar::core)
sar_add_test(NAME core/hash_test SRCS src/hash_test.cc LINK_LIBS sar::core)
