# App tests: the real `corrode` program, its command line, its headless fallback, and a
# screenshot of `corrode play` under Xvfb.
add_test(NAME app.cli COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:corrode>)
add_test(NAME app.headless_fallback COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/headless_test.sh $<TARGET_FILE:corrode>)
add_test(NAME app.play_under_xvfb COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/xvfb_smoke_test.sh $<TARGET_FILE:corrode>)
set_tests_properties(app.cli app.headless_fallback app.play_under_xvfb PROPERTIES LABELS app TIMEOUT 120)
