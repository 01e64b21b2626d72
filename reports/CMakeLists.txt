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
