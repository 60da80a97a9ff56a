xins_add_test(NAME auth_test SOURCES auth_test.cc LIBS xins_server)
xins_add_test(NAME options_test SOURCES options_test.cc LIBS xins_server)
xins_add_test(NAME metrics_test SOURCES metrics_test.cc LIBS xins_server)
# In-process server on port 0 with a real SQLite file, driven by the generated C++ stubs.
xins_add_test(NAME server_test SOURCES server_test.cc LIBS xins_server)
# HttpSessions: the HTTP JSON session API's tokens, idle expiry and forced ends.
xins_add_test(NAME http_sessions_test SOURCES http_sessions_test.cc LIBS xins_server)
# SessionRegistry: ids and tokens, the session limit, detach/resume/takeover and expiry.
xins_add_test(NAME session_registry_test SOURCES session_registry_test.cc LIBS xins_server)
# SessionRecorder: the --record-dir file format, read back with protobuf's delimited reader.
xins_add_test(NAME recorder_test SOURCES recorder_test.cc LIBS xins_server)
# ParseHttpRequest: what a connection makes of the bytes it reads.
xins_add_test(NAME http_parse_test SOURCES http_parse_test.cc LIBS xins_server)
# JsonQuote: escapes and always-valid JSON for hand-written bodies.
xins_add_test(NAME json_test SOURCES json_test.cc LIBS xins_server)
# SessionQueue: a session's tasks in order, one at a time, the searching ones on the search lane.
xins_add_test(NAME session_queue_test SOURCES session_queue_test.cc LIBS xins_server)
# The HTTP route table: labels, methods, HEAD, with no server.
xins_add_test(NAME http_routes_test SOURCES http_routes_test.cc LIBS xins_server)
# Locator batch conversion: limits, per-entry warnings, iBeacon keys, with no server.
xins_add_test(NAME convert_test SOURCES convert_test.cc LIBS xins_server)
# AdminCore on a real SQLite file, with no server: codes, publish snapshots, failed uploads.
xins_add_test(NAME admin_core_test SOURCES admin_core_test.cc LIBS xins_server)
# LocatorCore on a real SQLite file, with no server: starts, pinned versions, Locate's refusals.
xins_add_test(NAME locator_core_test SOURCES locator_core_test.cc LIBS xins_server)
# Per-caller quotas: addresses, trusted proxies, token buckets, refusals with a retry delay.
xins_add_test(NAME peer_limits_test SOURCES peer_limits_test.cc LIBS xins_server)
xins_add_test(NAME checkpoints_test SOURCES checkpoints_test.cc LIBS xins_server)
