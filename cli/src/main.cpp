// main.cpp — `magcal`, the capture client of magcald: command table, global options, dispatch.
//
//   magcal fit FILE.csv                     offline fit with fit/ (no server)
//   magcal upload DEVICE FILE.csv           upload a batch; prints the verdict in plain words
//   magcal get DEVICE [--at T]              the calibration in force
//   magcal history DEVICE                   past calibrations, newest first
//   magcal devices                          all devices and their current calibration
//   magcal drift DEVICE                     drift / repeatability / staleness verdict
//   magcal thermal DEVICE                   the temperature model of the offset
//   magcal apply DEVICE|--calibration F     calibrate a CSV stream (stdin → stdout)
//   magcal export DEVICE --target T         the calibration as a firmware/library file
//   magcal suit get|put|delete|upload|export SUIT  suits of devices
//
// Server: --server URL, else $MAGCAL_SERVER, else http://127.0.0.1:8080. Token: --token, else
// $MAGCAL_TOKEN (Authorization: Bearer). Exit statuses: see output.hpp / docs/cli.md.
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include "args.hpp"
#include "commands.hpp"
#include "output.hpp"

namespace magcal::cli {
namespace {

const OptionSpec kUnit{"unit", "U", "unit of the samples: uT (default), nT, mG, G, counts"};
const OptionSpec kModel{"model", "M", "auto (default), offset, diagonal or full"};
const OptionSpec kReference{"reference-field", "F",
                            "expected field strength in the samples' unit (e.g. from WMM)"};
const OptionSpec kRecordedAt{"recorded-at", "T", "when the batch was recorded (RFC 3339)"};
const OptionSpec kTemperature{"temperature", "C",
                              "sensor temperature during the batch, \xC2\xB0"
                              "C"};

const OptionSpec kAccelConvention{
    "accel-convention", "C",
    "6-column files: specific_force (default: +1 g on the axis pointing up) or gravity"};

const OptionSpec kIdempotencyKey{
    "idempotency-key", "K",
    "the upload's Idempotency-Key (default: derived from the device, options and file)"};
const OptionSpec kNoIdempotencyKey{"no-idempotency-key", "",
                                   "send no Idempotency-Key (a repeated upload is stored again)"};
const OptionSpec kTarget{"target", "T",
                         "ardupilot, px4, fusion, matlab, slimevr, betaflight, inav or json"};
const OptionSpec kInstance{"instance", "N", "compass slot: ArduPilot 1-3, PX4 0-3"};
const OptionSpec kCountsPerUt{
    "counts-per-ut", "X",
    "counts per \xC2\xB5T of the sensor's driver (counts <-> physical units)"};
const OptionSpec kMavlinkSystem{"mavlink-system-id", "N",
                                "PX4: the vehicle id of each row (1-255)"};
const OptionSpec kMavlinkComponent{"mavlink-component-id", "N",
                                   "PX4: the component id of each row (1-255)"};
const OptionSpec kCompensatedTemperature{"temperature", "C",
                                         "the offset compensated to C \xC2\xB0"
                                         "C by the device's thermal model"};
const OptionSpec kExportOutput{"output", "FILE", "write the file here instead of stdout"};
const OptionSpec kFrame{
    "frame", "F",
    "mag (default: the magnetometer's axes) or imu (the accelerometer's, via the alignment)"};

struct Command {
  CommandSpec spec;
  int (*run)(Context&);
};

const std::vector<Command>& commands() {
  static const std::vector<Command> table{
      {{"fit",
        "fit FILE.csv [--unit U] [--model M] [--reference-field F] [--accel-convention C] "
        "[--output CAL.json]",
        "Fit a calibration offline from a CSV of raw samples (no server).",
        "FILE.csv holds one x,y,z per line (optional header; ',' ';' tab or space separated),\n"
        "or, after the header mx,my,mz,ax,ay,az, the magnetometer and the accelerometer of the\n"
        "same instant: the alignment with the accelerometer is fitted too and printed (axis map,\n"
        "misalignment, dip, heading 1\xCF\x83). '-' reads stdin. Prints the calibration and its\n"
        "verdict; exit status 4 when the calibration is refused (the reasons say why).",
        1,
        1,
        {kUnit,
         kModel,
         kReference,
         kAccelConvention,
         {"output", "CAL.json", "also write the calibration document (for apply --calibration)"}}},
       cmd_fit},
      {{"upload",
        "upload DEVICE FILE.csv [--unit U] [--model M] [--recorded-at T] [--temperature C] "
        "[--accel-convention C]",
        "Upload a batch of raw samples for DEVICE; the server fits, stores and judges it.",
        "Prints the verdict in plain words: accepted (and whether it is now the device's\n"
        "current calibration) or refused and why, the coverage, the offset with its 1\xCF\x83 and\n"
        "the drift verdict against the previous calibration. Progress on stderr for files over\n"
        "1 MiB. Exit status 4 when the calibration is refused.\n"
        "The upload carries an Idempotency-Key derived from the device, the options and the\n"
        "file, so running it again (a retry after a timeout) stores the batch once and shows the\n"
        "first answer; --no-idempotency-key uploads it again.\n"
        "A 6-column file (header mx,my,mz,ax,ay,az) carries the accelerometer too: the answer\n"
        "then shows the alignment (axis map, misalignment, dip, heading 1\xCF\x83).",
        2,
        2,
        {kUnit, kModel, kReference, kRecordedAt, kTemperature, kAccelConvention, kIdempotencyKey,
         kNoIdempotencyKey}},
       cmd_upload},
      {{"get",
        "get DEVICE [--at T] [--policy before|after|nearest] [--output CAL.json]",
        "Show the calibration in force for DEVICE (now, or for a recording made at T).",
        "With --at, says how long before T (or, with --policy after or nearest, after T) the\n"
        "calibration was recorded.",
        1,
        1,
        {{"at", "T", "time of the recording (RFC 3339); default: the current calibration"},
         {"policy", "P", "with --at: before (default), after or nearest"},
         {"output", "CAL.json", "also write the calibration document to a file"}}},
       cmd_get},
      {{"history",
        "history DEVICE [--limit N] [--all]",
        "List DEVICE's calibrations, newest first, refused ones included.",
        "",
        1,
        1,
        {{"limit", "N", "at most N entries (default 50)"}, {"all", "", "every entry"}}},
       cmd_history},
      {{"devices",
        "devices",
        "List all devices (every page) with a summary of their current calibration.",
        "",
        0,
        0,
        {}},
       cmd_devices},
      {{"drift",
        "drift DEVICE [--last N] [--since T] [--until T] [--max-age S] [--temperature C]",
        "Drift of DEVICE's calibrations: series, repeatability, latest change, verdict.",
        "The verdict is stable, drifting or recalibrate; staleness (older than --max-age\n"
        "seconds, or calibrated far from the --temperature you report) is flagged.",
        1,
        1,
        {{"last", "N", "the last N accepted calibrations"},
         {"since", "T", "from this time (RFC 3339)"},
         {"until", "T", "up to this time (RFC 3339)"},
         {"max-age", "S", "flag the calibration stale when older than S seconds"},
         {"temperature", "C",
          "flag it stale when made far from this temperature (\xC2\xB0"
          "C)"}}},
       cmd_drift},
      {{"thermal",
        "thermal DEVICE",
        "The temperature model of DEVICE's offset: coefficients with their 1\xCF\x83.",
        "offset(T) = b0 + b1 (T - T0) [+ b2 (T - T0)^2 + b3 (T - T0)^3] per axis, fitted by\n"
        "the server from the device's calibrations made at known temperatures; or why there is\n"
        "none yet (too few calibrations, too narrow a temperature span).",
        1,
        1,
        {}},
       cmd_thermal},
      {{"apply",
        "apply DEVICE|--calibration CAL.json [--at T] [--temperature C] [--frame mag|imu] "
        "[--digits N] < raw.csv > out.csv",
        "Apply a calibration to a CSV stream: calibrated = soft_iron \xC2\xB7 (raw - offset).",
        "Reads x,y,z rows on stdin, writes calibrated x,y,z rows on stdout (a header line is\n"
        "copied). The calibration comes from the server (DEVICE, optionally --at T) or from a\n"
        "file written by 'fit --output' / 'get --output' (or any fetch response). Memory use is\n"
        "constant; millions of rows per second.\n"
        "--frame imu writes the field in the accelerometer's frame, matrix \xC2\xB7 soft_iron "
        "\xC2\xB7\n"
        "(raw - offset), with the alignment of a batch uploaded with accelerometer samples; exit\n"
        "status 4 and nothing written when the calibration has no identified alignment.\n"
        "A refused calibration (e.g. the file of a refused 'fit --output') is applied in\n"
        "neither frame: exit status 4, its reasons on stderr, nothing written.\n"
        "Rows of 6 columns (after the header mx,my,mz,ax,ay,az) keep their accelerometer\n"
        "values: they are copied after the calibrated field.",
        0,
        1,
        {{"calibration", "CAL.json", "use this calibration document instead of the server"},
         {"at", "T", "with DEVICE: the calibration in force at T (RFC 3339)"},
         {"temperature", "C",
          "with DEVICE: the offset compensated to C \xC2\xB0"
          "C by the device's thermal model"},
         kFrame,
         {"digits", "N", "significant digits in the output (default: shortest exact)"}}},
       cmd_apply},
      {{"export",
        "export DEVICE --target T [--frame mag|imu] [--instance N] [--output FILE] [--at T] "
        "[--policy P] [--temperature C] [--device-id-param N] [--counts-per-ut X]",
        "Export DEVICE's calibration in the file format a firmware or library loads.",
        "Writes the file to stdout (or --output FILE). What the target cannot represent is\n"
        "printed on stderr as 'magcal: lost: ...' lines. --at/--policy select the calibration\n"
        "as 'get' does; --temperature C exports it with the offset compensated to C by the\n"
        "device's thermal model (as 'apply --temperature'; a refusal such as C outside the\n"
        "calibrated range is the server's 422, exit status 1). docs/export.md describes each\n"
        "target.\n"
        "--frame imu exports the field in the accelerometer's frame through the stored\n"
        "alignment; exit status 4 and nothing written when the calibration has no identified\n"
        "alignment (as apply --frame imu).",
        1,
        1,
        {kTarget,
         kFrame,
         kInstance,
         kExportOutput,
         {"at", "T", "the calibration in force at T (RFC 3339)"},
         {"policy", "P", "with --at: before (default), after or nearest"},
         kCompensatedTemperature,
         {"device-id-param", "N", "COMPASS_DEV_ID / CAL_MAGn_ID to write (ArduPilot, PX4)"},
         kCountsPerUt,
         kMavlinkSystem,
         kMavlinkComponent}},
       cmd_export},
      {{"suit get",
        "suit get SUIT [--members] [--output FILE.json]",
        "Show whether every device of SUIT has a valid calibration (ready for a take).",
        "A member that is not ready is shown with why; one without an accepted calibration\n"
        "with its newest batch's refusal reasons. Exit status 4 when the suit is NOT READY\n"
        "(also with --json), so a script can gate a take on it.",
        1,
        1,
        {{"members", "", "show only the suit's members and names"},
         {"output", "FILE.json", "also write the whole suit calibration response"}}},
       cmd_suit_get},
      {{"suit put",
        "suit put SUIT DEVICE[=NAME]...",
        "Create or replace SUIT with these devices, e.g. imu-01=left_forearm.",
        "",
        1,
        SIZE_MAX,
        {}},
       cmd_suit_put},
      {{"suit delete",
        "suit delete SUIT",
        "Delete SUIT (its devices and calibrations stay).",
        "",
        1,
        1,
        {}},
       cmd_suit_delete},
      {{"suit upload",
        "suit upload SUIT DEVICE=FILE.csv... [--unit U] [--model M] [--recorded-at T] "
        "[--temperature C] [--accel-convention C]",
        "Upload one batch per device of SUIT in one request (the suit rotated together).",
        "All batches are stored in one transaction; prints each device's verdict and whether\n"
        "the suit is ready. Exit status 4 when any device's calibration is refused.\n"
        "Carries an Idempotency-Key derived from the suit and the request, as upload does.",
        2,
        SIZE_MAX,
        {kUnit, kModel, kRecordedAt, kTemperature, kAccelConvention, kIdempotencyKey,
         kNoIdempotencyKey}},
       cmd_suit_upload},
      {{"suit export",
        "suit export SUIT --target T [--frame mag|imu] [--instance N] [--output FILE] "
        "[--skip-uncalibrated]",
        "Export every device of SUIT as one tar archive (one file per device + MANIFEST.txt).",
        "Writes the archive to stdout (or --output FILE). A device without an accepted\n"
        "calibration fails the export (the error names it) unless --skip-uncalibrated.\n"
        "--frame imu applies each device's own alignment; devices without an identified one\n"
        "fail it with exit status 4 (the error names each) unless --skip-uncalibrated.",
        1,
        1,
        {kTarget,
         kFrame,
         kInstance,
         kExportOutput,
         kCountsPerUt,
         kMavlinkSystem,
         kMavlinkComponent,
         {"skip-uncalibrated", "", "leave devices without an accepted calibration out"}}},
       cmd_suit_export},
  };
  return table;
}

std::string usage() {
  std::string text =
      "usage: magcal COMMAND [ARGS] [--server URL] [--token TOKEN] [--json]\n\n"
      "magcal is the client of magcald, the magnetometer calibration service.\n\ncommands:\n";
  for (const auto& c : commands()) {
    std::string name = "  " + c.spec.name;
    name.resize(16, ' ');
    text += name + c.spec.summary + "\n";
  }
  text +=
      "\nRun 'magcal COMMAND --help' for a command's options. Server: --server, $MAGCAL_SERVER,\n"
      "default http://127.0.0.1:8080. Token: --token or $MAGCAL_TOKEN.\n"
      "Exit status: 0 ok, 1 error, 2 usage, 3 server unreachable, 4 calibration refused or suit\n"
      "not ready.\n";
  return text;
}

const Command* find_command(const std::string& name) {
  for (const auto& c : commands())
    if (c.spec.name == name) return &c;
  return nullptr;
}

int run(int argc, char** argv) {
  std::vector<std::string> words(argv + 1, argv + argc);
  // The command is the first word that is not an option or an option's value (global options
  // may come before it).
  std::size_t at = 0;
  while (at < words.size() && words[at].rfind("-", 0) == 0 && words[at] != "-") {
    if (words[at] == "--help" || words[at] == "-h") {
      std::cout << usage();
      return kExitOk;
    }
    if (words[at] == "--version") {
      std::cout << "magcal 0.1.0\n";
      return kExitOk;
    }
    // A global option with a separate value ("--server URL") consumes the next word too.
    bool takes_value = false;
    for (const auto& o : global_options())
      if (words[at] == "--" + o.name && !o.value_name.empty()) takes_value = true;
    at += takes_value ? 2 : 1;
  }
  if (at >= words.size()) {
    print_error("no command given (see magcal --help)");
    return kExitUsage;
  }
  std::string name = words[at];
  std::vector<std::string> rest(words.begin(), words.begin() + static_cast<long>(at));  // globals
  std::size_t next = at + 1;
  if (name == "suit") {
    if (next >= words.size() || words[next].rfind("-", 0) == 0) {
      if (next < words.size() && (words[next] == "--help" || words[next] == "-h")) {
        std::cout << "usage: magcal suit get|put|delete|upload|export ...\n\n";
        for (const auto& c : commands())
          if (c.spec.name.rfind("suit ", 0) == 0)
            std::cout << "  magcal " << c.spec.synopsis << "\n";
        return kExitOk;
      }
      print_error("suit needs an action: get, put, delete, upload or export");
      return kExitUsage;
    }
    name += " " + words[next++];
  }
  rest.insert(rest.end(), words.begin() + static_cast<long>(next), words.end());
  const Command* command = find_command(name);
  if (!command) {
    print_error("unknown command '" + name + "' (see magcal --help)");
    return kExitUsage;
  }
  std::string error;
  auto parsed = parse_args(command->spec, rest, &error);
  if (!parsed) {
    print_error(error);
    return kExitUsage;
  }
  if (parsed->help) {
    std::cout << help_text(command->spec);
    return kExitOk;
  }
  Context ctx;
  ctx.args = std::move(*parsed);
  ctx.json = ctx.args.flag("json");
  ctx.quiet = ctx.args.flag("quiet");
  if (auto s = ctx.args.value("server"))
    ctx.server.url = *s;
  else if (const char* env = std::getenv("MAGCAL_SERVER"); env && *env)
    ctx.server.url = env;
  if (auto t = ctx.args.value("token"))
    ctx.server.token = *t;
  else if (const char* env = std::getenv("MAGCAL_TOKEN"); env && *env)
    ctx.server.token = env;
  if (auto t = ctx.args.value("timeout")) {
    const auto v = parse_double(*t);
    if (!v || *v <= 0) {
      print_error("--timeout must be a positive number of seconds");
      return kExitUsage;
    }
    ctx.server.timeout_s = *v;
  }
  return command->run(ctx);
}

}  // namespace
}  // namespace magcal::cli

int main(int argc, char** argv) {
  try {
    return magcal::cli::run(argc, argv);
  } catch (const std::bad_alloc&) {
    magcal::cli::print_error("out of memory");
  } catch (const std::exception& e) {
    magcal::cli::print_error(std::string("internal error: ") + e.what());
  }
  return magcal::cli::kExitFailure;
}
