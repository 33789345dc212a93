#include "args.hpp"

#include <charconv>
#include <cmath>
#include <cstdint>

namespace magcal::cli {

std::optional<std::string> ParsedArgs::value(const std::string& name) const {
  const auto it = values.find(name);
  if (it == values.end()) return std::nullopt;
  return it->second;
}

const std::vector<OptionSpec>& global_options() {
  static const std::vector<OptionSpec> options{
      {"server", "URL", "magcald base URL (default $MAGCAL_SERVER, else http://127.0.0.1:8080)"},
      {"token", "TOKEN", "bearer token for Authorization (default $MAGCAL_TOKEN)"},
      {"timeout", "SECONDS", "connect/read timeout for the server (default 60)"},
      {"json", "", "print the machine-readable JSON instead of a table"},
      {"quiet", "", "no progress or notes on stderr (errors are still printed)"},
      {"help", "", "show this help"},
  };
  return options;
}

namespace {

const OptionSpec* find_option(const CommandSpec& spec, std::string_view name) {
  for (const auto& o : spec.options)
    if (o.name == name) return &o;
  for (const auto& o : global_options())
    if (o.name == name) return &o;
  return nullptr;
}

}  // namespace

std::optional<ParsedArgs> parse_args(const CommandSpec& spec, const std::vector<std::string>& args,
                                     std::string* error) {
  ParsedArgs parsed;
  bool options_done = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& word = args[i];
    if (options_done || word == "-" || word.size() < 2 || word[0] != '-') {
      parsed.positionals.push_back(word);
      continue;
    }
    if (word == "--") {
      options_done = true;
      continue;
    }
    if (word == "-h") {
      parsed.help = true;
      continue;
    }
    if (word.rfind("--", 0) != 0) {
      *error = "unknown option '" + word + "' (see magcal " + spec.name + " --help)";
      return std::nullopt;
    }
    std::string name = word.substr(2);
    std::optional<std::string> inline_value;
    if (const auto eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name.resize(eq);
    }
    const OptionSpec* option = find_option(spec, name);
    if (!option) {
      *error = "unknown option '--" + name + "' (see magcal " + spec.name + " --help)";
      return std::nullopt;
    }
    if (option->value_name.empty()) {
      if (inline_value) {
        *error = "option '--" + name + "' takes no value";
        return std::nullopt;
      }
      if (name == "help") parsed.help = true;
      parsed.flags.insert(name);
      continue;
    }
    if (!inline_value) {
      if (i + 1 >= args.size()) {
        *error = "option '--" + name + "' needs a value (" + option->value_name + ")";
        return std::nullopt;
      }
      inline_value = args[++i];
    }
    parsed.values[name] = *inline_value;
  }
  if (parsed.help) return parsed;  // positional counts do not matter for --help
  if (parsed.positionals.size() < spec.min_positionals) {
    *error = "missing argument: usage: magcal " + spec.synopsis;
    return std::nullopt;
  }
  if (parsed.positionals.size() > spec.max_positionals) {
    *error = "unexpected argument '" + parsed.positionals[spec.max_positionals] +
             "': usage: magcal " + spec.synopsis;
    return std::nullopt;
  }
  return parsed;
}

std::string help_text(const CommandSpec& spec) {
  std::string text = "usage: magcal " + spec.synopsis + "\n\n" + spec.summary + "\n";
  if (!spec.description.empty()) text += "\n" + spec.description + "\n";
  const auto list = [&text](const char* title, const std::vector<OptionSpec>& options) {
    if (options.empty()) return;
    text += std::string("\n") + title + ":\n";
    for (const auto& o : options) {
      std::string left = "  --" + o.name + (o.value_name.empty() ? "" : " " + o.value_name);
      if (left.size() < 26)
        left.resize(26, ' ');
      else
        left += "\n" + std::string(26, ' ');
      text += left + o.help + "\n";
    }
  };
  list("options", spec.options);
  list("global options", global_options());
  return text;
}

std::optional<double> parse_double(std::string_view text) {
  double value = 0.0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (text.empty() || ec != std::errc() || ptr != end || !std::isfinite(value)) return std::nullopt;
  return value;
}

std::optional<long long> parse_integer(std::string_view text) {
  long long value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (text.empty() || ec != std::errc() || ptr != end) return std::nullopt;
  return value;
}

}  // namespace magcal::cli
