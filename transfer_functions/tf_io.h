// Transfer-function files: mvr's own JSON format (read and write), ParaView's preset JSON and
// 3D Slicer's volume property (.vp) files (read). Every error is an mvr::Error
// "file:line: message" naming the offending point, so a user can fix the file.
//
// mvr JSON (one point per line when written, so line numbers in errors are useful):
//   { "name": "bone", "unit_distance": 1.0,
//     "color":   [[x, r, g, b], ...],
//     "opacity": [[x, a], ...] }
// "name" and "unit_distance" (default 1) and "color" (default: white) are optional;
// "opacity" is required and not empty. Points are sorted by x (equal x allowed: a step),
// opacity and colour components are in [0, 1], unit_distance > 0. Unknown keys are errors,
// with a suggestion for near misses ("colour" -> "color").
//
// ParaView preset JSON ("Save as preset" / ColorMaps.json): an array of objects, or one
// object, with "Name", "RGBPoints" (flat x, r, g, b, ...), "Points" (flat x, opacity,
// midpoint, sharpness, ...), "ColorSpace", "NanColor", ... Imported as stored (no rescaling to
// a data range; colour maps are often normalised to 0..1 or -1..1). Decisions:
//   - Opacity midpoint/sharpness other than 0.5/0 are reproduced by densifying each segment
//     with VTK's vtkPiecewiseFunction rule (vtk_piecewise_segment below): exact for
//     sharpness < 0.01 (one extra point at the midpoint) and sharpness > 0.99 (a step, two
//     points with the same x), within kParaViewOpacityTolerance otherwise. A note says so.
//   - "ColorSpace" other than "RGB" (Diverging, Lab, HSV, Step, ...): the same colour points
//     are interpolated linearly in RGB; a note says that colours between points differ.
//   - "UseLogScale": interpolated linearly in x; a note says so.
//   - No "Points" (a colour map only): opacity ramps linearly 0 -> 1 over the colour points'
//     range, which is what ParaView gives a new opacity function; a note says so.
//   - "IndexedColors" (categorical) without "RGBPoints": an error.
//   - Other keys (Creator, DefaultMap, License, Annotations, ...) are ignored.
//
// Slicer .vp (vtkMRMLVolumePropertyStorageNode; format documented in Slicer's
// Docs/developer_guide/modules/volumerendering.md): nine lines,
//   1 interpolation type, 2 shade, 3 diffuse, 4 ambient, 5 specular, 6 specular power,
//   7 scalar opacity "N x1 y1 x2 y2 ..." (N counts values, 2 per point),
//   8 gradient opacity, same form, 9 colour "N x1 r1 g1 b1 ..." (N counts values, 4 per point).
// Scalar opacity and colour make the TransferFunction; lighting and gradient opacity are kept
// in VolumePropertyExtras (and a note says when the gradient opacity is not constant 1,
// because a plain TransferFunction cannot apply it). The file has no opacity unit distance;
// VTK's default 1 is used. Slicer nudges equal x apart and clamps decreasing x; mvr keeps
// equal x (a step) and rejects decreasing x.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "plugin/base/json.h"
#include "transfer_functions/transfer_function.h"
#include "transfer_functions/volume_property.h"

namespace mvr {

enum class TfFormat { Mvr, ParaView, SlicerVp };
const char* format_name(TfFormat f);

// A transfer function read from a file, with what the file said that the TransferFunction
// cannot hold, and what was approximated.
struct TfImport {
    TransferFunction tf;
    TfFormat format = TfFormat::Mvr;
    // "file:line: ..." lines: approximations made and data not imported. Empty when exact.
    std::vector<std::string> notes;
    // Slicer .vp: lighting, interpolation, gradient opacity.
    std::optional<VolumePropertyExtras> volume_property;
    // ParaView: "ColorSpace" as written (empty when absent) and "NanColor".
    std::string color_space;
    std::optional<Rgb> nan_color;
};

// ---- mvr JSON ---------------------------------------------------------------------------

// Reads a transfer function object (e.g. embedded in a scene config); `file` is for messages.
TransferFunction transfer_function_from_json(const json::Value& v, const std::string& file);
// The object written by save_transfer_function; fails on an invalid transfer function.
json::Value transfer_function_to_json(const TransferFunction& tf);
// Writes mvr JSON. Refuses to replace an existing file unless `overwrite`; writes a temporary
// file next to `path` and renames it, so a crash never leaves a half-written file.
void save_transfer_function(const TransferFunction& tf, const std::string& path,
                            bool overwrite = false);

// ---- any format -------------------------------------------------------------------------

// Detects the format from the content: "[" or an object with ParaView's keys ("RGBPoints",
// "Points", "IndexedColors", "ColorSpace") -> ParaView (first preset); another object -> mvr;
// a number first -> Slicer .vp.
TfImport import_transfer_function(const std::string& path);
// import_transfer_function(path).tf; use import_transfer_function to see the notes.
TransferFunction load_transfer_function(const std::string& path);

// ---- ParaView ---------------------------------------------------------------------------

// Largest difference between the densified opacity curve and VTK's curve.
constexpr double kParaViewOpacityTolerance = 1e-3;

// Reads the preset called `name` (the first one when `name` is empty) from a ParaView preset
// file; an unknown name fails, listing the names in the file.
TfImport load_paraview_json(const std::string& path, const std::string& name = "");
TfImport paraview_from_json(const json::Value& v, const std::string& file,
                            const std::string& name = "");
// Names of the presets in a ParaView preset file, in file order ("" for an unnamed one).
std::vector<std::string> paraview_preset_names(const std::string& path);

// VTK's vtkPiecewiseFunction value between two nodes (x1, y1, midpoint, sharpness) and
// (x2, y2), at t = (x - x1) / (x2 - x1) in [0, 1] (vtkPiecewiseFunction::GetTable).
double vtk_piecewise_segment(double y1, double y2, double midpoint, double sharpness, double t);

// ---- 3D Slicer .vp ------------------------------------------------------------------------

TfImport load_slicer_vp(const std::string& path);
TfImport slicer_vp_from_text(const std::string& text, const std::string& file);

}  // namespace mvr
