# reports: the experiment runner and the kfsim program, which wire every part together (top of the chain)
# snapshots render off-screen with OSMesa (Mesa's software rasteriser) and are written as PNG with libpng;
# the render loader reads PCD scans with PCL's io module
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
find_package(PNG REQUIRED)
file(GLOB KF_REPORTS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER KF_REPORTS_SOURCES EXCLUDE REGEX "/summarize\\.cpp$")
# kfsim summarize: core + io only (no Embree, no MuJoCo), so summarizing recorded data needs no simulator
add_library(kf_summarize STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/summarize.cpp)
target_include_directories(kf_summarize PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(kf_summarize PUBLIC kf_core kf_io nlohmann_json::nlohmann_json)
kf_warnings(kf_summarize)

add_library(kf_reports STATIC ${KF_REPORTS_SOURCES})
target_include_directories(kf_reports PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(kf_reports SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(kf_reports PUBLIC kf_sim kf_summarize PRIVATE PkgConfig::OSMESA PNG::PNG ${PCL_IO_LIBRARIES}
                                                       ${PCL_COMMON_LIBRARIES})
kf_warnings(kf_reports)

add_executable(kfsim ${CMAKE_CURRENT_SOURCE_DIR}/kfsim.cpp)
target_link_libraries(kfsim PRIVATE kf_reports CLI11::CLI11)
kf_warnings(kfsim)

# the report's manifest: the commit the build was configured at (configure again when HEAD moves), build type,
# compiler, flags and library versions CMake found
find_package(Git QUIET)
set(KF_GIT_COMMIT "unknown")
set(KF_GIT_DIRTY "unknown")
if(GIT_FOUND)
  execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                  OUTPUT_VARIABLE KF_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE git_rc)
  if(git_rc EQUAL 0)
    execute_process(COMMAND ${GIT_EXECUTABLE} status --porcelain --untracked-files=no
                    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE git_status ERROR_QUIET)
    if(git_status STREQUAL "")
      set(KF_GIT_DIRTY "clean")
    else()
      set(KF_GIT_DIRTY "with uncommitted changes")
    endif()
    # HEAD and the branch it points to: a commit reconfigures
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --absolute-git-dir WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                    OUTPUT_VARIABLE git_dir OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --symbolic-full-name HEAD
                    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE git_ref OUTPUT_STRIP_TRAILING_WHITESPACE
                    ERROR_QUIET)
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse --path-format=absolute --git-path ${git_ref}
                    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE git_ref_file
                    OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    foreach(f ${git_dir}/HEAD ${git_ref_file})
      if(EXISTS ${f})
        set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${f})
      endif()
    endforeach()
  else()
    set(KF_GIT_COMMIT "unknown")
  endif()
endif()
string(TOUPPER "${CMAKE_BUILD_TYPE}" kf_build_type_upper)
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/report.cpp PROPERTIES COMPILE_DEFINITIONS
  "KF_GIT_COMMIT=\"${KF_GIT_COMMIT}\";KF_GIT_DIRTY=\"${KF_GIT_DIRTY}\";KF_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\";KF_CXX_COMPILER=\"${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}\";KF_CXX_FLAGS=\"${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${kf_build_type_upper}}\";KF_MESA_VERSION=\"${OSMESA_VERSION}\";KF_YAML_CPP_VERSION=\"${yaml-cpp_VERSION}\"")
