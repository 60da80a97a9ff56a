# Tests of xins_mapstore, on real SQLite files in a temporary directory; every *_test.cc here.
xins_add_tests_in(DIR ${CMAKE_CURRENT_SOURCE_DIR} LIBS xins_mapstore GTest::gmock ZLIB::ZLIB)
