# one Google Benchmark binary per area, built into build/bin/
file(GLOB files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(file ${files})
  get_filename_component(name ${file} NAME_WE)
  add_executable(${name} ${file})
  target_link_libraries(${name} PRIVATE kf_sim benchmark::benchmark)
  kf_warnings(${name})
endforeach()
