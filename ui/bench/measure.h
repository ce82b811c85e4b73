// Small helpers the bench's measurements share: the median of repeated timings and the CPU's
// name for the reports.
#pragma once

#include <string>
#include <vector>

namespace mvr {

// Median (mean of the middle two for an even count); 0 for no values.
double median(std::vector<double> v);
// The CPU's model name from /proc/cpuinfo, or "unknown CPU".
std::string cpu_name();

}  // namespace mvr
