# The real xinsd binary on port 0, driven by third-party clients: Python grpcio (Debian's
# python3-grpcio, stubs generated at test time by python3-grpc-tools) and curl.
add_test(NAME XinsdIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/xinsd_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(XinsdIntegration PROPERTIES TIMEOUT 300)

# The HTTP JSON API (sessions, locate, venues/floors, the viewer's files) and Locator.Locate.
add_test(NAME HttpApiIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/http_api_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(HttpApiIntegration PROPERTIES TIMEOUT 300)

# The web viewer in real headless Chromium (Debian's chromium + python3-websocket, from
# scripts/install-deps.sh); the screenshot lands in tests/screenshots/viewer.png of the build
# dir. Exits 77 (skipped, with the reason printed) only when Chromium cannot start here.
add_test(NAME ViewerBrowser
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/viewer_browser_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto
          --out-dir ${CMAKE_BINARY_DIR}/tests/screenshots)
set_tests_properties(ViewerBrowser PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)

# Track session lifecycles: resume after a killed client, concurrency, the shutdown drain, the
# session flags, --record-dir, and misbehaving clients.
add_test(NAME SessionLifecycleIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/session_lifecycle_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(SessionLifecycleIntegration PROPERTIES TIMEOUT 300)

# xins-replay against the real xinsd on a simulated venue (xins-sim + xins-survey import-ilc):
# --plot's SVGs read back with Python's XML parser and checked against the estimates.
add_test(NAME ReplayIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/replay_test.py
          --xinsd $<TARGET_FILE:xinsd> --bin-dir $<TARGET_FILE_DIR:xinsd>
          --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(ReplayIntegration PROPERTIES TIMEOUT 300)

# The Python example client (clients/python/xins_example.py) against the real xinsd; its stubs
# are generated at test time into the build dir's python/ (clients/python/xins_stubs.py).
add_test(NAME PythonExample
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/python_example_test.py
          --xinsd $<TARGET_FILE:xinsd> --bin-dir $<TARGET_FILE_DIR:xinsd>
          --proto-dir ${PROJECT_SOURCE_DIR}/proto
          --example ${PROJECT_SOURCE_DIR}/clients/python/xins_example.py
          --stubs-dir ${CMAKE_BINARY_DIR}/python)
set_tests_properties(PythonExample PROPERTIES TIMEOUT 300)

# xins-survey, the MapAdmin command line, against the real xinsd: a venue built step by step
# (create-venue, upload-floor, upload-survey from JSON lines, publish), read back, deleted; and
# its errors (unknown venue, broken GeoJSON, a malformed JSONL line, a missing token file).
add_test(NAME SurveyToolIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/survey_tool_test.py
          --xinsd $<TARGET_FILE:xinsd> --bin-dir $<TARGET_FILE_DIR:xinsd>
          --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(SurveyToolIntegration PROPERTIES TIMEOUT 300)

# The bad-input matrix: every class of bad input against a live xinsd, each with its status,
# while a good session goes on and the store stays as it was (the table is in docs/testing.md).
add_test(NAME BadInputMatrix
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(BadInputMatrix PROPERTIES TIMEOUT 300)

# TLS: gRPC and HTTPS with a certificate generated at test time (openssl), nothing in the
# clear, and the start-up errors of bad TLS flags.
add_test(NAME TlsIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/tls_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(TlsIntegration PROPERTIES TIMEOUT 120)

# Faults: SIGKILL during publish then restart, the disk full during an upload (a small tmpfs),
# start-up on a read-only store (a read-only bind mount); the mounts need root with
# CAP_SYS_ADMIN, else those cases are skipped saying so.
add_test(NAME FaultsIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/faults_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(FaultsIntegration PROPERTIES TIMEOUT 300)

# xins-ins-eval (issue 3's INS figures) on a simulated walk: its per-trace lines and summary.
add_test(NAME InsEvalTool
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/ins_eval_test.py
          --bin-dir $<TARGET_FILE_DIR:xinsd>)
set_tests_properties(InsEvalTool PROPERTIES TIMEOUT 120)

# The measuring tools' command lines: xins-sim-experiment's run, results.json and plot; bad
# values refused there and by xins-wifi-eval.
add_test(NAME ToolCommandLines
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/tool_cli_test.py
          --bin-dir $<TARGET_FILE_DIR:xinsd>)
set_tests_properties(ToolCommandLines PROPERTIES TIMEOUT 120)

# Per-caller quotas against floods of session starts (HTTP and Track) at the default limits,
# a visitor from another loopback address meanwhile, and X-Forwarded-For from trusted proxies.
add_test(NAME QuotaIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/quota_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto)
set_tests_properties(QuotaIntegration PROPERTIES TIMEOUT 300)

# The balancer's per-address limits: Debian's HAProxy with scripts/balancer-config.sh in front
# of a real xinsd (gRPC over h2 and HTTP), X-Forwarded-For to a --trusted-proxy xinsd.
add_test(NAME BalancerIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/balancer_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto
          --scripts-dir ${PROJECT_SOURCE_DIR}/scripts)
set_tests_properties(BalancerIntegration PROPERTIES TIMEOUT 300)

# A fleet as scripts/fleet.sh starts it (Redis, the admin, 3 replicas, HAProxy): its JSON-lines
# contract, map versions on every replica within 5 s, replicas refusing map writes, and 300
# real-time sessions for 60 s spread over the replicas.
add_test(NAME FleetIntegration
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/fleet_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto
          --scripts-dir ${PROJECT_SOURCE_DIR}/scripts FleetTest)
set_tests_properties(FleetIntegration PROPERTIES TIMEOUT 400)
# Sessions through a replica killed, a rolling restart, Redis stopped and back, and tampered
# or foreign checkpoints (another fleet of the same shape).
add_test(NAME FleetResilience
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/fleet_test.py
          --xinsd $<TARGET_FILE:xinsd> --proto-dir ${PROJECT_SOURCE_DIR}/proto
          --scripts-dir ${PROJECT_SOURCE_DIR}/scripts FleetResilienceTest)
set_tests_properties(FleetResilience PROPERTIES TIMEOUT 600)

# docker/compose.yaml against scripts/fleet.sh and xinsd --help (no Docker engine runs here).
add_test(NAME DeployFiles
  COMMAND ${XINS_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/deploy_files_test.py
          --xinsd $<TARGET_FILE:xinsd> --repo ${PROJECT_SOURCE_DIR})
set_tests_properties(DeployFiles PROPERTIES TIMEOUT 60)
