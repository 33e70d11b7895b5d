# Render tests: draw known scenes offscreen through EGL surfaceless and assert on the pixels.
add_executable(corrode_render_tests render_test.cpp)
target_compile_options(corrode_render_tests PRIVATE ${CORRODE_WARNINGS})
target_link_libraries(corrode_render_tests PRIVATE corrode_ui GTest::gtest_main)
gtest_discover_tests(corrode_render_tests PROPERTIES LABELS render ENVIRONMENT "DISPLAY=" DISCOVERY_TIMEOUT 60)
