// magcal/immutable_file.hpp — make a file or folder read-only for root too, for fault tests.
//
// Tests run as root, where chmod stops nothing. The immutable attribute (FS_IOC_SETFLAGS with
// FS_IMMUTABLE_FL) stops root's writes as well; the tests that need a write to fail use it.
#pragma once

#include <fcntl.h>
#include <linux/fs.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <string>

namespace magcal::test {

// Sets or clears the immutable attribute of `path`. False when the file system does not support
// it (the caller then skips: the fault cannot be made).
inline bool set_immutable(const std::string& path, bool on) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return false;
  int flags = 0;
  bool done = ioctl(fd, FS_IOC_GETFLAGS, &flags) == 0;
  if (done) {
    flags = on ? (flags | FS_IMMUTABLE_FL) : (flags & ~FS_IMMUTABLE_FL);
    done = ioctl(fd, FS_IOC_SETFLAGS, &flags) == 0;
  }
  ::close(fd);
  return done;
}

}  // namespace magcal::test
