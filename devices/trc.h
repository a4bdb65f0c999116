#pragma once

// TRC ("Track Row Column", Motion Analysis Corporation; the marker format OpenSim reads): a
// text file of five header lines, then one row per frame.
//
//   1  PathFileType  4  (X/Y/Z)  <file name>
//   2  DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames
//   3  the values of the names on line 2
//   4  Frame#  Time  <marker 1>  <marker 2> ...          (each name heads three columns)
//   5          X1 Y1 Z1 X2 Y2 Z2 ...
//   6  (often empty)
//      <frame number>  <time, s>  x1 y1 z1 x2 y2 z2 ...
//
// What the reader accepts beyond that layout, as real writers produce it:
// - Fields separated by tabs (a blank field is a missing value) or, on a line without any tab,
//   by runs of spaces. Header values padded with spaces or doubled tabs, CRLF line endings, a
//   UTF-8 byte order mark, trailing tabs, blank lines anywhere after line 5.
// - Marker names are the non-blank fields of line 4 after Frame# and Time, trimmed (inner spaces
//   kept), wherever their columns fall; they must be unique, ASCII (as C3D labels are), and as many
//   as NumMarkers.
// - Values in E-notation; NaN in any spelling ("nan", "NaN", "-nan", "nan(ind)", and MSVC's
//   "1.#QNAN" and "-1.#IND"). A marker is either fully present or missing: three blank fields or
//   any NaN coordinate make the whole sample missing (NaN in all three coordinates).
// - A row may leave off whole trailing markers (a writer that strips trailing blank fields);
//   those read as missing. A row that stops inside a marker, has more values than the markers,
//   or is the last line of the file, short and without its newline (a cut file), is an error.
// - NumFrames is not trusted: the rows present are the frames (a warning when they are fewer or
//   more). Frame numbers must be consecutive integers; the Time column must be numeric but is
//   otherwise ignored (time follows from first_frame and DataRate).
// - An empty coordinate labels line (line 5) when the names and the rows agree (a warning).
// - A file saved as comma-separated values ("PathFileType,4,..."): commas separate the fields
//   as tabs do (a warning).
//
// Every error is one line: "<name>:<line>: <what is wrong, expected versus found>[; hint]".

#include <istream>
#include <ostream>
#include <string>
#include <vector>

#include "base/status.h"
#include "devices/take.h"

namespace efase::devices {

// Reads a TRC file from `in`. `name` (the file name) starts every error message. Fills
// layout.names, units (as the header writes them, not converted: "mm", "m", ...), meta.rate_hz
// (DataRate, Hz), first_frame (the Frame# of the first row; 1 when there are no rows) and xyz
// (frames × markers × 3 floats, in `units`; NaN for a missing sample), and warnings for what
// was tolerated. No analog data, no events, no roles. Errors: not a TRC file, an incomplete or
// inconsistent header, a malformed row (see the file comment). Memory use is bounded by the
// bytes actually read, whatever the header says.
Result<Take> ReadTrc(std::istream& in, const std::string& name);

// Opens `path` and reads it with ReadTrc (messages start with `path`); also sets
// meta.source_path. Errors: the file cannot be opened, or any error of ReadTrc.
Result<Take> ReadTrcFile(const std::string& path);

// Writes `take` as TRC in OpenSim's layout: tab-separated, the header lines above with `name`
// as the file name on line 1, an empty line 6, then one row per frame. Frame# counts from
// take.first_frame; Time is (Frame# - 1) / rate_hz seconds, so Frame# 1 is time 0 as in C3D.
// Each coordinate is written in the shortest form that reads back as the same float, so
// ReadTrc gives every sample back bit for bit; a missing sample (any NaN coordinate) is three
// empty fields. Units are written as take.units, unconverted. Analog data and events are not
// written (TRC has no place for them). TRC readers need unique marker names: repeated ones (as
// C3D files have them) are written made unique by MakeNamesUnique ("RKNE", "RKNE_2"), and what
// became of each goes to `notes`. Errors: a take whose sizes disagree (CheckShape), with no
// markers, a non-positive or non-finite rate, a marker name or unit TRC cannot hold (empty,
// tab, line break, outer spaces), an infinite coordinate, or a failing stream.
Status WriteTrc(std::ostream& out,
                const Take& take,
                const std::string& name,
                std::vector<std::string>* notes = nullptr);

// Writes `take` to `path` with WriteTrc (line 1 names the file's last path component).
// Errors: the file cannot be created or written, or any error of WriteTrc.
Status WriteTrcFile(const std::string& path,
                    const Take& take,
                    std::vector<std::string>* notes = nullptr);

}  // namespace efase::devices
