#pragma once

// Making files durable: what a write-then-rename needs so that the new file, and its name,
// survive a power loss.

#include <string>

#include "himm/common/status.h"

namespace himm {

// fsync of a file, or of a directory (after a rename into it). UNAVAILABLE on failure.
Status FsyncPath(const std::string& path, bool directory);

}  // namespace himm
