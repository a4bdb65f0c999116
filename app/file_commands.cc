// efase inspect, efase convert: marker files (C3D, TRC) without a database.

#include <charconv>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "app/commands.h"
#include "devices/c3d_reader.h"
#include "devices/motion_file.h"
#include "devices/trc.h"

namespace efase::app {
namespace {

using devices::C3dReader;
using devices::MotionFormat;
using devices::Take;

// A float as JSON with its shortest decimal form (1.5f prints 1.5, not 1.5000000000000000).
nlohmann::json FloatJson(float v) {
  char buf[32];
  auto [ptr, ec] = std::to_chars(buf, buf + sizeof buf, v);
  double d = 0;
  std::from_chars(buf, ptr, d);
  return d;
}

// What `inspect` reports, whichever the format.
struct Summary {
  std::string path;
  MotionFormat format = MotionFormat::kC3d;
  std::optional<devices::C3dInfo> c3d;  // C3D only
  int points = 0;
  int64_t frames = 0;
  int64_t first_frame = 1;
  double rate_hz = 0;
  std::string units;
  std::vector<std::string> labels;
  int analog_channels = 0;
  double analog_rate_hz = 0;
  std::vector<devices::Event> events;
  std::vector<std::string> warnings;
  int64_t frame = 0;
  FloatBuffer xyz;  // frame `frame`: points × 3
};

Summary Inspect(const std::string& path, int64_t frame) {
  Summary s;
  s.path = path;
  s.frame = frame;
  s.format = OrFail(devices::DetectMotionFormat(path));
  auto check_frame = [&](int64_t frames) {
    if (frame < 0 || (frame >= frames && !(frames == 0 && frame == 0))) {
      throw UsageError{path + ": --frame " + std::to_string(frame) +
                       " is out of range (the file has " + std::to_string(frames) + " frames, 0.." +
                       std::to_string(frames - 1) + ")"};
    }
  };
  if (s.format == MotionFormat::kC3d) {
    std::unique_ptr<C3dReader> reader = OrFail(C3dReader::OpenFile(path));
    const devices::C3dInfo& info = reader->info();
    s.c3d = info;
    s.points = info.points;
    s.frames = info.frames;
    s.first_frame = info.first_frame;
    s.rate_hz = info.rate_hz;
    s.units = info.units;
    s.labels = info.labels;
    s.analog_channels = info.analog_channels;
    s.analog_rate_hz = info.analog_rate_hz;
    s.events = info.events;
    s.warnings = info.warnings;
    check_frame(info.frames);
    if (info.frames > 0) OrFail(reader->ReadPoints(frame, 1, s.xyz));  // this frame alone
    return s;
  }
  if (s.format == MotionFormat::kCsv)
    throw UsageError{path + ": inspect reads .c3d and .trc files"};
  const Take take = OrFail(devices::ReadTrcFile(path));
  s.points = take.markers();
  s.frames = take.frames();
  s.first_frame = take.first_frame;
  s.rate_hz = take.meta.rate_hz;
  s.units = take.units;
  s.labels = take.layout.names;
  s.warnings = take.warnings;
  check_frame(take.frames());
  if (take.frames() > 0) s.xyz.assign(take.frame(frame), take.frame(frame) + 3 * take.markers());
  return s;
}

nlohmann::json SummaryJson(const Summary& s) {
  using nlohmann::json;
  json j;
  j["format"] = std::string(devices::MotionFormatName(s.format));
  j["processor"] = s.c3d ? json(std::string(devices::C3dProcessorName(s.c3d->processor))) : json();
  j["storage"] = s.c3d ? json(s.c3d->float_storage ? "float" : "int") : json();
  j["points"] = s.points;
  j["frames"] = s.frames;
  j["first_frame"] = s.first_frame;
  j["rate"] = FloatJson(static_cast<float>(s.rate_hz));
  j["units"] = s.units;
  j["labels"] = s.labels;
  j["analog_channels"] = s.analog_channels;
  j["analog_rate"] = FloatJson(static_cast<float>(s.analog_rate_hz));
  j["events"] = json::array();
  for (const devices::Event& e : s.events) {
    j["events"].push_back({{"label", e.label},
                           {"context", e.context},
                           {"time", FloatJson(static_cast<float>(e.time_s))}});
  }
  j["warnings"] = s.warnings;
  j["frame"] = s.frame;
  j["xyz"] = json::array();
  for (size_t m = 0; m + 2 < s.xyz.size(); m += 3) {
    if (std::isnan(s.xyz[m])) {
      j["xyz"].push_back(nullptr);
    } else {
      j["xyz"].push_back({FloatJson(s.xyz[m]), FloatJson(s.xyz[m + 1]), FloatJson(s.xyz[m + 2])});
    }
  }
  return j;
}

void PrintSummary(const Summary& s) {
  std::ostringstream o;
  o << s.path << "\n  format     " << devices::MotionFormatName(s.format);
  if (s.c3d) {
    o << " (" << devices::C3dProcessorName(s.c3d->processor) << ", "
      << (s.c3d->float_storage ? "float" : "int") << " storage)";
  }
  o << "\n  points     " << s.points << "\n  frames     " << s.frames << " from frame "
    << s.first_frame << " at " << s.rate_hz << " Hz";
  if (s.rate_hz > 0)
    o << " (" << std::fixed << std::setprecision(2) << s.frames / s.rate_hz << " s)";
  o.unsetf(std::ios::fixed);
  o << std::setprecision(6) << "\n  units      " << s.units << "\n  analog     "
    << s.analog_channels << " channels";
  if (s.analog_channels > 0) o << " at " << s.analog_rate_hz << " Hz";
  o << "\n  events     " << s.events.size();
  for (const devices::Event& e : s.events)
    o << "\n    " << e.time_s << " s  " << e.label << " " << e.context;
  for (const std::string& w : s.warnings) o << "\n  note       " << w;
  o << "\n  frame " << s.frame << ":";
  for (int m = 0; m < s.points && 3 * m + 2 < static_cast<int>(s.xyz.size()); ++m) {
    o << "\n    " << std::left << std::setw(24) << s.labels[m] << std::right;
    if (std::isnan(s.xyz[3 * m])) {
      o << "missing";
    } else {
      for (int k = 0; k < 3; ++k) o << std::setw(12) << s.xyz[3 * m + k];
    }
  }
  std::cout << o.str() << "\n";
}

CommandSpec InspectCommand() {
  return {"inspect",
          "show what a .c3d or .trc file holds, and one frame's points",
          "usage: efase inspect FILE [--frame K] [--json]\n"
          "  FILE       a .c3d or .trc file (the format is read from its content)\n"
          "  --frame K  the frame to show, 0-based (default 0)\n"
          "  --json     one JSON document: format, processor, storage, points, frames,\n"
          "             first_frame, rate, units, labels, analog_channels, analog_rate,\n"
          "             events [{label, context, time}], warnings, frame, xyz\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto file = std::make_shared<std::string>();
            auto frame = std::make_shared<int64_t>(0);
            auto json = std::make_shared<bool>(false);
            cmd.add_option("FILE", *file)->required();
            cmd.add_option("--frame", *frame);
            cmd.add_flag("--json", *json);
            return [=] {
              const Summary s = Inspect(*file, *frame);
              if (*json) {
                // Labels are bytes from the file: invalid UTF-8 is replaced, not an error.
                std::cout << SummaryJson(s).dump(
                                 -1, ' ', false, nlohmann::json::error_handler_t::replace)
                          << "\n";
              } else {
                PrintSummary(s);
              }
              return 0;
            };
          }};
}

CommandSpec ConvertCommand() {
  return {"convert",
          "convert a marker file between .c3d, .trc and .csv",
          "usage: efase convert IN OUT [--int] [--scale S]\n"
          "  IN         a .c3d or .trc file\n"
          "  OUT        .c3d (Intel, float storage), .trc (tab-separated, as OpenSim reads)\n"
          "             or .csv (frame, time_s, then x, y, z per marker); by extension\n"
          "  --int      .c3d with integer storage instead of float\n"
          "  --scale S  units per integer step for --int (default: fitted to the data)\n"
          "Samples keep the input's units; analog channels and events go to .c3d only.\n",
          [](CLI::App& cmd) -> std::function<int()> {
            auto in = std::make_shared<std::string>();
            auto out = std::make_shared<std::string>();
            auto options = std::make_shared<devices::C3dWriteOptions>();
            auto int_storage = std::make_shared<bool>(false);
            cmd.add_option("IN", *in)->required();
            cmd.add_option("OUT", *out)->required();
            cmd.add_flag("--int", *int_storage);
            cmd.add_option("--scale", options->int_scale);
            return [=] {
              OrFail(devices::FormatFromExtension(*out).status());
              const Take take = OrFail(devices::ReadMotionFile(*in));
              for (const std::string& w : take.warnings) {
                std::cerr << "efase: " << *in << ": " << w << "\n";
              }
              options->float_storage = !*int_storage;
              std::vector<std::string> notes;
              OrFail(devices::WriteMotionFile(*out, take, *options, &notes));
              for (const std::string& n : notes)
                std::cerr << "efase: " << *out << ": " << n << "\n";
              std::cerr << "efase: wrote " << *out << " (" << take.markers() << " markers, "
                        << take.frames() << " frames, " << take.analog.channels()
                        << " analog channels)\n";
              return 0;
            };
          }};
}

}  // namespace

std::vector<CommandSpec> FileCommands() { return {InspectCommand(), ConvertCommand()}; }

}  // namespace efase::app
