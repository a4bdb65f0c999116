#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/c3d_writer.h"
#include "devices/take.h"

namespace efase::devices {

// Marker file formats the devices module reads and writes.
enum class MotionFormat { kC3d, kTrc, kCsv };

// "c3d", "trc", "csv".
std::string_view MotionFormatName(MotionFormat format);

// The format of `path` by its extension (case-insensitive); an unknown one is an error that
// lists the known ones.
Result<MotionFormat> FormatFromExtension(const std::string& path);

// The format of the file at `path` by its content (a C3D header's 0x50 key, a TRC's
// "PathFileType" line), falling back to the extension; used so that a misnamed file still reads.
Result<MotionFormat> DetectMotionFormat(const std::string& path);

// Reads a C3D or TRC file whole, in the file's units (see Take::units).
Result<Take> ReadMotionFile(const std::string& path);

// Writes `take` in the format of `path`'s extension. `c3d` applies to .c3d only. What the writer
// had to change (repeated names made unique for TRC) goes to `notes`.
Status WriteMotionFile(const std::string& path,
                       const Take& take,
                       const C3dWriteOptions& c3d = {},
                       std::vector<std::string>* notes = nullptr);

// CSV for spreadsheets and plotting: a header `frame,time_s,<name>_x,<name>_y,<name>_z,...`,
// one row per frame (frame number from take.first_frame, time (frame - first_frame) / rate),
// values in take.units with the shortest text that reads back as the same float, missing
// samples as empty fields.
Status WriteCsv(std::ostream& out, const Take& take, const std::string& name);

}  // namespace efase::devices
