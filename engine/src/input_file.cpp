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

namespace {

// 'text' (built by appending: GCC 12 warns falsely on "'" + std::string).
std::string quote(const std::string& text) {
  std::string q;
  q.reserve(text.size() + 2);
  q += '\'';
  q += text;
  q += '\'';
  return q;
}

bool isInside(const fs::path& base, const fs::path& full) {
  auto b = base.begin(), f = full.begin();
  for (; b != base.end() && f != full.end(); ++b, ++f)
    if (*b != *f) break;
  // A trailing separator leaves an empty last element of base.
  return b == base.end() || (b->empty() && std::next(b) == base.end());
}

std::string outside(const std::string& reference, const fs::path& base) {
  return quote(reference) + " lies outside the folder " + base.string() +
         " (refused: only files beside it or below may be read)";
}

}  // namespace

Status checkInsideFolder(const fs::path& folder, const fs::path& file, const std::string& referrer) {
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(folder.empty() ? fs::path(".") : folder, ec);
  const fs::path full = fs::weakly_canonical(file, ec);
  if (ec) return Error(referrer, "", quote(file.string()) + ": " + ec.message());
  if (!isInside(base, full)) return Error(referrer, "", outside(file.string(), base));
  return Ok{};
}

Result<fs::path> resolveInside(const fs::path& folder, const std::string& reference, const std::string& referrer) {
  const fs::path ref(reference);
  if (ref.is_absolute())
    return Error(referrer, "", quote(reference) + " is an absolute path, outside the folder " + folder.string() +
                                   " (refused: only files beside it or below may be read)");
  std::error_code ec;
  const fs::path base = fs::weakly_canonical(folder.empty() ? fs::path(".") : folder, ec);
  const fs::path full = fs::weakly_canonical(base / ref, ec);
  if (ec) return Error(referrer, "", quote(reference) + ": " + ec.message());
  if (!isInside(base, full)) return Error(referrer, "", outside(reference, base));
  return full;
}

}  // namespace nimbus
