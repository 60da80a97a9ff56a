# Engine tests link xins_engine and GoogleTest, nothing else (docs/design.md "Dependency rule").

# The dependency rule is enforced by link lines. These two probes prove it: the same source,
# which calls into gRPC, must fail to link with the engine's link line and must link once
# gRPC is added. (A probe that failed for any other reason would fail the positive control.)
foreach(probe engine_link_rule_probe engine_link_rule_control)
  add_executable(${probe} EXCLUDE_FROM_ALL link_rule_probe.cc)
  target_link_libraries(${probe} PRIVATE xins_engine GTest::gtest)
  set_target_properties(${probe} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  # The headers are on the system include path either way; only the link line differs.
endforeach()
target_link_libraries(engine_link_rule_control PRIVATE gRPC::grpc++)
add_test(NAME EngineLinkRule.EngineAloneCannotLinkGrpc
  COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target engine_link_rule_probe)
set_tests_properties(EngineLinkRule.EngineAloneCannotLinkGrpc PROPERTIES WILL_FAIL TRUE)
add_test(NAME EngineLinkRule.ControlWithGrpcLinks
  COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target engine_link_rule_control)
set_tests_properties(EngineLinkRule.EngineAloneCannotLinkGrpc EngineLinkRule.ControlWithGrpcLinks
  PROPERTIES RESOURCE_LOCK cmake_build)

# ---- engine unit tests ----
# Every tests/engine/**/*_test.cc is a test of its own.
xins_add_tests_in(DIR ${CMAKE_CURRENT_SOURCE_DIR} LIBS xins_engine)
