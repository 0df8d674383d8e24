#include "nimbus/engine/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace nimbus {

namespace fs = std::filesystem;

namespace {

fs::path folderOf(const fs::path& file) { return file.parent_path().empty() ? fs::path(".") : file.parent_path(); }

}  // namespace

Status writeFileAtomically(const fs::path& file, const std::function<Status(const fs::path&)>& write) {
  // ".<stem>.partial-<pid><ext>": hidden, this process's, same format.
  std::string name(1, '.');
  name += file.stem().string();
  name += ".partial-" + std::to_string(getpid());
  name += file.extension().string();
  const fs::path temporary = folderOf(file) / name;
  Status written = write(temporary);
  std::error_code ec;
  if (!written) {
    fs::remove(temporary, ec);
    return written;
  }
  if (std::rename(temporary.c_str(), file.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    fs::remove(temporary, ec);
    return Error(file.string(), "", "cannot replace the file: " + why);
  }
  return Ok{};
}

Status writeBytesAtomically(const fs::path& file, const void* bytes, size_t size) {
  return writeFileAtomically(file, [&](const fs::path& temporary) -> Status {
    std::FILE* out = std::fopen(temporary.c_str(), "wb");
    if (!out) return Error(file.string(), "", std::string("cannot open for writing: ") + std::strerror(errno));
    const size_t put = std::fwrite(bytes, 1, size, out);
    const int writeErrno = errno;
    const bool flushed = std::fflush(out) == 0;
    const int flushErrno = errno;
    const bool closed = std::fclose(out) == 0;
    if (put != size || !flushed || !closed)
      return Error(file.string(), "", std::string("write failed: ") +
                                          std::strerror(put != size ? writeErrno : !flushed ? flushErrno : errno));
    return Ok{};
  });
}

Status writeTextAtomically(const fs::path& file, const std::string& text) {
  return writeBytesAtomically(file, text.data(), text.size());
}

Status checkWritableFolder(const fs::path& folder) {
  const fs::path probe = folderOf(folder / "x") / (".nimbus-probe-" + std::to_string(getpid()));
  const int fd = ::open(probe.c_str(), O_CREAT | O_EXCL | O_WRONLY, 0644);
  if (fd < 0) return Error("", "", "cannot write to " + folder.string() + ": " + std::strerror(errno));
  ::close(fd);
  ::unlink(probe.c_str());
  return Ok{};
}

}  // namespace nimbus
