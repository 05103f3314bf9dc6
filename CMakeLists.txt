cmake_minimum_required(VERSION 3.25)
project(sar VERSION 0.1.0 LANGUAGES C CXX)

# Spatial augmented reality projector runtime. Layers (dependencies point down only):
#   apps -> scene -> gfx, assets -> camera -> core
# See docs/architecture.md.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(SAR_WERROR "Treat warnings as errors (CI turns this on)" OFF)
option(SAR_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SAR_BUILD_TESTS "Build the tests and benchmarks" ON)

set(SAR_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wno-missing-field-initializers)
if(SAR_WERROR)
  list(APPEND SAR_WARNINGS -Werror)
endif()
if(SAR_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core calib3d imgproc imgcodecs videoio structured_light)
find_package(TinyGLTF REQUIRED)
find_package(assimp REQUIRED)
find_package(glfw3 3.3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EGL REQUIRED IMPORTED_TARGET egl)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
if(SAR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  find_package(benchmark REQUIRED)
endif()

# sar_add_library(NAME <name> SRCS ... [PUBLIC_LINK_LIBS ...] [PRIVATE_LINK_LIBS ...])
# One module, one target `sar_<name>` (alias sar::<name>); public headers under include/sar/<name>/.
function(sar_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_LINK_LIBS;PRIVATE_LINK_LIBS" ${ARGN})
  add_library(sar_${ARG_NAME} STATIC ${ARG_SRCS})
  add_library(sar::${ARG_NAME} ALIAS sar_${ARG_NAME})
  target_include_directories(sar_${ARG_NAME} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                             PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(sar_${ARG_NAME} PUBLIC ${ARG_PUBLIC_LINK_LIBS} PRIVATE ${ARG_PRIVATE_LINK_LIBS})
  target_compile_options(sar_${ARG_NAME} PRIVATE ${SAR_WARNINGS})
endfunction()

# sar_add_test(NAME <module/test> SRCS ... [LINK_LIBS ...] [LABELS ...])
# CTest name `module/test`, so `ctest -R camera/` runs one module's tests. Label `gl` = needs a
# GL context (headless Mesa is enough).
function(sar_add_test)
  if(NOT SAR_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS;LABELS" ${ARGN})
  string(REPLACE "/" "_" target ${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_LINK_LIBS} sar_test_main)
  target_compile_options(${target} PRIVATE ${SAR_WARNINGS})
  add_test(NAME ${ARG_NAME} COMMAND ${target})
  set_tests_properties(${ARG_NAME} PROPERTIES
    ENVIRONMENT "SAR_SOURCE_DIR=${PROJECT_SOURCE_DIR};SAR_TEST_OUTPUT_DIR=${PROJECT_BINARY_DIR}/test_output"
    LABELS "${ARG_NAME};${ARG_LABELS}")
endfunction()

if(SAR_BUILD_TESTS)
  add_library(sar_test_main STATIC tests/support/test_main.cc tests/support/test_support.cc)
  target_include_directories(sar_test_main PUBLIC tests/support)
  target_link_libraries(sar_test_main PUBLIC GTest::gtest GTest::gmock sar::core)
endif()

add_subdirectory(shaders)
add_subdirectory(engine/core)
add_subdirectory(engine/camera)
add_subdirectory(engine/assets)
add_subdirectory(engine/gfx)
add_subdirectory(engine/scene)
add_subdirectory(engine/sensing)
add_subdirectory(engine/sim)
add_subdirectory(calib)
add_subdirectory(apps)
if(SAR_BUILD_TESTS)
  add_subdirectory(tests)
endif()
