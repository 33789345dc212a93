// args.hpp — a small, strict command-line parser for `magcal` and its subcommands.
//
// Every subcommand declares its positional arguments and options (CommandSpec); the parser
// accepts `--name value`, `--name=value`, flags, `--` (end of options) and `-` as a positional
// (stdin). Global options (--server, --token, --json, --timeout, --quiet, --help) are accepted
// before or after the subcommand. Unknown options and wrong positional counts are usage errors
// (exit status 2) with a one-line reason; --help prints the subcommand's help (exit status 0).
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace magcal::cli {

struct OptionSpec {
  std::string name;        // without the leading "--"
  std::string value_name;  // empty: a flag without value
  std::string help;
};

struct CommandSpec {
  std::string name;         // "fit", "suit put", …
  std::string synopsis;     // after "magcal ": "fit FILE.csv [--unit U] [--model M]"
  std::string summary;      // one line for the command list
  std::string description;  // paragraphs for --help
  std::size_t min_positionals = 0;
  std::size_t max_positionals = 0;  // SIZE_MAX: unbounded
  std::vector<OptionSpec> options;
};

struct ParsedArgs {
  std::vector<std::string> positionals;
  std::map<std::string, std::string> values;  // options with a value (last one wins)
  std::set<std::string> flags;                // flags present
  bool help = false;

  bool flag(const std::string& name) const { return flags.count(name) > 0; }
  std::optional<std::string> value(const std::string& name) const;
};

// The options every subcommand accepts.
const std::vector<OptionSpec>& global_options();

// Parses `args` (the words after the subcommand name) against `spec` + the global options.
// Returns nullopt and sets *error to a one-line reason on a usage error.
std::optional<ParsedArgs> parse_args(const CommandSpec& spec, const std::vector<std::string>& args,
                                     std::string* error);

// The --help text of a subcommand.
std::string help_text(const CommandSpec& spec);

// Strict number parsing for option values (whole string, finite).
std::optional<double> parse_double(std::string_view text);
std::optional<long long> parse_integer(std::string_view text);

}  // namespace magcal::cli
