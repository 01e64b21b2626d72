# one Google Benchmark binary per area, built into build/bin/
file(GLOB files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(file ${files})
  get_filename_component(name ${file} NAME_WE)
  add_executable(${name} ${file})
  target_link_libraries(${name} PRIVATE kf_sim benchmark::benchmark)
  kf_warnings(${name})
endforeach()

# gicp_bench runs PCL's GICP as the reference: library files only (the imported targets drag VTK and Qt),
# PCL headers as system headers so our warning flags do not apply to them
if(TARGET gicp_bench)
  target_include_directories(gicp_bench SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_link_libraries(gicp_bench PRIVATE ${PCL_REGISTRATION_LIBRARY} ${PCL_SEARCH_LIBRARY}
                                           ${PCL_KDTREE_LIBRARY} ${PCL_COMMON_LIBRARY})
  # g++ 12 reports a false -Warray-bounds inside Eigen's SSE loads once PCL's SVD estimator is inlined here
  target_compile_options(gicp_bench PRIVATE -Wno-array-bounds)
endif()
