// Built-in transfer functions: 3D Slicer's published volume rendering presets, so that a
// segment rendered by mvr with "ct-bone" looks like Slicer's CT-Bone.
//
// Source: 3D Slicer, Modules/Loadable/VolumeRendering/Resources/presets.xml (repository
// Slicer/Slicer), the scalarOpacity and colorTransfer attributes of each VolumeProperty, one
// preset per entry; mvr's name is Slicer's in lower case ("CT-Bone" -> "ct-bone"). The scalar
// is the CT number in HU for the CT-* presets and the raw intensity for the MR-* ones. Slicer's
// gradient opacity and lighting (shade, ambient, diffuse, specular, specular power) are not part
// of a TransferFunction; preset_volume_property() returns them. presets.xml has no opacity unit
// distance; presets use VTK's default of 1 (world unit, mm for medical images).
//
// Every CT-* and MR-* entry of the file is here; DTI-FA-Brain (for fractional anisotropy maps,
// not CT or MR intensities) is not. There is no "CT-Air" preset in that file, so mvr has none;
// "ct-fat" and "ct-lung" are Slicer's CT-Fat and CT-Lung.
#pragma once

#include <string>
#include <vector>

#include "transfer_functions/transfer_function.h"
#include "transfer_functions/volume_property.h"

namespace mvr {

// All preset names, in the order of presets.xml.
std::vector<std::string> preset_names();
// The preset `name` (case-insensitive, so Slicer's "CT-Bone" works too). An unknown name
// fails with the list of known ones.
TransferFunction preset(const std::string& name);
// Slicer's lighting and gradient opacity for the preset (not used by the TransferFunction).
VolumePropertyExtras preset_volume_property(const std::string& name);
// Where the numbers come from, e.g. "3D Slicer presets.xml, VolumeProperty \"CT-Bone\"".
std::string preset_source(const std::string& name);

}  // namespace mvr
