# Cross-module tests, golden images and benchmarks.

# The layers of docs/architecture.md hold: no module includes one above or beside it.
add_test(NAME layers/check COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.py ${PROJECT_SOURCE_DIR})
set_tests_properties(layers/check PROPERTIES PASS_REGULAR_EXPRESSION "check_layers: [0-9]+ modules, 0 violation")
# Every InputError names where: a file or a key (docs/architecture.md, "Errors"). An empty
# location in the library or the program fails this test.
add_test(NAME errors/located COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_errors.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(errors/located PROPERTIES PASS_REGULAR_EXPRESSION "every InputError has a location")
sar_add_test(NAME render/geometry_test SRCS render_geometry_test.cc
  LINK_LIBS sar::scene opencv_core opencv_calib3d LABELS gl)
sar_add_test(NAME render/golden_test SRCS golden_test.cc LINK_LIBS sar::scene LABELS gl)

# The sar program as a user runs it.
add_test(NAME apps/sar_render_demo
  COMMAND sar render ${PROJECT_SOURCE_DIR}/content/demo/scene.yaml
          --calibration ${PROJECT_SOURCE_DIR}/content/demo/projector.yml
          --out ${PROJECT_BINARY_DIR}/test_output/demo_projector.png)
set_tests_properties(apps/sar_render_demo PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "wrote .*demo_projector.png")
add_test(NAME apps/sar_render_bad_scene
  COMMAND sar render ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_scene.yaml
          --calibration ${PROJECT_SOURCE_DIR}/content/demo/projector.yml --out ${PROJECT_BINARY_DIR}/test_output/bad.png)
set_tests_properties(apps/sar_render_bad_scene PROPERTIES WILL_FAIL FALSE
  PASS_REGULAR_EXPRESSION "bad_scene.yaml:6:5: key 'objects\\[0\\].shadng': unknown key \\(did you mean 'shading'\\?\\)")
# A calibration file whose image is 2000000000 pixels wide: a clear error and exit 1, not an
# out-of-memory abort.
add_test(NAME apps/sar_render_huge_calibration
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.sh 1
          "huge_calibration.yml: key 'projector': image size must be at most 16384x16384 \\(got 2000000000x800\\)"
          $<TARGET_FILE:sar> render ${PROJECT_SOURCE_DIR}/content/demo/scene.yaml
          --calibration ${CMAKE_CURRENT_SOURCE_DIR}/data/huge_calibration.yml --out ${PROJECT_BINARY_DIR}/test_output/huge.png)
add_test(NAME apps/sar_help COMMAND sar render --help)
set_tests_properties(apps/sar_help PROPERTIES PASS_REGULAR_EXPRESSION "--calibration")

add_executable(render_bench render_bench.cc)
target_link_libraries(render_bench PRIVATE sar::scene benchmark::benchmark)
target_compile_options(render_bench PRIVATE ${SAR_WARNINGS})

add_test(NAME apps/sar_sim COMMAND sar sim --rig sim --out ${PROJECT_BINARY_DIR}/test_output/sim)
set_tests_properties(apps/sar_sim PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "camera 1280x1024 in [0-9]+ ms \\([1-9][0-9]* % of pixels lit by the projector\\), depth 640x480")
add_test(NAME apps/sar_sim_bad_rig COMMAND sar sim --rig ${CMAKE_CURRENT_SOURCE_DIR}/data/bad_rig.yaml)
set_tests_properties(apps/sar_sim_bad_rig PROPERTIES
  PASS_REGULAR_EXPRESSION "bad_rig.yaml:5:3: key 'depth.drivr': unknown key \\(did you mean 'driver'\\?\\)")

add_executable(sim_bench sim_bench.cc)
target_link_libraries(sim_bench PRIVATE sar::sim benchmark::benchmark)
target_compile_options(sim_bench PRIVATE ${SAR_WARNINGS})

add_test(NAME apps/sar_calibrate_no_capture COMMAND sar calibrate run ${PROJECT_BINARY_DIR}/test_output/no_capture_here)
set_tests_properties(apps/sar_calibrate_no_capture PROPERTIES
  PASS_REGULAR_EXPRESSION "no_capture_here/capture.yml: no capture here \\(capture.yml missing\\): run `sar calibrate capture` first")

# Where the first board lies is the twin's to say on the simulated rig (a real rig: --first-board X,Y,YAW).
add_test(NAME apps/sar_calibrate_first_board_on_sim
  COMMAND sar calibrate capture --rig sim --first-board 0,0,0 --out ${PROJECT_BINARY_DIR}/test_output/first_board)
set_tests_properties(apps/sar_calibrate_first_board_on_sim PROPERTIES
  PASS_REGULAR_EXPRESSION "key '--first-board': the simulated rig states where its first board lies")

# Closed-loop validation of the twin's calibration (the one the runtime believes) at two places,
# against the twin's truth of the same squares.
add_test(NAME apps/sar_calibrate_validate
  COMMAND sar calibrate validate --rig sim --grid 1 --heights 0,0.1 --out ${PROJECT_BINARY_DIR}/test_output/validate)
set_tests_properties(apps/sar_calibrate_validate PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "10.00 cm \\(measured 10.0[0-9] cm, 1 board, 20 squares\\): median 0.[0-4][0-9] mm.*all heights: truth median 0.[0-4][0-9] mm.*the reading differs from it by median 0.[01][0-9] mm")

# An output folder that is a file: a clear error naming it, not a filesystem exception.
add_test(NAME apps/sar_calibrate_out_is_a_file
  COMMAND sar calibrate capture --rig sim --out ${PROJECT_BINARY_DIR}/CMakeCache.txt)
set_tests_properties(apps/sar_calibrate_out_is_a_file PROPERTIES
  PASS_REGULAR_EXPRESSION "CMakeCache.txt: key '--out': is a file, not a folder")

add_executable(calib_bench calib_bench.cc)
target_link_libraries(calib_bench PRIVATE sar::calib sar::sim benchmark::benchmark opencv_core opencv_structured_light)
target_compile_options(calib_bench PRIVATE ${SAR_WARNINGS})

# The lesson parser's fuzz checks: replayed over the corpus and seeded mutations in every test
# run; the libFuzzer target itself is built by the fuzz preset (SAR_FUZZ=ON, clang).
sar_add_test(NAME lesson/fuzz_replay SRCS fuzz/lesson_fuzz_replay.cc LINK_LIBS sar::lesson)
target_compile_definitions(lesson_fuzz_replay PRIVATE SAR_FUZZ_LESSON_DIR="${PROJECT_SOURCE_DIR}/tests/data/lessons/bad")
if(SAR_FUZZ)
  add_executable(lesson_fuzz fuzz/lesson_fuzz.cc)
  target_link_libraries(lesson_fuzz PRIVATE sar::lesson)
  target_compile_options(lesson_fuzz PRIVATE -fsanitize=fuzzer)
  target_link_options(lesson_fuzz PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(lesson_fuzz PRIVATE SAR_FUZZ_LESSON_DIR="${PROJECT_SOURCE_DIR}/tests/data/lessons/bad")
endif()

# sar author, as a lesson's author runs it.
add_test(NAME apps/sar_author_check_demo COMMAND sar author check ${PROJECT_SOURCE_DIR}/content/demo/lesson.yaml --rig sim)
set_tests_properties(apps/sar_author_check_demo PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "lesson.yaml: ok \\(6 steps, 0 problem")
add_test(NAME apps/sar_author_check_bad
  COMMAND sar author check ${CMAKE_CURRENT_SOURCE_DIR}/data/lessons/bad/24_misspelt_step_key.yaml)
set_tests_properties(apps/sar_author_check_bad PROPERTIES
  PASS_REGULAR_EXPRESSION "24_misspelt_step_key.yaml:19:5: key 'steps\\[0\\].txt': error: unknown key \\(did you mean 'text'\\?\\).*FAILED")
# A part's tracker options are checked by the app (the lesson module does not know their keys).
add_test(NAME apps/sar_author_check_tracker_options
  COMMAND sar author check ${CMAKE_CURRENT_SOURCE_DIR}/data/lessons/bad/55_misspelt_tracker_option.yaml)
set_tests_properties(apps/sar_author_check_tracker_options PROPERTIES
  PASS_REGULAR_EXPRESSION "55_misspelt_tracker_option.yaml:15:[0-9]+: key 'parts\\[0\\].tracking.track.max_distanse_m': error: unknown key \\(did you mean 'max_distance_m'\\?\\).*FAILED")
add_test(NAME apps/sar_author_check_bad_exit_code
  COMMAND sar author check ${CMAKE_CURRENT_SOURCE_DIR}/data/lessons/bad/24_misspelt_step_key.yaml --json)
set_tests_properties(apps/sar_author_check_bad_exit_code PROPERTIES WILL_FAIL TRUE)
add_test(NAME apps/sar_author_preview
  COMMAND sar author preview ${PROJECT_SOURCE_DIR}/content/demo/lesson.yaml --rig sim --top --out ${PROJECT_BINARY_DIR}/test_output/preview)
set_tests_properties(apps/sar_author_preview PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "step_06_inspection.png, _top.png.*contact_sheet.png")
add_test(NAME apps/sar_author_watch
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/author_watch_test.sh $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/watch)
set_tests_properties(apps/sar_author_watch PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "PASS: only the changed step")
# The JSON Schema editors use agrees with the demo lesson and rejects a broken one.
add_test(NAME lesson/schema_demo COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/validate_schema.py
  ${PROJECT_SOURCE_DIR}/docs/lesson.schema.json ${PROJECT_SOURCE_DIR}/content/demo/lesson.yaml)
add_test(NAME lesson/schema_evidence COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/validate_schema.py
  ${PROJECT_SOURCE_DIR}/docs/lesson.schema.json ${CMAKE_CURRENT_SOURCE_DIR}/data/lessons/evidence_forms.yaml)
add_test(NAME lesson/schema_rejects_bad COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/validate_schema.py
  ${PROJECT_SOURCE_DIR}/docs/lesson.schema.json ${CMAKE_CURRENT_SOURCE_DIR}/data/lessons/bad/24_misspelt_step_key.yaml)
set_tests_properties(lesson/schema_rejects_bad PROPERTIES PASS_REGULAR_EXPRESSION "'txt' was unexpected")

# sar teach, the main job, as the README runs it (lower frame rates to keep the suite quick), with
# the outline check every 8 s.
add_test(NAME apps/sar_teach_demo
  COMMAND sar teach ${PROJECT_SOURCE_DIR}/content/demo/lesson.yaml --rig sim --out ${PROJECT_BINARY_DIR}/test_output/teach
          --mistakes ${PROJECT_SOURCE_DIR}/content/demo/mistakes.yaml --render-fps 4 --camera-fps 0.5 --fresh --outline-check 8)
# The main job as ./dev.sh demo runs it: the two planned mistakes shown, put right, and each step verified.
set_tests_properties(apps/sar_teach_demo PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "step 6/6  inspection.*lesson complete after.*05  bolts .*\\(2 visits\\).*outline check: [1-9] readings, [1-9] with a figure; the outline lies a median 0\\.[0-6][0-9] mm.*bearing +verified after [^\n]*; shown: wrong_part\n +pick [0-9.]+ s, place [0-9.]+ s, verify [0-9.]+ s\n +shaft +verified after.*cover +verified after [^\n]*; shown: turned.*wrote .*projector.avi")
add_test(NAME apps/sar_teach_resume
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/teach_resume_test.sh $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/resume)
set_tests_properties(apps/sar_teach_resume PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "PASS: resumed")
add_test(NAME apps/sar_calibrate_depth_replay
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/depth_replay_test.sh $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/depth_replay)
set_tests_properties(apps/sar_calibrate_depth_replay PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "PASS: depth replay")
# The bench check on the twin with the demo lesson's buttons: the scripted operator presses each
# once (the seek strip too), and each is read once (exit 3 otherwise).
add_test(NAME apps/sar_rig_check
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.sh 0 "5 of 5 buttons pressed"
          $<TARGET_FILE:sar> rig check --rig sim --lesson ${PROJECT_SOURCE_DIR}/content/demo/lesson.yaml
          -o ${PROJECT_BINARY_DIR}/test_output/rig_check_app)
set_tests_properties(apps/sar_rig_check PROPERTIES LABELS "gl")
add_test(NAME apps/sar_rig_init
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/rig_init_test.sh $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/rig_init)
set_tests_properties(apps/sar_rig_init PROPERTIES PASS_REGULAR_EXPRESSION "PASS: rig init")
# The window projector on a virtual monitor of the twin projector's size (xvfb from ./setup.sh).
# -noreset: Xvfb resets whenever its last client leaves. On a loaded CI machine (2026-12-25) a
# window opened after one such leave found no display ("Failed to open display :99"), most
# likely mid-reset; without resets the server stays as it is between clients.
find_program(SAR_XVFB_RUN xvfb-run)
if(SAR_XVFB_RUN)
  add_test(NAME apps/sar_window_projector
    COMMAND ${SAR_XVFB_RUN} -a -s "-screen 0 1280x800x24 -noreset" ${CMAKE_CURRENT_SOURCE_DIR}/window_projector_test.sh
            $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/window_projector)
else()
  add_test(NAME apps/sar_window_projector COMMAND sh -c "echo 'xvfb-run is missing: run ./setup.sh'; exit 1")
endif()
set_tests_properties(apps/sar_window_projector PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "PASS: window projector")
add_test(NAME apps/sar_teach_continuous
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/teach_continuous_test.sh $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/continuous)
set_tests_properties(apps/sar_teach_continuous PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "PASS: continuous")
add_test(NAME apps/sar_teach_bad_lesson
  COMMAND sar teach ${CMAKE_CURRENT_SOURCE_DIR}/data/lessons/bad/30_jump_to_unknown_step.yaml --rig sim --out ${PROJECT_BINARY_DIR}/test_output/teach_bad)
set_tests_properties(apps/sar_teach_bad_lesson PROPERTIES
  PASS_REGULAR_EXPRESSION "30_jump_to_unknown_step.yaml:[0-9]+:[0-9]+: key 'steps\\[1\\].jumps.restart': error: no step with id 'zero'.*fix them first")

find_package(PCL 1.12 REQUIRED COMPONENTS common kdtree search features filters keypoints registration sample_consensus segmentation surface)
# A benchmark with PCL's pipelines beside ours: PCL's comparison pipelines live here, beside their
# benchmarks, not in the tracking library.
function(sar_pcl_benchmark name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE sar::tracking sar::registration sar::sim sar::devices ${PCL_LIBRARIES})
  target_include_directories(${name} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(${name} PRIVATE ${PCL_DEFINITIONS} SAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(${name} PRIVATE -Wno-maybe-uninitialized -Wno-array-bounds)  # see engine/tracking
  target_compile_options(${name} PRIVATE ${SAR_WARNINGS})
endfunction()
sar_pcl_benchmark(tracking_bench tracking_bench.cc pcl_stock.cc)
# Does the confidence predict the error? A reliability curve over six parts (docs/tracking.md).
add_executable(tracking_reliability tracking_reliability.cc)
target_link_libraries(tracking_reliability PRIVATE sar::tracking sar::sim sar::devices)
target_compile_options(tracking_reliability PRIVATE ${SAR_WARNINGS})
target_compile_definitions(tracking_reliability PRIVATE SAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# sar track: the seed's scenario on the simulated rig; at the last frame the moved part is tracked
# within a few millimetres of the truth.
add_test(NAME apps/sar_track_move COMMAND sar track --rig sim --move --frames 45
  --cache ${PROJECT_BINARY_DIR}/test_output/model_cache --out ${PROJECT_BINARY_DIR}/test_output/track)
set_tests_properties(apps/sar_track_move PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "   44 [ .0-9]+s  housing    tracking .*\\(truth: [0-4]\\.[0-9] mm off\\)")
# sar track on a replay of the same scenario: the same states and poses frame by frame
add_test(NAME apps/sar_track_replay
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/track_replay_test.sh $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/track_replay)
set_tests_properties(apps/sar_track_replay PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "PASS: replay matches")

# sar outline on the demo housing: the coloured mesh and the pictures are written
add_test(NAME apps/sar_outline COMMAND sar outline ${PROJECT_SOURCE_DIR}/content/demo/gearbox_housing.glb
  --out ${PROJECT_BINARY_DIR}/test_output/outline)
set_tests_properties(apps/sar_outline PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "green .*feature edges.*wrote .*outline.glb, outline_texture.glb, outline.ply, outline.png, outline_texture.png, edges.png, edges.ply")

# sar scan on the simulated rig: a turntable scan, its replay, a lost scan (partial, exit 3), an empty one
add_test(NAME apps/sar_scan
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scan_cli_test.sh $<TARGET_FILE:sar> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/test_output/scan_cli)
set_tests_properties(apps/sar_scan PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "PASS: sar scan" FIXTURES_SETUP scan_glb)
set_tests_properties(apps/sar_outline PROPERTIES FIXTURES_SETUP outline_glb)
# The Khronos glTF validator (npm gltf-validator, installed by setup.sh) on the GLBs those write:
# no errors, no warnings. Skipped (exit 2) where the validator could not be installed.
find_program(NODE_EXECUTABLE node)
if(NODE_EXECUTABLE)
  add_test(NAME apps/gltf_validator COMMAND ${NODE_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/gltf_validate.js --strict
    ${PROJECT_BINARY_DIR}/test_output/scan_cli/full/scan.glb ${PROJECT_BINARY_DIR}/test_output/scan_cli/full/outline.glb
    ${PROJECT_BINARY_DIR}/test_output/outline/outline.glb ${PROJECT_BINARY_DIR}/test_output/outline/outline_texture.glb
    ${PROJECT_SOURCE_DIR}/content/cad_demo/parts/e_core.glb ${PROJECT_SOURCE_DIR}/content/cad_demo/outlines/i_core.glb)
  set_tests_properties(apps/gltf_validator PROPERTIES FIXTURES_REQUIRED "scan_glb;outline_glb" SKIP_RETURN_CODE 2)
endif()

# TSDF integration and meshing against Open3D on the same frames (./dev.sh bench)
# Scans of five shapes the scanner was not tuned on, carved and Poisson (issue #13, docs/scanning.md).
add_executable(scan_shapes_bench scan_shapes_bench.cc)
target_link_libraries(scan_shapes_bench PRIVATE sar::recon sar::sim sar::devices sar::scene ${PCL_LIBRARIES})
target_include_directories(scan_shapes_bench SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_options(scan_shapes_bench PRIVATE ${SAR_WARNINGS} -Wno-maybe-uninitialized -Wno-array-bounds)
target_compile_definitions(scan_shapes_bench PRIVATE ${PCL_DEFINITIONS} SAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(scan_bench scan_bench.cc)
target_link_libraries(scan_bench PRIVATE sar::recon sar::sim opencv_core opencv_imgcodecs)
target_compile_options(scan_bench PRIVATE ${SAR_WARNINGS})
target_compile_definitions(scan_bench PRIVATE SAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# From CAD to lesson (docs/cad.md): drafts from real STEP files not written here (FreeCAD's ferrite
# core assembly, occt-misc's screw), the CAD demo lesson checked, previewed and taught on the twin.
set(ferrite_step /usr/share/freecad/Mod/Idf/Idflibs/I22_2_5_16withEPL22_6_16.stp)
add_test(NAME apps/sar_author_new_assembly
  COMMAND sar author new --from ${ferrite_step} --out ${PROJECT_BINARY_DIR}/test_output/author_new/core --force)
set_tests_properties(apps/sar_author_new_assembly PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "2 part\\(s\\).*step 1: [^\n]*in the fixture\n  step 2: [^\n]*from the left bin.*too small or thin for the depth sensor.*wrote [^\n]*lesson.yaml \\(3 steps\\)")
add_test(NAME apps/sar_author_new_part
  COMMAND sar author new --from /usr/share/opencascade/data/step/screw.step --out ${PROJECT_BINARY_DIR}/test_output/author_new/screw --force)
set_tests_properties(apps/sar_author_new_part PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "1 part\\(s\\).*step 1: screw [^\n]*in the fixture.*wrote [^\n]*lesson.yaml \\(2 steps\\)")
add_test(NAME apps/sar_author_new_wrong_unit
  COMMAND sar author new --from /usr/share/opencascade/data/iges/hammer.iges --deviation-mm 5 --out ${PROJECT_BINARY_DIR}/test_output/author_new/hammer --force)
set_tests_properties(apps/sar_author_new_wrong_unit PROPERTIES
  PASS_REGULAR_EXPRESSION "hammer.iges: .*wrong unit.*--unit")
add_test(NAME apps/sar_author_check_cad_demo COMMAND sar author check ${PROJECT_SOURCE_DIR}/content/cad_demo/lesson.yaml --rig sim)
set_tests_properties(apps/sar_author_check_cad_demo PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "lesson.yaml: ok \\(3 steps, 0 problem")
add_test(NAME apps/sar_author_preview_cad_demo
  COMMAND sar author preview ${PROJECT_SOURCE_DIR}/content/cad_demo/lesson.yaml --rig sim --out ${PROJECT_BINARY_DIR}/test_output/preview_cad)
set_tests_properties(apps/sar_author_preview_cad_demo PROPERTIES LABELS "gl" PASS_REGULAR_EXPRESSION "step_03_inspection.png.*contact_sheet.png")
add_test(NAME lesson/schema_cad_demo COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/validate_schema.py
  ${PROJECT_SOURCE_DIR}/docs/lesson.schema.json ${PROJECT_SOURCE_DIR}/content/cad_demo/lesson.yaml)
add_test(NAME apps/sar_teach_cad_demo
  COMMAND sar teach ${PROJECT_SOURCE_DIR}/content/cad_demo/lesson.yaml --rig sim --out ${PROJECT_BINARY_DIR}/test_output/teach_cad
          --render-fps 4 --camera-fps 0.5 --fresh)
set_tests_properties(apps/sar_teach_cad_demo PROPERTIES LABELS "gl"
  PASS_REGULAR_EXPRESSION "laid out for the lesson: 2 parts, 2 bins.*step 3/3  inspection.*lesson complete after")

# The simulated rig's calibration, made on its twin as `calibration: auto` does on first use, into
# the build folder's cache: every test on the simulated rig then reads it (SAR_CACHE_DIR).
add_test(NAME rig/twin_calibration COMMAND sar calibrate twin --rig sim)
set_tests_properties(rig/twin_calibration PROPERTIES LABELS "gl" FIXTURES_SETUP twin_calibration
  PASS_REGULAR_EXPRESSION "depth sensor: calibrated pose 0\\.[0-9]+ mm")
get_property(app_tests DIRECTORY PROPERTY TESTS)
foreach(t IN LISTS app_tests)
  set_property(TEST ${t} APPEND PROPERTY ENVIRONMENT "SAR_CACHE_DIR=${PROJECT_BINARY_DIR}/cache")
  if(NOT t STREQUAL "rig/twin_calibration")
    set_property(TEST ${t} APPEND PROPERTY FIXTURES_REQUIRED twin_calibration)
  endif()
endforeach()

# Issue #11: how often the placement check accepts a wrong step or rejects a right one (docs/verification.md).
add_executable(verification_reliability verification_reliability.cc)
target_link_libraries(verification_reliability PRIVATE sar::tracking sar::sim sar::devices)
target_compile_options(verification_reliability PRIVATE ${SAR_WARNINGS})
target_compile_definitions(verification_reliability PRIVATE SAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Issue #11: how long after a part comes to rest its step is confirmed, in sessions on the twin.
add_executable(confirmation_time confirmation_time.cc)
target_link_libraries(confirmation_time PRIVATE sar::session sar::devices)
target_compile_options(confirmation_time PRIVATE ${SAR_WARNINGS})
target_compile_definitions(confirmation_time PRIVATE SAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Recognising every part on a cluttered bench (docs/recognition.md), ours beside PCL's stock
# pipeline (seed 003's) and PCL's point-pair features: a benchmark that prints the figures, not a
# test.
sar_pcl_benchmark(recognition_bench recognition_bench.cc pcl_recognition.cc ppf_recognition.cc)
