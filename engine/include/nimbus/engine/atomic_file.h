// Output that loses nothing: a file is written whole or not at all. The
// bytes go to a temporary file in the same folder (named after the target,
// with its extension, so that image writers pick the same format), every
// write, flush and close is checked, and only then is it renamed over the
// target: a failed, full-disk or killed write leaves the previous file as
// it was, and a symlink at the target is replaced, never written through.
// (No fsync: this guards against failures of the program and the disk's
// space, not against power loss.)
#pragma once

#include <filesystem>
#include <functional>
#include <string>

#include "nimbus/engine/result.h"

namespace nimbus {

// `write` writes the whole file to the path it is given.
Status writeFileAtomically(const std::filesystem::path& file,
                           const std::function<Status(const std::filesystem::path& temporary)>& write);
Status writeBytesAtomically(const std::filesystem::path& file, const void* bytes, size_t size);
Status writeTextAtomically(const std::filesystem::path& file, const std::string& text);

// Ok when a file can be created in `folder` (tried with a probe file);
// otherwise "cannot write to <folder>: <reason>". For checking an output
// folder before long work.
Status checkWritableFolder(const std::filesystem::path& folder);

}  // namespace nimbus
