# Tests of the client library, the simulator and the tools; every *_test.cc here.
xins_add_tests_in(DIR ${CMAKE_CURRENT_SOURCE_DIR} LIBS xins_client xins_sim xins_sim_experiment GTest::gmock)
