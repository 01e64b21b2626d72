# one GoogleTest executable per *_test.cpp; tests/<part>/ mirrors <part>/ and its tests carry the label <part>;
# files named *_slow_test.cpp carry the label "slow" instead, so CI can run them separately (ctest -LE slow)
include(GoogleTest)
function(kf_add_tests part libs)
  file(GLOB files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/*_test.cpp)
  foreach(file ${files})
    get_filename_component(name ${file} NAME_WE)
    add_executable(${name} ${file})
    target_link_libraries(${name} PRIVATE ${libs} GTest::gtest GTest::gtest_main)
    target_compile_definitions(${name} PRIVATE KF_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                               KF_KFSIM="$<$<TARGET_EXISTS:kfsim>:$<TARGET_FILE:kfsim>>")
    kf_warnings(${name})
    set(label ${part})  # one label: gtest_discover_tests does not pass lists through
    if(name MATCHES "_slow_test$")
      set(label slow)
    endif()
    # listing a test's cases loads its ~290 shared libraries; on a 2-core machine running other jobs that took
    # 31-37 s of wall time for 0.8 s of CPU (2026-12-25), and a discovery timeout fails the build
    gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 300)
  endforeach()
endfunction()

kf_add_tests(core kf_core)
kf_add_tests(io kf_io)
# the independent MCAP reader (tests/io/mcap_read.mjs) finds its npm packages here unless KF_MCAP_NPM_PREFIX is set
# (.ci/run installs them there)
target_compile_definitions(mcap_test PRIVATE KF_MCAP_NPM_PREFIX="${CMAKE_BINARY_DIR}/npm")
# submap_policies_test holds a transcription of DLIO's submap rule that calls PCL's hulls itself, as DLIO does
target_include_directories(submap_policies_test SYSTEM PRIVATE ${PCL_SURFACE_INCLUDE_DIR})
target_link_libraries(submap_policies_test PRIVATE ${PCL_SURFACE_LIBRARY} ${PCL_SEARCH_LIBRARY} ${PCL_KDTREE_LIBRARY}
                                                   ${PCL_COMMON_LIBRARY})
if(KF_BUILD_SIM)
  kf_add_tests(scenes kf_scenes)
  kf_add_tests(sim kf_sim)
  # the descriptor grading uses the project's one Spearman correlation (reports/stats, tested against hand values)
  target_link_libraries(descriptor_sim_test PRIVATE kf_reports)
  kf_add_tests(reports "kf_reports;${PCL_IO_LIBRARIES};${PCL_COMMON_LIBRARIES}")
  # the regression suite: short scenarios run with kfsim and checked against reports/baselines/ (label regression)
  kf_add_tests(regression kf_reports)
  # mcap_run_test runs the independent MCAP reader too (its npm packages: see mcap_test above)
  target_compile_definitions(mcap_run_test PRIVATE KF_MCAP_NPM_PREFIX="${CMAKE_BINARY_DIR}/npm")
  foreach(t kfsim_test kfsim_help_test check_test check_ci_test ci_examples_test map_source_test summarize_test report_test regression_test mission_slow_test sweep_test
            sweep_slurm_slow_test bag_run_test mcap_run_test learned_descriptor_cli_test score_test)
    if(TARGET ${t})
      add_dependencies(${t} kfsim)
      target_include_directories(${t} SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
    endif()
  endforeach()
endif()
