#include "xins/client/cli.h"

#include <cstdio>
#include <memory>
#include <sstream>

namespace xins::client {
namespace {

// "xins-survey" for the tool, "xins-survey import-ilc" for one of its subcommands.
std::string CommandName(const CLI::App& app) {
  std::string name = app.get_name();
  for (const CLI::App* parent = app.get_parent(); parent; parent = parent->get_parent()) {
    name = parent->get_name() + " " + name;
  }
  return name;
}

// CLI11's layout, with a subcommand's usage line naming the tool too ("Usage: xins-calib accel").
class Formatter : public CLI::Formatter {
 public:
  std::string make_usage(const CLI::App* app, std::string) const override {
    return CLI::Formatter::make_usage(app, CommandName(*app));
  }
};

void UseFormatter(CLI::App* app, const std::shared_ptr<Formatter>& formatter) {
  app->formatter(formatter);
  for (CLI::App* sub : app->get_subcommands([](CLI::App*) { return true; })) {
    UseFormatter(sub, formatter);
  }
}

// A number's text as CLI11 would read it; false when it is not one.
bool ReadNumber(const std::string& text, double* value) {
  return CLI::detail::lexical_cast(text, *value);
}

std::string NumberText(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

CLI::Validator Bound(double min, bool inclusive) {
  const std::string description = (inclusive ? ">=" : ">") + NumberText(min);
  return CLI::Validator(
      [min, inclusive](std::string& text) -> std::string {
        double v = 0;
        if (!ReadNumber(text, &v)) return "'" + text + "' is not a number";
        if (inclusive ? v >= min : v > min) return "";
        return std::string(inclusive ? "must be at least " : "must be more than ") +
               NumberText(min) + ", not " + text;
      },
      description);
}

}  // namespace

std::optional<int> ParseCommandLine(CLI::App& app, int argc, char** argv) {
  UseFormatter(&app, std::make_shared<Formatter>());
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    // The help of the subcommand that was asked about, when --help came after one.
    const CLI::App* asked = &app;
    for (bool deeper = true; deeper;) {
      deeper = false;
      for (const CLI::App* sub : asked->get_subcommands()) {
        asked = sub;
        deeper = true;
        break;
      }
    }
    std::fputs(asked->help().c_str(), stdout);
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::fputs(app.help("", CLI::AppFormatMode::All).c_str(), stdout);
    return 0;
  } catch (const CLI::ParseError& e) {
    return UsageError(app, e.what());
  }
  return std::nullopt;
}

int UsageError(const CLI::App& app, const std::string& message) {
  std::fprintf(stderr, "%s: %s\nRun '%s --help' for the usage.\n", CommandName(app).c_str(),
               message.c_str(), CommandName(app).c_str());
  return 2;
}

CLI::Validator AtLeast(double min) { return Bound(min, true); }
CLI::Validator GreaterThan(double min) { return Bound(min, false); }

}  // namespace xins::client
