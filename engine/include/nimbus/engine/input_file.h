// Checks on the files that input names, before anything reads them: what
// kind of file it is (a FIFO would hang a reader, a device never ends, a
// folder is not a file), and whether a file named by another file (a glTF
// buffer, an NRRD data file, a mricron: template) stays inside the folder
// it is allowed to read from.
#pragma once

#include <filesystem>
#include <string>

#include "nimbus/engine/result.h"

namespace nimbus {

// Ok for a regular file (or a symlink to one); otherwise an error naming
// the file and what it is: "no such file", "is a directory, expected a
// file", "is a FIFO, not a regular file", ...
Status checkInputFile(const std::filesystem::path& file);

// `reference` (as written in `referrer`) resolved against `folder`: refused
// when it is absolute or leaves `folder` (by "..", or by a symlink), so
// that a downloaded model cannot read /etc/passwd. The error names the
// referrer and the reference.
// Ok when `file` (after resolving "..", and symlinks that exist) lies in
// `folder` or below; otherwise an error naming the referrer.
Status checkInsideFolder(const std::filesystem::path& folder, const std::filesystem::path& file,
                         const std::string& referrer);

Result<std::filesystem::path> resolveInside(const std::filesystem::path& folder, const std::string& reference,
                                            const std::string& referrer);

}  // namespace nimbus
