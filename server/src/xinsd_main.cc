// xinsd: the xins positioning service. See `xinsd --help` and README.md.
#include <csignal>
#include <cstdio>
#include <string>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/signal_set.hpp>

#include "xins/server/log.h"
#include "xins/server/server.h"

using xins::server::Log;
using xins::server::LogLevel;

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);
  auto options = xins::server::ParseServerFlags(std::vector<std::string>(argv + 1, argv + argc));
  if (!options.ok()) {
    if (options.status().code() == absl::StatusCode::kNotFound) {  // --help
      std::fputs(std::string(options.status().message()).c_str(), stdout);
      return 0;
    }
    // As the tools' usage errors read (xins/client/cli.h).
    std::fprintf(stderr, "xinsd: %s\nRun 'xinsd --help' for the usage.\n",
                 std::string(options.status().message()).c_str());
    return 2;
  }
  const std::string& level = options->log_level;
  xins::server::SetLogLevel(level == "debug"     ? LogLevel::kDebug
                            : level == "warning" ? LogLevel::kWarning
                            : level == "error"   ? LogLevel::kError
                                                 : LogLevel::kInfo);

  // Install the handlers before starting, so a signal during start-up is not lost.
  boost::asio::io_context signals_io;
  boost::asio::signal_set signals(signals_io, SIGINT, SIGTERM, SIGHUP);

  auto server = xins::server::Server::Start(*options);
  if (!server.ok()) {
    Log(LogLevel::kError, "cannot start", {{"error", server.status().ToString()}});
    std::fprintf(stderr, "xinsd: %s\n", server.status().ToString().c_str());
    return 1;
  }

  std::function<void(const boost::system::error_code&, int)> on_signal =
      [&](const boost::system::error_code& ec, int signo) {
        if (ec) return;
        if (signo == SIGHUP) {
          auto st = (*server)->ReloadAdminToken();
          Log(st.ok() ? LogLevel::kInfo : LogLevel::kError, "admin token reload",
              {{"result", st.ok() ? "ok" : st.ToString()}});
          signals.async_wait(on_signal);
          return;
        }
        Log(LogLevel::kInfo, "signal", {{"signal", signo == SIGINT ? "SIGINT" : "SIGTERM"}});
        (*server)->Shutdown();
      };
  signals.async_wait(on_signal);
  signals_io.run();
  return 0;
}
