#include "nimbus/engine/input_file.h"

namespace nimbus {

namespace fs = std::filesystem;

Status checkInputFile(const fs::path& file) {
  std::error_code ec;
  const fs::file_status s = fs::status(file, ec);
  if (ec || s.type() == fs::file_type::not_found) return Error(file.string(), "", "no such file");
  switch (s.type()) {
    case fs::file_type::regular: return Ok{};
    case fs::file_type::directory: return Error(file.string(), "", "is a directory, expected a file");
    case fs::file_type::fifo: return Error(file.string(), "", "is a FIFO, not a regular file");
    case fs::file_type::character:
    case fs::file_type::block: return Error(file.string(), "", "is a device, not a regular file");
    case fs::file_type::socket: return Error(file.string(), "", "is a socket, not a regular file");
    default: return Error(file.string(), "", "is not a regular file");
  }
}

Result<fs::path> resolveInside(const fs::path& folder, const std::string& reference, const std::string& referrer) {
  const fs::path ref(reference);
  if (ref.is_absolute())
    return Error(referrer, "", "'" + reference + "' is an absolute path, outside the folder " + folder.string() +
                                   " (refused: only files beside it or below may be read)");
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(folder.empty() ? fs::path(".") : folder, ec);
  const fs::path full = fs::weakly_canonical(base / ref, ec);
  if (ec) return Error(referrer, "", "'" + reference + "': " + ec.message());
  // Inside when base is a prefix of full, element by element.
  auto b = base.begin(), f = full.begin();
  for (; b != base.end() && f != full.end(); ++b, ++f)
    if (*b != *f) break;
  if (b != base.end() && !(b->empty() && std::next(b) == base.end()))
    return Error(referrer, "", "'" + reference + "' lies outside the folder " + base.string() +
                                   " (refused: only files beside it or below may be read)");
  return full;
}

}  // namespace nimbus
