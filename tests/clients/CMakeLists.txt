# Tests of the client library, the simulator and the tools; every *_test.cc here.
# track_client_test runs the real server in-process, hence xins_server.
xins_add_tests_in(DIR ${CMAKE_CURRENT_SOURCE_DIR} LIBS xins_client xins_sim xins_sim_experiment xins_server GTest::gmock)
