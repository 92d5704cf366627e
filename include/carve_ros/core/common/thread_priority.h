#pragma once

#include <string>

namespace carve {

// Lowers the calling thread's CPU priority to `nice` (0 = normal … 19 = lowest; Linux keeps a nice
// value per thread, and threads this one starts inherit it). Background work — map integration,
// rebuilds — yields the cores to the image path on a loaded machine instead of delaying it.
// Returns an empty string, or why it could not (raising priority back needs privileges, so a
// value below the thread's current one is refused, not an error a caller must handle).
std::string setThreadNice(int nice);

// The calling thread's nice value.
int threadNice();

}  // namespace carve
