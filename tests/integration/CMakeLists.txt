# The real xinsd binary on port 0, driven by third-party clients: Python grpcio (Debian's
# python3-grpcio, stubs generated at test time by python3-grpc-tools) and curl.
add_test(NAME XinsdIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/xinsd_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(XinsdIntegration PROPERTIES TIMEOUT 300)
