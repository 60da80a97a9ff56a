# Tests of xins_mapstore, on real SQLite files in a temporary directory.
xins_add_test(NAME store_test SOURCES store_test.cc LIBS xins_mapstore GTest::gmock)
