#include "xins/client/cli.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <sstream>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"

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

// The app and the subcommands the parse reached in it, outermost first.
std::vector<const CLI::App*> ParsedChain(const CLI::App& app) {
  std::vector<const CLI::App*> chain = {&app};
  for (auto parsed = app.get_subcommands(); !parsed.empty();
       parsed = chain.back()->get_subcommands()) {
    chain.push_back(parsed.front());
  }
  return chain;
}

// "unknown command 'X'; the commands are a, b" when the parse of an app with commands reached
// none and left a word over; empty otherwise.
std::string UnknownCommand(const CLI::App& app) {
  const auto commands = app.get_subcommands([](const CLI::App*) { return true; });
  if (commands.empty() || !app.get_subcommands().empty()) return "";
  for (const std::string& word : app.remaining()) {
    if (word.empty() || word[0] == '-') continue;
    std::string names;
    for (const CLI::App* c : commands) names += (names.empty() ? "" : ", ") + c->get_name();
    return "unknown command '" + word + "'; the commands are " + names;
  }
  return "";
}

// "unknown flag --x" when the parse left a flag over (CLI11 would first report a missing
// required flag instead); empty otherwise.
std::string UnknownFlag(const CLI::App& app) {
  for (const CLI::App* at : ParsedChain(app)) {
    for (const std::string& word : at->remaining()) {
      double number = 0;
      if (word.size() > 1 && word[0] == '-' && !ReadNumber(word, &number)) {
        return "unknown flag " + word.substr(0, word.find('='));
      }
    }
  }
  return "";
}

}  // namespace

ToolApp::ToolApp(std::string description, std::string name)
    : CLI::App(std::move(description), std::move(name)) {
  option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
}

std::optional<int> ParseCommandLine(CLI::App& app, int argc, char** argv) {
  UseFormatter(&app, std::make_shared<Formatter>());
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    // The help of the subcommand that was asked about, when --help came after one.
    std::fputs(ParsedChain(app).back()->help().c_str(), stdout);
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::fputs(app.help("", CLI::AppFormatMode::All).c_str(), stdout);
    return 0;
  } catch (const CLI::ParseError& e) {
    std::string message = UnknownFlag(app);
    if (message.empty()) message = UnknownCommand(app);
    return UsageError(*ParsedChain(app).back(), message.empty() ? e.what() : message);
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

CLI::Validator Finite(double min, double max) {
  const bool low = std::isfinite(min), high = std::isfinite(max);
  const std::string range = low && high ? "[" + NumberText(min) + " - " + NumberText(max) + "]"
                            : low       ? ">=" + NumberText(min)
                            : high      ? "<=" + NumberText(max)
                                        : "";
  return CLI::Validator(
      [=](std::string& text) -> std::string {
        double v = 0;
        if (!ReadNumber(text, &v)) return "'" + text + "' is not a number";
        if (std::isfinite(v) && v >= min && v <= max) return "";
        if (low && high) {
          return "must be from " + NumberText(min) + " to " + NumberText(max) + ", not " + text;
        }
        if (low) return "must be a finite number from " + NumberText(min) + ", not " + text;
        if (high) return "must be a finite number up to " + NumberText(max) + ", not " + text;
        return "must be a finite number, not " + text;
      },
      range);
}

CLI::Validator WholeNumber(bool negative_ok) {
  return CLI::Validator(
      [negative_ok](std::string& text) -> std::string {
        uint64_t u = 0;
        int64_t i = 0;
        if (absl::SimpleAtoi(text, &u)) {
          text = std::to_string(u);
        } else if (negative_ok && absl::SimpleAtoi(text, &i)) {
          text = std::to_string(i);
        } else {
          return "'" + text + "' is not a whole number" + (negative_ok ? "" : " >= 0");
        }
        return "";
      },
      "");
}

}  // namespace xins::client
